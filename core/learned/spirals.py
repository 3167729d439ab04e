"""Spiral sequences on triangle meshes (SpiralNet, Lim et al. 2018).

A spiral enumerates a neighbourhood outward, ring by ring, always turning the same
way around the surface normal (counter-clockwise for consistently oriented faces),
so a fully connected layer over the k elements is a convolution with a fixed
orientation. Vertex spirals start at the vertex itself; triangle spirals start with
the triangle's three vertices in face order. Short neighbourhoods (tiny components)
are padded by repeating the sequence from its start.

Everything is numba-compiled: ~0.1 s for 32k vertices once compiled.
"""
from __future__ import annotations

import numba
import numpy as np

from core.learned.config import DEFAULT_LENGTH


@numba.njit(cache=True)
def _one_rings(faces: np.ndarray, num_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR (offsets, neighbours) of each vertex's one-ring, counter-clockwise.

    In face (a, b, c) the corner at a sends b to c; chaining these "next" links
    around a vertex gives its neighbours in rotational order. At a boundary vertex
    the walk starts at the neighbour that has no predecessor.
    """
    m = faces.shape[0]
    deg = np.zeros(num_vertices + 1, np.int64)
    for f in range(m):
        for k in range(3):
            deg[faces[f, k] + 1] += 1
    start = np.cumsum(deg)
    # per corner: (from neighbour, to neighbour), grouped by centre vertex
    src = np.empty(3 * m, np.int64)
    dst = np.empty(3 * m, np.int64)
    fill = start[:-1].copy()
    for f in range(m):
        for k in range(3):
            a, b, c = faces[f, k], faces[f, (k + 1) % 3], faces[f, (k + 2) % 3]
            src[fill[a]] = b
            dst[fill[a]] = c
            fill[a] += 1
    # a ring has one more neighbour than corners at a boundary vertex
    ring_off = np.zeros(num_vertices + 1, np.int64)
    for v in range(num_vertices):
        s, e = start[v], start[v + 1]
        open_fan = 0
        for i in range(s, e):
            found = False
            for j in range(s, e):
                if dst[j] == src[i]:
                    found = True
                    break
            if not found:
                open_fan += 1
        ring_off[v + 1] = ring_off[v] + (e - s) + open_fan
    ring = np.full(ring_off[-1], -1, np.int64)
    used = np.zeros(3 * m, np.bool_)
    for v in range(num_vertices):
        s, e = start[v], start[v + 1]
        out = ring_off[v]
        remaining = e - s
        while remaining > 0:
            # start a fan at a corner whose "from" neighbour nobody points to, else anywhere
            first = -1
            for i in range(s, e):
                if used[i]:
                    continue
                has_pred = False
                for j in range(s, e):
                    if not used[j] and dst[j] == src[i]:
                        has_pred = True
                        break
                if not has_pred:
                    first = i
                    break
            closed = first < 0
            if closed:
                for i in range(s, e):
                    if not used[i]:
                        first = i
                        break
            cur = first
            ring[out] = src[cur]
            out += 1
            while cur >= 0:
                used[cur] = True
                remaining -= 1
                nxt = dst[cur]
                cur = -1
                for j in range(s, e):
                    if not used[j] and src[j] == nxt:
                        cur = j
                        break
                if cur >= 0 or not closed:
                    if out < ring_off[v + 1]:
                        ring[out] = nxt
                        out += 1
        # closed fans wrote their first neighbour once; trim unused slots by repeating
        for i in range(out, ring_off[v + 1]):
            ring[i] = ring[ring_off[v]]
    return ring_off, ring


@numba.njit(cache=True)
def _grow(seed: np.ndarray, ring_off: np.ndarray, ring: np.ndarray, k: int, mark: np.ndarray, stamp: int) -> np.ndarray:
    """Spiral of length k from an ordered seed: ring by ring, each vertex's ring rotated to continue the turn."""
    out = np.empty(k, np.int64)
    n = 0
    for i in range(seed.shape[0]):
        if n < k:
            out[n] = seed[i]
            n += 1
        mark[seed[i]] = stamp
    lo = 0
    while n < k:
        hi = n
        if lo == hi:
            break
        for idx in range(lo, hi):
            w = out[idx]
            s, e = ring_off[w], ring_off[w + 1]
            d = e - s
            # continue counter-clockwise from the last already-visited neighbour
            rot = 0
            for j in range(d):
                if mark[ring[s + j]] == stamp and mark[ring[s + (j + 1) % d]] != stamp:
                    rot = (j + 1) % d
                    break
            for j in range(d):
                u = ring[s + (rot + j) % d]
                if mark[u] != stamp:
                    mark[u] = stamp
                    if n < k:
                        out[n] = u
                        n += 1
            if n >= k:
                break
        lo = hi
    # tiny components: repeat the sequence from its start
    filled = n
    for i in range(n, k):
        out[i] = out[(i - filled) % filled]
    return out


@numba.njit(cache=True)
def _vertex_spirals(ring_off, ring, num_vertices, k):
    out = np.empty((num_vertices, k), np.int64)
    mark = np.zeros(num_vertices, np.int64)
    seed = np.empty(1, np.int64)
    for v in range(num_vertices):
        seed[0] = v
        out[v] = _grow(seed, ring_off, ring, k, mark, v + 1)
    return out


@numba.njit(cache=True)
def _triangle_spirals(faces, ring_off, ring, num_vertices, k):
    m = faces.shape[0]
    out = np.empty((m, k), np.int64)
    mark = np.zeros(num_vertices, np.int64)
    seed = np.empty(3, np.int64)
    for f in range(m):
        seed[0], seed[1], seed[2] = faces[f, 0], faces[f, 1], faces[f, 2]
        out[f] = _grow(seed, ring_off, ring, k, mark, f + 1)
    return out


def _start_towards(ring_off: np.ndarray, ring: np.ndarray, faces: np.ndarray, vertices: np.ndarray, reference) -> np.ndarray:
    """Rotate every closed one-ring to start at the neighbour pointing most along ``reference``.

    The spiral's start is otherwise arbitrary (storage order); starting towards a fixed
    direction makes the k spiral slots mean the same thing at every vertex. Rings of
    boundary vertices (open fans) keep their start on the boundary.
    """
    n = len(ring_off) - 1
    sizes = np.diff(ring_off)
    closed = sizes == np.bincount(faces.ravel(), minlength=n)
    centre = np.repeat(np.arange(n), sizes)
    d = vertices[ring] - vertices[centre]
    score = (d @ np.asarray(reference, np.float64)) / np.maximum(np.linalg.norm(d, axis=1), 1e-300)
    order = np.lexsort((-score, centre))
    shift = np.zeros(n, np.int64)
    has = sizes > 0
    shift[has] = order[ring_off[:-1][has]] - ring_off[:-1][has]
    shift[~closed] = 0
    j = np.arange(len(ring)) - ring_off[centre]
    return ring[ring_off[centre] + (j + shift[centre]) % np.maximum(sizes[centre], 1)]


def _rings(faces: np.ndarray, num_vertices: int, vertices, reference) -> tuple[np.ndarray, np.ndarray]:
    off, ring = _one_rings(faces, int(num_vertices))
    if reference is not None:
        if vertices is None:
            raise ValueError("a spiral reference direction needs the vertex positions")
        ring = _start_towards(off, ring, faces, np.asarray(vertices, np.float64), reference)
    return off, ring


def one_rings(faces: np.ndarray, num_vertices: int) -> list[np.ndarray]:
    """Counter-clockwise one-ring of every vertex (for inspection and tests)."""
    off, ring = _one_rings(np.ascontiguousarray(faces, np.int64), int(num_vertices))
    return [ring[off[v] : off[v + 1]] for v in range(num_vertices)]


def vertex_spirals(faces: np.ndarray, num_vertices: int, k: int = DEFAULT_LENGTH) -> np.ndarray:
    """(n, k) spirals: element 0 is the vertex, then its rings counter-clockwise."""
    faces = np.ascontiguousarray(faces, np.int64)
    off, ring = _one_rings(faces, int(num_vertices))
    return _vertex_spirals(off, ring, int(num_vertices), int(k))


def triangle_spirals(faces: np.ndarray, num_vertices: int, k: int = DEFAULT_LENGTH) -> np.ndarray:
    """(m, k) spirals: elements 0..2 are the face's vertices, then the rings around it."""
    faces = np.ascontiguousarray(faces, np.int64)
    off, ring = _one_rings(faces, int(num_vertices))
    return _triangle_spirals(faces, off, ring, int(num_vertices), int(k))


def spirals(faces: np.ndarray, num_vertices: int, k: int = DEFAULT_LENGTH, vertices: np.ndarray | None = None,
            reference=None) -> tuple[np.ndarray, np.ndarray]:
    """Vertex and triangle spirals sharing one one-ring computation.

    With ``vertices`` and a ``reference`` direction, every interior vertex's spiral
    starts at the neighbour that points most along it (see :func:`_start_towards`).
    """
    faces = np.ascontiguousarray(faces, np.int64)
    off, ring = _rings(faces, num_vertices, vertices, reference)
    return _vertex_spirals(off, ring, int(num_vertices), int(k)), _triangle_spirals(faces, off, ring, int(num_vertices), int(k))
