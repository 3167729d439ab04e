"""core.quadrangulate.doublets: interior valence-2 vertices merged away, the mesh kept manifold."""
import numpy as np
import pytest
from meshes import grid

from core.mesh import validate
from core.mesh.quadmesh import topology_report
from core.pipeline import FieldRequest, QuadRequest, run
from core.quadrangulate.doublets import dissolve_doublets, without_doublets


def _doublet_vertices(quads: np.ndarray, num_vertices: int) -> int:
    """Vertices in exactly two quads that share both their edges at it."""
    count = 0
    for v in np.nonzero(np.bincount(quads.ravel(), minlength=num_vertices) == 2)[0]:
        a, b = [q for q in quads if v in q]
        count += len(set(a.tolist()) & set(b.tolist())) == 3
    return count


def test_a_doublet_in_a_grid_becomes_the_quad_it_splits():
    V, Q = grid(4, 4)  # 4 x 4 quads
    centre = 4
    p = Q[centre]
    v = len(V)
    V = np.vstack([V, V[p].mean(axis=0)])
    split = np.array([[v, p[0], p[1], p[2]], [v, p[2], p[3], p[0]]])  # share the edges v-p0 and v-p2
    Q2 = np.vstack([np.delete(Q, centre, axis=0), split])
    assert _doublet_vertices(Q2, len(V)) == 1
    merged, dissolved = dissolve_doublets(Q2, len(V))
    assert dissolved == 1 and len(merged) == len(Q)
    last = merged[-1].tolist()
    assert any(last == np.roll(p, k).tolist() for k in range(4))  # the original quad, same orientation
    before, after = topology_report(Q2, len(V)), topology_report(merged, len(V))
    assert after["boundary_edges"] == before["boundary_edges"] and after["consistently_oriented"]
    vertices, quads, n = without_doublets(V, Q2)
    assert n == 1 and len(vertices) == len(V) - 1 and quads.max() == len(vertices) - 1


def test_boundary_corners_of_valence_2_are_kept():
    V, Q = grid(3, 3)  # a corner is in one quad, the other boundary vertices in two sharing one edge
    merged, dissolved = dissolve_doublets(Q, len(V))
    assert dissolved == 0 and np.array_equal(merged, Q)


def _star_prism():
    """A ten-pointed star extruded, each cap a fan of long triangles from its centre (40 triangles)."""
    angles = np.linspace(0, 2 * np.pi, 11)[:-1]
    radius = np.where(np.arange(10) % 2 == 0, 1.0, 0.5)
    ring = np.stack([np.cos(angles) * radius, np.sin(angles) * radius], axis=1)
    n = len(ring)
    V = np.vstack([np.c_[ring, np.zeros(n)], np.c_[ring, np.full(n, 0.3)], [[0, 0, 0], [0, 0, 0.3]]])
    F = []
    for i in range(n):
        j = (i + 1) % n
        F += [[i, j, n + j], [i, n + j, n + i], [2 * n, j, i], [2 * n + 1, n + i, n + j]]
    return validate(V, np.asarray(F))


@pytest.mark.parametrize("symmetry", ["none", "auto"])
def test_a_coarse_cad_part_gets_no_doublets(symmetry):
    """Between the star's cones the extracted iso-lines bend back: four doublets before they were merged."""
    out = run(_star_prism(), FieldRequest("curvature"), QuadRequest(symmetry=symmetry))
    assert _doublet_vertices(out.quads, len(out.vertices)) == 0
    topology = out.quality["topology"]
    assert topology["closed"] and topology["manifold_edges"] and topology["consistently_oriented"]
    assert topology["euler_characteristic"] == 2
