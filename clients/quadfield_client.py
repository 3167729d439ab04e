"""A client of the quadfield job API with nothing beyond Python's standard library.

One file, so that scripts and the Blender add-on can copy it next to themselves::

    from quadfield_client import Client

    client = Client("http://127.0.0.1:8000", api_key=None)
    job = client.submit("body.obj", method="learned", target_faces=5000)
    job = client.wait(job, progress=lambda j: print(j["stage"], j["progress"]))
    obj_text = client.quadmesh(job, "obj")

Every refusal of the service becomes a :class:`QuadfieldError` carrying its code and its sentence.
"""
from __future__ import annotations

import json
import time
import urllib.error
import urllib.parse
import urllib.request
import uuid
from collections.abc import Callable
from pathlib import Path

FINISHED = ("succeeded", "failed")


class QuadfieldError(Exception):
    """What the service refused, or why a job failed: a stable ``code`` and the service's ``detail`` sentence."""

    def __init__(self, code: str, detail: str, status: int | None = None):
        super().__init__(detail)
        self.code, self.detail, self.status = code, detail, status


class Client:
    """The job API at ``url``: submit a mesh, wait for the job, fetch its quad mesh, field and input."""

    def __init__(self, url: str = "http://127.0.0.1:8000", api_key: str | None = None, timeout: float = 60.0):
        self.url, self.api_key, self.timeout = url.rstrip("/"), api_key, timeout

    def submit(self, mesh: str | Path | bytes, filename: str | None = None, **params) -> dict:
        """POST /v1/jobs with a mesh file (a path, or bytes plus ``filename``); returns the created job.

        ``params`` are the query parameters: method, target_faces, scale, symmetry, up / forward as (x, y, z).
        """
        if isinstance(mesh, (str, Path)):
            filename, data = Path(mesh).name, Path(mesh).read_bytes()
        else:
            if not filename:
                raise ValueError("a mesh given as bytes needs a filename with its format's extension, e.g. 'body.obj'")
            data = bytes(mesh)
        body, content_type = _multipart({"file": (filename, data)})
        return self._json("POST", "/v1/jobs?" + _query(params), body, {"Content-Type": content_type})

    def job(self, job: dict | str) -> dict:
        """GET /v1/jobs/{id}: status, stage, progress, timings, quality, report."""
        return self._json("GET", f"/v1/jobs/{_id(job)}")

    def wait(self, job: dict | str, progress: Callable[[dict], None] = lambda job: None, poll_s: float = 0.5,
             timeout_s: float = 3600.0) -> dict:
        """Poll the job until it has finished, calling ``progress(job)`` at each poll; a failed job raises."""
        deadline = time.monotonic() + timeout_s
        while True:
            current = self.job(job)
            progress(current)
            if current["status"] in FINISHED:
                break
            if time.monotonic() > deadline:
                raise QuadfieldError("timeout", f"The job did not finish within {timeout_s:g} s; it is {current['status']}.")
            time.sleep(poll_s)
        if current["status"] == "failed":
            error = current.get("error") or {}
            raise QuadfieldError(error.get("code", "job_failed"), error.get("detail", "The job failed."))
        return current

    def quadmesh(self, job: dict | str, fmt: str = "obj") -> bytes:
        """The job's quad mesh: OBJ (quads kept) or GLB."""
        return self._request("GET", f"/v1/jobs/{_id(job)}/quadmesh?format={fmt}")

    def field(self, job: dict | str) -> dict:
        """The job's frame field (quadfield.frame_field/1 JSON)."""
        return json.loads(self._request("GET", f"/v1/jobs/{_id(job)}/field"))

    def input_mesh(self, job: dict | str) -> bytes:
        """The validated input triangles (OBJ), in the order the field's frames follow."""
        return self._request("GET", f"/v1/jobs/{_id(job)}/input")

    def delete(self, job: dict | str) -> None:
        self._request("DELETE", f"/v1/jobs/{_id(job)}")

    def _json(self, method: str, path: str, body: bytes | None = None, headers: dict | None = None) -> dict:
        return json.loads(self._request(method, path, body, headers))

    def _request(self, method: str, path: str, body: bytes | None = None, headers: dict | None = None) -> bytes:
        headers = dict(headers or {})
        if self.api_key:
            headers["Authorization"] = f"Bearer {self.api_key}"
        request = urllib.request.Request(self.url + path, data=body, method=method, headers=headers)
        try:
            with urllib.request.urlopen(request, timeout=self.timeout) as response:
                return response.read()
        except urllib.error.HTTPError as exc:
            raise _error_of(exc) from None
        except urllib.error.URLError as exc:
            raise QuadfieldError("unreachable", f"The service at {self.url} could not be reached: {exc.reason}.") from None


def _id(job: dict | str) -> str:
    return job["id"] if isinstance(job, dict) else str(job)


def _query(params: dict) -> str:
    """Query string of the set parameters; directions (x, y, z) become 'x,y,z'."""
    pairs = {}
    for key, value in params.items():
        if value is None:
            continue
        pairs[key] = ",".join(f"{c:g}" for c in value) if isinstance(value, (tuple, list)) else value
    return urllib.parse.urlencode(pairs)


def _multipart(files: dict[str, tuple[str, bytes]]) -> tuple[bytes, str]:
    """A multipart/form-data body of file parts, and its Content-Type."""
    boundary = uuid.uuid4().hex
    parts = []
    for name, (filename, data) in files.items():
        head = f'--{boundary}\r\nContent-Disposition: form-data; name="{name}"; filename="{filename}"\r\n' \
               "Content-Type: application/octet-stream\r\n\r\n"
        parts.append(head.encode() + data + b"\r\n")
    return b"".join(parts) + f"--{boundary}--\r\n".encode(), f"multipart/form-data; boundary={boundary}"


def _error_of(exc: urllib.error.HTTPError) -> QuadfieldError:
    """The service's {"error", "detail"} body as an exception (or the bare status when the body is not one)."""
    try:
        body = json.loads(exc.read())
        return QuadfieldError(body["error"], body["detail"], exc.code)
    except (ValueError, KeyError, TypeError):
        return QuadfieldError(f"http_{exc.code}", f"The service answered {exc.code} {exc.reason}.", exc.code)
