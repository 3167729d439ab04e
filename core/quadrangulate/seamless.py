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
from core.mesh import TriMesh
from core.quadrangulate.cutgraph import CutGraph
from core.quadrangulate.isolines import IsoConstraints, iso_constraints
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


@dataclass(frozen=True)
class IsoLines:
    """Mesh edges that must lie on integer iso-lines: boundary edges and the creases the field follows."""

    edges: np.ndarray  # (k,) edge ids into the mesh's edge topology
    faces: np.ndarray  # (k,2) the face each edge is read in, then the other face (-1 on a boundary)
    dirs: np.ndarray  # (k,2) each edge's direction in the basis of ``faces[:, 0]``


@dataclass(frozen=True)
class _Chains:
    """Per matching edge its cut chain and direction along it; per chain its transition rotation."""

    chain_of: np.ndarray  # (k,) chain id, -1 off the cut
    dir_of: np.ndarray  # (k,) +1 / -1 along the chain's direction, 0 off the cut
    rho: np.ndarray  # (n_c,) quarter turns ρ_c of W_B = R^ρ W_A + t_c
    mismatches: int  # chain edges whose combed rotation disagrees with the chain's first


@dataclass(frozen=True)
class _CutEdges:
    """The cut's matching edges with, at both ends, the vertex and the wedges in faces f and g."""

    ids: np.ndarray  # (j,) matching-edge ids
    ends: dict[int, np.ndarray]  # end (0 low, 1 high) -> (j,) vertex ids
    sides: dict[int, tuple[np.ndarray, np.ndarray]]  # end -> ((j,) wedge in face f, (j,) wedge in face g)


@dataclass
class _WedgeForms:
    """Every wedge as R^k · X_vertex + Σ M t_c: wedge per corner, its vertex, k, and the (wedge, chain, M) terms."""

    W: np.ndarray  # (m,3) wedge id per corner
    vertex: np.ndarray  # (n_w,)
    k: np.ndarray  # (n_w,) quarter turns
    terms: list[tuple[int, int, np.ndarray]]


@dataclass(frozen=True)
class _Columns:
    """Where each unknown sits in z: free vertex coordinates, then translations, cones, pins, iso-lines."""

    cont_mask: np.ndarray  # (n,2) bool: the coordinate is a continuous unknown of its own
    cont_col: np.ndarray  # (n,2) its column, -1 where it is not
    col: dict  # ("t", chain) / ("W", vertex) -> first of its two integer columns
    beta_col: np.ndarray  # (n_beta,) column per iso-line value
    kinds: list[str]  # per integer column
    n_y: int  # continuous unknowns
    n_z: int  # all unknowns


def build_system(mesh: TriMesh, m: EdgeMatching, cut: CutGraph, index4: np.ndarray, jac: np.ndarray, iso: IsoLines) -> SeamlessSystem:
    """The wedge map of the cut mesh, with ``iso``'s edges on integer iso-lines.

    ``index4`` (n,) is each vertex's index × 4, ``jac`` (m,2,2) the inverse combed target frame per face.
    """
    F, edges = mesh.faces, mesh.topology.edges
    n = len(mesh.vertices)
    singular = index4 != 0
    W, n_w = wedges(F, edges, m, cut.is_cut)
    chains = _chains(m, cut)
    report: dict = {"chain_rotation_mismatches": chains.mismatches}
    forms = _primary_forms(F, W, n_w)
    cut_edges = _cut_edges(F, edges, W, m, cut)
    _set_chain_interior_forms(forms, cut_edges, chains, cut.nodes, n)
    constraints = _set_node_forms(forms, cut_edges, chains, cut, _iso_wedges(F, edges, W, iso))
    report["node_constraints"] = len(constraints)
    report["inconsistent_regular_nodes"] = sum(("W", p) in cexpr and not singular[p] for p, cexpr in constraints.items())
    subs, elim_report = _eliminate(constraints, cut, singular, index4)
    report.update(elim_report)

    n_c = len(cut.chains)
    free_t = [c for c in range(n_c) if ("t", c) not in subs]
    free_w = [p for p in np.nonzero(singular)[0].tolist() if ("W", p) not in subs]
    pins = _pins_off_iso_lines(mesh, singular, iso, cut)
    iso_rows = _iso_rows(F, edges, jac, forms, iso, singular, pins)
    report["iso_lines"] = iso_rows.num_beta
    report["pinned_vertices"] = len(pins)
    cols = _columns(singular, pins, iso_rows, free_t, free_w)

    Pm = _primary_map(cols, subs, iso_rows, singular, pins)
    T = _translation_map(cols, subs, n_c)
    Bp, Bt = _wedge_maps(forms, n, n_c)
    S = (Bp @ Pm + Bt @ T).tocsr()
    report["wedges"] = n_w
    report["chains"] = n_c
    cone_slots = {p: cols.col[("W", p)] - cols.n_y for p in free_w}
    return SeamlessSystem(S=S, wedge_of_corner=W, num_continuous=cols.n_y, num_integer=cols.n_z - cols.n_y,
                          integer_kind=cols.kinds, cone_slots=cone_slots, report=report)


def _chains(m: EdgeMatching, cut: CutGraph) -> _Chains:
    """Chain and direction per cut edge, and one rotation per chain (its first edge's, oriented along it)."""
    chain_of = np.full(len(m.f), -1, dtype=np.int64)
    dir_of = np.zeros(len(m.f), dtype=np.int64)
    for c, ch in enumerate(cut.chains):
        chain_of[ch.edges] = c
        dir_of[ch.edges] = ch.dirs
    rho = np.zeros(len(cut.chains), dtype=np.int64)
    mismatched = 0
    for c, ch in enumerate(cut.chains):
        vals = np.where(ch.dirs > 0, cut.r_combed[ch.edges], -cut.r_combed[ch.edges]) % 4
        rho[c] = vals[0]
        mismatched += int((vals != vals[0]).sum())
    return _Chains(chain_of=chain_of, dir_of=dir_of, rho=rho, mismatches=mismatched)


def _primary_forms(F: np.ndarray, W: np.ndarray, n_w: int) -> _WedgeForms:
    """Every wedge as its vertex's primary copy (k = 0, no terms), before the cut's transitions are set."""
    vertex = np.zeros(n_w, dtype=np.int64)
    vertex[W.ravel()] = F.ravel()
    return _WedgeForms(W=W, vertex=vertex, k=np.zeros(n_w, dtype=np.int64), terms=[])


def _cut_edges(F: np.ndarray, edges: np.ndarray, W: np.ndarray, m: EdgeMatching, cut: CutGraph) -> _CutEdges:
    """The wedges on both sides of every cut edge at both its ends: what the transitions relate."""
    ids = np.nonzero(cut.is_cut)[0]
    ends = {0: edges[m.edge[ids], 0], 1: edges[m.edge[ids], 1]}
    sides = {end: (W.ravel()[corner_of(F, m.f[ids], p)], W.ravel()[corner_of(F, m.g[ids], p)]) for end, p in ends.items()}
    return _CutEdges(ids=ids, ends=ends, sides=sides)


def _set_chain_interior_forms(forms: _WedgeForms, cut_edges: _CutEdges, chains: _Chains, nodes: np.ndarray, n: int) -> None:
    """Chain-interior vertices have two wedges: the one right of the chain is B = R^{ρ_c} A + t_c."""
    node_mask = np.zeros(n, dtype=bool)
    node_mask[nodes] = True
    ids = cut_edges.ids
    interior_b: dict[int, int] = {}
    forward = chains.dir_of[ids] > 0
    for end in (0, 1):
        a, b = cut_edges.sides[end]
        wb = np.where(forward, b, a)
        sel = ~node_mask[cut_edges.ends[end]]
        forms.k[wb[sel]] = chains.rho[chains.chain_of[ids[sel]]]
        interior_b.update(zip(wb[sel].tolist(), chains.chain_of[ids[sel]].tolist()))
    for w, c in interior_b.items():
        forms.terms.append((w, c, _I))


def _set_node_forms(forms: _WedgeForms, cut_edges: _CutEdges, chains: _Chains, cut: CutGraph,
                    iso_wedges: dict[int, list[int]]) -> dict[int, _Expr]:
    """Wedges at cut nodes, reached by walking over the chains meeting there; returns each node's closure (= 0)."""
    incident: dict[int, list[tuple[int, int]]] = {}
    for j in range(len(cut_edges.ids)):
        for end in (0, 1):
            incident.setdefault(int(cut_edges.ends[end][j]), []).append((j, end))
    constraints: dict[int, _Expr] = {}
    for p in cut.nodes.tolist():
        arcs = _node_arcs(incident[p], cut_edges, chains, cut.r_combed)
        # on a boundary or crease the primary copy is one that holds such an edge, so that edge's
        # iso-line constraint applies to the vertex's own unknowns
        start = next((w for w in iso_wedges.get(p, []) if any(w in arc[:2] for arc in arcs)), arcs[0][0])
        known, closure = _walk_node(p, arcs, start)
        for w, (k, T) in known.items():
            forms.k[w] = k
            for var, mat in T.pruned().items():
                forms.terms.append((w, var[1], mat))
        closure = closure.pruned()
        if closure:
            constraints[p] = closure
    return constraints


_Arc = tuple[int, int, int, _Expr]  # (wedge a in face f, wedge b in face g, r, tau): b = R^r a + tau


def _node_arcs(incident: list[tuple[int, int]], cut_edges: _CutEdges, chains: _Chains, r_combed: np.ndarray) -> list[_Arc]:
    """The transitions between the wedges of a node across its cut edges ((cut edge, end) pairs)."""
    arcs = []
    for j, end in incident:
        a, b = int(cut_edges.sides[end][0][j]), int(cut_edges.sides[end][1][j])
        e = cut_edges.ids[j]
        r = int(r_combed[e])
        c = int(chains.chain_of[e])
        tau = _Expr({("t", c): _I.copy()}) if chains.dir_of[e] > 0 else _Expr({("t", c): -rotation_powers(r)})
        arcs.append((a, b, r, tau))
    return arcs


def _walk_node(p: int, arcs: list[_Arc], start: int) -> tuple[dict[int, tuple[int, _Expr]], _Expr]:
    """Each wedge reached from ``start`` over ``arcs`` as (k, T), i.e. R^k X_p + T, and the walk's closure."""
    known = {start: (0, _Expr())}
    closure = _Expr()
    pending = deque(range(len(arcs)))
    stalled = 0
    while pending and stalled <= len(pending):
        i = pending.popleft()
        a, b, r, tau = arcs[i]
        if a in known and b in known:
            _add_closure(closure, p, known[a], known[b], r, tau)
        elif a in known:
            known[b] = _carried_forward(known[a], r, tau)
        elif b in known:
            known[a] = _carried_back(known[b], r, tau)
        else:
            pending.append(i)
            stalled += 1
            continue
        stalled = 0
    return known, closure


def _add_closure(closure: _Expr, p: int, form_a: tuple[int, _Expr], form_b: tuple[int, _Expr], r: int, tau: _Expr) -> None:
    """Add the arc's mismatch R^kb X + Tb − R^r (R^ka X + Ta) − tau, which must vanish."""
    (ka, Ta), (kb, Tb) = form_a, form_b
    coef = rotation_powers(kb) - rotation_powers(r + ka)
    if np.abs(coef).max() > 0:
        closure.add(("W", p), coef)
    for var, mat in Tb.items():
        closure.add(var, mat)
    for var, mat in Ta.scaled(rotation_powers(r)).items():
        closure.add(var, -mat)
    for var, mat in tau.items():
        closure.add(var, -mat)


def _carried_forward(form_a: tuple[int, _Expr], r: int, tau: _Expr) -> tuple[int, _Expr]:
    """Form of wedge b = R^r a + tau from that of a."""
    ka, Ta = form_a
    Tb = Ta.scaled(rotation_powers(r))
    for var, mat in tau.items():
        Tb.add(var, mat)
    return (ka + r) % 4, Tb


def _carried_back(form_b: tuple[int, _Expr], r: int, tau: _Expr) -> tuple[int, _Expr]:
    """Form of wedge a = R^-r (b − tau) from that of b."""
    kb, Tb = form_b
    Rinv = rotation_powers(-r)
    Ta = _Expr()
    for var, mat in Tb.items():
        Ta.add(var, Rinv @ mat)
    for var, mat in tau.items():
        Ta.add(var, -(Rinv @ mat))
    return (kb - r) % 4, Ta


def _pins_off_iso_lines(mesh: TriMesh, singular: np.ndarray, iso: IsoLines, cut: CutGraph) -> list[int]:
    """Pins of the components that no singular, boundary or iso-line vertex anchors (a pin there would sit off the integers)."""
    on_iso = mesh.boundary_vertices.copy()
    on_iso[mesh.topology.edges[iso.edges].ravel()] = True
    return _pins(mesh.faces, singular, on_iso, cut)


def _iso_rows(F: np.ndarray, edges: np.ndarray, jac: np.ndarray, forms: _WedgeForms, iso: IsoLines,
              singular: np.ndarray, pins: list[int]) -> IsoConstraints:
    """Vertex coordinates fixed to iso-line values; singular and pinned vertices have integer positions of their own."""
    wedge_terms: dict[int, list] = {}
    for w, c, mat in forms.terms:
        wedge_terms.setdefault(w, []).append((c, mat))
    excluded = singular.copy()
    excluded[pins] = True
    return iso_constraints(F, jac, forms.W, forms.k, wedge_terms, iso.edges, iso.faces, iso.dirs, excluded, edges)


def _columns(singular: np.ndarray, pins: list[int], iso_rows: IsoConstraints, free_t: list[int], free_w: list[int]) -> _Columns:
    """Number the unknowns: regular coordinates not on an iso-line, then per free translation, cone and pin two integers, then one per iso-line."""
    n = len(singular)
    cont_col = np.full((n, 2), -1, dtype=np.int64)
    regular = ~singular
    regular[pins] = False
    cont_mask = np.repeat(regular[:, None], 2, axis=1)
    for (p, j) in iso_rows.rows:
        cont_mask[p, j] = False
    n_y = int(cont_mask.sum())
    cont_col[cont_mask] = np.arange(n_y)
    col = {}
    kinds: list[str] = []
    nxt = n_y
    integer_pairs = [(("t", c), "translation") for c in free_t] + [(("W", p), "singularity") for p in free_w]
    integer_pairs += [(("W", p), "pin") for p in pins]
    for var, kind in integer_pairs:
        col[var] = nxt
        nxt += 2
        kinds += [kind] * 2
    n_beta = iso_rows.num_beta
    kinds += ["iso"] * n_beta
    return _Columns(cont_mask=cont_mask, cont_col=cont_col, col=col, beta_col=nxt + np.arange(n_beta), kinds=kinds,
                    n_y=n_y, n_z=nxt + n_beta)


def _in_free_unknowns(subs: dict, var: tuple) -> dict:
    """``var`` as a combination of free unknowns: its substitution, or itself."""
    return subs[var] if var in subs else {var: _I}


def _add_triplets(col: dict, row0: int, expr: dict, rows: list, cols: list, vals: list) -> None:
    """The 2×2 blocks of ``expr`` as sparse triplets in rows row0, row0 + 1."""
    for var, mat in expr.items():
        c0 = col[var]
        for a in range(2):
            for b in range(2):
                if mat[a, b] != 0:
                    rows.append(row0 + a)
                    cols.append(c0 + b)
                    vals.append(mat[a, b])


def _primary_map(cols: _Columns, subs: dict, iso_rows: IsoConstraints, singular: np.ndarray, pins: list[int]) -> sp.csr_matrix:
    """z -> (s,t) of every vertex's primary wedge (2n × n_z): free, on an iso-line, or an integer point."""
    n = len(singular)
    rows, cc, vals = [], [], []
    pr, pj = np.nonzero(cols.cont_mask)
    rows += (2 * pr + pj).tolist()
    cc += cols.cont_col[pr, pj].tolist()
    vals += [1.0] * len(pr)
    for (p, j), (sign, bidx, offset) in iso_rows.rows.items():
        rows.append(2 * p + j)
        cc.append(int(cols.beta_col[bidx]))
        vals.append(sign)
        for (c, comp), coef in offset.items():
            for v2, mat in _in_free_unknowns(subs, ("t", c)).items():
                for b in range(2):
                    if mat[comp, b] != 0:
                        rows.append(2 * p + j)
                        cc.append(cols.col[v2] + b)
                        vals.append(coef * mat[comp, b])
    for p in np.nonzero(singular)[0].tolist() + list(pins):
        _add_triplets(cols.col, 2 * p, _in_free_unknowns(subs, ("W", p)), rows, cc, vals)
    return sp.coo_matrix((vals, (rows, cc)), shape=(2 * n, cols.n_z)).tocsr()


def _translation_map(cols: _Columns, subs: dict, n_c: int) -> sp.csr_matrix:
    """z -> chain translations t_c (2 n_c × n_z)."""
    rows, cc, vals = [], [], []
    for c in range(n_c):
        _add_triplets(cols.col, 2 * c, _in_free_unknowns(subs, ("t", c)), rows, cc, vals)
    return sp.coo_matrix((vals, (rows, cc)), shape=(2 * n_c, cols.n_z)).tocsr()


def _wedge_maps(forms: _WedgeForms, n: int, n_c: int) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """Wedge (s,t) from primaries, R^k (2 n_w × 2n), and from chain translations, Σ M (2 n_w × 2 n_c)."""
    n_w = len(forms.k)
    Rk = rotation_powers(forms.k)  # (n_w,2,2)
    wr = np.repeat(np.arange(n_w), 4) * 2 + np.tile([0, 0, 1, 1], n_w)
    wc = np.repeat(forms.vertex, 4) * 2 + np.tile([0, 1, 0, 1], n_w)
    Bp = sp.coo_matrix((Rk.reshape(-1), (wr, wc)), shape=(2 * n_w, 2 * n)).tocsr()
    rows, cols, vals = [], [], []
    for w, c, mat in forms.terms:
        for a in range(2):
            for b in range(2):
                if mat[a, b] != 0:
                    rows.append(2 * w + a)
                    cols.append(2 * c + b)
                    vals.append(mat[a, b])
    Bt = sp.coo_matrix((vals, (rows, cols)), shape=(2 * n_w, 2 * n_c)).tocsr()
    return Bp, Bt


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


def _iso_wedges(F: np.ndarray, edges: np.ndarray, W: np.ndarray, iso: IsoLines) -> dict[int, list[int]]:
    """Per vertex of an iso edge, the wedges of its corners in that edge's faces."""
    out: dict[int, list[int]] = {}
    for side in range(iso.faces.shape[1] if len(iso.faces) else 0):
        has = iso.faces[:, side] >= 0
        face = iso.faces[has, side]
        for end in (0, 1):
            p = edges[iso.edges[has], end]
            for v, w in zip(p.tolist(), W.ravel()[corner_of(F, face, p)].tolist()):
                out.setdefault(v, []).append(w)
    return out
