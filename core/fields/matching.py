"""Stage 2: matchings across interior edges and the singular vertices they imply.

For an interior edge with faces f (slot 0 of ``edge_topology``) and g (slot 1), g's frame is
transported into f's basis by unfolding the pair along the shared edge (a rotation by ρ_e), and
the matching r_e ∈ {0..3} is the number of frame quarter turns (u -> v, v -> -u) that maps the
transported frame best onto f's:  A_f ≈ Rot(ρ_e) A_g R^{r_e}.

The index of an interior vertex is (K_v + Σ d_e) / 2π over its one-ring edges, K_v the angle
defect and d_e the field's rotation relative to transport across e (measured on the cross angle
of the frame, which turns by π/2 under a quarter turn), so that index·4 is an integer.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.mesh import EdgeTopology, FaceFrames


@dataclass
class EdgeMatching:
    """Per interior edge: ids, its two faces, unfold rotation ρ (g -> f) and matching r."""

    edge: np.ndarray
    f: np.ndarray
    g: np.ndarray
    rho: np.ndarray
    r: np.ndarray


def wrap(angle: np.ndarray) -> np.ndarray:
    """Angles to [-π, π)."""
    return (angle + np.pi) % (2 * np.pi) - np.pi


def _rotate(vec: np.ndarray, angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * vec[:, 0] - s * vec[:, 1], s * vec[:, 0] + c * vec[:, 1]], axis=1)


def _unit(vec: np.ndarray) -> np.ndarray:
    return vec / np.maximum(np.linalg.norm(vec, axis=1, keepdims=True), 1e-300)


def compute_matchings(V: np.ndarray, frames: FaceFrames, topo: EdgeTopology, A: np.ndarray) -> EdgeMatching:
    edges, ef = topo.edges, topo.edge_faces
    interior = np.nonzero(topo.interior)[0]
    f, g = ef[interior, 0], ef[interior, 1]
    d = V[edges[interior, 1]] - V[edges[interior, 0]]
    ang_f = np.arctan2((d * frames.y[f]).sum(1), (d * frames.x[f]).sum(1))
    ang_g = np.arctan2((d * frames.y[g]).sum(1), (d * frames.x[g]).sum(1))
    rho = wrap(ang_f - ang_g)
    uf, vf = _unit(A[f, :, 0]), _unit(A[f, :, 1])
    ug, vg = _unit(_rotate(A[g, :, 0], rho)), _unit(_rotate(A[g, :, 1], rho))
    dot = lambda a, b: (a * b).sum(1)
    # candidates A_g R^r: r=0 (u, v), 1 (v, -u), 2 (-u, -v), 3 (-v, u)
    score = np.stack(
        [dot(uf, ug) + dot(vf, vg), dot(uf, vg) - dot(vf, ug), -dot(uf, ug) - dot(vf, vg), -dot(uf, vg) + dot(vf, ug)],
        axis=1,
    )
    return EdgeMatching(edge=interior, f=f, g=g, rho=rho, r=np.argmax(score, axis=1).astype(np.int64))


def cross_angles(A: np.ndarray) -> np.ndarray:
    """Angle of the cross a frame deforms to: the circular mean of angle(u) and angle(v) − π/2."""
    au = np.arctan2(A[:, 1, 0], A[:, 0, 0])
    av = np.arctan2(A[:, 1, 1], A[:, 0, 1]) - np.pi / 2
    return np.angle(np.exp(1j * au) + np.exp(1j * av))


def angle_defects(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """2π minus the sum of corner angles at every vertex."""
    total = np.zeros(len(V))
    for c in range(3):
        a = V[F[:, (c + 1) % 3]] - V[F[:, c]]
        b = V[F[:, (c + 2) % 3]] - V[F[:, c]]
        ang = np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), (a * b).sum(1))
        np.add.at(total, F[:, c], ang)
    return 2 * np.pi - total


def vertex_indices(V: np.ndarray, F: np.ndarray, topo: EdgeTopology, A: np.ndarray, m: EdgeMatching, boundary_vertex: np.ndarray) -> tuple[np.ndarray, float]:
    """Index·4 (integer) of every vertex (0 on the boundary) and the largest rounding residual."""
    theta = cross_angles(A)
    d = wrap(theta[m.f] - theta[m.g] - m.rho - m.r * (np.pi / 2))
    lo, hi = topo.edges[m.edge, 0], topo.edges[m.edge, 1]
    total = angle_defects(V, F)
    # counter-clockwise around lo the edge is crossed from g to f, around hi from f to g
    np.add.at(total, lo, d)
    np.add.at(total, hi, -d)
    quarter = total * (2.0 / np.pi)
    index4 = np.rint(quarter).astype(np.int64)
    interior = ~boundary_vertex
    residual = float(np.abs(quarter - index4)[interior].max()) if interior.any() else 0.0
    index4[boundary_vertex] = 0
    return index4, residual
