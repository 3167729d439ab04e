"""Synchronous endpoints for small meshes: the quad mesh or the frame field in the response."""
from __future__ import annotations

import shutil
import time
import uuid
from pathlib import Path

from fastapi import APIRouter, Depends, Query, Request
from fastapi.responses import JSONResponse, Response

from service import pipeline
from service.context import ServiceContext, get_ctx
from service.errors import ApiError, status_of
from service.export import MEDIA_TYPES, export
from service.inputs import FieldOptions, OutputFormat, QuadOptions, Upload, build_input, single_parts
from service.pool import SYNC_PRIORITY
from service.schemas import ErrorBody

router = APIRouter(prefix="/v1", tags=["synchronous"], dependencies=[Depends(single_parts)])

ERRORS = {code: {"model": ErrorBody} for code in (400, 401, 413, 415, 422, 503, 504)}


def _work_dir(ctx: ServiceContext) -> Path:
    """A fresh folder for one synchronous request: its upload, then its results (removed when answered)."""
    return ctx.settings.data_dir / "tmp" / uuid.uuid4().hex


def _run(ctx: ServiceContext, inp: pipeline.JobInput, request: Request, work: Path) -> dict:
    """Run one request's pipeline in a pool process; returns its summary (results in ``work``) or raises ApiError.

    The time limit counts from the request's arrival, waiting for a worker included.
    """
    if ctx.jobs.stopping:
        raise ApiError(503, "shutting_down", "The service is shutting down; retry on another instance or later.")
    arrived = getattr(request.state, "arrived", time.monotonic())
    outcome = ctx.pool.run(pipeline.run, inp, work, ctx.settings.sync_time_limit_s,
                           priority=SYNC_PRIORITY, deadline=arrived + ctx.settings.sync_time_limit_s)
    if outcome.ok:
        ctx.metrics.observe_timings(outcome.summary.get("timings"))
        return outcome.summary
    if outcome.status == "timeout":
        raise ApiError(504, "timeout", outcome.detail + " Submit large meshes to POST /v1/jobs, which allows longer.")
    if outcome.status == "crashed":
        raise ApiError(500, "worker_crashed", outcome.detail)
    raise ApiError(status_of(outcome.code), outcome.code, outcome.detail)


@router.post(
    "/quadmesh",
    summary="Quad mesh of a small triangle mesh, synchronously",
    response_class=Response,
    responses={200: {"content": {MEDIA_TYPES["obj"]: {}, MEDIA_TYPES["glb"]: {}},
                     "description": "the quad mesh (OBJ keeps quads; GLB has triangles, a LINES wireframe and the quads in extras)"},
               **ERRORS},
)
def quadmesh(
    request: Request,
    upload: Upload = Depends(),
    options: QuadOptions = Depends(),
    output_format: OutputFormat = Query("obj", alias="format", description="obj or glb"),
    ctx: ServiceContext = Depends(get_ctx),
) -> Response:
    work = _work_dir(ctx)
    try:
        inp = build_input(ctx, upload, options, sync=True, quadrangulate=True, staging=work, keep_field=False)
        summary = _run(ctx, inp, request, work)
        vertices, quads = pipeline.read_quadmesh(work)
        body = export(vertices, quads, output_format)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    quality, report = summary.get("quality") or {}, summary.get("report") or {}
    headers = {
        "Content-Disposition": f'attachment; filename="quadmesh.{output_format}"',
        "X-Quadfield-Quads": str(quality.get("faces", len(quads))),
        "X-Quadfield-Irregular-Vertices": str((quality.get("irregular_vertices") or {}).get("total", "")),
        "X-Quadfield-Hausdorff": str((quality.get("hausdorff") or {}).get("two_sided", "")),
        "X-Quadfield-Field-Method": str(report.get("field_source", "")),
    }
    plane = (report.get("symmetry") or {}).get("plane")
    headers["X-Quadfield-Symmetry"] = ("plane " + " ".join(f"{x:.6g}" for x in [*plane["normal"], plane["offset"]])
                                       if plane else "none")
    fallback = (report.get("field") or {}).get("fallback")
    if fallback:
        headers["X-Quadfield-Fallback"] = fallback
    return Response(body, media_type=MEDIA_TYPES[output_format], headers=headers)


@router.post(
    "/fields",
    summary="Frame field of a small triangle mesh, synchronously",
    response_class=JSONResponse,
    responses={200: {"content": {"application/json": {}}, "description": "quadfield.frame_field/1 JSON, one frame per input face"},
               **ERRORS},
)
def fields(
    request: Request,
    upload: Upload = Depends(),
    options: FieldOptions = Depends(),
    ctx: ServiceContext = Depends(get_ctx),
) -> Response:
    work = _work_dir(ctx)
    try:
        inp = build_input(ctx, upload, options, sync=True, quadrangulate=False, staging=work)
        _run(ctx, inp, request, work)
        body = (work / "field.json").read_bytes()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return Response(body, media_type="application/json")
