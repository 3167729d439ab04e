"""What one job computes: mesh bytes -> frame field -> quad mesh -> quality report.

Runs inside a worker process (the embedded pool's child, or a Celery worker), never
in the API process, so a crash in geometry code costs one job. The result is kept
as files (``field.json``, ``quadmesh.npz``) plus a small JSON summary.
"""
from __future__ import annotations

import base64
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from core import pipeline
from core.fields.frame_field import FrameField, parse_json_text
from core.mesh import MeshError, load
from core.pipeline import NETWORK_METHODS, FieldRequest, QuadRequest

Progress = Callable[[str, float], None]

#: the validated input triangles in a job's directory
INPUT_FILE = "input.npz"


@dataclass
class JobInput:
    """Everything a worker needs; JSON-serialisable through :meth:`to_payload`."""

    mesh: bytes
    format: str
    method: str = "auto"
    target_faces: int | None = None
    scale: float | None = None
    #: an uploaded frame field's JSON text, parsed and checked against the mesh in the worker
    field: str | None = None
    max_faces: int | None = None
    checkpoint: str | None = None
    time_limit: float | None = None
    quadrangulate: bool = True
    #: keep the frame field's JSON as a result (the synchronous quad mesh endpoint has no use for it, and making
    #: it costs about half a second at 40k faces)
    keep_field: bool = True
    #: the mesh's up and facing directions for the learned field (None: estimated)
    up: list[float] | None = None
    forward: list[float] | None = None
    #: mirror symmetry of the quad mesh (core.mesh.mirror_plane.SYMMETRY_MODES)
    symmetry: str = "auto"
    #: where the network runs (the service's device setting)
    device: str = "auto"
    mesh_path: str | None = None  # the upload's file, written by the API (then ``mesh`` is empty)
    #: where the validated input mesh is written as soon as it is loaded (the viewer shows it while the job runs)
    input_path: str | None = None

    def moved_to(self, path: Path) -> JobInput:
        """A copy whose upload file has been moved to ``path`` (into the job's own folder)."""
        from dataclasses import replace

        path.parent.mkdir(parents=True, exist_ok=True)
        if self.mesh_path:
            Path(self.mesh_path).replace(path)
        else:
            path.write_bytes(self.mesh)
        return replace(self, mesh=b"", mesh_path=str(path))

    def mesh_bytes(self) -> bytes:
        return Path(self.mesh_path).read_bytes() if self.mesh_path else self.mesh

    def to_payload(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if k not in ("mesh", "mesh_path", "input_path")}
        d["mesh_b64"] = base64.b64encode(self.mesh_bytes()).decode("ascii")
        return d

    @classmethod
    def from_payload(cls, payload: dict) -> JobInput:
        d = dict(payload)
        mesh = base64.b64decode(d.pop("mesh_b64"))
        return cls(mesh=mesh, **d)


@dataclass
class PipelineResult:
    #: the frame field's JSON, None when the request did not ask to keep it
    field: dict | None
    vertices: np.ndarray | None = None
    quads: np.ndarray | None = None
    quality: dict | None = None
    report: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    #: the validated input triangles (the field's frames follow their order), for GET /v1/jobs/{id}/input
    input_vertices: np.ndarray | None = None
    input_faces: np.ndarray | None = None

    def summary(self) -> dict:
        """The small part that goes into the job store."""
        return {"quality": self.quality, "report": self.report, "timings": self.timings}

    def write(self, directory: Path) -> None:
        directory.mkdir(parents=True, exist_ok=True)
        if self.field is not None:
            (directory / "field.json").write_text(json.dumps(self.field))
        if self.input_faces is not None:
            write_input_mesh(directory / INPUT_FILE, self.input_vertices, self.input_faces)
        if self.quads is not None:
            np.savez(directory / "quadmesh.npz", vertices=self.vertices, quads=self.quads)

    def to_payload(self) -> dict:
        d = self.summary()
        d["field"] = self.field
        if self.quads is not None:
            d["vertices"] = np.asarray(self.vertices, float).tolist()
            d["quads"] = np.asarray(self.quads, np.int64).tolist()
        if self.input_faces is not None:
            d["input_vertices"] = np.asarray(self.input_vertices, float).tolist()
            d["input_faces"] = np.asarray(self.input_faces, np.int64).tolist()
        return d

    @classmethod
    def from_payload(cls, d: dict) -> PipelineResult:
        has_quads = d.get("quads") is not None
        has_input = d.get("input_faces") is not None
        return cls(
            field=d.get("field"),
            vertices=np.asarray(d["vertices"], float).reshape(-1, 3) if has_quads else None,
            quads=np.asarray(d["quads"], np.int64).reshape(-1, 4) if has_quads else None,
            quality=d.get("quality"),
            report=d.get("report") or {},
            timings=d.get("timings") or {},
            input_vertices=np.asarray(d["input_vertices"], float).reshape(-1, 3) if has_input else None,
            input_faces=np.asarray(d["input_faces"], np.int64).reshape(-1, 3) if has_input else None,
        )


def read_quadmesh(directory: Path) -> tuple[np.ndarray, np.ndarray]:
    with np.load(directory / "quadmesh.npz") as data:
        return data["vertices"], data["quads"]


def write_input_mesh(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """The validated input, written beside ``path`` and renamed onto it, so a reader (GET .../input while the
    job runs) finds no file or a whole one, never a half-written one."""
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + ".partial")
    with open(partial, "wb") as out:
        np.savez(out, vertices=vertices, faces=faces)
    partial.replace(path)


def read_input_mesh(directory: Path) -> tuple[np.ndarray, np.ndarray] | None:
    if not (directory / INPUT_FILE).is_file():
        return None
    with np.load(directory / INPUT_FILE) as data:
        return data["vertices"], data["faces"]


def given_field(mesh, inp: JobInput):
    """The uploaded field, parsed and checked against the mesh; None when the request names a method."""
    if inp.field is None:
        return None
    return FrameField.from_json(parse_json_text(inp.field, "uploaded field"), mesh.frames, len(mesh.vertices))


def run(inp: JobInput, progress: Progress = lambda stage, fraction: None) -> PipelineResult:
    """Load the upload, then core.pipeline.run; the result as the service keeps it."""
    progress("load", 0.0)
    started = time.perf_counter()
    mesh = load(inp.mesh_bytes(), inp.format, max_faces=inp.max_faces)
    load_seconds = time.perf_counter() - started
    if inp.input_path:
        write_input_mesh(Path(inp.input_path), mesh.vertices, mesh.faces)
    uploaded = given_field(mesh, inp)
    if uploaded is None and inp.method in NETWORK_METHODS and not (inp.checkpoint and Path(inp.checkpoint).is_file()):
        raise MeshError("model_unavailable", "The learned method needs a checkpoint, and this worker has none.")
    quad_request = QuadRequest(inp.scale, inp.target_faces, inp.time_limit, symmetry=inp.symmetry) if inp.quadrangulate else None
    out = pipeline.run(mesh, FieldRequest(inp.method, inp.checkpoint, up=inp.up, forward=inp.forward, device=inp.device), quad_request,
                       given_field=uploaded, progress=progress)
    report = {"input": mesh.report, "field_source": "upload" if uploaded is not None else out.field.provenance["method"]}
    if uploaded is None:
        report["field"] = _jsonable(out.field.provenance)
    if out.quads is not None:
        report["symmetry"] = _jsonable(out.report["symmetry"])
        report["quadrangulation"] = _jsonable(out.report)
    timings = {"load": load_seconds, **out.timings}
    field_json = out.field.to_json() if inp.keep_field else None
    return PipelineResult(field_json, out.vertices, out.quads, out.quality, report, timings, mesh.vertices, mesh.faces)


def _jsonable(value):
    """Numpy scalars/arrays inside a report -> plain JSON values."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None  # JSON has no NaN/inf
    return value
