"""Turning a multipart upload into a :class:`service.pipeline.JobInput` (or a 4xx).

The API only sniffs: format, byte limits, the face count from the header or a byte count
(core.mesh.sniff), the parameters. Parsing and validating the mesh and the field happen once, in
the worker process, so the API's memory stays flat whatever is uploaded; what the worker
finds wrong comes back with the same codes (a 4xx for a synchronous request, a failed job).
"""
from __future__ import annotations

import math
import shutil
from pathlib import Path
from typing import Literal

from fastapi import Depends, File, Form, Query, Request, UploadFile

from core.errors import MeshError
from core.mesh import SUPPORTED_FORMATS, detect_format
from core.mesh.rotation import canonical_rotation
from core.mesh.sniff import sniff
from core.pipeline import NETWORK_METHODS
from core.quadrangulate.jacobian import MAX_SCALE
from service.errors import ApiError
from service.pipeline import JobInput

Method = Literal["auto", "learned", "curvature"]
Symmetry = Literal["auto", "x", "y", "z", "none"]
SYMMETRY_DESCRIPTION = ("mirror symmetry of the quad mesh: auto (find the mesh's mirror plane and enforce it when there is one), "
                        "x, y or z (the plane's normal; enforced) or none")
OutputFormat = Literal["obj", "glb"]
UP_DESCRIPTION = "the mesh's up direction for the learned field as 'X,Y,Z' (a z-up scan: 0,0,1; default: estimated)"
FORWARD_DESCRIPTION = "the direction the body faces, for the learned field, as 'X,Y,Z' (default: estimated)"


class Upload:
    """FastAPI dependency: the multipart parts ``file``, optional ``field`` and optional ``format``."""

    def __init__(
        self,
        file: UploadFile = File(..., description="triangle mesh: OBJ, PLY, STL, OFF or GLB (format from the file name)"),
        field: UploadFile | None = File(None, description="optional frame field JSON (quadfield.frame_field/1), one frame per input face"),
        mesh_format: str | None = Form(None, alias="format", description="input mesh format when the file name has no extension"),
    ):
        self.file, self.field, self.mesh_format = file, field, mesh_format

    def format(self) -> str:
        """The mesh format: the file name's extension, else the form field ``format``; never both disagreeing."""
        ext = Path(self.file.filename or "").suffix.lower().lstrip(".")
        if ext in SUPPORTED_FORMATS:
            if self.mesh_format is not None and self.mesh_format.lower().lstrip(".") != ext:
                raise ApiError(422, "invalid_parameter", f"The form field format='{self.mesh_format[:20]}' contradicts the file name "
                               f"'{(self.file.filename or '')[:80]}'; send format only for a file name without an extension.")
            return ext
        return detect_format(self.mesh_format or self.file.filename)


async def single_parts(request: Request) -> None:
    """FastAPI dependency: each multipart part (file, field, format) at most once, no unknown parts."""
    if not request.headers.get("content-type", "").startswith("multipart/form-data"):
        return
    form = await request.form()
    for key in set(form.keys()):
        if key not in ("file", "field", "format"):
            raise ApiError(422, "invalid_request", f"Unknown form part '{key[:40]}'; the parts are file, field and format.")
        if len(form.getlist(key)) > 1:
            raise ApiError(422, "invalid_request", f"The form part '{key}' was sent {len(form.getlist(key))} times; send it once.")


def _query_names(dependant) -> set[str]:
    """Aliases of every query parameter a route takes, its dependencies' included."""
    names = {p.alias for p in dependant.query_params}
    for sub in dependant.dependencies:
        names |= _query_names(sub)
    return names


def known_query(request: Request) -> None:
    """FastAPI dependency: a query parameter the route does not declare is an error, not silently ignored, and so
    is one given twice (which of the two would count is not for the server to guess)."""
    route = request.scope.get("route")
    if route is None or not hasattr(route, "dependant"):
        return
    repeated = sorted(k for k in set(request.query_params.keys()) if len(request.query_params.getlist(k)) > 1)
    if repeated:
        raise ApiError(422, "invalid_request", f"The query parameter '{repeated[0][:40]}' is given more than once.")
    known = _query_names(route.dependant)
    unknown = sorted(set(request.query_params.keys()) - known)
    if unknown:
        allowed = ", ".join(sorted(known)) or "none"
        raise ApiError(422, "invalid_parameter", f"Unknown query parameter '{unknown[0][:40]}' for {request.method} "
                       f"{route.path}; it takes: {allowed}.")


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
        symmetry: Symmetry = Query("auto", description=SYMMETRY_DESCRIPTION),
        orientation: Orientation = Depends(),
    ):
        self.method, self.target_faces, self.scale, self.symmetry = method, target_faces, scale, symmetry
        self.up, self.forward = orientation.up, orientation.forward


class FieldOptions:
    """FastAPI dependency: the query parameters of the field endpoint."""

    def __init__(
        self,
        method: Method | None = Query(None, description="field method (default: the server's)"),
        orientation: Orientation = Depends(),
    ):
        self.method, self.target_faces, self.scale, self.symmetry = method, None, None, "none"
        self.up, self.forward = orientation.up, orientation.forward


def parse_direction(name: str, text: str | None) -> list[float] | None:
    """'X,Y,Z' -> a non-zero direction, or a 422 naming the parameter and the problem."""
    if text is None:
        return None
    try:
        d = [float(c) for c in text.split(",")]
    except ValueError:
        d = []
    if len(d) != 3 or not all(math.isfinite(c) for c in d):
        raise ApiError(422, "invalid_request", f"{name} must be three numbers 'X,Y,Z' of a non-zero direction, not '{text}'.")
    if not any(d):
        raise ApiError(422, "invalid_parameter", f"{name} must be a non-zero direction, not '{text}'.")
    return d


def read_limited(upload: UploadFile, limit: int, what: str) -> bytes:
    data = upload.file.read(limit + 1)
    if len(data) > limit:
        raise ApiError(413, "upload_too_large", f"The {what} is larger than the limit of {limit} bytes.")
    return data


def stage_upload(upload: UploadFile, limit: int, path: Path) -> int:
    """Copy the uploaded file to ``path`` in chunks (the API never holds it whole); returns its size."""
    upload.file.seek(0, 2)
    size = upload.file.tell()
    if size > limit:
        raise ApiError(413, "upload_too_large", f"The mesh upload is larger than the limit of {limit} bytes.")
    upload.file.seek(0)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as out:
        shutil.copyfileobj(upload.file, out, 1 << 20)
    return size


def field_text(upload: UploadFile, limit: int) -> str:
    """The uploaded field's JSON text (parsed in the worker); it must at least be UTF-8."""
    try:
        return read_limited(upload, limit, "field upload").decode("utf-8")
    except UnicodeDecodeError:
        raise ApiError(422, "invalid_field", "The uploaded field is not valid JSON (it is not UTF-8 text).") from None


def build_input(ctx, upload: Upload, options: QuadOptions | FieldOptions, *, sync: bool, quadrangulate: bool, staging: Path,
                keep_field: bool = True) -> JobInput:
    """Check everything the API can check cheaply, and write the upload to ``staging``; the worker parses and computes.

    ``keep_field=False``: the request answers with the quad mesh only, so the worker does not keep the field's JSON.
    """
    settings = ctx.settings
    fmt = upload.format()
    face_limit = settings.sync_max_faces if sync else settings.max_faces
    try:
        sniff(upload.file.file, fmt, face_limit)  # from the spooled upload, in chunks
    except MeshError as exc:
        if exc.code == "too_many_faces" and sync:
            raise ApiError(413, "too_many_faces", f"{exc.detail[:-1]} for the synchronous endpoints. "
                           "Submit it to POST /v1/jobs instead and poll GET /v1/jobs/{id}.") from None
        raise
    field = field_text(upload.field, settings.max_upload_bytes) if upload.field is not None else None
    method = options.method or settings.default_method
    if field is None and method in NETWORK_METHODS and not ctx.model.ready:
        raise ApiError(503, "model_unavailable", f"method=learned needs the network checkpoint, which is not loaded: {ctx.model.reason} "
                       "Use method=curvature, or upload a field.")
    target_faces = options.target_faces
    if target_faces is not None and target_faces > settings.max_target_faces:
        raise ApiError(422, "target_faces_too_large", f"target_faces may be at most {settings.max_target_faces}.")
    scale = options.scale
    if scale is not None and not (math.isfinite(scale) and 1 / MAX_SCALE <= scale <= MAX_SCALE):
        raise ApiError(422, "invalid_parameter", f"scale must be a number from {1 / MAX_SCALE:g} to {MAX_SCALE:g}.")
    if scale is not None and target_faces is not None:
        raise ApiError(422, "invalid_parameter", "Give either scale or target_faces, not both.")
    up, forward = parse_direction("up", options.up), parse_direction("forward", options.forward)
    if up is not None and forward is not None:
        try:
            canonical_rotation(up, forward)  # parallel directions: refused now, not in the job
        except MeshError as exc:
            raise ApiError(422, exc.code, exc.detail) from None
    limit = settings.sync_time_limit_s if sync else settings.job_time_limit_s
    mesh_path = staging / f"upload.{fmt}"
    stage_upload(upload.file, settings.max_upload_bytes, mesh_path)
    return JobInput(
        mesh=b"", mesh_path=str(mesh_path), format=fmt, method=method, target_faces=target_faces, scale=scale, field=field,
        max_faces=face_limit, checkpoint=str(settings.checkpoint) if ctx.model.ready else None,
        time_limit=0.9 * limit, quadrangulate=quadrangulate, keep_field=keep_field, symmetry=options.symmetry, device=settings.device,
        up=up, forward=forward,
    )


def params_of(inp: JobInput, upload: Upload) -> dict:
    """What a job was asked to do, for its status document (what the mesh holds is in its report)."""
    return {
        "filename": upload.file.filename, "format": inp.format, "method": inp.method if inp.field is None else "upload",
        "target_faces": inp.target_faces, "scale": inp.scale, "symmetry": inp.symmetry, "up": inp.up, "forward": inp.forward,
        "input_bytes": Path(inp.mesh_path).stat().st_size if inp.mesh_path else len(inp.mesh), "field_uploaded": inp.field is not None,
    }
