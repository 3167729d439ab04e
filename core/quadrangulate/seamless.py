"""Stage 4: the seamless parametrization's unknowns and its energy.

Every cut-mesh vertex copy ("wedge") is written as an affine function of few unknowns:
a wedge W of vertex p is R^k · X_p + Σ_c M_c t_c with X_p the vertex's primary wedge and t_c
the integer translation of cut chain c (one transition W_B = R^{ρ_c} W_A + t_c per chain,
side A left of the chain's direction). Around a cut node the copies are reached walking over
the chains meeting there; closing the walk gives a constraint per node (between chain
translations, and the node's position if it is singular), eliminated by substitution where a
unit (invertible integer) coefficient allows, so integer unknowns give integer translations.
Vertices on boundaries and on creases the field follows put one coordinate per chain of such
edges on a shared integer unknown, so these edges end up on integer iso-lines.

Energy: Σ_f w_f area_f ‖∇(s,t)_f − J_f‖² with P1 gradients, assembled as a sparse
least-squares operator on the unknowns z = [continuous | integer].
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from core.fields.matching import EdgeMatching
from core.quadrangulate.cutgraph import CutGraph
from core.quadrangulate.isolines import iso_constraints
from core.quadrangulate.jacobian import rotation_powers

_I = np.eye(2)


@dataclass
class SeamlessSystem:
    """z -> per-wedge (s,t) map ``S``, wedge of every corner, and which unknowns are integer."""

    S: sp.csr_matrix
    wedge_of_corner: np.ndarray
    num_continuous: int
    num_integer: int
    integer_kind: list = field(default_factory=list)  # "translation" / "singularity" / "pin" / "iso" per integer unknown
    cone_slots: dict = field(default_factory=dict)  # singular vertex -> position of its (s,t) among the integer unknowns
    report: dict = field(default_factory=dict)


def corner_of(F: np.ndarray, faces: np.ndarray, verts: np.ndarray) -> np.ndarray:
    """Flat corner index 3f + c of vertex ``verts`` in face ``faces``."""
    return 3 * faces + np.argmax(F[faces] == verts[:, None], axis=1)


def wedges(F: np.ndarray, edges: np.ndarray, m: EdgeMatching, is_cut: np.ndarray) -> tuple[np.ndarray, int]:
    """Corners glued across interior edges that are not cut: wedge id per corner (m,3)."""
    keep = ~is_cut
    f, g, e = m.f[keep], m.g[keep], m.edge[keep]
    rows, cols = [], []
    for end in (0, 1):
        p = edges[e, end]
        rows.append(corner_of(F, f, p))
        cols.append(corner_of(F, g, p))
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    n = 3 * len(F)
    graph = sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    count, labels = csgraph.connected_components(graph, directed=False)
    return labels.reshape(-1, 3), int(count)


class _Expr(dict):
    """Linear combination {variable: 2×2 matrix}; variables are ("t", chain) or ("W", vertex)."""

    def add(self, var, mat) -> None:
        cur = self.get(var)
        self[var] = mat.copy() if cur is None else cur + mat

    def scaled(self, mat) -> _Expr:
        return _Expr({k: mat @ v for k, v in self.items()})

    def pruned(self) -> _Expr:
        return _Expr({k: v for k, v in self.items() if np.abs(v).max() > 1e-9})

    def substituted(self, subs: dict) -> _Expr:
        """This combination with every variable that has a substitution replaced by it, pruned."""
        out = _Expr()
        for var, mat in self.items():
            if var in subs:
                for v2, m2 in subs[var].items():
                    out.add(v2, mat @ m2)
            else:
                out.add(var, mat)
        return out.pruned()


def build_system(
    V: np.ndarray,
    F: np.ndarray,
    topo: dict,
    m: EdgeMatching,
    cut: CutGraph,
    index4: np.ndarray,
    jac: np.ndarray,
    boundary_vertex: np.ndarray,
    iso_edges: np.ndarray,
    iso_faces: np.ndarray,
    iso_dirs: np.ndarray,
) -> SeamlessSystem:
    """The wedge map of the cut mesh; ``iso_edges`` (with their one or two ``iso_faces``, and
    their directions ``iso_dirs`` in the first face's basis) must lie on integer iso-lines:
    boundary edges and the creases the field follows."""
    n = len(V)
    edges = topo.edges
    report: dict = {}
    W, n_w = wedges(F, edges, m, cut.is_cut)
    singular = index4 != 0

    # ---- per cut edge: chain, direction, transition rotation, wedges on both sides at both ends
    cut_ids = np.nonzero(cut.is_cut)[0]
    chain_of = np.full(len(m.f), -1, dtype=np.int64)
    dir_of = np.zeros(len(m.f), dtype=np.int64)
    for c, ch in enumerate(cut.chains):
        chain_of[ch.edges] = c
        dir_of[ch.edges] = ch.dirs
    n_c = len(cut.chains)
    rho_c = np.zeros(n_c, dtype=np.int64)
    mismatched = 0
    for c, ch in enumerate(cut.chains):
        vals = np.where(ch.dirs > 0, cut.r_combed[ch.edges], -cut.r_combed[ch.edges]) % 4
        rho_c[c] = vals[0]
        mismatched += int((vals != vals[0]).sum())
    report["chain_rotation_mismatches"] = mismatched

    wedge_vertex = np.zeros(n_w, dtype=np.int64)
    wedge_vertex[W.ravel()] = F.ravel()
    wedge_k = np.zeros(n_w, dtype=np.int64)
    terms: list[tuple[int, int, np.ndarray]] = []  # (wedge, chain, M)

    lo, hi = edges[m.edge[cut_ids], 0], edges[m.edge[cut_ids], 1]
    ends = {0: lo, 1: hi}
    side = {}
    for end in (0, 1):
        p = ends[end]
        side[end] = (W.ravel()[corner_of(F, m.f[cut_ids], p)], W.ravel()[corner_of(F, m.g[cut_ids], p)])

    node_mask = np.zeros(n, dtype=bool)
    node_mask[cut.nodes] = True
    # chain-interior vertices: two wedges, the one right of the chain B = R^{ρc} A + t_c
    interior_b: dict[int, int] = {}
    forward = dir_of[cut_ids] > 0
    for end in (0, 1):
        a, b = side[end]
        wb = np.where(forward, b, a)
        sel = ~node_mask[ends[end]]
        wedge_k[wb[sel]] = rho_c[chain_of[cut_ids[sel]]]
        interior_b.update(zip(wb[sel].tolist(), chain_of[cut_ids[sel]].tolist()))
    for w, c in interior_b.items():
        terms.append((w, c, _I))

    # ---- cut nodes: walk over the wedges, collect closure constraints
    incident: dict[int, list[tuple[int, int]]] = {}
    for j in range(len(cut_ids)):
        for end in (0, 1):
            incident.setdefault(int(ends[end][j]), []).append((j, end))
    constraints: dict[int, _Expr] = {}
    iso_wedges = _iso_wedges(F, edges, W, iso_edges, iso_faces)
    for p in cut.nodes.tolist():
        arcs = []
        for j, end in incident[p]:
            a, b = int(side[end][0][j]), int(side[end][1][j])
            e = cut_ids[j]
            r = int(cut.r_combed[e])
            c = int(chain_of[e])
            tau = _Expr({("t", c): _I.copy()}) if dir_of[e] > 0 else _Expr({("t", c): -rotation_powers(r)})
            arcs.append((a, b, r, tau))
        # on a boundary or crease the primary copy is one that holds such an edge, so that edge's
        # iso-line constraint applies to the vertex's own unknowns
        start = next((w for w in iso_wedges.get(p, []) if any(w in arc[:2] for arc in arcs)), arcs[0][0])
        known = {start: (0, _Expr())}
        closure = _Expr()
        pending = deque(range(len(arcs)))
        stalled = 0
        while pending and stalled <= len(pending):
            i = pending.popleft()
            a, b, r, tau = arcs[i]
            R = rotation_powers(r)
            if a in known and b in known:
                (ka, Ta), (kb, Tb) = known[a], known[b]
                # R^kb X + Tb = R^r (R^ka X + Ta) + tau
                coef = rotation_powers(kb) - rotation_powers(r + ka)
                if np.abs(coef).max() > 0:
                    closure.add(("W", p), coef)
                for var, mat in Tb.items():
                    closure.add(var, mat)
                for var, mat in Ta.scaled(R).items():
                    closure.add(var, -mat)
                for var, mat in tau.items():
                    closure.add(var, -mat)
                stalled = 0
            elif a in known:
                ka, Ta = known[a]
                Tb = Ta.scaled(R)
                for var, mat in tau.items():
                    Tb.add(var, mat)
                known[b] = ((ka + r) % 4, Tb)
                stalled = 0
            elif b in known:
                kb, Tb = known[b]
                Rinv = rotation_powers(-r)
                Ta = _Expr()
                for var, mat in Tb.items():
                    Ta.add(var, Rinv @ mat)
                for var, mat in tau.items():
                    Ta.add(var, -(Rinv @ mat))
                known[a] = ((kb - r) % 4, Ta)
                stalled = 0
            else:
                pending.append(i)
                stalled += 1
        for w, (k, T) in known.items():
            wedge_k[w] = k
            for var, mat in T.pruned().items():
                terms.append((w, var[1], mat))
        closure = closure.pruned()
        if closure:
            constraints[p] = closure
    report["node_constraints"] = len(constraints)
    bad_regular = [p for p, cexpr in constraints.items() if ("W", p) in cexpr and not singular[p]]
    report["inconsistent_regular_nodes"] = len(bad_regular)

    subs, elim_report = _eliminate(constraints, cut, singular, index4)
    report.update(elim_report)

    # ---- unknowns
    free_t = [c for c in range(n_c) if ("t", c) not in subs]
    free_w = [p for p in np.nonzero(singular)[0].tolist() if ("W", p) not in subs]
    # a component with iso-lines is anchored by them, as by a boundary: a pin there would sit off the integers
    on_iso = boundary_vertex.copy()
    on_iso[edges[iso_edges].ravel()] = True
    pins = _pins(F, singular, on_iso, cut)
    wedge_terms: dict[int, list] = {}
    for w, c, mat in terms:
        wedge_terms.setdefault(w, []).append((c, mat))
    excluded = singular.copy()
    excluded[pins] = True
    iso = iso_constraints(F, jac, W, wedge_k, wedge_terms, iso_edges, iso_faces, iso_dirs, excluded, edges)
    n_beta = iso.num_beta
    report["iso_lines"] = n_beta
    report["pinned_vertices"] = len(pins)

    cont_col = np.full((n, 2), -1, dtype=np.int64)
    regular = ~singular
    regular[pins] = False
    cont_mask = np.repeat(regular[:, None], 2, axis=1)
    for (p, j) in iso.rows:
        cont_mask[p, j] = False
    n_y = int(cont_mask.sum())
    cont_col[cont_mask] = np.arange(n_y)
    col = {}
    kinds: list[str] = []
    nxt = n_y
    for c in free_t:
        col[("t", c)] = nxt
        nxt += 2
        kinds += ["translation"] * 2
    for p in free_w:
        col[("W", p)] = nxt
        nxt += 2
        kinds += ["singularity"] * 2
    for p in pins:
        col[("W", p)] = nxt
        nxt += 2
        kinds += ["pin"] * 2
    beta_col = nxt + np.arange(n_beta)
    kinds += ["iso"] * n_beta
    n_z = nxt + n_beta

    def expr_triplets(row0: int, expr: dict, rows, cols, vals):
        for var, mat in expr.items():
            c0 = col[var]
            for a in range(2):
                for b in range(2):
                    if mat[a, b] != 0:
                        rows.append(row0 + a)
                        cols.append(c0 + b)
                        vals.append(mat[a, b])

    # primary-vertex map Pm (2n × n_z)
    rows, cols, vals = [], [], []
    pr, pj = np.nonzero(cont_mask)
    rows += (2 * pr + pj).tolist()
    cols += cont_col[pr, pj].tolist()
    vals += [1.0] * len(pr)
    for (p, j), (sign, bidx, offset) in iso.rows.items():
        rows.append(2 * p + j)
        cols.append(int(beta_col[bidx]))
        vals.append(sign)
        for (c, comp), coef in offset.items():
            var = ("t", c)
            for v2, mat in (subs[var] if var in subs else {var: _I}).items():
                for b in range(2):
                    if mat[comp, b] != 0:
                        rows.append(2 * p + j)
                        cols.append(col[v2] + b)
                        vals.append(coef * mat[comp, b])
    for p in np.nonzero(singular)[0].tolist() + list(pins):
        var = ("W", p)
        expr_triplets(2 * p, subs[var] if var in subs else {var: _I}, rows, cols, vals)
    Pm = sp.coo_matrix((vals, (rows, cols)), shape=(2 * n, n_z)).tocsr()

    # chain translations T (2 n_c × n_z)
    rows, cols, vals = [], [], []
    for c in range(n_c):
        var = ("t", c)
        expr_triplets(2 * c, subs[var] if var in subs else {var: _I}, rows, cols, vals)
    T = sp.coo_matrix((vals, (rows, cols)), shape=(2 * n_c, n_z)).tocsr()

    # wedge map: R^k · primary + Σ M t
    Rk = rotation_powers(wedge_k)  # (n_w,2,2)
    pv = wedge_vertex
    wr = np.repeat(np.arange(n_w), 4) * 2 + np.tile([0, 0, 1, 1], n_w)
    wc = np.repeat(pv, 4) * 2 + np.tile([0, 1, 0, 1], n_w)
    Bp = sp.coo_matrix((Rk.reshape(-1), (wr, wc)), shape=(2 * n_w, 2 * n)).tocsr()
    rows, cols, vals = [], [], []
    for w, c, mat in terms:
        for a in range(2):
            for b in range(2):
                if mat[a, b] != 0:
                    rows.append(2 * w + a)
                    cols.append(2 * c + b)
                    vals.append(mat[a, b])
    Bt = sp.coo_matrix((vals, (rows, cols)), shape=(2 * n_w, 2 * n_c)).tocsr()
    S = (Bp @ Pm + Bt @ T).tocsr()
    report["wedges"] = n_w
    report["chains"] = n_c
    cone_slots = {p: col[("W", p)] - n_y for p in free_w}
    return SeamlessSystem(S=S, wedge_of_corner=W, num_continuous=n_y, num_integer=n_z - n_y, integer_kind=kinds, cone_slots=cone_slots, report=report)


def _eliminate(constraints: dict[int, _Expr], cut: CutGraph, singular: np.ndarray, index4: np.ndarray) -> tuple[dict, dict]:
    """Substitute one unknown per node constraint, leaves of the node graph first.

    The pivot is, in order of preference, the translation of the chain towards the root (unit
    coefficient: integrality is kept), another unit-coefficient translation, the node's own
    position (singular node; fractional), or any invertible coefficient.
    """
    adjacency: dict[int, list[tuple[int, int]]] = {}
    for c, ch in enumerate(cut.chains):
        adjacency.setdefault(ch.start, []).append((c, ch.end))
        adjacency.setdefault(ch.end, []).append((c, ch.start))
    nodes = list(adjacency)
    # roots: a singular node of index ±1/4 where possible
    preference = sorted(nodes, key=lambda p: (not singular[p], index4[p] % 2 == 0, p))
    seen, order, parent_chain = set(), [], {}
    for root in preference:
        if root in seen:
            continue
        seen.add(root)
        queue = deque([root])
        parent_chain[root] = -1
        while queue:
            p = queue.popleft()
            order.append(p)
            for c, q in adjacency[p]:
                if q not in seen:
                    seen.add(q)
                    parent_chain[q] = c
                    queue.append(q)
    subs: dict = {}
    elim_order = []
    fractional = unresolved = 0
    for p in reversed(order):
        if p not in constraints:
            continue
        expr = _Expr(constraints[p]).substituted(subs)
        if not expr:
            continue
        det = {var: abs(np.linalg.det(mat)) for var, mat in expr.items()}
        units = [var for var in expr if var[0] == "t" and abs(det[var] - 1) < 1e-9]
        pref = ("t", parent_chain.get(p, -1))
        if pref in units:
            pivot = pref
        elif units:
            pivot = units[0]
        else:
            candidates = [var for var in expr if det[var] > 1e-9]
            if not candidates:
                unresolved += 1
                continue
            own = ("W", p)
            pivot = own if own in candidates else max(candidates, key=lambda v: det[v])
            fractional += 1
        inv = np.linalg.inv(expr[pivot])
        subs[pivot] = _Expr({var: -(inv @ mat) for var, mat in expr.items() if var != pivot})
        elim_order.append(pivot)
    # resolve substitutions into free unknowns only (later eliminations appear in earlier ones)
    for var in reversed(elim_order):
        subs[var] = subs[var].substituted(subs)
    return subs, {"fractional_eliminations": fractional, "unresolved_constraints": unresolved}


def _pins(F: np.ndarray, singular: np.ndarray, boundary_vertex: np.ndarray, cut: CutGraph) -> list[int]:
    """One vertex per connected component without singular or boundary/iso-line vertices: fixes the translation."""
    n = len(singular)
    rows = np.concatenate([F[:, 0], F[:, 1]])
    cols = np.concatenate([F[:, 1], F[:, 2]])
    graph = sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    _, label = csgraph.connected_components(graph, directed=False)
    used = np.zeros(n, dtype=bool)
    used[F.ravel()] = True
    anchored = np.zeros(label.max() + 1, dtype=bool)
    anchored[label[singular | boundary_vertex]] = True
    on_cut = np.zeros(n, dtype=bool)
    on_cut[cut.nodes] = True
    pins = []
    for comp in np.nonzero(~anchored)[0].tolist():
        members = np.nonzero((label == comp) & used)[0]
        if len(members) == 0:
            continue
        off_cut = members[~on_cut[members]]
        pins.append(int(off_cut[0] if len(off_cut) else members[0]))
    return pins


def _iso_wedges(F: np.ndarray, edges: np.ndarray, W: np.ndarray, iso_edges: np.ndarray, iso_faces: np.ndarray) -> dict[int, list[int]]:
    """Per vertex of an iso edge, the wedges of its corners in that edge's faces."""
    out: dict[int, list[int]] = {}
    for side in range(iso_faces.shape[1] if len(iso_faces) else 0):
        has = iso_faces[:, side] >= 0
        face = iso_faces[has, side]
        for end in (0, 1):
            p = edges[iso_edges[has], end]
            for v, w in zip(p.tolist(), W.ravel()[corner_of(F, face, p)].tolist()):
                out.setdefault(v, []).append(w)
    return out
