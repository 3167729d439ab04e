"""Every error is JSON ``{"error": CODE, "detail": SENTENCE}``; bad input is never a 500."""
from __future__ import annotations

import logging
from http import HTTPStatus

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from core.mesh import MeshError

log = logging.getLogger("quadfield.service")

#: every code the service can send: HTTP status and what it means (docs/service.md, "Errors", lists the same)
ERROR_CODES: dict[str, tuple[int, str]] = {
    # the request
    "bad_request": (400, "the request body could not be read (e.g. a broken multipart form)"),
    "invalid_request": (422, "a parameter or form part is missing, repeated or of the wrong type, or a form part is unknown"),
    "invalid_parameter": (422, "a parameter's value is out of range, not one of its choices (method, symmetry) or "
                               "contradicts another (scale, format, up/forward), or the route takes no such query parameter"),
    "target_faces_too_large": (422, "target_faces is above the server's max_target_faces"),
    "unauthorized": (401, "API keys are on and the request has no valid key"),
    "not_found": (404, "no such route"),
    "method_not_allowed": (405, "the route does not take this HTTP method"),
    "upload_too_large": (413, "the request body is larger than max_upload_bytes"),
    "too_many_faces": (413, "the mesh has more triangles than the endpoint takes (sync_max_faces, max_faces)"),
    "unsupported_format": (415, "the file's format is not OBJ, PLY, STL, OFF, GLB or glTF"),
    # the mesh
    "empty_file": (400, "the mesh file is empty"),
    "unparsable": (400, "the file is not a valid mesh of its format (truncated, corrupt, or a header that lies)"),
    "no_faces": (422, "the mesh has no faces with non-zero area"),
    "bad_index": (422, "faces refer to vertices that do not exist"),
    "non_finite": (422, "vertex coordinates are NaN or infinite"),
    "coordinates_out_of_range": (422, "coordinates so large or small that lengths and areas overflow"),
    "degenerate": (422, "too many zero-area faces to drop safely"),
    "non_manifold": (422, "edges shared by more than two faces"),
    "non_orientable": (422, "the surface cannot be oriented (a Möbius strip)"),
    # the field
    "invalid_field": (422, "the uploaded field is not a valid quadfield.frame_field/1 document"),
    "field_mismatch": (422, "the uploaded field has another number of frames than the mesh has faces"),
    "resample_failed": (422, "method=learned could not resample the mesh for the network"),
    "curvature_failed": (422, "principal curvatures could not be computed on the mesh"),
    # the quadrangulation
    "device_unavailable": (503, "the service is set to run the network on a GPU (QUADFIELD_DEVICE=cuda) that this worker does not have"),
    "no_quads": (422, "the field's quads are larger than the mesh: use a smaller scale or more target faces"),
    "too_many_quads": (422, "the field or the scale asks for more quads than the quadrangulator makes"),
    "parametrization_failed": (422, "the seamless parametrization folded or collapsed; the field cannot be followed"),
    # jobs
    "job_not_found": (404, "no such job (or it expired, or it belongs to another API key)"),
    "input_not_found": (404, "the job's input mesh is not stored (the job failed before reading it, or it expired)"),
    "job_not_finished": (409, "the job has not succeeded yet"),
    "job_failed": (409, "the job failed, so it has no result"),
    "cancelled": (409, "the job was cancelled"),
    "interrupted": (503, "the service stopped while the job was pending or running"),
    # the service
    "busy": (503, "all places for synchronous requests, or in the job queue, are taken: retry after Retry-After seconds"),
    "shutting_down": (503, "the service is stopping and takes no new work"),
    "model_unavailable": (503, "method=learned needs the checkpoint, which is not loaded"),
    "timeout": (504, "the request or job ran past its time limit"),
    "out_of_memory": (507, "the job ran out of memory"),
    "worker_crashed": (500, "the worker process died while running the job"),
    "internal_error": (500, "a bug: the server failed in a way it did not expect"),
}


def status_of(code: str) -> int:
    """HTTP status of an error code; an unlisted code (a bug) is a 500."""
    return ERROR_CODES.get(code, (500, ""))[0]


class ApiError(Exception):
    def __init__(self, status: int, code: str, detail: str, headers: dict | None = None):
        super().__init__(detail)
        self.status, self.code, self.detail, self.headers = status, code, detail, headers


def from_mesh_error(exc: MeshError) -> ApiError:
    return ApiError(status_of(exc.code), exc.code, exc.detail)


def error_response(status: int, code: str, detail: str, headers: dict | None = None) -> JSONResponse:
    return JSONResponse({"error": code, "detail": detail}, status_code=status, headers=headers)


#: pydantic error types of a well-formed value outside what the parameter allows (a range, a list of choices)
VALUE_ERROR_TYPES = frozenset({"greater_than", "greater_than_equal", "less_than", "less_than_equal", "literal_error", "enum",
                               "finite_number", "multiple_of"})


def _validation_code(exc: RequestValidationError) -> str:
    """invalid_parameter where every error is a value out of range or not among the choices (as the command line
    says), invalid_request where something is missing or of the wrong type."""
    return "invalid_parameter" if all(err.get("type") in VALUE_ERROR_TYPES for err in exc.errors()) else "invalid_request"


def _validation_sentence(exc: RequestValidationError) -> str:
    parts = []
    for err in exc.errors()[:5]:
        loc = ".".join(str(p) for p in err.get("loc", ()) if p not in ("body", "query", "path"))
        parts.append(f"{loc or 'request'}: {err.get('msg', 'invalid')}")
    return "Invalid request: " + "; ".join(parts) + "."


def install(app: FastAPI) -> None:
    @app.exception_handler(ApiError)
    async def _api_error(request: Request, exc: ApiError):
        return error_response(exc.status, exc.code, exc.detail, exc.headers)

    @app.exception_handler(MeshError)
    async def _mesh_error(request: Request, exc: MeshError):
        err = from_mesh_error(exc)
        return error_response(err.status, err.code, err.detail)

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError):
        return error_response(422, _validation_code(exc), _validation_sentence(exc))

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException):
        phrase = HTTPStatus(exc.status_code).phrase if exc.status_code in HTTPStatus._value2member_map_ else "error"
        code = phrase.lower().replace(" ", "_").replace("-", "_")
        if code not in ERROR_CODES:
            code = "bad_request" if 400 <= exc.status_code < 500 else "internal_error"
        detail = exc.detail if isinstance(exc.detail, str) and exc.detail != phrase else f"{phrase}: {request.method} {request.url.path}."
        return error_response(exc.status_code, code, detail, getattr(exc, "headers", None))

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception):
        log.exception("unhandled error on %s %s", request.method, request.url.path)
        return error_response(500, "internal_error", f"An unexpected server error occurred ({type(exc).__name__}).")
