"""Turning a multipart upload into a validated :class:`service.pipeline.JobInput` (or a 4xx)."""
from __future__ import annotations

import json
import math
from typing import Literal

from fastapi import Depends, File, Form, Query, UploadFile

from core.field import FrameField
from core.mesh import TriMesh, detect_format, load
from service.errors import ApiError
from service.pipeline import JobInput

Method = Literal["learned", "curvature"]
OutputFormat = Literal["obj", "glb"]
UP_DESCRIPTION = "the mesh's up direction for method=learned as 'X,Y,Z' (default y-up; a z-up scan: 0,0,1)"
FORWARD_DESCRIPTION = "the direction the body faces, for method=learned, as 'X,Y,Z' (default +z)"


class Upload:
    """FastAPI dependency: the multipart parts ``file``, optional ``field`` and optional ``format``."""

    def __init__(
        self,
        file: UploadFile = File(..., description="triangle mesh: OBJ, PLY, STL, OFF or GLB (format from the file name)"),
        field: UploadFile | None = File(None, description="optional frame field JSON (quadfield.frame_field/1), one frame per input face"),
        mesh_format: str | None = Form(None, alias="format", description="input mesh format when the file name has no extension"),
    ):
        self.file, self.field, self.mesh_format = file, field, mesh_format


class Orientation:
    """FastAPI dependency: the query parameters that orient a mesh for method=learned."""

    def __init__(
        self,
        up: str | None = Query(None, max_length=100, description=UP_DESCRIPTION),
        forward: str | None = Query(None, max_length=100, description=FORWARD_DESCRIPTION),
    ):
        self.up, self.forward = up, forward


class QuadOptions:
    """FastAPI dependency: query parameters of the quadrangulation."""

    def __init__(
        self,
        method: Method | None = Query(None, description="field method when no field is uploaded (default: the server's)"),
        target_faces: int | None = Query(None, ge=1, le=100_000_000, description="approximate number of quads wanted"),
        scale: float | None = Query(None, gt=0, description="global edge-length factor applied to the field's sizes"),
        orientation: Orientation = Depends(),
    ):
        self.method, self.target_faces, self.scale = method, target_faces, scale
        self.up, self.forward = orientation.up, orientation.forward


class FieldOptions:
    """FastAPI dependency: the query parameters of the field endpoint."""

    def __init__(
        self,
        method: Method | None = Query(None, description="field method (default: the server's)"),
        orientation: Orientation = Depends(),
    ):
        self.method, self.target_faces, self.scale = method, None, None
        self.up, self.forward = orientation.up, orientation.forward


def parse_direction(name: str, text: str | None) -> list[float] | None:
    """'X,Y,Z' -> a non-zero direction, or a 422 naming the parameter and the problem."""
    if text is None:
        return None
    try:
        d = [float(c) for c in text.split(",")]
    except ValueError:
        d = []
    if len(d) != 3 or not all(math.isfinite(c) for c in d) or not any(d):
        raise ApiError(422, "invalid_request", f"{name} must be three numbers 'X,Y,Z' of a non-zero direction, not '{text}'.")
    return d


def read_limited(upload: UploadFile, limit: int, what: str) -> bytes:
    data = upload.file.read(limit + 1)
    if len(data) > limit:
        raise ApiError(413, "upload_too_large", f"The {what} is larger than the limit of {limit} bytes.")
    return data


def parse_field(upload: UploadFile, limit: int, mesh: TriMesh) -> dict:
    raw = read_limited(upload, limit, "field upload")
    try:
        obj = json.loads(raw)
    except (ValueError, UnicodeDecodeError):
        raise ApiError(422, "invalid_field", "The uploaded field is not valid JSON.") from None
    FrameField.from_json(obj, mesh.frames())  # raises MeshError (422) on schema or face-count mismatch
    return obj


def build_input(ctx, upload: Upload, options: QuadOptions | FieldOptions, *, sync: bool, quadrangulate: bool) -> tuple[JobInput, TriMesh]:
    """Validate everything the API can check up front; the worker then only computes."""
    settings = ctx.settings
    data = read_limited(upload.file, settings.max_upload_bytes, "mesh upload")
    fmt = detect_format(upload.mesh_format or upload.file.filename)
    mesh = load(data, fmt, max_faces=settings.max_faces)
    if sync and mesh.num_faces > settings.sync_max_faces:
        raise ApiError(
            413, "too_many_faces",
            f"The mesh has {mesh.num_faces} faces; the synchronous endpoints take at most {settings.sync_max_faces}. "
            "Submit it to POST /v1/jobs instead and poll GET /v1/jobs/{id}.",
        )
    field_obj = parse_field(upload.field, settings.max_upload_bytes, mesh) if upload.field is not None else None
    method = options.method or settings.default_method
    if field_obj is None and method == "learned" and not ctx.model.ready:
        raise ApiError(503, "model_unavailable", f"method=learned needs the network checkpoint, which is not loaded: {ctx.model.reason} "
                       "Use method=curvature, or upload a field.")
    target_faces = options.target_faces
    if target_faces is not None and target_faces > settings.max_target_faces:
        raise ApiError(422, "target_faces_too_large", f"target_faces may be at most {settings.max_target_faces}.")
    scale = options.scale
    if scale is not None and not math.isfinite(scale):
        raise ApiError(422, "invalid_request", "scale must be a finite positive number.")
    limit = settings.sync_time_limit_s if sync else settings.job_time_limit_s
    inp = JobInput(
        mesh=data, format=fmt, method=method, target_faces=target_faces, scale=scale, field=field_obj,
        max_faces=settings.max_faces, checkpoint=str(settings.checkpoint) if ctx.model.ready else None,
        time_limit=0.9 * limit, quadrangulate=quadrangulate,
        up=parse_direction("up", options.up), forward=parse_direction("forward", options.forward),
    )
    return inp, mesh


def params_of(inp: JobInput, upload: Upload, mesh: TriMesh) -> dict:
    """What a job was asked to do, for its status document."""
    return {
        "filename": upload.file.filename, "format": inp.format, "method": inp.method if inp.field is None else "upload",
        "target_faces": inp.target_faces, "scale": inp.scale, "up": inp.up, "forward": inp.forward, "input_faces": mesh.num_faces,
        "input_vertices": int(len(mesh.vertices)), "field_uploaded": inp.field is not None,
    }


