"""One quadrangulation job, from triangles to an importable quad mesh, with no bpy.

``run()`` does it all in the calling thread (scripts, background mode); ``start()`` does it in a worker thread
and ``state()`` hands what it has reached to Blender's main thread, which alone may touch bpy data.
"""
from __future__ import annotations

import threading
from collections.abc import Sequence
from dataclasses import dataclass

from . import meshdata
from .quadfield_client import Client, QuadfieldError

#: how often the worker asks the service for the job's state
POLL_S = 0.25


@dataclass
class QuadResult:
    """What the add-on imports: world-space quad mesh, its irregular vertices, optional per-quad frames."""

    vertices: list[meshdata.Vec3]
    faces: list[tuple[int, ...]]
    irregular: list[int]
    job: dict
    frame_u: list[meshdata.Vec3] | None = None
    frame_v: list[meshdata.Vec3] | None = None


@dataclass
class State:
    """A snapshot for the main thread: where the job is, and its result or error once done."""

    stage: str = "upload"
    progress: float = 0.0
    done: bool = False
    result: QuadResult | None = None
    error: QuadfieldError | None = None
    job_id: str | None = None

    @property
    def text(self) -> str:
        return f"Quadfield: {self.stage} {round(100 * self.progress)} %"


class Cancelled(QuadfieldError):
    def __init__(self):
        super().__init__("cancelled", "The quadrangulation was cancelled.")


class JobRunner:
    """Submit the triangles, wait for the job, fetch and parse the quad mesh (and the field when asked)."""

    def __init__(self, client: Client, vertices: Sequence[meshdata.Vec3], triangles: Sequence[Sequence[int]],
                 params: dict, with_field: bool = False, upload_format: str = "ply"):
        self.client, self.params, self.with_field = client, params, with_field
        self.vertices, self.triangles, self.upload_format = vertices, triangles, upload_format
        self._state = State()
        self._lock = threading.Lock()
        self._cancel = threading.Event()
        self._thread: threading.Thread | None = None

    def state(self) -> State:
        with self._lock:
            return State(**vars(self._state))

    def cancel(self) -> None:
        """Stop at the next poll and delete the job on the service."""
        self._cancel.set()

    def start(self) -> None:
        """Run in a daemon thread; poll ``state()`` until ``done``."""
        self._thread = threading.Thread(target=self._run_catching, name="quadfield-job", daemon=True)
        self._thread.start()

    def join(self, timeout: float | None = None) -> None:
        if self._thread is not None:
            self._thread.join(timeout)

    def run(self) -> QuadResult:
        """The whole job in this thread; raises QuadfieldError (the service's code and sentence)."""
        filename, data = meshdata.mesh_file(self.vertices, self.triangles, self.upload_format)
        self._check_cancel()
        job = self.client.submit(data, filename=filename, **self.params)
        self._update(job_id=job["id"], stage="queued")
        try:
            job = self.client.wait(job, progress=self._progress, poll_s=POLL_S)
            self._check_cancel()
            self._update(stage="download", progress=1.0)
            vertices, faces = meshdata.parse_obj(self.client.quadmesh(job, "obj"))
            result = QuadResult(vertices, faces, meshdata.irregular_vertices(faces), job)
            if self.with_field:
                self._check_cancel()
                tri_vertices, triangles = meshdata.parse_obj(self.client.input_mesh(job))
                frames = self.client.field(job)
                result.frame_u, result.frame_v = meshdata.face_frames(
                    vertices, faces, tri_vertices, triangles, frames["u"], frames["v"])
            return result
        except Cancelled:
            self._delete(job)
            raise

    def _run_catching(self) -> None:
        try:
            result = self.run()
        except QuadfieldError as exc:
            self._update(done=True, error=exc)
        except Exception as exc:  # a bug or an unreadable answer: still reach the main thread
            self._update(done=True, error=QuadfieldError("client_error", f"{type(exc).__name__}: {exc}"))
        else:
            self._update(done=True, result=result, stage="done")

    def _progress(self, job: dict) -> None:
        self._check_cancel()
        self._update(stage=job.get("stage") or job["status"], progress=float(job.get("progress") or 0.0))

    def _check_cancel(self) -> None:
        if self._cancel.is_set():
            raise Cancelled()

    def _delete(self, job: dict) -> None:
        try:
            self.client.delete(job)
        except QuadfieldError:
            pass

    def _update(self, **changes) -> None:
        with self._lock:
            for key, value in changes.items():
                setattr(self._state, key, value)
