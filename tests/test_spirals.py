"""Spiral sequences: starts, ring structure, orientation, padding, speed."""

import numpy as np
import pytest
from meshes import grid, sphere, torus

from core.learned.spirals import one_rings, spirals, triangle_spirals, vertex_spirals


def _directed_edges(F):
    return {(int(a), int(b)) for f in F for a, b in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0]))}


def test_vertex_spiral_starts_at_vertex_and_walks_rings():
    V, F = torus()  # regular valence 6: ring sizes 6 and 12
    vs = vertex_spirals(F, len(V), k=19)
    assert vs.shape == (len(V), 19)
    assert (vs[:, 0] == np.arange(len(V))).all()
    rings = one_rings(F, len(V))
    for v in (0, 17, 500):
        assert set(vs[v, 1:7]) == set(rings[v])
        two_ring = set().union(*(set(rings[w]) for w in rings[v])) - set(rings[v]) - {v}
        assert set(vs[v, 7:19]) == two_ring
        assert len(set(vs[v])) == 19


def test_one_rings_are_counter_clockwise():
    # consecutive neighbours (a, b) of centre c close a face c -> a -> b in its winding
    V, F = sphere(2)
    directed = _directed_edges(F)
    for c, ring in enumerate(one_rings(F, len(V))):
        for a, b in zip(ring, np.roll(ring, -1)):
            assert (c, int(a)) in directed and (int(a), int(b)) in directed


def test_flipping_the_mesh_reverses_the_turn():
    V, F = sphere(2)
    ring = one_rings(F, len(V))[5]
    flipped = one_rings(F[:, ::-1], len(V))[5]
    assert set(ring) == set(flipped)
    # same cyclic sequence read backwards
    i = int(np.nonzero(flipped == ring[0])[0][0])
    assert list(np.roll(flipped[::-1], i + 1)) == list(ring)


def test_vertex_spirals_turn_consistently_beyond_the_first_ring():
    V, F = torus()
    vs = vertex_spirals(F, len(V), k=19)
    directed = _directed_edges(F)
    # the second ring (elements 7..18) is walked as a path turning the same way as the first
    for v in range(len(V)):
        ring2 = vs[v, 7:19]
        assert all((int(a), int(b)) in directed for a, b in zip(ring2[:-1], ring2[1:]))


def test_triangle_spirals_start_with_the_face():
    V, F = torus()
    ts = triangle_spirals(F, len(V))
    assert ts.shape == (len(F), 20)
    assert (ts[:, :3] == F).all()
    rings = one_rings(F, len(V))
    for f in (0, 100, 999):
        around = set().union(*(set(rings[int(c)]) for c in F[f])) - set(F[f].tolist())
        assert set(ts[f, 3 : 3 + len(around)]) == around
        assert len(set(ts[f])) == 20


def test_boundary_and_padding():
    V, F = grid(4, 3, quads=False)
    vs, ts = spirals(F, len(V))
    assert vs.min() >= 0 and vs.max() < len(V) and ts.max() < len(V)
    # a corner of the grid: the one-ring is an open fan starting on the boundary
    corner = one_rings(F, len(V))[0]
    assert len(corner) in (2, 3)
    # a lone triangle: the spiral repeats its three vertices
    tri = triangle_spirals(np.array([[0, 1, 2]]), 3, k=8)
    assert tri.tolist() == [[0, 1, 2, 0, 1, 2, 0, 1]]
    one = vertex_spirals(np.array([[0, 1, 2]]), 3, k=5)
    assert one[1].tolist() == [1, 2, 0, 1, 2]


@pytest.mark.timeout(120)  # a hang guard; bench/infer.py times the spirals
def test_spirals_of_a_40k_vertex_sphere():
    V, F = sphere(6)  # 40962 vertices, 81920 faces
    vs, ts = spirals(F, len(V))
    assert vs.shape == (len(V), 20) and ts.shape == (len(F), 20)
    assert all(len(set(r)) == 20 for r in vs[::997])


def test_reference_direction_picks_the_spiral_start():
    V, F = sphere(3)
    plain, _ = spirals(F, len(V))
    up, _ = spirals(F, len(V), vertices=V, reference=(0.0, 0.0, 1.0))
    # same rings, same turn, different start: the first neighbour points most upwards
    rings = one_rings(F, len(V))
    assert all(set(a[: 1 + len(r)]) == set(b[: 1 + len(r)]) for a, b, r in zip(plain, up, rings))
    d = V[up[:, 1]] - V
    cos = d[:, 2] / np.linalg.norm(d, axis=1)
    for v in range(0, len(V), 50):
        dv = V[rings[v]] - V[v]
        assert cos[v] == pytest.approx((dv[:, 2] / np.linalg.norm(dv, axis=1)).max())
    with pytest.raises(ValueError):
        spirals(F, len(V), reference=(0.0, 0.0, 1.0))
