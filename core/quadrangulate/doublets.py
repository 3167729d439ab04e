"""Dissolve doublets: an interior vertex of valence 2, whose two quads share both its edges.

Extraction can leave one where an iso-line bends back on itself between two cones. The two quads
(v, a, x, b) and (v, b, y, a) then fold around v (one of them has an angle above 180° there, and
split into triangles they can overlap), yet the mesh stays manifold. Dropping v and merging the two
into the quad (a, x, b, y) uses only edges the two already had, so the mesh stays manifold and
consistently oriented; a and b lose one quad each. Merging can make new doublets, so it repeats.
"""
from __future__ import annotations

import numpy as np


def dissolve_doublets(quads: np.ndarray, num_vertices: int) -> tuple[np.ndarray, int]:
    """(quads (q', 4) without doublets, the number dissolved); the dropped vertices are left unused.

    Inputs: ``quads`` (q, 4) int, consistently oriented; ``num_vertices`` their vertex count.
    """
    quads = np.asarray(quads, np.int64).reshape(-1, 4).copy()
    alive = np.ones(len(quads), dtype=bool)
    dissolved = 0
    while True:
        merged = _merge_round(quads, alive, num_vertices)
        if merged == 0:
            return quads[alive], dissolved
        dissolved += merged


def _merge_round(quads: np.ndarray, alive: np.ndarray, num_vertices: int) -> int:
    """Merge the doublets of the live quads that share no quad with each other, in place; returns how many."""
    live = np.nonzero(alive)[0]
    corners = quads[live].ravel()
    valence = np.bincount(corners, minlength=num_vertices)
    at = np.nonzero(valence[corners] == 2)[0]  # corners (quad, slot) at a valence-2 vertex
    if len(at) == 0:
        return 0
    order = np.argsort(corners[at], kind="stable")
    pairs = at[order].reshape(-1, 2)  # the two corners of each valence-2 vertex
    qa, ia = live[pairs[:, 0] // 4], pairs[:, 0] % 4
    qb, ib = live[pairs[:, 1] // 4], pairs[:, 1] % 4
    a, x, b = quads[qa, (ia + 1) % 4], quads[qa, (ia + 2) % 4], quads[qa, (ia + 3) % 4]
    y = quads[qb, (ib + 2) % 4]
    # both edges of v shared: the second quad runs v -> b -> y -> a
    shared = (quads[qb, (ib + 1) % 4] == b) & (quads[qb, (ib + 3) % 4] == a) & (x != y) & (qa != qb)
    chosen = []
    used = np.zeros(len(quads), dtype=bool)
    for k in np.nonzero(shared)[0]:  # one merge per quad a round: a quad may hold two valence-2 vertices
        if not (used[qa[k]] or used[qb[k]]):
            used[qa[k]] = used[qb[k]] = True
            chosen.append(k)
    chosen = np.asarray(chosen, np.int64)
    if len(chosen) == 0:
        return 0
    quads[qa[chosen]] = np.stack([a[chosen], x[chosen], b[chosen], y[chosen]], axis=1)
    alive[qb[chosen]] = False
    return len(chosen)


def without_doublets(vertices: np.ndarray, quads: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """:func:`dissolve_doublets`, then the dropped vertices removed (the others keep their order)."""
    quads, dissolved = dissolve_doublets(quads, len(vertices))
    if dissolved == 0:
        return vertices, quads, 0
    used, inverse = np.unique(quads, return_inverse=True)
    return vertices[used], inverse.reshape(-1, 4), dissolved
