"""Response bodies of the API (pydantic v2); they define the OpenAPI document at /openapi.json."""
from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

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


class Job(BaseModel):
    id: str
    status: JobStatusName
    stage: str | None = Field(None, description="queued, load, field, quadrangulate, quality or done")
    progress: float = Field(0.0, ge=0.0, le=1.0)
    created: float
    started: float | None = None
    finished: float | None = None
    expires: float | None = Field(None, description="when the job and its results are deleted (Unix time)")
    params: dict[str, Any] = Field(default_factory=dict)
    timings: dict[str, float] | None = Field(None, description="seconds per stage")
    quality: dict[str, Any] | None = Field(None, description="quad-mesh quality report (core.quality.report)")
    report: dict[str, Any] | None = Field(None, description="what loading repaired; quadrangulator diagnostics")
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
