"""The job API: submit, poll, fetch the field and the quad mesh, delete."""
from __future__ import annotations

import shutil
import uuid

from fastapi import APIRouter, Depends, Query
from fastapi.responses import FileResponse, JSONResponse, Response

from service import pipeline
from service.context import ServiceContext, get_ctx, get_owner
from service.errors import ApiError
from service.export import MEDIA_TYPES, export
from service.inputs import OutputFormat, QuadOptions, Upload, build_input, params_of, single_parts
from service.schemas import ErrorBody, Job, JobCreated, job_from_row, job_links
from service.store import UNFINISHED

router = APIRouter(prefix="/v1/jobs", tags=["jobs"])

NOT_FOUND = {404: {"model": ErrorBody, "description": "unknown (or expired) job"}}
NOT_READY = {409: {"model": ErrorBody, "description": "the job has not succeeded (yet)"}}


def _job(ctx: ServiceContext, job_id: str, owner: str | None) -> dict:
    row = ctx.store.get(job_id, owner)
    if row is None:
        raise ApiError(404, "job_not_found", f"There is no job '{job_id[:80]}' (it may have expired).")
    return row


def _gone(job_id: str) -> ApiError:
    return ApiError(404, "job_not_found", f"The results of job '{job_id[:80]}' have expired.")


def _succeeded(ctx: ServiceContext, job_id: str, owner: str | None) -> dict:
    row = _job(ctx, job_id, owner)
    if row["status"] == "failed":
        raise ApiError(409, "job_failed", f"The job failed, so it has no result: {row['error_detail']}")
    if row["status"] != "succeeded":
        raise ApiError(409, "job_not_finished", f"The job is {row['status']}; poll GET /v1/jobs/{job_id} until it has succeeded.")
    return row


@router.post(
    "",
    status_code=202,
    response_model=JobCreated,
    summary="Submit a mesh for quadrangulation",
    responses={code: {"model": ErrorBody} for code in (400, 401, 413, 415, 422, 503)},
    dependencies=[Depends(single_parts)],
)
def submit(upload: Upload = Depends(), options: QuadOptions = Depends(), ctx: ServiceContext = Depends(get_ctx),
           owner: str | None = Depends(get_owner)):
    staging = ctx.settings.data_dir / "uploads" / uuid.uuid4().hex
    try:
        inp = build_input(ctx, upload, options, sync=False, quadrangulate=True, staging=staging)
        job_id = ctx.jobs.submit(inp, params_of(inp, upload), owner)
    finally:
        shutil.rmtree(staging, ignore_errors=True)  # the job has moved (or sent) its upload
    body = JobCreated(id=job_id, status="queued", links=job_links(job_id))
    return JSONResponse(body.model_dump(), status_code=202, headers={"Location": body.links.self})


@router.get("/{job_id}", response_model=Job, summary="Status, stage, timings, quality report", responses=NOT_FOUND)
def status(job_id: str, ctx: ServiceContext = Depends(get_ctx), owner: str | None = Depends(get_owner)) -> Job:
    return job_from_row(_job(ctx, job_id, owner), expose_worker=ctx.settings.expose_worker)


@router.get(
    "/{job_id}/field",
    summary="The job's frame field JSON",
    response_class=FileResponse,
    responses={200: {"content": {"application/json": {}}}, **NOT_FOUND, **NOT_READY},
)
def field(job_id: str, ctx: ServiceContext = Depends(get_ctx), owner: str | None = Depends(get_owner)):
    _succeeded(ctx, job_id, owner)
    path = ctx.store.job_dir(job_id) / "field.json"
    if not path.is_file():
        raise _gone(job_id)
    return FileResponse(path, media_type="application/json")


@router.get(
    "/{job_id}/quadmesh",
    summary="The job's quad mesh as OBJ or GLB",
    response_class=Response,
    responses={200: {"content": {MEDIA_TYPES["obj"]: {}, MEDIA_TYPES["glb"]: {}}}, **NOT_FOUND, **NOT_READY},
)
def quadmesh(job_id: str, output_format: OutputFormat = Query("obj", alias="format"), ctx: ServiceContext = Depends(get_ctx),
             owner: str | None = Depends(get_owner)):
    _succeeded(ctx, job_id, owner)
    try:
        vertices, quads = pipeline.read_quadmesh(ctx.store.job_dir(job_id))
    except FileNotFoundError:
        raise _gone(job_id) from None
    return Response(
        export(vertices, quads, output_format), media_type=MEDIA_TYPES[output_format],
        headers={"Content-Disposition": f'attachment; filename="{job_id}.{output_format}"'},
    )


@router.get(
    "/{job_id}/input",
    summary="The validated input triangle mesh (OBJ) whose faces the field's frames follow, in order",
    response_class=Response,
    responses={200: {"content": {MEDIA_TYPES["obj"]: {}}}, **NOT_FOUND, **NOT_READY},
)
def input_mesh(job_id: str, ctx: ServiceContext = Depends(get_ctx), owner: str | None = Depends(get_owner)):
    row = _job(ctx, job_id, owner)
    mesh = pipeline.read_input_mesh(ctx.store.job_dir(job_id))
    if mesh is None and row["status"] in UNFINISHED:
        raise ApiError(409, "job_not_finished", "The input mesh is not read yet: a worker stores it once it has loaded the "
                       f"upload. Retry shortly, or poll GET /v1/jobs/{job_id}.")
    if mesh is None:
        raise ApiError(404, "input_not_found", f"The input mesh of job '{job_id[:80]}' is not stored: the job failed "
                       "before its upload was read, or the mesh has expired.")
    vertices, faces = mesh
    return Response(export(vertices, faces, "obj"), media_type=MEDIA_TYPES["obj"],
                    headers={"Content-Disposition": f'attachment; filename="{job_id}.input.obj"'})


@router.delete("/{job_id}", status_code=204, summary="Delete a job and its results (cancels it if unfinished)",
               responses=NOT_FOUND)
def delete(job_id: str, ctx: ServiceContext = Depends(get_ctx), owner: str | None = Depends(get_owner)):
    if not ctx.jobs.delete(job_id, owner):
        raise ApiError(404, "job_not_found", f"There is no job '{job_id[:80]}' (it may have expired).")
    return Response(status_code=204)
