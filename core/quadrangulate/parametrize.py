"""Stages 1–5 in order: frames -> matchings/singularities -> cut -> seamless integer-grid map.

The result is a per-corner (s,t) on the cut mesh that satisfies the extractor's contract:
across every interior edge the corner values of g are R^r(values of f) + (a,b) with integer
(a,b), singular vertices sit on integer points, and boundary chains and the creases the field
follows lie on integer iso-lines.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from core.fields import matching
from core.fields.frame_field import FrameField
from core.fields.frame_matrices import frame_matrices
from core.linalg.cholesky import Factor
from core.mesh import EdgeTopology, MeshError, TriMesh
from core.mesh.features import MIN_CHAIN_EDGES, crease_chains, edge_directions
from core.quadrangulate import energy, jacobian
from core.quadrangulate.cutgraph import build_cut
from core.quadrangulate.rounding import reduce_system, repair_flips, solve_perturbed, solve_rounded
from core.quadrangulate.seamless import IsoLines, SeamlessSystem, build_system

#: fewer expected quads than this: the field's quads are larger than the mesh, refused before solving
MIN_EXPECTED_QUADS = 0.25
#: ... and refused before any solve when it asks for more quads than this
MAX_EXPECTED_QUADS = 20_000_000
#: a crease gets an iso-line when the field is this close to its direction on both sides
CREASE_ALIGN_DEG = 15.0
#: a crease chain from corner to corner gets an iso-line where it is at least this many quad edges long
CORNERED_CREASE_QUADS = 2.0
#: re-solves with flipped triangles stiffened (each an exact low-rank update of the factor; they
#: stop when a round lowers the flips no further), and the stiffening factor per round
FLIP_ROUNDS = 4
FLIP_WEIGHT = 10.0
#: weight of alignment against size errors in the energy (see energy.wedge_normal_equations)
ALIGN_WEIGHT = 64.0
#: ... and within CONE_RINGS face rings of singular vertices, where sizes must stay put or triangles fold
ALIGN_WEIGHT_AT_CONES = 16.0
CONE_RINGS = 1
#: (s,t) of the vertex that fixes the translation of a component without singular or boundary
#: vertices: off the integers, so grid points do not land exactly on the mesh's own vertices
PIN_OFFSET = (0.3183098861837907, 0.2718281828459045)


class StageClock:
    """Per-stage wall-clock timings, and a MeshError('timeout') once a stage overruns."""

    def __init__(self, limit: float | None):
        self.limit = limit
        self.timings: dict[str, float] = {}
        self.stage = "start"
        self._t0 = time.perf_counter()

    def start(self, stage: str) -> None:
        self.stage = stage
        self._t0 = time.perf_counter()

    def stop(self) -> None:
        self.timings[self.stage] = round(self.timings.get(self.stage, 0.0) + time.perf_counter() - self._t0, 4)
        self.check()

    def check(self) -> None:
        if self.limit is not None and time.perf_counter() - self._t0 > self.limit:
            raise MeshError("timeout", f"Quadrangulation stage '{self.stage}' ran past its time limit of {self.limit:g} s.")


@dataclass
class Parametrization:
    uv: np.ndarray  # (m,3,2) per corner
    r_combed: np.ndarray  # (k,) per interior edge of ``edges``
    edges: np.ndarray  # (k,) interior edge ids (into edge_topology's edges)
    singular: np.ndarray  # vertex ids
    index4: np.ndarray  # their index × 4
    scale: float
    report: dict = field(default_factory=dict)


def parametrize(mesh: TriMesh, ff: FrameField, *, scale=None, target_faces=None, clock: StageClock | None = None) -> Parametrization:
    """The seamless integer-grid map of ``mesh`` along ``ff``, stage by stage (each timed by ``clock``): target
    frames snapped to boundaries and aligned creases and scaled (:func:`_target_frames`), matchings and
    singularities, the cut graph, the seamless system and its energy, the rounded solve and the flip repairs."""
    clock = clock or StageClock(None)
    V, F = mesh.vertices, mesh.faces
    if ff.num_faces != len(F):
        raise MeshError("field_mismatch", f"The frame field has {ff.num_faces} frames but the mesh has {len(F)} faces.")
    report: dict = {}

    clock.start("jacobian")
    frames, topo = mesh.frames, mesh.topology
    A, s, iso = _target_frames(mesh, ff, scale, target_faces, report)
    clock.stop()

    clock.start("matching")
    m = matching.compute_matchings(V, frames, topo, A)
    index4, residual = matching.vertex_indices(V, F, topo, A, m, mesh.boundary_vertices)
    report["index_residual"] = residual
    singular = index4 != 0
    clock.stop()

    clock.start("cut_graph")
    cut = build_cut(len(V), len(F), topo.edges, m, singular, mesh.boundary_vertices)
    report["cut_edges"] = int(cut.is_cut.sum())
    report["cut_nodes"] = int(len(cut.nodes))
    target = jacobian.combed_frames(A, cut.combing) * s
    clock.stop()

    clock.start("seamless_system")
    system = build_system(mesh, m, cut, index4, np.linalg.inv(target), iso)
    report.update(system.report)
    energy_terms = _Energy.of(mesh, target, singular)
    K, rhs = energy_terms.normal_equations(system, np.arange(len(F)), energy_terms.weight)
    clock.stop()

    clock.start("solve_and_round")
    pins = {i: PIN_OFFSET[i % 2] for i, kind in enumerate(system.integer_kind) if kind == "pin"}
    size_of = lambda z: 0.5 * float(np.abs(energy.signed_uv_areas(_corner_uv(system, z))).sum())
    z, resolve, factor, rep = solve_rounded(K, rhs, system.num_continuous, pins, clock.check, size_of, report["expected_quads"])
    report.update(rep)
    flipped_faces = lambda zz: np.nonzero(energy.signed_uv_areas(_corner_uv(system, zz)) <= 0)[0]
    report["flipped_after_rounding"] = int(len(flipped_faces(z)))
    moves = lambda zz, faces: _unfolding_moves(system, F, zz, faces)
    z, report["cone_moves"] = repair_flips(z, system.num_continuous, resolve, flipped_faces, system.cone_slots, moves)
    clock.check()
    uv = _corner_uv(system, z)
    flips = energy.signed_uv_areas(uv) <= 0
    report["flipped_before_stiffening"] = int(flips.sum())
    uv, flips = _stiffen_flips(system, energy_terms, factor, K, rhs, rep["size_correction"], z, uv, flips, clock)
    report["flipped_triangles"] = int(flips.sum())
    clock.stop()
    sing = np.nonzero(singular)[0]
    return Parametrization(uv=uv, r_combed=cut.r_combed, edges=m.edge, singular=sing, index4=index4[sing], scale=s, report=report)


def _target_frames(mesh: TriMesh, ff: FrameField, scale, target_faces, report: dict) -> tuple[np.ndarray, float, IsoLines]:
    """(the per-face frame matrices A, snapped to the boundary and to the creases the field follows; the global
    size multiplier; those iso-line edges), with the expected quad count in ``report`` (refused outside
    MIN_EXPECTED_QUADS to MAX_EXPECTED_QUADS)."""
    V, frames, topo = mesh.vertices, mesh.frames, mesh.topology
    A, counts = frame_matrices(frames.to_local(ff.u), frames.to_local(ff.v))
    report.update(counts)
    ef = topo.edge_faces
    bnd_edges = np.nonzero((ef < 0).any(axis=1))[0]
    rough_edge = np.sqrt(frames.area.sum() * jacobian.global_scale(A, frames.area, target_faces, scale) ** 2
                         / max(jacobian.expected_quads(A, frames.area), 1e-300))
    creases = aligned_creases(V, topo, frames, A, CORNERED_CREASE_QUADS * rough_edge)
    report["aligned_crease_edges"] = int(len(creases))
    iso_edges = np.concatenate([bnd_edges, creases])
    iso_faces = np.concatenate([np.stack([ef[bnd_edges].max(axis=1), np.full(len(bnd_edges), -1)], 1), ef[creases]])
    iso_dirs = edge_directions(V, topo, frames, iso_edges, iso_faces[:, 0])
    if len(iso_edges):
        faces = np.concatenate([iso_faces[:, 0], ef[creases, 1]])
        dirs = np.concatenate([iso_dirs, edge_directions(V, topo, frames, creases, ef[creases, 1])])
        A = jacobian.snap_to_boundary(A, faces, dirs)
    s = jacobian.global_scale(A, frames.area, target_faces, scale)
    report["scale"] = s
    report["expected_quads"] = jacobian.expected_quads(A, frames.area) / s**2
    if not report["expected_quads"] >= MIN_EXPECTED_QUADS:
        raise MeshError(
            "no_quads",
            f"The field asks for about {report['expected_quads']:.2g} quads on this mesh: its target edge length is "
            "larger than the mesh. Use a smaller scale or more target faces.",
        )
    if report["expected_quads"] > MAX_EXPECTED_QUADS:
        raise MeshError(
            "too_many_quads",
            f"The field asks for about {report['expected_quads']:.3g} quads on this mesh (limit {MAX_EXPECTED_QUADS:.0e}). "
            "Use a larger scale or fewer target faces.",
        )
    return A, s, IsoLines(edges=iso_edges, faces=iso_faces, dirs=iso_dirs)


@dataclass
class _Energy:
    """The per-face parts of the map's energy (energy.wedge_normal_equations): the faces' basis gradients
    and areas, target Jacobians' inverses, alignment weights, and the per-face weights the flip repair raises."""

    grads: np.ndarray
    area: np.ndarray
    target: np.ndarray
    align: np.ndarray
    weight: np.ndarray

    @classmethod
    def of(cls, mesh: TriMesh, target: np.ndarray, singular: np.ndarray) -> _Energy:
        P = energy.local_corners(mesh.vertices, mesh.faces, mesh.frames.x, mesh.frames.y)
        grads, area = energy.basis_gradients(P)
        return cls(grads, area, target, alignment_weights(mesh.faces, singular), np.ones(len(mesh.faces)))

    def normal_equations(self, system: SeamlessSystem, faces: np.ndarray, weight: np.ndarray) -> tuple[sp.csr_matrix, np.ndarray]:
        """The reduced system's matrix and right-hand side of the energy of ``faces`` weighted by ``weight``."""
        n_wedges = int(system.S.shape[0] // 2)
        return reduce_system(system.S, *energy.wedge_normal_equations(
            self.grads[faces], self.area[faces], system.wedge_of_corner[faces], n_wedges, self.target[faces], weight,
            self.align[faces]))


def _stiffen_flips(system: SeamlessSystem, terms: _Energy, factor: Factor, K: sp.csr_matrix, rhs: np.ndarray, size_correction: float, z: np.ndarray,
                   uv: np.ndarray, flips: np.ndarray, clock: StageClock) -> tuple[np.ndarray, np.ndarray]:
    """(uv, flipped faces) after up to FLIP_ROUNDS re-solves with the flipped faces' weights raised FLIP_WEIGHT
    times, each an exact low-rank update of ``factor``; they stop when a round lowers the flips no further."""
    stiffened = sp.csr_matrix(K.shape)
    for _ in range(FLIP_ROUNDS):
        if not flips.any():
            break
        fl = np.nonzero(flips)[0]
        extra = (FLIP_WEIGHT - 1.0) * terms.weight[fl]
        terms.weight[fl] *= FLIP_WEIGHT
        dK, drhs = terms.normal_equations(system, fl, extra)
        stiffened, rhs = (stiffened + dK).tocsr(), rhs + drhs
        # the same size correction as the rounded solution (it is linear in the right-hand side)
        z2 = solve_perturbed(factor, K, stiffened, rhs * size_correction, system.num_continuous, z[system.num_continuous :])
        uv2 = _corner_uv(system, z2)
        flips2 = energy.signed_uv_areas(uv2) <= 0
        if flips2.sum() >= flips.sum():
            break
        z, uv, flips = z2, uv2, flips2
        clock.check()
    return uv, flips


def aligned_creases(V: np.ndarray, topo: EdgeTopology, frames, A: np.ndarray, min_cornered_length: float) -> np.ndarray:
    """Crease edges (core.mesh.features) that the field follows in both faces, within CREASE_ALIGN_DEG,
    where at least MIN_CHAIN_EDGES of their chain do, or all of a chain that runs from corner to corner: they
    get integer iso-lines, so quads keep the crease instead of cutting it (a few stray aligned edges on a
    smooth surface do not); a chain from corner to corner must be ``min_cornered_length`` long."""
    creases, chain, cornered = crease_chains(V, topo, frames, min_cornered_length)
    if len(creases) == 0:
        return creases
    ok = np.ones(len(creases), dtype=bool)
    for side in (0, 1):
        faces = topo.edge_faces[creases, side]
        offset = jacobian.line_offsets(A, faces, edge_directions(V, topo, frames, creases, faces))
        ok &= np.abs(offset) < np.radians(CREASE_ALIGN_DEG)
    aligned_per_chain = np.bincount(chain[ok], minlength=int(chain.max()) + 1)
    whole = aligned_per_chain == np.bincount(chain, minlength=len(aligned_per_chain))
    return creases[ok & ((aligned_per_chain[chain] >= MIN_CHAIN_EDGES) | (cornered & whole[chain]))]


def alignment_weights(F: np.ndarray, singular: np.ndarray) -> np.ndarray:
    """Per face: ALIGN_WEIGHT, or ALIGN_WEIGHT_AT_CONES within CONE_RINGS face rings of a singular vertex."""
    near_vertex = singular.copy()
    near_face = np.zeros(len(F), dtype=bool)
    for _ in range(CONE_RINGS):
        near_face = near_vertex[F].any(axis=1)
        near_vertex[F[near_face].ravel()] = True
    return np.where(near_face, ALIGN_WEIGHT_AT_CONES, ALIGN_WEIGHT)


_UNIT_MOVES = ((1, 0), (-1, 0), (0, 1), (0, -1))


def _unfolding_moves(system, F: np.ndarray, z: np.ndarray, faces: np.ndarray) -> list[tuple[int, tuple[int, int]]]:
    """(cone, unit move) pairs that grow the signed uv area of a flipped face, largest gain first.

    The gain is the area's gradient at the cone's corner times the corner's direct response to
    the move (a column pair of the wedge map S), before the rest of the map re-settles.
    """
    uv = _corner_uv(system, z)
    n_y = system.num_continuous
    gains: dict = {}
    for f in faces.tolist():
        for i in range(3):
            c = int(F[f, i])
            if c not in system.cone_slots:
                continue
            a, b = uv[f, (i + 1) % 3], uv[f, (i + 2) % 3]
            grad = np.array([a[1] - b[1], b[0] - a[0]])  # ∂(2·area)/∂uv_i
            w = int(system.wedge_of_corner[f, i])
            col = n_y + system.cone_slots[c]
            response = system.S[[2 * w, 2 * w + 1]][:, [col, col + 1]].toarray()
            for move in _UNIT_MOVES:
                gain = float(grad @ (response @ np.asarray(move, float)))
                if gain > 0:
                    gains[(c, move)] = max(gains.get((c, move), 0.0), gain)
    return sorted(gains, key=lambda k: -gains[k])


def _corner_uv(system, z: np.ndarray) -> np.ndarray:
    wedge_uv = (system.S @ z).reshape(-1, 2)
    return wedge_uv[system.wedge_of_corner]
