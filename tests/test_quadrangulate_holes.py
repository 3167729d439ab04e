"""Hole filling in the quadrangulator's clean-up (core.quadrangulate.holes)."""
import numpy as np
import pytest
from meshes import cube, grid

from core.mesh.quadmesh import topology_report, triangulate_quads, valences
from core.quadrangulate.holes import boundary_loops, fill_holes


def _patch(n: int, patch: int) -> np.ndarray:
    """Ids of a patch × patch block of quads on the first cube side (quads ordered i-major)."""
    i0 = (n - patch) // 2
    return np.array([i * n + j for i in range(i0, i0 + patch) for j in range(i0, i0 + patch)])


def _no_degenerate(quads):
    s = np.sort(quads, axis=1)
    return not (s[:, 1:] == s[:, :-1]).any()


@pytest.mark.parametrize("n, patch, loop", [(6, 1, 4), (6, 2, 8), (8, 5, 20), (10, 8, 32)])
def test_closed_input_holes_are_filled(n, patch, loop):
    V, Q = cube(n)
    holed = np.delete(Q, _patch(n, patch), axis=0)
    assert [len(l) for l in boundary_loops(holed, V)] == [loop]
    V2, Q2, rep = fill_holes(V, triangulate_quads(Q), V, holed)
    topo = topology_report(Q2, len(V2))
    assert topo["closed"] and topo["manifold_edges"] and topo["consistently_oriented"]
    assert topo["euler_characteristic"] == 2
    assert rep["holes_filled"] == 1 and rep["hole_sizes"] == [loop] and rep["holes_left"] == []
    assert _no_degenerate(Q2)
    # new vertices lie on the input surface (the cube)
    assert (len(V2) == len(V)) == (loop == 4)
    assert np.abs(V2[len(V):]).max(axis=1) == pytest.approx(0.5)
    if loop == 8:  # a star with a valence-4 centre restores the grid's valences
        assert valences(Q2, len(V2))[len(V):].tolist() == [4]


def test_odd_holes_are_paired_by_a_strip_split_and_filled():
    nx = ny = 12
    V, Q = grid(nx, ny)
    q = lambda a, b: a * ny + b
    vid = lambda a, b: a * (ny + 1) + b
    # two holes at x = 5, y = 3 and y = 8; between them quads of columns 4 and 5 merged pairwise,
    # which makes each hole a 5-gon
    merged = [[vid(4, j), vid(6, j), vid(6, j + 1), vid(4, j + 1)] for j in range(4, 8)]
    drop = [q(5, 3), q(5, 8)] + [q(a, j) for a in (4, 5) for j in range(4, 8)]
    holed = np.concatenate([np.delete(Q, drop, axis=0), merged])
    sizes = sorted(len(l) for l in boundary_loops(holed, V))
    assert sizes == [5, 5, 48]
    V2, Q2, rep = fill_holes(V, triangulate_quads(Q), V, holed)
    assert rep["holes_found"] == 2 and rep["odd_holes_paired"] == 1
    assert rep["holes_filled"] == 2 and rep["hole_sizes"] == [6, 6] and rep["holes_left"] == []
    topo = topology_report(Q2, len(V2))
    assert topo["manifold_edges"] and topo["consistently_oriented"]
    # only the grid's own boundary is left
    assert [len(l) for l in boundary_loops(Q2, V2)] == [48]
    assert _no_degenerate(Q2)
    assert np.abs(V2[:, 2]).max() < 1e-12


def test_input_boundary_is_not_a_hole():
    V, Q = grid(6, 5)
    V2, Q2, rep = fill_holes(V, triangulate_quads(Q), V, Q)
    assert rep["holes_found"] == 0 and len(Q2) == len(Q)


def test_loops_meeting_at_a_vertex_are_separated():
    V, Q = cube(6)
    # two single-quad holes sharing one corner vertex
    holed = np.delete(Q, [2 * 6 + 2, 3 * 6 + 3], axis=0)
    assert sorted(len(l) for l in boundary_loops(holed, V)) == [4, 4]
    V2, Q2, rep = fill_holes(V, triangulate_quads(Q), V, holed)
    assert rep["holes_filled"] == 2
    assert topology_report(Q2, len(V2))["closed"]
