"""Stage 3: dual spanning tree, combing, and the pruned cut graph split into chains.

The dual tree (breadth-first over faces, one tree per component) fixes a combing c_f so that
the combed matching r'_e = r_e − c_g + c_f is 0 on every tree edge. The primal cut is every
interior edge the tree does not cross, pruned of dangling branches that end at neither a
singular vertex nor the boundary. The rest is split into chains between nodes (singular
vertices, boundary vertices, branch points); every chain carries one transition function.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from core.fields.matching import EdgeMatching


@dataclass
class CutGraph:
    combing: np.ndarray  # (m,) quarter turns applied to each face's frame
    r_combed: np.ndarray  # (k,) combed matching per interior edge of the EdgeMatching
    is_cut: np.ndarray  # (k,) bool, interior edge on the pruned cut
    chains: list[CutChain]
    nodes: np.ndarray  # vertex ids of the cut's nodes
    tree_components: int


def dual_tree(num_faces: int, m: EdgeMatching) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """BFS order, parent face and parent matching-edge id of every face (-1 at roots)."""
    k = len(m.f)
    adj = sp.coo_matrix((np.arange(1, k + 1, dtype=np.float64), (m.f, m.g)), shape=(num_faces, num_faces)).tocsr()
    adj = adj.maximum(adj.T)  # symmetric; a duplicate face pair keeps one of its edges
    ncomp, labels = csgraph.connected_components(adj, directed=False)
    roots = np.unique(labels, return_index=True)[1]
    orders, parents = [], np.full(num_faces, -1, dtype=np.int64)
    for root in roots:
        order, pred = csgraph.breadth_first_order(adj, int(root), directed=False, return_predecessors=True)
        orders.append(order)
        sel = order[1:]
        parents[sel] = pred[sel]
    order = np.concatenate(orders).astype(np.int64)
    child = np.nonzero(parents >= 0)[0]
    parent_edge = np.full(num_faces, -1, dtype=np.int64)
    if len(child):  # (a one-face mesh has no tree edges; empty fancy indexing would give a matrix)
        parent_edge[child] = np.asarray(adj[parents[child], child]).ravel().astype(np.int64) - 1
    return order, parents, parent_edge, ncomp


@numba.njit(cache=True)
def _comb(order, parents, parent_edge, ef, eg, r):
    c = np.zeros(len(parents), dtype=np.int64)
    for q in order:
        p = parents[q]
        if p < 0:
            continue
        e = parent_edge[q]
        if ef[e] == p:  # q is the slot-1 face g: c_g = c_f + r
            c[q] = (c[p] + r[e]) % 4
        else:  # q is f: c_f = c_g - r
            c[q] = (c[p] - r[e]) % 4
    return c


@numba.njit(cache=True)
def _prune(num_vertices, lo, hi, alive, protected):
    deg = np.zeros(num_vertices, dtype=np.int64)
    for e in range(len(lo)):
        if alive[e]:
            deg[lo[e]] += 1
            deg[hi[e]] += 1
    # vertex -> incident candidate edges (CSR)
    start = np.zeros(num_vertices + 1, dtype=np.int64)
    for e in range(len(lo)):
        if alive[e]:
            start[lo[e] + 1] += 1
            start[hi[e] + 1] += 1
    for v in range(num_vertices):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    inc = np.empty(start[-1], dtype=np.int64)
    for e in range(len(lo)):
        if alive[e]:
            inc[fill[lo[e]]] = e
            fill[lo[e]] += 1
            inc[fill[hi[e]]] = e
            fill[hi[e]] += 1
    stack = [v for v in range(num_vertices) if deg[v] == 1 and not protected[v]]
    while len(stack) > 0:
        v = stack.pop()
        if deg[v] != 1 or protected[v]:
            continue
        for k in range(start[v], start[v + 1]):
            e = inc[k]
            if alive[e]:
                alive[e] = False
                w = hi[e] if lo[e] == v else lo[e]
                deg[v] -= 1
                deg[w] -= 1
                if deg[w] == 1 and not protected[w]:
                    stack.append(w)
                break
    return alive


def build_cut(num_vertices: int, num_faces: int, edges: np.ndarray, m: EdgeMatching, singular: np.ndarray, boundary_vertex: np.ndarray) -> CutGraph:
    order, parents, parent_edge, ncomp = dual_tree(num_faces, m)
    combing = _comb(order, parents, parent_edge, m.f, m.g, m.r)
    r_combed = (m.r - combing[m.g] + combing[m.f]) % 4
    in_tree = np.zeros(len(m.f), dtype=bool)
    in_tree[parent_edge[parent_edge >= 0]] = True
    lo, hi = edges[m.edge, 0], edges[m.edge, 1]
    is_cut = _prune(num_vertices, lo, hi, ~in_tree, singular | boundary_vertex)
    chains, nodes = _chains(num_vertices, lo, hi, is_cut, singular | boundary_vertex)
    return CutGraph(combing, r_combed, is_cut, chains, nodes, ncomp)


@dataclass(frozen=True)
class CutChain:
    """A maximal path of the cut between two nodes: matching ids ``edges``, ``dirs`` +1 where it runs lo->hi, else -1."""

    edges: np.ndarray
    dirs: np.ndarray
    start: int
    end: int


def _chains(num_vertices: int, lo: np.ndarray, hi: np.ndarray, is_cut: np.ndarray, special: np.ndarray) -> tuple[list[CutChain], np.ndarray]:
    """Split the cut into maximal paths between nodes (degree != 2 or special vertices)."""
    cut = np.nonzero(is_cut)[0]
    deg = np.bincount(np.concatenate([lo[cut], hi[cut]]), minlength=num_vertices)
    node = (deg > 0) & ((deg != 2) | special)
    incident: dict[int, list[int]] = {}
    for e in cut.tolist():
        incident.setdefault(int(lo[e]), []).append(e)
        incident.setdefault(int(hi[e]), []).append(e)
    used = np.zeros(len(lo), dtype=bool)
    chains = []

    def walk(start: int, first: int) -> CutChain:
        ids, dirs, v, e = [], [], start, first
        while True:
            used[e] = True
            forward = lo[e] == v
            ids.append(e)
            dirs.append(1 if forward else -1)
            v = int(hi[e] if forward else lo[e])
            if node[v]:
                return CutChain(np.asarray(ids), np.asarray(dirs), start, v)
            nxt = [x for x in incident[v] if not used[x]]
            if not nxt:  # closed loop back to the start vertex
                return CutChain(np.asarray(ids), np.asarray(dirs), start, v)
            e = nxt[0]

    for v in np.nonzero(node)[0].tolist():
        for e in incident[v]:
            if not used[e]:
                chains.append(walk(v, e))
    # loops without any node: make their first vertex a node
    for e in cut.tolist():
        if not used[e]:
            v = int(lo[e])
            node[v] = True
            chains.append(walk(v, e))
    return chains, np.nonzero(node)[0]
