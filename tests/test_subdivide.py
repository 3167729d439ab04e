"""core.mesh.subdivide: Catmull–Clark on closed and open quad meshes."""
import numpy as np
import pytest
from meshes import body_quads, cube, grid, torus

from core.mesh.quadmesh import irregular_vertices, topology_report
from core.mesh.subdivide import catmull_clark


def _irregular_counts(Q, n):
    return {k: len(v) for k, v in irregular_vertices(Q, n).items()}


@pytest.mark.usefixtures("makehuman_body")
def test_body_keeps_closedness_euler_and_irregular_vertices():
    V, Q = body_quads()
    assert len(Q) == 13378
    before = topology_report(Q, len(V))
    assert before["closed"] and before["euler_characteristic"] == 2
    assert _irregular_counts(Q, len(V)) == {3: 164, 5: 156}
    V1, Q1 = catmull_clark(V, Q)
    assert len(Q1) == 4 * len(Q)
    after = topology_report(Q1, len(V1))
    assert after["closed"] and after["consistently_oriented"] and after["euler_characteristic"] == 2
    assert _irregular_counts(Q1, len(V1)) == {3: 164, 5: 156}


def test_cube_converges_inside_and_keeps_corners_irregular():
    V, Q = cube(2)
    V2, Q2 = catmull_clark(V, Q, steps=2)
    assert len(Q2) == 16 * len(Q)
    assert _irregular_counts(Q2, len(V2)) == {3: 8}
    r = np.linalg.norm(V2, axis=1)
    assert r.max() <= np.sqrt(3) / 2 + 1e-12  # CC is a convex-hull-preserving smoothing


def test_open_grid_keeps_boundary_and_planarity():
    V, Q = grid(4, 3, shear=0.3)
    V1, Q1 = catmull_clark(V, Q)
    rep = topology_report(Q1, len(V1))
    assert not rep["closed"] and rep["manifold_edges"] and rep["euler_characteristic"] == 1
    assert rep["boundary_edges"] == 2 * 2 * (4 + 3)
    assert np.allclose(V1[:, 2], 0)
    # a planar affine grid is reproduced exactly: subdivided points stay on the affine lattice
    lattice = np.linalg.solve(np.array([[1, 0.3], [0, 1]]), V1[:, :2].T).T * 2
    assert np.allclose(lattice, np.round(lattice), atol=1e-9)


def test_torus_euler_zero():
    V, Q = torus(12, 6, quads=True)
    V1, Q1 = catmull_clark(V, Q)
    rep = topology_report(Q1, len(V1))
    assert rep["closed"] and rep["euler_characteristic"] == 0 and _irregular_counts(Q1, len(V1)) == {}
