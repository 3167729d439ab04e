"""Move a frame field's singular vertices (cones) to prescribed vertices, keeping the field elsewhere.

The index of a vertex is set by the matchings r_e of its one-ring edges (:mod:`core.fields.matching`):
adding one quarter turn to r_e on the edge (a, b) moves index ¼ from a to b. So a cone travels along
a path of edges, and a pair of opposite cones is made (or removed) along a path between its two
vertices. Which existing cone goes to which prescribed one is an assignment of least total path
length (cones farther apart than ``reach`` are left where they are). The cross angles are then
turned by the smoothest turn field that takes up the quarter turns added to the matchings, held
near the given directions:

    min_φ  Σ_e (φ_f − φ_g − t_e π/2)²  +  λ Σ_f w_f (a_f / ā) (φ_f − k_f π/2)²

with t_e the quarter turns added on edge e, φ_f the turn of face f's frame, k_f the quarter turn
nearest to it (chosen again after each solve) and w_f = 1 except near the new cones (FREE_FACTOR),
where the turn a cone brings must spread around it. Where nothing moved, φ = 0: the field's own
variation is kept everywhere, and changes only around the paths. Every frame keeps its lengths
and skew; only its direction turns by φ_f.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linear_sum_assignment
from scipy.sparse.csgraph import dijkstra
from scipy.sparse.linalg import cg

from core.fields import matching
from core.fields.frame_field import FrameField
from core.fields.frame_matrices import frame_matrices
from core.mesh import TriMesh

#: weight λ of the given directions against smoothness across edges
HOLD_WEIGHT = 0.3
#: ... times this within FREE_RINGS face rings of the new field's cones, so that the turn a cone
#: brings spreads around it instead of piling up on the last edge of its path
FREE_FACTOR = 0.01
FREE_RINGS = 2
#: solves, each after choosing every face's quarter turn k_f anew
ROUNDS = 3
#: sources whose distances are found together in the cone assignment (a dense (chunk, vertices) array each)
ASSIGN_CHUNK = 16
#: conjugate-gradient tolerance (relative residual) and step limit of each solve
SOLVE_TOLERANCE = 1e-8
SOLVE_STEPS = 2000


@dataclass
class ConeMove:
    """What :func:`relocate_cones` did (the new field's cones: :func:`core.fields.singularities.field_singularities`).

    ``moved``: units of index ¼ sent along a path; ``left``: units on the sending side with no partner within
    reach (a positive cone of the field or a prescribed negative one, left as it was)."""

    moved: int
    left: int


def relocate_cones(mesh: TriMesh, ff: FrameField, targets: np.ndarray, target_index4: np.ndarray, reach: float,
                   hold: float = HOLD_WEIGHT) -> tuple[FrameField, ConeMove]:
    """``ff`` with its cones moved to ``targets`` (vertex ids, (c,)) of index ``target_index4``/4 ((c,) ints).

    ``reach`` (mesh units) is the longest path a unit of index travels; a cone with no prescribed cone
    within reach stays, and a prescribed cone with none stays unmade.
    """
    V, F = mesh.vertices, mesh.faces
    frames, topo = mesh.frames, mesh.topology
    A, _ = frame_matrices(frames.to_local(ff.u), frames.to_local(ff.v))
    m = matching.compute_matchings(V, frames, topo, A)
    boundary = mesh.boundary_vertices
    index4, _ = matching.vertex_indices(V, F, topo, A, m, boundary)
    ends = topo.edges[m.edge]  # sorted pairs in np.unique order, so their keys are sorted
    graph = interior_graph(V, ends, boundary, len(V))

    target_index4 = np.asarray(target_index4, np.int64)
    keep = ~boundary[targets] & (target_index4 != 0)
    sources, sinks = _charges(index4, np.asarray(targets, np.int64)[keep], target_index4[keep])
    pairs = _assign(graph, sources, sinks, reach)
    if not pairs:
        return ff, ConeMove(moved=0, left=len(sources))
    steps = np.concatenate([np.stack([path[:-1], path[1:]], 1) for _, _, path in pairs])
    lo, hi = steps.min(axis=1), steps.max(axis=1)
    k = np.searchsorted(ends[:, 0] * len(V) + ends[:, 1], lo * len(V) + hi)  # the interior edge of each step
    turns = np.zeros(len(m.edge), np.int64)  # quarter turns added to r_e
    np.add.at(turns, k, np.where(steps[:, 0] == lo, 1, -1))  # index ¼ leaves the step's first vertex

    intended = index4.copy()
    for a, b, _ in pairs:
        intended[a] -= 1
        intended[b] += 1
    weight = hold * frames.area / float(np.mean(frames.area))
    weight[_rings(F, intended != 0, FREE_RINGS)] *= FREE_FACTOR
    phi = _solve_turns(len(F), m.f, m.g, -turns * (np.pi / 2), weight)
    c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
    rot = lambda w: np.concatenate([c * w[:, :1] - s * w[:, 1:], s * w[:, :1] + c * w[:, 1:]], axis=1)
    out = FrameField(ff.frames, rot(ff.local_u), rot(ff.local_v), [], dict(ff.provenance))
    return out, ConeMove(moved=len(pairs), left=len(sources) - len(pairs))


def interior_graph(V: np.ndarray, edges: np.ndarray, boundary: np.ndarray, n: int) -> sp.csr_matrix:
    """Edge-length graph over the interior edges whose two ends are interior vertices."""
    ok = ~boundary[edges].any(axis=1)
    e = edges[ok]
    w = np.linalg.norm(V[e[:, 0]] - V[e[:, 1]], axis=1)
    g = sp.coo_matrix((w, (e[:, 0], e[:, 1])), shape=(n, n))
    return (g + g.T).tocsr()


def _charges(index4: np.ndarray, targets: np.ndarray, target_index4: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit charges to move: sources (where index ¼ must leave) and sinks (where it must arrive).

    A positive cone of the field is a source, a negative one a sink; a prescribed positive cone is
    a sink, a prescribed negative one a source. Where a prescribed cone already sits on a cone of
    the field, the two cancel.
    """
    want = np.zeros_like(index4)
    np.add.at(want, targets, target_index4)
    diff = index4 - want  # > 0: index to send away, < 0: index to receive
    src = np.repeat(np.nonzero(diff > 0)[0], diff[diff > 0])
    dst = np.repeat(np.nonzero(diff < 0)[0], -diff[diff < 0])
    return src, dst


def _assign(graph: sp.csr_matrix, sources: np.ndarray, sinks: np.ndarray, reach: float) -> list[tuple[int, int, np.ndarray]]:
    """(source, sink, path of vertices from source to sink) pairs of least total path length, each within ``reach``.

    The distances are found ASSIGN_CHUNK sources at a time and only those to the sinks kept, and the paths
    again for the assigned sources alone: dijkstra's outputs are dense (sources, vertices) arrays, hundreds
    of megabytes for all of a 200k-face body's cones at once. A source sending several units (a pole) is
    searched once.
    """
    if len(sources) == 0 or len(sinks) == 0:
        return []
    uniq, inv = np.unique(sources, return_inverse=True)
    to_sinks = np.concatenate([dijkstra(graph, indices=uniq[k:k + ASSIGN_CHUNK], limit=reach)[:, sinks]
                               for k in range(0, len(uniq), ASSIGN_CHUNK)])
    cost = to_sinks[inv]
    big = 10.0 * reach
    cost = np.where(np.isfinite(cost), cost, big)
    rows, cols = linear_sum_assignment(cost)
    chosen = [(int(sources[i]), int(sinks[j])) for i, j in zip(rows, cols) if cost[i, j] < big]
    pred_of = {a: dijkstra(graph, indices=a, limit=reach, return_predecessors=True)[1] for a in {a for a, _ in chosen}}
    return [(a, b, np.asarray(_path(pred_of[a], a, b))) for a, b in chosen]


def _path(pred: np.ndarray, a: int, b: int) -> list[int]:
    path = [b]
    while path[-1] != a:
        path.append(int(pred[path[-1]]))
    return path[::-1]


def _rings(F: np.ndarray, vertices: np.ndarray, rings: int) -> np.ndarray:
    """(m,) bool: faces within ``rings`` face rings of the marked ``vertices`` (n,) bool."""
    marked = vertices.copy()
    near = np.zeros(len(F), dtype=bool)
    for _ in range(rings):
        near = marked[F].any(axis=1)
        marked[F[near].ravel()] = True
    return near


def _solve_turns(n_faces: int, f: np.ndarray, g: np.ndarray, delta: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Per-face turns φ minimising the energy in the module docstring.

    The hold term bounds the system's condition number (about 1 + 2·(largest face degree)/λ), so
    conjugate gradients with a Jacobi preconditioner solve it in a few dozen steps at any mesh size.
    """
    k = len(f)
    D = sp.coo_matrix((np.r_[np.ones(k), -np.ones(k)], (np.r_[np.arange(k), np.arange(k)], np.r_[f, g])),
                      shape=(k, n_faces)).tocsr()
    K = (D.T @ D + sp.diags(w)).tocsr()
    jacobi = sp.diags(1.0 / K.diagonal())
    quarter = np.zeros(n_faces)
    phi = np.zeros(n_faces)
    for _ in range(ROUNDS):
        phi, _ = cg(K, -D.T @ delta + w * quarter, x0=phi, rtol=SOLVE_TOLERANCE, maxiter=SOLVE_STEPS, M=jacobi)
        quarter = np.rint(phi / (np.pi / 2)) * (np.pi / 2)
    return phi
