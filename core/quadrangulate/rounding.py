"""Stage 5: least squares with greedy rounding of the integer unknowns.

Unknowns z = [y continuous | w integer]. The continuous block K_yy is factorised once; the
integer unknowns are handled through the dense Schur complement S = K_ww − K_wy K_yy⁻¹ K_yw
(a few hundred to a few thousand unknowns), on which greedy rounding is cheap: each round
fixes the batch of free unknowns closest to an integer and re-solves the rest exactly.
"""
from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from core.linalg.cholesky import Factor

#: share of the still-free integer unknowns rounded per round
BATCH_FRACTION = 0.125
#: above this many integer unknowns the dense Schur complement is too big (memory n², n columns):
#: they are then rounded all at once from the continuous solution of the full system
MAX_SCHUR_UNKNOWNS = 1200
#: cone moves solved together in the flip repair (one solve with this many right-hand sides)
TRIAL_BATCH = 4
#: a perturbation touching more rows than this (or than WOODBURY_MAX_SHARE of the unknowns) is solved by a new
#: factor: the Woodbury update's dense block grows as rows³ (5371 rows of a 10k system: 13 s, a new factor 0.1 s)
WOODBURY_MAX_ROWS = 1000
WOODBURY_MAX_SHARE = 0.05


def reduce_system(S: sp.csr_matrix, M: sp.csr_matrix, r: np.ndarray) -> tuple[sp.csr_matrix, np.ndarray]:
    """Normal equations on the unknowns z from those on wedges: (SᵀMS, Sᵀr)."""
    St = S.T.tocsr()
    return (St @ (M @ S)).tocsr(), St @ r


def solve_rounded(
    K: sp.csr_matrix,
    rhs: np.ndarray,
    n_y: int,
    preset: dict[int, float] | None = None,
    check_time=lambda: None,
    size_of=None,
    target_size: float | None = None,
) -> tuple[np.ndarray, callable, Factor, dict]:
    """Minimise with the unknowns from ``n_y`` on integer; returns z, ``resolve``, the K_yy factor, a report.

    ``resolve(w)`` gives z for other integer values w (one solve with the same factor; a
    matrix w, one set of values per column, gives one z per column). The report carries the
    seconds of the factorisation and of the Schur complement (one column per integer unknown,
    from the factor's sparse forward substitutions: the part of the cost that grows with the
    number of singularities).

    ``preset`` maps integer-unknown positions (counted from ``n_y``) to fixed values (gauge pins).
    Least squares shrinks a non-integrable target (its curl is projected away), so with
    ``size_of(z)`` (the parametric area, i.e. the quad count) and ``target_size`` the
    continuous solution is rescaled to the target size before rounding: the solution is
    linear in the right-hand side.
    """
    n_z = K.shape[0]
    Kyy = K[:n_y, :n_y]
    started = time.perf_counter()
    factor = Factor(Kyy)
    n_w = n_z - n_y
    report = {"integer_unknowns": int(n_w), "rounding_rounds": 0, "size_correction": 1.0, "factor_seconds": round(time.perf_counter() - started, 4)}
    check_time()
    by, bw = rhs[:n_y], rhs[n_y:]
    y0 = factor.solve(by)
    if n_w == 0:
        if size_of is not None and target_size:
            lam = _size_correction(size_of(y0), target_size)
            report["size_correction"] = lam
            y0 = y0 * lam
        return y0, lambda w: y0, factor, report
    Kyw = K[:n_y, n_y:].tocsc()

    def resolve(w_new: np.ndarray) -> np.ndarray:
        """z for integer values ``w_new``: a vector, or a matrix with one set of values per column."""
        b = by - Kyw @ w_new if w_new.ndim == 1 else by[:, None] - Kyw @ w_new
        return np.concatenate([factor.solve(b), w_new])

    if n_w > MAX_SCHUR_UNKNOWNS:
        zc = Factor(K).solve(rhs)
        lam = _size_correction(size_of(zc), target_size) if size_of is not None and target_size else 1.0
        report["size_correction"] = lam
        by, w = by * lam, np.rint(zc[n_y:] * lam)
        for idx, value in (preset or {}).items():
            w[idx] = value
        report["rounding"] = "all_at_once"
        return resolve(w), resolve, factor, report
    report["rounding"] = "greedy"
    started = time.perf_counter()
    schur = K[n_y:, n_y:].toarray() - factor.inverse_form(Kyw, check_time)
    schur = 0.5 * (schur + schur.T)
    report["schur_seconds"] = round(time.perf_counter() - started, 4)
    g = bw - Kyw.T @ y0
    if size_of is not None and target_size:
        diag = 1e-12 * max(np.abs(np.diag(schur)).max(), 1e-300) * np.eye(n_w)
        wc = np.linalg.solve(schur + diag, g)
        lam = _size_correction(size_of(np.concatenate([y0 - factor.solve(Kyw @ wc), wc])), target_size)
        report["size_correction"] = lam
        by, y0, g = by * lam, y0 * lam, g * lam
    w, rounds = greedy_rounding(schur, g, preset or {}, check_time)
    report["rounding_rounds"] = rounds
    return resolve(w), resolve, factor, report


def greedy_rounding(schur: np.ndarray, g: np.ndarray, preset: dict[int, float], check_time) -> tuple[np.ndarray, int]:
    """(integer values w of the unknowns whose energy is ½ wᵀ·schur·w − gᵀw, the rounds taken): the ``preset``
    ones fixed first; then, each round, the free ones solved for with the fixed ones held, and the
    BATCH_FRACTION of them nearest an integer rounded and fixed."""
    n_w = len(g)
    w = np.zeros(n_w)
    free = np.ones(n_w, dtype=bool)
    for idx, value in preset.items():
        w[idx] = value
        free[idx] = False
    rounds = 0
    while free.any():
        fixed = ~free
        F = np.nonzero(free)[0]
        r = g[F] - schur[np.ix_(F, np.nonzero(fixed)[0])] @ w[fixed]
        S_FF = schur[np.ix_(F, F)] + 1e-12 * np.abs(np.diag(schur)).max() * np.eye(len(F))
        wf = np.linalg.solve(S_FF, r)
        dist = np.abs(wf - np.rint(wf))
        take = np.argsort(dist, kind="stable")[: max(1, int(np.ceil(BATCH_FRACTION * len(F))))]
        w[F[take]] = np.rint(wf[take])
        free[F[take]] = False
        rounds += 1
        check_time()
    return w, rounds


def repair_flips(
    z: np.ndarray, n_y: int, resolve, flipped_faces, cone_slots: dict[int, int], candidate_moves, max_trials: int = 48, batch: int = TRIAL_BATCH
) -> tuple[np.ndarray, int]:
    """Move cones of flipped triangles by one grid unit where that lowers the number of flips.

    Greedy rounding ignores geometry, so two or three cones of one triangle can land on integer
    points that fold it. ``flipped_faces(z)`` lists flipped faces; ``candidate_moves(z, faces)``
    lists (cone vertex, unit move) pairs, most promising first; ``cone_slots[v]`` is the
    position of cone v's (s,t) among the integer unknowns. Moves are tried in that order and
    the first that lowers the number of flips is kept; at most ``max_trials`` tries. The next
    ``batch`` moves are solved together, ahead of need (one multi-column solve with the existing
    factor costs far less per move than one solve each). Returns z and the number of moves kept.
    """
    flipped = flipped_faces(z)
    kept = trials = 0
    tried: set = set()
    while len(flipped) and trials < max_trials:
        candidates = [cm for cm in candidate_moves(z, flipped) if cm not in tried]
        if not candidates:
            break
        improved = False
        for start in range(0, len(candidates), batch):
            chunk = candidates[start : start + min(batch, max_trials - trials)]
            if not chunk:
                break
            W = np.repeat(z[n_y:, None], len(chunk), axis=1)
            for k, (c, move) in enumerate(chunk):
                W[cone_slots[c] : cone_slots[c] + 2, k] += move
            Z = resolve(W)
            for k, cm in enumerate(chunk):
                tried.add(cm)
                trials += 1
                now = flipped_faces(Z[:, k])
                if len(now) < len(flipped):
                    z, flipped, improved = np.ascontiguousarray(Z[:, k]), now, True
                    break
            if improved:
                kept += 1
                tried.clear()
                break
        if not improved:
            break
    return z, kept


def _size_correction(size: float, target: float) -> float:
    """Factor on the solution that turns parametric area ``size`` into ``target`` (area ∝ factor²)."""
    if not (np.isfinite(size) and size > 0):
        return 1.0
    return float(np.sqrt(target / size))


def solve_perturbed(factor: Factor, K: sp.csr_matrix, dK: sp.csr_matrix, rhs: np.ndarray, n_y: int, w: np.ndarray) -> np.ndarray:
    """Continuous unknowns of K + dK (a few stiffened faces), integer ones fixed at w; ``factor`` is K_yy's.

    dK touches few rows R, so (K_yy + dK_RR)⁻¹ follows from the factor exactly (Woodbury, in
    the form that needs no inverse of dK_RR): x = x₀ − K_yy⁻¹ E (C (I + G C)⁻¹ x₀[R]) with
    x₀ = K_yy⁻¹ b, C = dK_RR, G = (K_yy⁻¹)_RR from the factor's sparse forward substitutions and
    E scattering into R: two solves, against one per iteration of an iterative solver. Where dK touches more
    rows than WOODBURY_MAX_ROWS (or WOODBURY_MAX_SHARE of them), K_yy + dK_yy is factorised anew instead.
    """
    b = rhs[:n_y] - (K[:n_y, n_y:] + dK[:n_y, n_y:]) @ w
    local = sp.csr_matrix(dK[:n_y, :n_y])
    rows = np.unique(local.nonzero()[0])
    if len(rows) > min(WOODBURY_MAX_ROWS, WOODBURY_MAX_SHARE * n_y):
        return np.concatenate([Factor(K[:n_y, :n_y] + local).solve(b), w])
    x = factor.solve(b)
    if len(rows):
        C = local[rows][:, rows].toarray()
        G = factor.inverse_form(sp.csc_matrix((np.ones(len(rows)), (rows, np.arange(len(rows)))), shape=(n_y, len(rows))))
        correction = np.zeros(n_y)
        correction[rows] = C @ np.linalg.solve(np.eye(len(rows)) + G @ C, x[rows])
        x = x - factor.solve(correction)
    return np.concatenate([x, w])
