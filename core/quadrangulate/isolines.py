"""Edges that must lie on integer iso-lines: boundary edges and the creases the field follows.

Each such edge e, read in one of its faces f, has a coordinate j that is constant along it;
both endpoints' copies (wedges) in f must have that coordinate equal to an integer unknown β_e.
A wedge of vertex p is R^k X_p + Σ_c M_c t_c (see seamless.py), so each endpoint gives

    σ X_{p,i} + Σ_c (M_c t_c)_j = β_e        (row j of R^k is σ e_i, σ = ±1),

i.e. X_{p,i} is an affine function of β_e and chain translations. Where a vertex gets several such
equations for the same X_{p,i} (a chain continuing through it, also across the cut with a
rotated coordinate), the β's are merged: union-find with affine offsets in the translations.
Integer coefficients (±1) keep integer β's and t's giving integer iso-lines.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.quadrangulate.jacobian import rotation_powers

Offset = dict  # (chain, component) -> coefficient: a linear form in the chain translations


@dataclass
class IsoConstraints:
    """X_{p,i} = sign · β_{beta} + Σ coef · t_{chain, component} for each constrained (p, i)."""

    rows: dict  # (vertex, coordinate) -> (sign, beta index, Offset)
    num_beta: int


def _add(a: Offset, b: Offset, scale: float = 1.0) -> Offset:
    out = dict(a)
    for key, val in b.items():
        out[key] = out.get(key, 0.0) + scale * val
        if out[key] == 0:
            del out[key]
    return out


def _scaled(a: Offset, scale: float) -> Offset:
    return {key: scale * val for key, val in a.items()}


class _AffineUnionFind:
    """β_e = sign_e · β_root + offset_e(t) for every β that was merged into a root."""

    def __init__(self):
        self.parent: dict[int, tuple[int, float, Offset]] = {}

    def find(self, e: int) -> tuple[int, float, Offset]:
        sign, offset = 1.0, {}
        while e in self.parent:
            nxt, s, off = self.parent[e]
            # β_e = s β_nxt + off, and β_nxt = ... (applied from the inside out below)
            offset = _add(_scaled(off, sign), offset)
            sign *= s
            e = nxt
        return e, sign, offset

    def relate(self, a: int, b: int, sign: float, offset: Offset) -> None:
        """Record β_b = sign · β_a + offset (ignored when a and b already share a root)."""
        ra, sa, oa = self.find(a)
        rb, sb, ob = self.find(b)
        if ra == rb:
            return
        # sb β_rb + ob = sign (sa β_ra + oa) + offset  ->  β_rb = sb sign sa β_ra + sb (sign oa + offset - ob)
        self.parent[rb] = (ra, sb * sign * sa, _scaled(_add(_add(_scaled(oa, sign), offset), ob, -1.0), sb))


def iso_constraints(F: np.ndarray, jac: np.ndarray, W: np.ndarray, wedge_k: np.ndarray, wedge_terms: dict,
                    iso_edges: np.ndarray, iso_faces: np.ndarray, iso_dirs: np.ndarray, excluded: np.ndarray,
                    edges: np.ndarray) -> IsoConstraints:
    """The constrained vertex coordinates of the iso edges (``iso_faces[:, 0]`` is the face each
    edge is read in, ``iso_dirs`` its direction in that face's basis; ``wedge_terms`` maps a wedge
    to its [(chain, M)]). Singular and pinned vertices (``excluded``) are left alone: they have
    integer positions of their own."""
    if len(iso_edges) == 0:
        return IsoConstraints({}, 0)
    face = iso_faces[:, 0]
    a, b = edges[iso_edges, 0], edges[iso_edges, 1]
    coord = np.argmin(np.abs(np.einsum("kij,kj->ki", jac[face], iso_dirs)), axis=1)
    first: dict[tuple[int, int], tuple[int, float, Offset]] = {}  # (p, i) -> (β, σ, L): X = σ β + L
    uf = _AffineUnionFind()
    for end in (a, b):
        wedges_at = W.ravel()[3 * face + np.argmax(F[face] == end[:, None], axis=1)]
        for e, (p, w) in enumerate(zip(end.tolist(), wedges_at.tolist())):
            if excluded[p]:
                continue
            j = int(coord[e])
            row = rotation_powers(int(wedge_k[w]))[j]
            i = int(np.argmax(np.abs(row)))
            sigma = float(row[i])
            # σ X_i + Σ_c M_c[j] · t_c = β_e  ->  X_i = σ β_e - σ Σ_c M_c[j] · t_c
            L: Offset = {}
            for c, M in wedge_terms.get(w, []):
                for comp in (0, 1):
                    if M[j, comp] != 0:
                        L = _add(L, {(c, comp): -sigma * float(M[j, comp])})
            key = (p, i)
            if key not in first:
                first[key] = (e, sigma, L)
                continue
            e1, s1, L1 = first[key]
            # s1 β_e1 + L1 = σ β_e + L  ->  β_e = σ s1 β_e1 + σ (L1 - L)
            uf.relate(e1, e, sigma * s1, _scaled(_add(L1, L, -1.0), sigma))
    roots: dict[int, int] = {}
    rows = {}
    for key, (e, s1, L1) in first.items():
        r, s, off = uf.find(e)
        idx = roots.setdefault(r, len(roots))
        # X = s1 (s β_r + off) + L1
        rows[key] = (s1 * s, idx, _add(_scaled(off, s1), L1))
    return IsoConstraints(rows, len(roots))
