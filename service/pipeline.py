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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from core.mesh import MeshError, load

Progress = Callable[[str, float], None]

#: the validated input triangles in a job's directory
INPUT_FILE = "input.npz"
#: (stage, progress fraction at its start) in the order a job runs them
STAGES = (("load", 0.0), ("field", 0.1), ("quadrangulate", 0.35), ("quality", 0.9))


@dataclass
class JobInput:
    """Everything a worker needs; JSON-serialisable through :meth:`to_payload`."""

    mesh: bytes
    format: str
    method: str = "learned"
    target_faces: int | None = None
    scale: float | None = None
    #: an uploaded frame field's JSON text, parsed and checked against the mesh in the worker
    field: str | None = None
    max_faces: int | None = None
    checkpoint: str | None = None
    time_limit: float | None = None
    quadrangulate: bool = True
    #: the mesh's up and facing directions for the learned method (None: y-up, facing +z)
    up: list[float] | None = None
    forward: list[float] | None = None
    mesh_path: str | None = None  # where the upload waits on disk while queued (then ``mesh`` is empty)
    #: where the validated input mesh is written as soon as it is loaded (the viewer shows it while the job runs)
    input_path: str | None = None

    def spooled(self, path: Path) -> "JobInput":
        """A copy whose mesh bytes wait in ``path`` instead of memory (queued jobs can be many and large)."""
        from dataclasses import replace

        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(self.mesh)
        return replace(self, mesh=b"", mesh_path=str(path))

    def mesh_bytes(self) -> bytes:
        return Path(self.mesh_path).read_bytes() if self.mesh_path else self.mesh

    def to_payload(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if k not in ("mesh", "mesh_path", "input_path")}
        d["mesh_b64"] = base64.b64encode(self.mesh_bytes()).decode("ascii")
        return d

    @classmethod
    def from_payload(cls, payload: dict) -> "JobInput":
        d = dict(payload)
        mesh = base64.b64decode(d.pop("mesh_b64"))
        return cls(mesh=mesh, **d)


@dataclass
class PipelineResult:
    field: dict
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
    def from_payload(cls, d: dict) -> "PipelineResult":
        has_quads = d.get("quads") is not None
        has_input = d.get("input_faces") is not None
        return cls(
            field=d["field"],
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
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, vertices=vertices, faces=faces)


def read_input_mesh(directory: Path) -> tuple[np.ndarray, np.ndarray] | None:
    if not (directory / INPUT_FILE).is_file():
        return None
    with np.load(directory / INPUT_FILE) as data:
        return data["vertices"], data["faces"]


def compute_frame_field(mesh, inp: JobInput):
    """The uploaded field when there is one, else the named method's field."""
    from core.field import FrameField, parse_json_text

    if inp.field is not None:
        return FrameField.from_json(parse_json_text(inp.field, "uploaded field"), mesh.frames())
    if inp.method == "learned":
        if not inp.checkpoint or not Path(inp.checkpoint).is_file():
            raise MeshError("model_unavailable", "The learned method needs a checkpoint, and this worker has none.")
    from core.cli import compute_field

    return compute_field(mesh, inp.method, checkpoint=inp.checkpoint, up=inp.up, forward=inp.forward)


def run(inp: JobInput, progress: Progress = lambda stage, fraction: None) -> PipelineResult:
    """Run the whole pipeline, reporting each stage as it starts."""
    timings: dict[str, float] = {}
    stages = dict(STAGES)

    def stage(name: str) -> float:
        progress(name, stages[name])
        return time.perf_counter()

    t = stage("load")
    mesh = load(inp.mesh_bytes(), inp.format, max_faces=inp.max_faces)
    timings["load"] = time.perf_counter() - t
    if inp.input_path:
        write_input_mesh(Path(inp.input_path), mesh.vertices, mesh.faces)

    t = stage("field")
    frame_field = compute_frame_field(mesh, inp)
    timings["field"] = time.perf_counter() - t
    report = {"input": mesh.report, "field_source": "upload" if inp.field is not None else inp.method}
    if not inp.quadrangulate:
        return PipelineResult(field=frame_field.to_json(), report=report, timings=timings,
                              input_vertices=mesh.vertices, input_faces=mesh.faces)

    t = stage("quadrangulate")
    from core.quadrangulate import quadrangulate

    res = quadrangulate(mesh, frame_field, scale=inp.scale, target_faces=inp.target_faces, time_limit=inp.time_limit)
    timings["quadrangulate"] = time.perf_counter() - t
    report["quadrangulation"] = _jsonable(res.report)
    for sub, seconds in (res.report.get("timings") or {}).items():  # the quadrangulator's own stages
        timings[f"quadrangulate.{sub}"] = float(seconds)

    from core.quality import quality_report

    t = stage("quality")
    vertices = np.asarray(res.vertices, float).reshape(-1, 3)
    quads = np.asarray(res.quads, np.int64).reshape(-1, 4)
    quality = quality_report(mesh.vertices, mesh.faces, vertices, quads)
    timings["quality"] = time.perf_counter() - t
    return PipelineResult(frame_field.to_json(), vertices, quads, quality, report, timings, mesh.vertices, mesh.faces)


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
