"""Closing small holes the extractor leaves in a quad mesh, so that a closed input gives a closed output.

Where the parametrization folds, the extractor drops the cycles it cannot make into quads and
leaves a boundary loop the input does not have. Such a loop is a hole when the input is closed,
or, for an open input, when all its vertices are farther than ``HOLE_DISTANCE`` median edge
lengths from the input's boundary. Holes are closed with quads only:

- odd loops come in pairs (a quad mesh has an even number of boundary edges); a strip of quads
  running from an odd hole to another hole is split lengthwise, which adds one edge to each (a
  strip that ends at an even hole passes the oddness on, for when no strip joins two odd ones);
- loops longer than ``MAX_STAR`` are split along a chord of new vertices into two even loops;
- an even loop of 4 becomes one quad, a longer one a star of n/2 quads around a centre vertex
  (the loop's mean projected onto the input), starting at the vertex that gives the flatter,
  more convex quads.

Filled quads run against the neighbouring quads' boundary edges, so orientation stays
consistent; a loop whose filling would break manifoldness is left and reported.
"""
from __future__ import annotations

import igl
import numpy as np

from core.mesh import edge_topology, median_edge_length, unique_pairs

#: an output loop counts as a hole of an open input only this many median edge lengths from its boundary
HOLE_DISTANCE = 0.5
#: even loops up to this length get a star; longer ones are split first
MAX_STAR = 16
#: longest quad strip split to fix the parity of two odd holes
MAX_STRIP = 400
#: strip splits tried while fixing parities (a strip to an even hole moves the oddness, so keep it bounded)
MAX_PARITY_SPLITS = 8


class HalfEdges:
    """The directed edges a→b of quads, looked up by binary search on sorted keys (no dict over the mesh).

    ``find(a, b)`` gives (quad, slot) of the edge a→b or None; ``boundary()`` the edges whose
    reverse is missing. Vertex ids beyond the quads' (vertices added later) are never found.
    """

    def __init__(self, quads: np.ndarray):
        quads = np.asarray(quads, np.int64)
        self.n = int(quads.max()) + 1 if quads.size else 0
        keys = (quads * self.n + np.roll(quads, -1, 1)).ravel()
        self._order = np.argsort(keys, kind="stable")
        self._keys = keys[self._order]
        self._quads = quads

    def _slots(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Flat slot 4q + k of each edge a→b, or -1."""
        a, b = np.asarray(a, np.int64), np.asarray(b, np.int64)
        valid = (a >= 0) & (a < self.n) & (b >= 0) & (b < self.n)
        key = np.where(valid, a * self.n + b, -1)
        i = np.minimum(np.searchsorted(self._keys, key), max(len(self._keys) - 1, 0))
        found = valid & (len(self._keys) > 0) & (self._keys[i] == key)
        return np.where(found, self._order[i], -1)

    def find(self, a: int, b: int) -> tuple[int, int] | None:
        slot = int(self._slots(a, b))
        return None if slot < 0 else divmod(slot, 4)

    def contains_any(self, edges: np.ndarray) -> bool:
        edges = np.asarray(edges, np.int64).reshape(-1, 2)
        return bool((self._slots(edges[:, 0], edges[:, 1]) >= 0).any())

    def boundary(self) -> list[tuple[int, int]]:
        """Edges a→b (as int pairs) whose reverse b→a is no quad's edge."""
        a, b = self._quads.ravel(), np.roll(self._quads, -1, 1).ravel()
        lonely = self._slots(b, a) < 0
        return list(zip(a[lonely].tolist(), b[lonely].tolist()))


def fill_holes(tri_vertices: np.ndarray, tri_faces: np.ndarray, vertices: np.ndarray, quads: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict]:
    """(vertices, quads, report) with the holes closed; see the module docstring.

    ``quads`` must be manifold and consistently oriented (the extractor guarantees both). The
    report lists the sizes of the holes filled, the odd holes paired by strip splits, and the
    loops left open (input boundaries are not counted).
    """
    tv = np.asarray(tri_vertices, np.float64)
    tf = np.asarray(tri_faces, np.int64)
    vertices = np.asarray(vertices, np.float64)
    quads = np.asarray(quads, np.int64)
    report = {"holes_found": 0, "holes_filled": 0, "hole_sizes": [], "odd_holes_paired": 0, "holes_left": []}
    if len(quads) == 0:
        return vertices, quads, report
    if not _has_boundary(quads):
        return vertices, quads, report
    median = median_edge_length(vertices, quads)
    is_hole = _hole_test(tv, tf, HOLE_DISTANCE * median)
    holes = [loop for loop in boundary_loops(quads, vertices) if is_hole(vertices[loop])]
    report["holes_found"] = len(holes)
    if not holes:
        return vertices, quads, report

    project = _Projector(tv, tf)
    if sum(len(h) % 2 for h in holes) >= 2:
        vertices, quads, paired = _pair_odd_holes(vertices, quads, holes, project)
        report["odd_holes_paired"] = paired
        holes = [loop for loop in boundary_loops(quads, vertices) if is_hole(vertices[loop])]

    points = [vertices]
    count = len(vertices)
    new_quads = [quads]
    existing, added_edges = HalfEdges(quads), set()
    for loop in holes:
        n = len(loop)
        if n % 2 or len(set(loop.tolist())) != n:
            report["holes_left"].append({"size": int(n), "reason": "odd length" if n % 2 else "repeated vertex"})
            continue
        allv = np.concatenate(points)
        chord, pieces = _split_long(allv, loop, median, project, count)
        added, fill = [chord], []
        for piece in pieces:
            centre, qs = _fill_even(np.concatenate([allv, *added]), piece, project, count + sum(len(x) for x in added))
            added.append(centre)
            fill.append(qs)
        fill = np.concatenate(fill)
        fill_edges = list(map(tuple, np.stack([fill, np.roll(fill, -1, 1)], 2).reshape(-1, 2).tolist()))
        # each new directed edge must be new, and its reverse either new or a hole edge (the mesh's b->a)
        if len(set(fill_edges)) != len(fill_edges) or existing.contains_any(fill_edges) or any(e in added_edges for e in fill_edges):
            report["holes_left"].append({"size": int(n), "reason": "filling would not be manifold"})
            continue
        added_edges.update(fill_edges)
        points.extend(added)
        count += sum(len(x) for x in added)
        new_quads.append(fill)
        report["holes_filled"] += 1
        report["hole_sizes"].append(int(n))
    vertices, quads = np.concatenate(points), np.concatenate(new_quads)
    return vertices, quads, report


def boundary_loops(quads: np.ndarray, vertices: np.ndarray) -> list[np.ndarray]:
    """Boundary loops as vertex sequences oriented like a face filling the hole would be.

    A boundary edge a->b of a quad gives the hole edge b->a. Where several loops meet at one
    vertex, a hole edge u->v continues with the out-edge v->w first met turning clockwise from
    v->u about the vertex normal (the same hole's side), never the end of u's own quad fan when
    there is another choice, so loops stay simple and in the right cyclic order.
    """
    prv = np.roll(quads, 1, 1)
    directed = HalfEdges(quads)
    hole_edges = [(b, a) for (a, b) in directed.boundary()]
    out_edges: dict[int, list[int]] = {}
    for v, w in hole_edges:
        out_edges.setdefault(v, []).append(w)
    successor: dict[tuple[int, int], tuple[int, int]] = {}
    for u, v in hole_edges:
        if len(out_edges[v]) == 1:
            successor[(u, v)] = (v, out_edges[v][0])
            continue
        # the end of the fan of quads that starts with the quad holding v->u
        q, k = directed.find(v, u)
        for _ in range(len(quads) + 1):
            p = int(prv[q, k])
            step = directed.find(v, p)
            if step is None:
                break
            q, k = step
        candidates = [w for w in out_edges[v] if w != p]
        successor[(u, v)] = (v, _clockwise_first(vertices, quads, v, u, candidates))
    loops, seen = [], set()
    for start in hole_edges:
        if start in seen or start not in successor:
            continue
        loop, e = [], start
        while e not in seen and e in successor:
            seen.add(e)
            loop.append(e[0])
            e = successor[e]
        if e == start:
            loops.append(np.asarray(loop, np.int64))
    return loops


def _clockwise_first(vertices: np.ndarray, quads: np.ndarray, v: int, u: int, candidates: list[int]) -> int:
    """The candidate w whose direction from v is reached first turning clockwise from v->u."""
    around = quads[(quads == v).any(axis=1)]
    p = vertices[around]
    n = np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1]).sum(axis=0)
    n /= max(np.linalg.norm(n), 1e-300)
    x = vertices[u] - vertices[v]
    x -= (x @ n) * n
    y = np.cross(n, x)
    d = vertices[candidates] - vertices[v]
    clockwise = np.mod(-np.arctan2(d @ y, d @ x), 2 * np.pi)
    return int(candidates[int(np.argmin(clockwise))])


def _has_boundary(quads: np.ndarray) -> bool:
    e = np.sort(np.stack([quads, np.roll(quads, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    return bool((unique_pairs(e, return_counts=True)[1] == 1).any())


def _hole_test(tv: np.ndarray, tf: np.ndarray, distance: float):
    """Predicate on loop positions: True when the loop is not (part of) an input boundary."""
    from scipy.spatial import cKDTree


    topo = edge_topology(tf)
    bnd = topo.edges[(topo.edge_faces < 0).any(axis=1)]
    if len(bnd) == 0:
        return lambda points: True
    # the input boundary sampled densely enough that point distances stand for segment distances
    a, b = tv[bnd[:, 0]], tv[bnd[:, 1]]
    steps = max(2, int(np.ceil(np.max(np.linalg.norm(b - a, axis=1)) / max(distance * 0.25, 1e-300))) + 1)
    t = np.linspace(0.0, 1.0, min(steps, 64))[:, None, None]
    tree = cKDTree((a[None] * (1 - t) + b[None] * t).reshape(-1, 3))
    return lambda points: bool((tree.query(points)[0] > distance).all())


class _Projector:
    """Closest points on the input surface, from one libigl AABB tree built for all the fills' projections
    (a tree per call rebuilt it for every hole: seconds on a 200k-face input)."""

    def __init__(self, tv: np.ndarray, tf: np.ndarray):
        self._tv, self._tf = np.ascontiguousarray(tv, np.float64), np.ascontiguousarray(tf, np.int64)
        self._tree = igl.AABB()
        self._tree.init(self._tv, self._tf)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        points = np.ascontiguousarray(np.asarray(points, np.float64).reshape(-1, 3))
        _, _, closest = self._tree.squared_distance(self._tv, self._tf, points)
        return np.asarray(closest, np.float64).reshape(-1, 3)


def _fill_even(vertices: np.ndarray, loop: np.ndarray, project, centre_id: int) -> tuple[np.ndarray, np.ndarray]:
    """(new centre vertex (0 or 1,3), quads) closing the even ``loop``: one quad, or a star."""
    n = len(loop)
    if n == 4:
        return np.zeros((0, 3)), loop[None].copy()
    centre = project(vertices[loop].mean(axis=0))
    pos = np.concatenate([vertices, centre])
    best = None
    for parity in (0, 1):
        ring = np.roll(loop, -parity)
        qs = np.stack([np.full(n // 2, centre_id), ring[0::2], ring[1::2], np.roll(ring[0::2], -1)], axis=1)
        cost = _quad_cost(pos, qs)
        if best is None or cost < best[0]:
            best = (cost, qs)
    return centre, best[1]


def _quad_cost(pos: np.ndarray, qs: np.ndarray) -> float:
    """Non-planarity plus non-convexity of quads: 0 for flat convex ones."""
    p = pos[qs]
    n = np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    cost = 0.0
    for k in range(4):
        a, b, c = p[:, k - 1], p[:, k], p[:, (k + 1) % 4]
        corner = np.cross(b - a, c - b)
        corner /= np.maximum(np.linalg.norm(corner, axis=1, keepdims=True), 1e-300)
        cost += float((1.0 - (corner * n).sum(axis=1)).sum())  # 0 when the corner turns with the normal
    return cost


def _split_long(vertices: np.ndarray, loop: np.ndarray, median: float, project, first_id: int) -> tuple[np.ndarray, list[np.ndarray]]:
    """Split an even loop longer than MAX_STAR along short chords of new vertices into even loops.

    A chord from loop[i] to loop[i+h] with k edges gives loops of h+k and n-h+k edges, both
    even when k has the parity of h. Returns the chord vertices and the pieces.
    """
    new: list[np.ndarray] = []
    pending, done = [loop], []
    next_id = first_id
    while pending:
        cur = pending.pop()
        n = len(cur)
        if n <= MAX_STAR:
            done.append(cur)
            continue
        pos = np.concatenate([vertices, *new]) if new else vertices
        p = pos[cur]
        best = None
        for h in range(n // 3, n // 2 + 1):
            d = np.linalg.norm(p - np.roll(p, -h, axis=0), axis=1)
            i = int(np.argmin(d))
            # at least one new vertex: a direct chord could duplicate an edge outside the hole
            k = max(2, int(round(d[i] / max(median, 1e-300))))
            if k % 2 != h % 2:
                k += 1
            longest = max(h + k, n - h + k)
            if longest < n and (best is None or longest < best[0]):
                best = (longest, i, h, k)
        if best is None:
            done.append(cur)
            continue
        _, i, h, k = best
        cur = np.roll(cur, -i)
        a, b = pos[cur[0]], pos[cur[h]]
        t = np.arange(1, k)[:, None] / k
        chord = project(b[None] * (1 - t) + a[None] * t)  # from cur[h] back to cur[0]
        ids = np.arange(next_id, next_id + len(chord))
        next_id += len(chord)
        new.append(chord)
        pending.append(np.concatenate([cur[: h + 1], ids]))
        pending.append(np.concatenate([cur[h:], cur[:1], ids[::-1]]))
    extra = np.concatenate(new) if new else np.zeros((0, 3))
    return extra, done


def _pair_odd_holes(vertices: np.ndarray, quads: np.ndarray, holes: list[np.ndarray], project) -> tuple[np.ndarray, np.ndarray, int]:
    """Fix the parity of odd holes by splitting quad strips that start at one (each end gains one
    edge); (vertices, quads, splits). A strip that reaches an even hole passes the oddness on to it,
    which helps where no straight strip joins two odd holes; at most MAX_PARITY_SPLITS splits."""
    sets = [set(h.tolist()) for h in holes]
    odd = [len(h) % 2 == 1 for h in holes]
    splits = 0
    while sum(odd) >= 2 and splits < MAX_PARITY_SPLITS:
        strip = _shortest_strip(quads, sets, odd)
        if strip is None:
            break
        quad_ids, entry, (i, j) = strip
        vertices, quads = _split_strip(vertices, quads, quad_ids, entry, project)
        odd[i], odd[j] = not odd[i], not odd[j]
        splits += 1
    return vertices, quads, splits


def _shortest_strip(quads: np.ndarray, holes: list[set], odd: list[bool]):
    """Best quad strip from a boundary edge of an odd hole to one of another hole: one ending at an
    odd hole first, then the shortest; (quads, entry edge slots, (start hole, end hole)) or None."""
    directed = HalfEdges(quads)
    owner = {}
    for a, b in directed.boundary():
        for h, verts in enumerate(holes):
            if a in verts and b in verts:
                owner[(a, b)] = h
    best, best_key = None, None
    for (a, b), h in owner.items():
        if not odd[h]:
            continue
        q, k = directed.find(a, b)
        quad_ids, entry, visited = [], [], set()
        while len(quad_ids) < MAX_STRIP and q not in visited:
            visited.add(q)
            quad_ids.append(q)
            entry.append(k)
            c, d = int(quads[q, (k + 2) % 4]), int(quads[q, (k + 3) % 4])
            step = directed.find(d, c)
            if step is None:
                end = owner.get((c, d))
                key = None if end is None or end == h else (not odd[end], len(quad_ids))
                if key is not None and (best_key is None or key < best_key):
                    best, best_key = (list(quad_ids), list(entry), (h, end)), key
                break
            q, k = step
    return best


def _split_strip(vertices: np.ndarray, quads: np.ndarray, quad_ids: list[int], entry: list[int], project) -> tuple[np.ndarray, np.ndarray]:
    """Split each strip quad in two through the midpoints of its entry and exit edges."""
    mids: dict[tuple[int, int], int] = {}
    points: list[np.ndarray] = []

    def mid(a: int, b: int) -> int:
        key = (min(a, b), max(a, b))
        if key not in mids:
            mids[key] = len(vertices) + len(points)
            points.append(0.5 * (vertices[a] + vertices[b]))
        return mids[key]

    out = [quads[np.setdiff1d(np.arange(len(quads)), quad_ids)]]
    for q, k in zip(quad_ids, entry):
        v = [int(quads[q, (k + s) % 4]) for s in range(4)]
        m1, m2 = mid(v[0], v[1]), mid(v[2], v[3])
        out.append(np.array([[v[0], m1, m2, v[3]], [m1, v[1], v[2], m2]], np.int64))
    return np.concatenate([vertices, project(np.array(points))]), np.concatenate(out)
