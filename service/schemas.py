"""Response bodies of the API (pydantic v2); they define the OpenAPI document at /openapi.json."""
from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

from core.learned.self_agreement import MAX_SELF_DISAGREEMENT_DEG, TURN_DEG
from core.mesh.mirror_plane import SYMMETRY_RESIDUAL

JobStatusName = Literal["queued", "running", "succeeded", "failed"]


class ErrorBody(BaseModel):
    """Every error response: a stable machine code and a sentence for people."""

    error: str = Field(examples=["non_manifold"])
    detail: str = Field(examples=["The mesh has 3 non-manifold edge(s) shared by more than two faces."])


class Health(BaseModel):
    status: Literal["ok"] = "ok"


class Readiness(BaseModel):
    ready: bool = Field(description="true when the checkpoint is loaded (method=learned available)")
    checkpoint_loaded: bool
    methods: list[str] = Field(description="field methods this instance can run now")
    backend: Literal["local", "celery"]
    detail: str = ""


class ModelInfo(BaseModel):
    loaded: bool
    path: str
    detail: str = ""
    metadata: dict[str, Any] = Field(default_factory=dict, description="checkpoint config, training metrics, hash")


class JobLinks(BaseModel):
    self: str
    field: str
    quadmesh_obj: str
    quadmesh_glb: str


class JobError(BaseModel):
    code: str
    detail: str


class JobCreated(BaseModel):
    id: str
    status: JobStatusName
    links: JobLinks


class Histogram(BaseModel):
    edges: list[float] = Field(description="bin edges; values past the last edge are counted in the last bin")
    counts: list[int]


class Distribution(BaseModel):
    """Summary statistics of a per-element quantity, with its histogram."""

    mean: float | None
    std: float | None
    median: float | None
    p90: float | None
    max: float | None
    histogram: Histogram


class IrregularVertices(BaseModel):
    total: int
    by_valence: dict[str, int] = Field(description="count per valence (interior valence != 4, boundary not 2 or 3)")


class Topology(BaseModel):
    manifold_edges: bool
    closed: bool
    consistently_oriented: bool
    boundary_edges: int
    euler_characteristic: int
    components: int = Field(description="connected pieces of the quad mesh")


class Hausdorff(BaseModel):
    """Sampled distances between the quad mesh and its input, as fractions of the input's bounding-box diagonal."""

    quad_to_input: float
    input_to_quad: float
    two_sided: float
    mean_quad_to_input: float
    mean_input_to_quad: float
    bbox_diagonal: float = Field(description="in mesh units")
    samples_per_side: int


class QualityReport(BaseModel):
    """The quad mesh's quality (core.quality.report.quality_report)."""

    faces: int
    vertices: int
    irregular_vertices: IrregularVertices
    topology: Topology | None = None
    hausdorff: Hausdorff | None = None
    corner_angle_deviation_deg: Distribution | None = None
    aspect_ratio: Distribution | None = Field(None, description="per quad: the longer mean side over the shorter")
    symmetry: QualitySymmetry | None = None


class MirrorPlane(BaseModel):
    """The plane normal·x = offset (normal a unit vector, in the mesh's units)."""

    normal: list[float]
    offset: float


class QualitySymmetry(BaseModel):
    """How mirror-symmetric the quad mesh is (core.quality.symmetry)."""

    plane: MirrorPlane | None = Field(description="the plane enforced, or null (symmetry=none, or no symmetry found)")
    residual: float | None = Field(description="the input's mean distance from its own mirror image, in RMS radii of the surface")
    mirrored_vertex_fraction: float | None = Field(description="share of vertices with a vertex at their mirror image "
                                                   "(within 1 % of the median edge length)")
    matching_valence_fraction: float | None = Field(description="share of vertices whose mirror partner has their valence")


class InputReport(BaseModel):
    """What loading found and repaired (core.mesh.loading.validate)."""

    input_vertices: int
    input_faces: int
    merged_vertices: int
    removed_degenerate_faces: int
    removed_duplicate_faces: int
    removed_unreferenced_vertices: int
    reoriented_faces: int
    vertices: int
    faces: int


class FieldAxes(BaseModel):
    """The axes the learned field was computed in (core.learned.orientation.Axes)."""

    up: list[float] = Field(description="the mesh's up direction used")
    forward: list[float] = Field(description="the direction the body faces, used")
    source: str = Field(description="given, estimated, 'given up, estimated forward' or 'given forward, estimated up'")
    agreement: float | None = Field(None, description="share of the orientation estimator's four refined votes in its "
                                    "largest agreeing group (0.5 or 1 on bodies the networks know; below 0.5, auto uses "
                                    "curvature)")
    body_likeness: float = Field(description="share of the validation bodies that are at least as far from the training "
                                 "bodies (about 0.5 for a typical body, 0 beyond all of them); method=auto uses "
                                 "curvature below 0.02")
    body_distance: float = Field(description="Chamfer distance to the nearest training body, in RMS radii of the mesh")


class ConePlacement(BaseModel):
    """Whether the learned field's cones were moved to the cone head's predictions (core.learned.infer.place_cones)."""

    placed: bool = Field(description="whether the cone head ran")
    predicted: int | None = Field(None, description="cones the cone head predicted")
    moved: int | None = Field(None, description="units of index 1/4 moved along the mesh to reach them")
    left: int | None = Field(None, description="units of index 1/4 that found no partner within reach and stayed as they were")
    reason: str | None = Field(None, description="why the cone head did not run, when it did not")


class FieldProvenance(BaseModel):
    """How the field was made."""

    method: str = Field(description="the method that computed the field: learned or curvature")
    requested: str = Field(description="the method the request asked for (auto when it named none)")
    axes: FieldAxes | None = Field(None, description="for auto and learned: the axes used and the body likeness")
    fallback: str | None = Field(None, description="why auto used the curvature field, when it did")
    self_disagreement_deg: float | None = Field(
        None, description="for auto: the mean angle (degrees) by which the network's frames move when the mesh is turned "
                          f"by {TURN_DEG:g}° (core.learned.self_agreement); above {MAX_SELF_DISAGREEMENT_DEG:g} auto uses curvature")
    cones: ConePlacement | None = Field(None, description="for the learned field: where its cones came from")
    refined: int | None = Field(None, description="for a computed field's quad mesh: how many times the input was split "
                                "4-to-1 (the same surface) because the map failed on its coarse triangles, when it was")


class SymmetryOutcome(BaseModel):
    """What the symmetry stage found and did (core.pipeline.SymmetryOutcome)."""

    requested: str = Field(description="auto, x, y, z or none")
    plane: MirrorPlane | None = Field(description="the plane the quad mesh is mirror-symmetric in, or null")
    residual: float | None = Field(description="the input's mean distance from its mirror image in the plane tried, in RMS radii; "
                                   f"auto enforces a plane up to {SYMMETRY_RESIDUAL}")
    enforced: bool
    reason: str | None = Field(description="why no plane was enforced, when none was")


class JobReport(BaseModel):
    input: InputReport
    field_source: str = Field(description="the method that computed the field, or upload")
    field: FieldProvenance | None = Field(None, description="how the field was made (not for an uploaded field)")
    symmetry: SymmetryOutcome | None = Field(None, description="for a quad mesh: its mirror symmetry")
    quadrangulation: dict[str, Any] | None = Field(None, description="the quadrangulator's diagnostics per stage (for "
                                                   "people and tuning; its keys are not part of the API's contract)")


class Job(BaseModel):
    id: str
    status: JobStatusName
    stage: str | None = Field(None, description="queued, load, field, symmetry, quadrangulate, quality or done")
    progress: float = Field(0.0, ge=0.0, le=1.0)
    created: float
    started: float | None = None
    finished: float | None = None
    expires: float | None = Field(None, description="when the job and its results are deleted (Unix time)")
    params: dict[str, Any] = Field(default_factory=dict)
    timings: dict[str, float] | None = Field(None, description="seconds per stage")
    quality: QualityReport | None = None
    report: JobReport | None = None
    error: JobError | None = None
    worker: dict[str, Any] | None = None
    links: JobLinks


def job_links(job_id: str) -> JobLinks:
    base = f"/v1/jobs/{job_id}"
    return JobLinks(self=base, field=f"{base}/field", quadmesh_obj=f"{base}/quadmesh?format=obj", quadmesh_glb=f"{base}/quadmesh?format=glb")


def job_from_row(row: dict, expose_worker: bool = False) -> Job:
    """The job document; the worker's host and PID only when the operator allows it (settings.expose_worker)."""
    error = JobError(code=row["error_code"], detail=row["error_detail"] or "") if row.get("status") == "failed" else None
    return Job(
        id=row["id"], status=row["status"], stage=row.get("stage"), progress=row.get("progress") or 0.0,
        created=row["created"], started=row.get("started"), finished=row.get("finished"), expires=row.get("expires"),
        params=row.get("params") or {}, timings=row.get("timings"), quality=row.get("quality"), report=row.get("report"),
        error=error, worker=_worker(row.get("worker"), expose_worker), links=job_links(row["id"]),
    )


def _worker(worker: dict | None, expose: bool) -> dict | None:
    if worker is None or expose:
        return worker
    return {"backend": worker.get("backend")}
