"""The one pipeline: mesh -> frame field -> quad mesh -> quality report.

The command line (``quadfield field``, ``quadfield quad``), the service's worker and the
benchmarks all call :func:`compute_field` and :func:`run`, so a request means the same
thing wherever it is made. The learned method's modules (torch) are imported only when
that method is asked for.
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from numbers import Integral
from typing import TYPE_CHECKING

import numpy as np

from core.errors import MeshError
from core.fields.frame_field import FrameField
from core.mesh import TriMesh
from core.mesh.mirror_plane import SYMMETRY_MODES, SYMMETRY_RESIDUAL, MirrorPlane

if TYPE_CHECKING:  # the learned method imports torch; the curvature path and `quadfield quad --field` do not
    from core.learned.orientation import Axes

#: "auto": learned, or curvature where the mesh looks unlike a body, the orientation networks have no
#: answer for it (core.learned.orientation's likeness and vote agreement), or the frame network is unsure of
#: it (core.learned.self_agreement)
METHODS = ("auto", "learned", "curvature")
#: the methods that need the network's checkpoint
NETWORK_METHODS = ("auto", "learned")

#: progress(stage, fraction of the whole run at which the stage starts)
Progress = Callable[[str, float], None]
#: (stage, progress fraction at its start) in the order :func:`run` runs them, after loading (0.0)
STAGES = (("symmetry", 0.05), ("field", 0.1), ("quadrangulate", 0.35), ("quality", 0.9))


@dataclass
class FieldRequest:
    """Which field to compute when none is given: the method and its options."""

    method: str = "auto"
    checkpoint: str | None = None
    edge_length: float | None = None
    #: the mesh's up and facing directions for the learned method (None: estimated)
    up: list[float] | None = None
    forward: list[float] | None = None
    #: where the network runs (core.learned.device: auto, cpu, cuda; None: QUADFIELD_DEVICE, else auto)
    device: str | None = None
    #: move the field's cones: the learned field's to the cone head's predictions (core.learned.infer.place_cones),
    #: the curvature field's poles apart into quarter cones (core.fields.pole_split)
    cones: bool = True


@dataclass
class QuadRequest:
    """The quad mesh's size (at most one of ``scale`` and ``target_faces``), the per-stage time limit,
    and its mirror symmetry (core.mesh.mirror_plane.SYMMETRY_MODES; the command line and the service
    ask for "auto")."""

    scale: float | None = None
    target_faces: int | None = None
    time_limit: float | None = None
    quality: bool = True
    symmetry: str = "none"

    def __post_init__(self) -> None:
        """Refuse sizes and limits no quad mesh can meet, before any work (the scale's range is the quadrangulator's)."""
        if self.scale is not None and not (math.isfinite(self.scale) and self.scale > 0):
            raise MeshError("invalid_parameter", f"The scale must be a positive number, not {self.scale}.")
        if self.target_faces is not None and not (isinstance(self.target_faces, Integral) and not isinstance(self.target_faces, bool)
                                                 and self.target_faces >= 1):
            raise MeshError("invalid_parameter", f"The target face count must be a positive integer, not {self.target_faces}.")
        if self.time_limit is not None and not (math.isfinite(self.time_limit) and self.time_limit > 0):
            raise MeshError("invalid_parameter", f"The time limit must be a positive number of seconds, not {self.time_limit}.")


@dataclass
class SymmetryOutcome:
    """What the symmetry stage found and did: the plane (None: no symmetry enforced) and why."""

    requested: str
    plane: MirrorPlane | None = None
    residual: float | None = None
    reason: str | None = None

    def to_json(self) -> dict:
        return {"requested": self.requested, "plane": self.plane.to_json() if self.plane else None,
                "residual": self.residual, "enforced": self.plane is not None, "reason": self.reason}


@dataclass
class PipelineOutput:
    """The field, and when asked for, the quad mesh (vertices (k,3), quads (q,4)), its report and its quality."""

    field: FrameField
    vertices: np.ndarray | None = None
    quads: np.ndarray | None = None
    report: dict = field(default_factory=dict)
    quality: dict | None = None
    timings: dict[str, float] = field(default_factory=dict)


def compute_field(mesh: TriMesh, request: FieldRequest, singularities: bool = True,
                  mirror: MirrorPlane | None = None) -> FrameField:
    """Frame field of a loaded mesh by the named method, with its provenance and (unless ``singularities`` is
    False, for a field that is changed before use) its singular vertices. ``mirror``: the plane the field will be
    averaged in (its cones are then placed in mirror pairs or not moved), or None."""
    if request.method not in METHODS:
        raise MeshError("invalid_parameter", f"Unknown field method '{request.method}'; use one of {', '.join(METHODS)}.")
    if request.method == "curvature":
        return _curvature(mesh, request, {}, mirror)  # it finds its singularities anyway
    from core.fields.singularities import field_singularities
    from core.learned.infer import finish_field, load_checkpoint, raw_prediction
    from core.learned.orientation import resolve_axes

    if request.checkpoint is not None:
        load_checkpoint(request.checkpoint)  # a named checkpoint that cannot be loaded is an error, fallback or not
    axes = resolve_axes(mesh, request.up, request.forward)
    fallback = _unknown_to_networks(axes) if request.method == "auto" else None
    if fallback:
        return _curvature(mesh, request, {"axes": axes.to_json(), "fallback": fallback}, mirror)
    auto = request.method == "auto"
    try:
        raw = raw_prediction(mesh, checkpoint=request.checkpoint, axes=axes, device=request.device,
                             cones=request.cones and mirror is None,
                             self_check=auto)
    except MeshError as exc:
        if not auto or exc.code != "resample_failed":
            raise
        return _curvature(mesh, request, {"axes": axes.to_json(), "fallback": f"{exc.detail} The network's resolution "
                                          "cannot be reached on this mesh, so the curvature field was used."}, mirror)
    fallback = _unsure_network(raw.self_disagreement_deg) if auto else None
    if fallback:  # decided before the prediction is smoothed, carried to the input's faces and given its cones
        return _curvature(mesh, request, {"axes": axes.to_json(), "fallback": fallback,
                                          "self_disagreement_deg": raw.self_disagreement_deg}, mirror)
    ff = finish_field(mesh, raw)
    ff.provenance["requested"] = request.method
    if singularities:
        ff.singularities = field_singularities(mesh, ff)
    return ff


def _unknown_to_networks(axes: Axes) -> str | None:
    """Why method=auto should not use the network on this mesh, or None: it looks unlike the training
    bodies (body likeness), or the orientation networks do not recognise its shape or pose (vote agreement)."""
    from core.learned.orientation import LIKENESS_THRESHOLD, MIN_AGREEMENT

    anyway = "so the curvature field was used; ask for method=learned to use the network anyway."
    if axes.body_likeness < LIKENESS_THRESHOLD:
        return (f"The mesh looks unlike the bodies the network was trained on (body likeness "
                f"{axes.body_likeness:.2f}, below {LIKENESS_THRESHOLD}), {anyway}")
    if axes.agreement < MIN_AGREEMENT:
        return (f"The orientation networks have no answer for the mesh's shape or pose (no two of their four "
                f"votes agree: agreement {axes.agreement:.2f}, below {MIN_AGREEMENT:g}; a body in a pose far from "
                f"the training poses, or not a body), {anyway}")
    return None


def _unsure_network(disagreement: float) -> str | None:
    """Why method=auto should not keep the network's field, or None: its frames move too much when the
    mesh is turned a little (core.learned.self_agreement), as they do where its error is large."""
    from core.learned.self_agreement import MAX_SELF_DISAGREEMENT_DEG, TURN_DEG

    if disagreement <= MAX_SELF_DISAGREEMENT_DEG:
        return None
    return (f"The network is unsure of this mesh: its frames move by {disagreement:.2f} degrees on average when the "
            f"mesh is turned by {TURN_DEG:g} degrees (above {MAX_SELF_DISAGREEMENT_DEG:g}; a pose or shape far from the "
            "training bodies), so the curvature field was used; ask for method=learned to use the network anyway.")


def _curvature(mesh: TriMesh, request: FieldRequest, provenance: dict, mirror: MirrorPlane | None) -> FrameField:
    from core.fields.curvature import curvature_field

    ff = curvature_field(mesh, edge_length=request.edge_length, split_poles=request.cones, mirror=mirror)
    ff.provenance = {"method": "curvature", "requested": request.method, **provenance}
    return ff


def run(
    mesh: TriMesh,
    field_request: FieldRequest,
    quad_request: QuadRequest | None,
    given_field: FrameField | None = None,
    progress: Progress = lambda stage, fraction: None,
    refine: bool = True,
) -> PipelineOutput:
    """The given field (or the requested one), then, with a ``quad_request``, the quad mesh and its quality; where
    the map fails on a coarse mesh and ``refine`` holds, on the mesh split 4-to-1 (:func:`_on_refined_mesh`)."""
    from core.quality.report import quality_report
    from core.quality.symmetry import symmetry_report

    stages = dict(STAGES)
    timings: dict[str, float] = {}

    def stage(name: str) -> float:
        progress(name, stages[name])
        return time.perf_counter()

    if quad_request is None:
        t = stage("field")
        ff = given_field if given_field is not None else compute_field(mesh, field_request)
        timings["field"] = time.perf_counter() - t
        return PipelineOutput(ff, timings=timings)

    t = stage("symmetry")  # first: a field that will be mirror-averaged needs no singular vertices of its own
    symmetry = find_symmetry(mesh, quad_request.symmetry)
    timings["symmetry"] = time.perf_counter() - t
    t = stage("field")
    ff = _field_for_layout(mesh, field_request, given_field, symmetry)
    timings["field"] = time.perf_counter() - t

    t = stage("quadrangulate")
    unmirrored = (lambda: given_field) if given_field is not None else (lambda: compute_field(mesh, field_request))
    try:
        res, ff = _quadrangulate(mesh, ff, quad_request, symmetry, unmirrored)
    except MeshError as exc:
        if not refine or exc.code != "parametrization_failed" or given_field is not None or mesh.num_faces > REFINE_MAX_FACES:
            raise
        return _on_refined_mesh(mesh, ff, field_request, quad_request, progress, exc)
    timings["quadrangulate"] = time.perf_counter() - t
    for sub, seconds in (res.report.get("timings") or {}).items():  # the quadrangulator's own stages
        timings[f"quadrangulate.{sub}"] = float(seconds)
    res.report["symmetry"] = symmetry.to_json()
    vertices = np.asarray(res.vertices, float).reshape(-1, 3)
    quads = np.asarray(res.quads, np.int64).reshape(-1, 4)
    quality = None
    if quad_request.quality:
        t = stage("quality")
        quality = quality_report(mesh.vertices, mesh.faces, vertices, quads)
        quality["symmetry"] = symmetry_report(vertices, quads, symmetry.plane, symmetry.residual)
        timings["quality"] = time.perf_counter() - t
    return PipelineOutput(ff, vertices, quads, res.report, quality, timings)


#: a computed field whose quad mesh cannot be parametrized on a mesh of at most this many triangles is computed
#: again, with the same sizes (and the learned field in the same axes), on the mesh split 4-to-1 (the same surface),
#: at most REFINE_LEVELS times
REFINE_MAX_FACES = 20_000
REFINE_LEVELS = 3


def _on_refined_mesh(mesh: TriMesh, ff: FrameField, field_request: FieldRequest, quad_request: QuadRequest,
                     progress: Progress, failure: MeshError) -> PipelineOutput:
    """:func:`run` on ``mesh`` split 4-to-1 (core.mesh.refine) until it succeeds, for a coarse mesh whose fans of
    long triangles leave a pole no ring to split onto (a two-fan cone) or its quads as wide as the part (a 50:1
    capsule's one-band side), or whose few triangles each get one learned frame that the map cannot follow around
    their corners (a 20-triangle L-shaped prism). The curvature field keeps the first one's edge length, so the quads
    keep their size; the learned one the axes it was inferred in. The field returned is carried back to the input's
    faces (each child lies in its parent's plane), and the report's ``refined`` entry says what was done. Raises
    ``failure`` where no level succeeds."""
    from core.fields.curvature import default_size
    from core.fields.singularities import field_singularities
    from core.mesh.refine import midpoint_subdivide

    if ff.provenance["method"] == "curvature":
        request = replace(field_request, method="curvature", edge_length=field_request.edge_length or default_size(mesh))
    else:
        axes = ff.provenance["axes"]
        request = replace(field_request, method="learned", up=axes["up"], forward=axes["forward"])
    V, F, parent = mesh.vertices, mesh.faces, np.arange(mesh.num_faces)
    for level in range(1, REFINE_LEVELS + 1):
        V, F, child_parent = midpoint_subdivide(V, F)
        parent = parent[child_parent]
        if len(F) > 4 * REFINE_MAX_FACES:
            break
        try:
            out = run(TriMesh(V, F), request, quad_request, progress=progress, refine=False)
        except MeshError as exc:
            if exc.code != "parametrization_failed":
                raise
            continue
        first = np.unique(parent, return_index=True)[1]  # one child per input face
        out.field = FrameField.from_world(mesh.frames, out.field.u[first], out.field.v[first])
        out.field.singularities = field_singularities(mesh, out.field)
        out.field.provenance = {**ff.provenance, "refined": level}
        out.report["refined"] = {"levels": level, "input_faces": int(mesh.num_faces), "faces": int(len(F)),
                                 "reason": failure.detail}
        return out
    raise failure


def _field_for_layout(mesh: TriMesh, request: FieldRequest, given: FrameField | None, symmetry: SymmetryOutcome) -> FrameField:
    """The field the quad mesh follows: the given one or the requested one, mirror-averaged where a plane is enforced
    and the field is computed here."""
    if given is not None:
        if symmetry.plane is None:
            return given
        # the symmetric layout moves the field's cones near the plane: find them in the frames, not in the upload's record
        from core.fields.singularities import field_singularities

        return replace(given, singularities=field_singularities(mesh, given))
    if symmetry.plane is None:
        return compute_field(mesh, request)
    ff = mirrored_field(mesh, compute_field(mesh, request, singularities=False, mirror=symmetry.plane), symmetry.plane)
    if "cones" in ff.provenance:
        ff.provenance["cones"] = {"placed": False, "reason": "the field is mirror-averaged for a symmetric quad mesh"}
    return ff


def find_symmetry(mesh: TriMesh, mode: str) -> SymmetryOutcome:
    """The mirror plane to enforce for ``mode`` (auto: the mesh's own, when it has one; x, y, z: that normal)."""
    if mode not in SYMMETRY_MODES:
        raise MeshError("invalid_parameter", f"Unknown symmetry '{mode}'; use one of {', '.join(SYMMETRY_MODES)}.")
    if mode == "none":
        return SymmetryOutcome(mode, reason="not asked for")
    from core.mesh.mirror_plane import find_mirror_plane, unmirrored_pieces

    fit = find_mirror_plane(mesh, mode)
    if fit.plane is None:
        return SymmetryOutcome(mode, None, fit.residual, f"no symmetry: the best mirror plane leaves a residual of "
                                                         f"{fit.residual:.4f} RMS radii, above {SYMMETRY_RESIDUAL}")
    missing = unmirrored_pieces(mesh, fit.plane)
    if missing:
        return SymmetryOutcome(mode, None, fit.residual, f"no symmetry: {missing} of the mesh's pieces have no mirror image "
                                                         "across the best plane, and a mirrored layout would lose them")
    return SymmetryOutcome(mode, fit.plane, fit.residual)


def mirrored_field(mesh: TriMesh, ff: FrameField, plane: MirrorPlane) -> FrameField:
    """``ff`` averaged with its mirror image (core.fields.mirror), with its singular vertices found again."""
    from core.fields.mirror import mirror_averaged
    from core.fields.singularities import field_singularities

    averaged = mirror_averaged(mesh, ff, plane)
    averaged.singularities = field_singularities(mesh, averaged)
    return averaged


#: a symmetric quad mesh whose parametrization folds more than this share of the triangles is compared with the
#: asymmetric one (bodies fold a few hundredths of a percent; a poor mirrored layout of a CAD part several percent)
MAX_SYMMETRIC_FLIPPED_SHARE = 0.01


def _quadrangulate(mesh: TriMesh, ff: FrameField, request: QuadRequest, symmetry: SymmetryOutcome,
                   unmirrored: Callable[[], FrameField]):
    """The quad mesh and the field it follows: mirror-symmetric where a plane was found. Where the half cannot be
    parametrized or the halves cannot be welded, the asymmetric one from ``unmirrored()`` (the field as it is without
    the plane, whose poles on the plane are split: the mirror-averaged field leaves them to the half); where the
    half folds more than MAX_SYMMETRIC_FLIPPED_SHARE of its triangles, the asymmetric one if it folds fewer. The
    reason goes in ``symmetry``."""
    from core.quadrangulate import quadrangulate
    from core.quadrangulate.symmetric import quadrangulate_symmetric

    sizes = {"scale": request.scale, "target_faces": request.target_faces, "time_limit": request.time_limit}
    if symmetry.plane is None:
        return quadrangulate(mesh, ff, **sizes), ff
    try:
        mirrored = quadrangulate_symmetric(mesh, ff, symmetry.plane, **sizes)
    except MeshError as exc:
        if exc.code == "parametrization_failed":
            reason = f"the half could not be parametrized, the whole mesh was ({exc.detail})"
        elif exc.code in ("symmetry_failed", "no_symmetric_half"):
            reason = exc.detail
        else:
            raise
        symmetry.reason, symmetry.plane = f"symmetry not enforced: {reason}", None
        ff = unmirrored()
        return quadrangulate(mesh, ff, **sizes), ff
    flipped = int(mirrored.report["flipped_triangles"])
    if flipped <= MAX_SYMMETRIC_FLIPPED_SHARE * 2 * mirrored.report["mirror"]["half_faces"]:
        return mirrored, ff
    whole_ff = unmirrored()
    whole = quadrangulate(mesh, whole_ff, **sizes)
    if int(whole.report["flipped_triangles"]) >= flipped:
        return mirrored, ff
    symmetry.reason = (f"symmetry not enforced: the mirrored half folded {flipped} triangles, the whole mesh "
                       f"{int(whole.report['flipped_triangles'])}")
    symmetry.plane = None
    return whole, whole_ff
