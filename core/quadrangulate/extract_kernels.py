"""Numba kernels of the quad extraction (see :mod:`core.quadrangulate.extract`).

Charts: ``uv[f]`` is face f's chart. A transition ``(r, t)`` maps a point x of one chart to
``R^r x + t`` in the neighbour's chart (R = counter-clockwise quarter turn, t integer).
Directions are indices 0:+s, 1:+t, 2:-s, 3:-t, so ``R^r`` maps direction d to (d + r) % 4.
An iso-line is (axis, k): the points whose coordinate ``axis`` equals the integer k.

Nodes of the iso-line graph: mesh vertices with an integer coordinate, points of edge
interiors where an iso-line meets the edge, integer points inside triangles. Nodes with two
integer coordinates are grid nodes (quad vertices); the others are crossings that a quad
edge passes through. Pieces are the iso-line segments between consecutive nodes inside one
triangle, or along a mesh edge that lies on an iso-line (counted once, by the edge).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

#: no integer coordinate
SENTINEL = np.int64(-(2**62))
TWO_PI = 2.0 * math.pi


@njit(cache=True)
def rotate(r, x, y):
    """R^r (x, y)."""
    r = r % 4
    if r == 0:
        return x, y
    if r == 1:
        return -y, x
    if r == 2:
        return -x, -y
    return y, -x


@njit(cache=True)
def corner_fans(faces, nbr_face, nbr_rot, nbr_t, uv, num_vertices):
    """Order the corners around each vertex counter-clockwise and make corner uv consistent.

    Returns ``fan_index`` (m,3): position of the corner in its vertex's fan; per vertex
    ``fan_size``, ``boundary``, the fan's first corner (``start_f``, ``start_c``), the quarter
    turns of the transitions composed once around an interior vertex (``turns``; non-zero at
    a cone point) and how far that composition moves the vertex's uv (``gap``; non-zero when
    a cone point is not on an integer point). The uv of every corner is rewritten as the
    fan's first corner carried by the exact (integer) composition of edge transitions, so the
    charts of one vertex agree to rounding.
    """
    m = faces.shape[0]
    start_f = np.full(num_vertices, -1, np.int64)
    start_c = np.full(num_vertices, -1, np.int64)
    boundary = np.zeros(num_vertices, np.bool_)
    for f in range(m):
        for c in range(3):
            v = faces[f, c]
            has_prev = nbr_face[f, c] >= 0  # face across the corner's first edge (c -> c+1)
            if start_f[v] < 0 or (not has_prev and not boundary[v]):
                start_f[v] = f
                start_c[v] = c
                if not has_prev:
                    boundary[v] = True
    fan_index = np.full((m, 3), -1, np.int64)
    fan_size = np.zeros(num_vertices, np.int64)
    turns = np.zeros(num_vertices, np.int64)
    gap = np.zeros(num_vertices, np.float64)
    for v in range(num_vertices):
        f = start_f[v]
        if f < 0:
            continue
        c = start_c[v]
        u0s = uv[f, c, 0]
        u0t = uv[f, c, 1]
        racc = 0
        tas = 0.0
        tat = 0.0
        n = 0
        while True:
            fan_index[f, c] = n
            n += 1
            xs, xt = rotate(racc, u0s, u0t)
            uv[f, c, 0] = xs + tas
            uv[f, c, 1] = xt + tat
            lo = (c + 2) % 3  # the edge c+2 -> c, shared with the next face counter-clockwise
            g = nbr_face[f, lo]
            if g < 0:
                break
            cg = -1
            for k in range(3):
                if faces[g, k] == faces[f, c]:
                    cg = k
            rg = nbr_rot[f, lo]
            a, b = rotate(rg, tas, tat)
            tas = a + nbr_t[f, lo, 0]
            tat = b + nbr_t[f, lo, 1]
            racc = (racc + rg) % 4
            if cg >= 0 and g == start_f[v] and cg == start_c[v]:
                xs, xt = rotate(racc, u0s, u0t)
                turns[v] = racc
                gap[v] = max(abs(xs + tas - u0s), abs(xt + tat - u0t))
            if cg < 0 or fan_index[g, cg] >= 0:
                break
            f = g
            c = cg
            if n > 10000:
                break
        fan_size[v] = n
    return fan_index, fan_size, boundary, start_f, start_c, turns, gap


@njit(cache=True)
def edge_nodes(uv, edge_cf, edge_cl, eps):
    """Points of each edge interior where an iso-line meets it, in the edge's canonical chart.

    Returns CSR ``start`` (E+1) and per node its integer s and t (SENTINEL where not
    integer) and its parameter lam from the canonical face's corner cl to cl+1. Grid points
    (both integer) are found from the axis P of larger extent; the other axis Q only adds the
    crossings that are not grid points. Nodes on axis P come in order of lam.
    """
    ne = edge_cf.shape[0]
    bound = 0
    for e in range(ne):
        f = edge_cf[e]
        for ax in range(2):
            x0 = uv[f, edge_cl[e], ax]
            x1 = uv[f, (edge_cl[e] + 1) % 3, ax]
            bound += max(0, int(math.ceil(max(x0, x1))) - int(math.floor(min(x0, x1))) - 1)
    s_int = np.full(bound, SENTINEL, np.int64)
    t_int = np.full(bound, SENTINEL, np.int64)
    lam = np.zeros(bound, np.float64)
    start = np.zeros(ne + 1, np.int64)
    n = 0
    for e in range(ne):
        start[e] = n
        f = edge_cf[e]
        ca = edge_cl[e]
        cb = (ca + 1) % 3
        a0, a1 = uv[f, ca, 0], uv[f, ca, 1]
        b0, b1 = uv[f, cb, 0], uv[f, cb, 1]
        length = math.hypot(b0 - a0, b1 - a1)
        if length == 0.0:
            continue
        P = 0 if abs(b0 - a0) >= abs(b1 - a1) else 1
        aP, bP = (a0, b0) if P == 0 else (a1, b1)
        aQ, bQ = (a1, b1) if P == 0 else (a0, b0)
        k_lo = int(math.floor(min(aP, bP))) + 1
        k_hi = int(math.ceil(max(aP, bP))) - 1
        for idx in range(k_hi - k_lo + 1):
            k = k_lo + idx if bP > aP else k_hi - idx
            lm = (k - aP) / (bP - aP)
            q = aQ + lm * (bQ - aQ)
            jq = np.int64(round(q))
            grid = abs(q - jq) * abs(bP - aP) / length <= eps
            if P == 0:
                s_int[n] = k
                if grid:
                    t_int[n] = jq
            else:
                t_int[n] = k
                if grid:
                    s_int[n] = jq
            lam[n] = lm
            n += 1
        n_primary_end = n
        j_lo = int(math.floor(min(aQ, bQ))) + 1
        j_hi = int(math.ceil(max(aQ, bQ))) - 1
        for j in range(j_lo, j_hi + 1):
            dup = False
            for x in range(start[e], n_primary_end):
                if (t_int[x] if P == 0 else s_int[x]) == j:
                    dup = True
            if dup:
                continue
            if P == 0:
                t_int[n] = j
            else:
                s_int[n] = j
            lam[n] = (j - aQ) / (bQ - aQ)
            n += 1
    start[ne] = n
    return start, s_int[:n], t_int[:n], lam[:n]


@njit(cache=True)
def face_nodes(uv, valid, eps):
    """Integer points strictly inside each valid triangle (farther than eps from its edges).

    Returns CSR ``start`` (m+1) and the points' integer (s, t).
    """
    m = uv.shape[0]
    counts = np.zeros(m, np.int64)
    for pass_ in range(2):
        if pass_ == 1:
            start = np.zeros(m + 1, np.int64)
            for f in range(m):
                start[f + 1] = start[f] + counts[f]
            pts = np.zeros((start[m], 2), np.int64)
        for f in range(m):
            if not valid[f]:
                continue
            smin = min(uv[f, 0, 0], uv[f, 1, 0], uv[f, 2, 0])
            smax = max(uv[f, 0, 0], uv[f, 1, 0], uv[f, 2, 0])
            tmin = min(uv[f, 0, 1], uv[f, 1, 1], uv[f, 2, 1])
            tmax = max(uv[f, 0, 1], uv[f, 1, 1], uv[f, 2, 1])
            n = 0
            for i in range(int(math.ceil(smin)), int(math.floor(smax)) + 1):
                for j in range(int(math.ceil(tmin)), int(math.floor(tmax)) + 1):
                    inside = True
                    for l in range(3):
                        l1 = (l + 1) % 3
                        ex = uv[f, l1, 0] - uv[f, l, 0]
                        ey = uv[f, l1, 1] - uv[f, l, 1]
                        d = (ex * (j - uv[f, l, 1]) - ey * (i - uv[f, l, 0])) / math.hypot(ex, ey)
                        if not d > eps:
                            inside = False
                            break
                    if inside:
                        if pass_ == 1:
                            pts[start[f] + n, 0] = i
                            pts[start[f] + n, 1] = j
                        n += 1
            counts[f] = n
    return start, pts


@njit(cache=True)
def _angle_key(sector, direction, sx, sy, clockwise):
    """Sortable key of an outgoing direction: sector, then angle from the sector's start."""
    ang = direction * (math.pi / 2.0) - math.atan2(sy, sx)
    if clockwise:
        ang = -ang
    ang = ang % TWO_PI
    return sector * 8.0 + ang


class Charts(NamedTuple):
    """Per face its chart and the transitions into its neighbours' charts; per corner its place in its fan."""

    faces: np.ndarray  # (m,3) vertex ids
    uv: np.ndarray  # (m,3,2) corner (s,t), consistent around every vertex
    flipped: np.ndarray  # (m,) bool: negative uv area
    face_edges: np.ndarray  # (m,3) edge id of local edge l (corner l -> l+1)
    nbr_rot: np.ndarray  # (m,3) quarter turns of the transition into the face across local edge l
    nbr_t: np.ndarray  # (m,3,2) its integer translation
    fan_index: np.ndarray  # (m,3) position of the corner in its vertex's fan
    fan_size: np.ndarray  # (n,) corners in each vertex's fan


class EdgeCharts(NamedTuple):
    """Per edge the canonical face (whose chart holds the edge's nodes) and the other face, each with the
    corner that starts its run of the edge."""

    cf: np.ndarray  # (E,) canonical face
    cl: np.ndarray  # (E,) its corner
    of: np.ndarray  # (E,) other face, -1 on the boundary
    ol: np.ndarray  # (E,) its corner


class NodeIds(NamedTuple):
    """Nodes of the iso-line graph: vertex nodes, then edge nodes from ``edge0``, then face nodes from ``face0``."""

    vnode: np.ndarray  # (n,) node of each mesh vertex, -1 where no coordinate is integer
    en_start: np.ndarray  # (E+1,) CSR of the edge nodes (see :func:`edge_nodes`)
    en_s: np.ndarray  # (q_e,) integer s of each edge node, SENTINEL where not integer
    en_t: np.ndarray  # (q_e,) integer t, likewise
    en_lam: np.ndarray  # (q_e,) parameter along the edge in the canonical chart
    edge0: int
    fn_start: np.ndarray  # (m+1,) CSR of the face nodes (see :func:`face_nodes`)
    fn_pts: np.ndarray  # (q_f,2) their integer (s, t)
    face0: int


def pieces(charts: Charts, edges: EdgeCharts, nodes: NodeIds) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """All iso-line pieces: (node_a, node_b, key_a, key_b, signed uv length), each (p,), plus a
    count of inconsistencies.

    key_x is the sortable direction of the piece leaving node x (see :func:`_angle_key`).
    Iso-lines run through flipped and degenerate triangles too (so a fold-over without grid
    points inside does not cut the quad edges that pass it); in a flipped triangle angles are
    measured clockwise, which is counter-clockwise on the surface.
    """
    # plain tuples: numba types a NamedTuple argument in Python (about 0.3 ms a call), a tuple in C
    return _pieces(tuple(charts), tuple(edges), tuple(nodes))


@njit(cache=True)
def _pieces(charts, edges, nodes):
    """:func:`pieces` on the three records as plain tuples, in their fields' order."""
    cap = 64
    out = (np.empty(cap, np.int64), np.empty(cap, np.int64), np.empty(cap, np.float64), np.empty(cap, np.float64),
           np.empty(cap, np.float64))
    out, n, face_problems = _face_pieces(charts, edges, nodes, out, 0)
    out, n, edge_problems = _edge_pieces(charts, edges, nodes, out, n)
    pa, pb, ka, kb, plen = out
    return pa[:n], pb[:n], ka[:n], kb[:n], plen[:n], face_problems + edge_problems


@njit(cache=True)
def _face_pieces(charts, edges, nodes, out, n):
    """Append the pieces inside triangles to ``out`` (from entry n): per face and iso-line, the
    segments between consecutive nodes along it. Returns out, the new count and the iso-lines
    that do not cross the triangle at exactly two consistent nodes.

    The per-line helpers take arrays, not the records: records passed once per line make this
    loop about 1.5 times slower.
    """
    faces, uv, flipped, face_edges, nbr_rot, nbr_t, fan_index, _ = charts
    edge_cf, _, _, _ = edges
    vnode, en_start, en_s, en_t, _, edge0, fn_start, fn_pts, face0 = nodes
    m = faces.shape[0]
    problems = 0
    buf = 3
    for f in range(m):
        buf = max(buf, fn_start[f + 1] - fn_start[f] + 3)
    bnode = np.empty(buf, np.int64)
    bpos = np.empty(buf, np.float64)
    bkind = np.empty(buf, np.int64)  # 0: face node, 1: edge node (local edge), 2: vertex (corner)
    bloc = np.empty(buf, np.int64)
    for f in range(m):
        for ax in range(2):
            ot = 1 - ax
            cmin = min(uv[f, 0, ax], uv[f, 1, ax], uv[f, 2, ax])
            cmax = max(uv[f, 0, ax], uv[f, 1, ax], uv[f, 2, ax])
            for k in range(int(math.floor(cmin)) + 1, int(math.ceil(cmax))):
                # where the line enters and leaves the triangle: a corner or an edge node
                nb = 0
                bad = False
                for l in range(3):
                    l1 = (l + 1) % 3
                    ci = uv[f, l, ax]
                    cj = uv[f, l1, ax]
                    if ci == k:
                        node = vnode[faces[f, l]]
                        pos = uv[f, l, ot]
                        kind = 2
                    elif (ci - k) * (cj - k) < 0.0:
                        lm = (k - ci) / (cj - ci)
                        e = face_edges[f, l]
                        ax_e, k_e = (ax, k) if edge_cf[e] == f else _in_neighbour_chart(ax, k, nbr_rot[f, l], nbr_t[f, l])
                        node = _edge_node(e, ax_e, k_e, en_start, en_s, en_t, edge0)
                        pos = uv[f, l, ot] + lm * (uv[f, l1, ot] - uv[f, l, ot])
                        kind = 1
                    else:
                        continue
                    bad = bad or node < 0
                    bnode[nb] = node
                    bpos[nb] = pos
                    bkind[nb] = kind
                    bloc[nb] = l
                    nb += 1
                if nb != 2 or bad:
                    problems += 1
                    continue
                for x in range(fn_start[f], fn_start[f + 1]):
                    if fn_pts[x, ax] == k:
                        bnode[nb] = face0 + x
                        bpos[nb] = fn_pts[x, ot]
                        bkind[nb] = 0
                        bloc[nb] = 0
                        nb += 1
                _sort_along_line(nb, bnode, bpos, bkind, bloc)
                d_up = 1 if ax == 0 else 0  # moving towards larger other-coordinate
                for i in range(nb - 1):
                    length = (bpos[i + 1] - bpos[i]) * (-1.0 if flipped[f] else 1.0)
                    key_a = _face_key(f, bkind[i], bloc[i], d_up, uv, flipped, edge_cf, face_edges, fan_index)
                    key_b = _face_key(f, bkind[i + 1], bloc[i + 1], (d_up + 2) % 4, uv, flipped, edge_cf, face_edges,
                                      fan_index)
                    out = _append_piece(out, n, bnode[i], bnode[i + 1], key_a, key_b, length)
                    n += 1
    return out, n, problems


@njit(cache=True)
def _in_neighbour_chart(ax, k, r, t):
    """Iso-line (ax, k) of a chart as (axis, value) in the chart that transition (r, t) maps it to."""
    D = (ax + r) % 4
    ax2 = D % 2
    sigma = 1 if D < 2 else -1
    return ax2, sigma * k + t[ax2]


@njit(cache=True)
def _edge_node(e, ax, k, en_start, en_s, en_t, edge0):
    """Global id of the node of edge e on iso-line (ax, k) of the edge's canonical chart, or -1."""
    for x in range(en_start[e], en_start[e + 1]):
        v = en_s[x] if ax == 0 else en_t[x]
        if v == k:
            return edge0 + x
    return -1


@njit(cache=True)
def _sort_along_line(nb, bnode, bpos, bkind, bloc):
    """Insertion sort of the first nb line nodes by their position ``bpos`` along the line."""
    for i in range(1, nb):
        j = i
        while j > 0 and bpos[j - 1] > bpos[j]:
            bnode[j - 1], bnode[j] = bnode[j], bnode[j - 1]
            bpos[j - 1], bpos[j] = bpos[j], bpos[j - 1]
            bkind[j - 1], bkind[j] = bkind[j], bkind[j - 1]
            bloc[j - 1], bloc[j] = bloc[j], bloc[j - 1]
            j -= 1


@njit(cache=True)
def _edge_pieces(charts, edges, nodes, out, n):
    """Append the pieces along mesh edges that lie on an iso-line (each edge once, in its canonical
    chart) to ``out`` from entry n. Returns out, the new count and the edges whose end vertices
    have no node."""
    faces, uv, _, _, _, _, fan_index, fan_size = charts
    edge_cf, edge_cl, edge_of, edge_ol = edges
    vnode, en_start, _, _, en_lam, edge0, _, _, _ = nodes
    problems = 0
    for e in range(edge_cf.shape[0]):
        f = edge_cf[e]
        g = edge_of[e]
        ca = edge_cl[e]
        cb = (ca + 1) % 3
        a0, a1 = uv[f, ca, 0], uv[f, ca, 1]
        b0, b1 = uv[f, cb, 0], uv[f, cb, 1]
        on_s = a0 == b0 and a0 == math.floor(a0)
        on_t = a1 == b1 and a1 == math.floor(a1)
        if not (on_s or on_t):
            continue
        # an edge collapsed to one integer point gives a piece of length 0, which the
        # contraction of zero-length traces later merges into one vertex
        va = vnode[faces[f, ca]]
        vb = vnode[faces[f, cb]]
        if va < 0 or vb < 0:
            problems += 1
            continue
        key_b = fan_index[g, edge_ol[e]] * 8.0 if g >= 0 else fan_size[faces[f, cb]] * 8.0
        prev = va
        prev_key = fan_index[f, ca] * 8.0
        first = en_start[e]
        cnt = en_start[e + 1] - first
        for i in range(cnt + 1):
            if i < cnt:
                cur = edge0 + first + i
                cur_key_back = 8.0  # leaving an edge node towards the edge's start a
            else:
                cur = vb
                cur_key_back = key_b
            lam_prev = 0.0 if i == 0 else en_lam[first + i - 1]
            lam_cur = 1.0 if i == cnt else en_lam[first + i]
            length = (lam_cur - lam_prev) * math.hypot(b0 - a0, b1 - a1)
            out = _append_piece(out, n, prev, cur, prev_key, cur_key_back, length)
            n += 1
            prev = cur
            prev_key = 0.0  # leaving the node towards the edge's end b
    return out, n, problems


@njit(cache=True)
def _face_key(f, kind, loc, direction, uv, flipped, edge_cf, face_edges, fan_index):
    """Key (see :func:`_angle_key`) of direction ``direction`` leaving a node of kind ``kind`` at local
    edge or corner ``loc`` of face f (0: face node, 1: edge node, 2: vertex)."""
    if kind == 0:
        return float(direction)
    l1 = (loc + 1) % 3
    sx = uv[f, l1, 0] - uv[f, loc, 0]
    sy = uv[f, l1, 1] - uv[f, loc, 1]
    if kind == 1:
        sector = 0 if edge_cf[face_edges[f, loc]] == f else 1
    else:
        sector = fan_index[f, loc]
    return _angle_key(sector, direction, sx, sy, flipped[f])


@njit(cache=True)
def _append_piece(out, n, a, b, key_a, key_b, length):
    """``out`` (the piece buffers: end nodes, end keys, lengths) with piece n written, doubled first when full."""
    pa, pb, ka, kb, plen = out
    if n == pa.shape[0]:
        cap = 2 * n
        pa, pb, ka, kb, plen = _grow_i(pa, cap), _grow_i(pb, cap), _grow_f(ka, cap), _grow_f(kb, cap), _grow_f(plen, cap)
    pa[n] = a
    pb[n] = b
    ka[n] = key_a
    kb[n] = key_b
    plen[n] = length
    return pa, pb, ka, kb, plen


@njit(cache=True)
def _grow_i(a, cap):
    b = np.empty(cap, np.int64)
    b[: a.shape[0]] = a
    return b


@njit(cache=True)
def _grow_f(a, cap):
    b = np.empty(cap, np.float64)
    b[: a.shape[0]] = a
    return b


@njit(cache=True)
def trace_half_edges(num_nodes, grid, pa, pb, ka, kb, plen):
    """Trace quad edges from grid nodes through crossings to the next grid node.

    A half-edge is (grid node, incident piece), one per incidence slot; it is followed through
    crossing nodes (which must have exactly two pieces). Returns per slot: origin, head (-1
    when the trace stays open), twin, key (direction at the origin), the signed uv length of
    the trace (about 1 for a quad edge, about 0 for a trace between two copies of one integer
    point across a fold-over), and the number of open traces.
    """
    npieces = pa.shape[0]
    deg = np.zeros(num_nodes + 1, np.int64)
    for p in range(npieces):
        deg[pa[p] + 1] += 1
        deg[pb[p] + 1] += 1
    start = np.cumsum(deg)
    fill = start[:-1].copy()
    inc_piece = np.empty(2 * npieces, np.int64)
    inc_end = np.empty(2 * npieces, np.int64)
    for p in range(npieces):
        inc_piece[fill[pa[p]]] = p
        inc_end[fill[pa[p]]] = 0
        fill[pa[p]] += 1
        inc_piece[fill[pb[p]]] = p
        inc_end[fill[pb[p]]] = 1
        fill[pb[p]] += 1
    ns = 2 * npieces
    origin = np.full(ns, -1, np.int64)
    head = np.full(ns, -1, np.int64)
    twin = np.full(ns, -1, np.int64)
    key = np.zeros(ns, np.float64)
    net = np.zeros(ns, np.float64)
    open_traces = 0
    for x in range(num_nodes):
        if not grid[x]:
            continue
        for s in range(start[x], start[x + 1]):
            p = inc_piece[s]
            origin[s] = x
            if inc_end[s] == 0:
                key[s] = ka[p]
                cur = pb[p]
            else:
                key[s] = kb[p]
                cur = pa[p]
            length = plen[p]
            last = p
            steps = 0
            ok = True
            while not grid[cur]:
                if start[cur + 1] - start[cur] != 2 or steps > npieces:
                    ok = False
                    break
                q = inc_piece[start[cur]]
                if q == last:
                    q = inc_piece[start[cur] + 1]
                cur = pb[q] if pa[q] == cur else pa[q]
                length += plen[q]
                last = q
                steps += 1
            if not ok:
                open_traces += 1
                continue
            net[s] = length
            for t in range(start[cur], start[cur + 1]):
                if inc_piece[t] == last:
                    twin[s] = t
                    head[s] = cur
    return origin, head, twin, key, net, open_traces


@njit(cache=True)
def link_next(num_nodes, cyclic, origin, head, twin, key):
    """``nxt`` per half-edge: the next half-edge of the face on its left, -1 where that face
    is outside the surface. Half-edges with head -1 are ignored. Outgoing half-edges are
    ordered counter-clockwise by key; next(h) is the one just clockwise of twin(h).
    """
    ns = origin.shape[0]
    count = np.zeros(num_nodes + 1, np.int64)
    for s in range(ns):
        if head[s] >= 0:
            count[origin[s] + 1] += 1
    ostart = np.cumsum(count)
    fill = ostart[:-1].copy()
    order = np.empty(ostart[num_nodes], np.int64)
    for s in range(ns):
        if head[s] >= 0:
            order[fill[origin[s]]] = s
            fill[origin[s]] += 1
    pos = np.full(ns, -1, np.int64)
    for x in range(num_nodes):
        s0 = ostart[x]
        for i in range(s0 + 1, ostart[x + 1]):
            j = i
            while j > s0 and key[order[j - 1]] > key[order[j]]:
                order[j - 1], order[j] = order[j], order[j - 1]
                j -= 1
        for i in range(s0, ostart[x + 1]):
            pos[order[i]] = i
    nxt = np.full(ns, -1, np.int64)
    for s in range(ns):
        if head[s] < 0:
            continue
        t = twin[s]
        y = origin[t]
        i = pos[t]
        if i > ostart[y]:
            nxt[s] = order[i - 1]
        elif cyclic[y]:
            nxt[s] = order[ostart[y + 1] - 1]
    return nxt


@njit(cache=True)
def face_cycles(head, nxt, origin, max_len):
    """Walk next pointers into cycles. Returns the quads (4 distinct vertices, in walking order)
    and counts: cycles built, non-quad cycles, open walks (reaching a half-edge without next).
    """
    ns = head.shape[0]
    visited = np.zeros(ns, np.bool_)
    quads = np.empty((ns // 4 + 1, 4), np.int64)
    nq = 0
    cycles = 0
    non_quad = 0
    open_walks = 0
    buf = np.empty(max_len + 1, np.int64)
    for s in range(ns):
        if head[s] < 0 or visited[s] or nxt[s] < 0:
            continue
        h = s
        length = 0
        closed = False
        while True:
            if visited[h] or nxt[h] < 0 or length >= max_len:
                break
            visited[h] = True
            buf[length] = origin[h]
            length += 1
            h = nxt[h]
            if h == s:
                closed = True
                break
        if not closed:
            open_walks += 1
            continue
        cycles += 1
        distinct = length == 4
        if distinct:
            for i in range(4):
                for j in range(i + 1, 4):
                    if buf[i] == buf[j]:
                        distinct = False
        if distinct:
            for i in range(4):
                quads[nq, i] = buf[i]
            nq += 1
        else:
            non_quad += 1
    return quads[:nq], cycles, non_quad, open_walks

