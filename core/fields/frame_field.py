"""Frame fields: per-face pairs of tangent vectors (direction and size), JSON, metrics.

A frame is two tangent vectors u, v per face, neither unit nor orthogonal; their
lengths are target edge lengths in mesh units. They are stored in each face's
local (x, y) basis (see :func:`core.mesh.face_frames`) and exchanged as 3D world
vectors. Comparisons respect the frame's symmetry: each vector is defined up to
sign (π-symmetry) and the pair is unordered.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from core.mesh import FaceFrames, MeshError

SCHEMA = "quadfield.frame_field/1"
#: |sin| of the angle between u and v below which a frame counts as parallel (about 0.06°)
PARALLEL_SINE = 1e-3
#: a field read from outside may have this share of parallel frames (the quadrangulator replaces them, and
#: counts them); more is not a frame field
MAX_PARALLEL_SHARE = 0.01


@dataclass
class FrameField:
    """Per-face frames in local 2D coordinates of ``frames``."""

    frames: FaceFrames
    local_u: np.ndarray
    local_v: np.ndarray
    singularities: list[dict] = field(default_factory=list)
    #: how the field was made (method, axes, fallback), for its JSON and the reports; empty for an uploaded field
    provenance: dict = field(default_factory=dict)

    def __post_init__(self):
        self.local_u = np.asarray(self.local_u, dtype=np.float64).reshape(-1, 2)
        self.local_v = np.asarray(self.local_v, dtype=np.float64).reshape(-1, 2)
        if not (len(self.local_u) == len(self.local_v) == len(self.frames)):
            raise ValueError("u, v and frames must have one row per face")

    @property
    def num_faces(self) -> int:
        return len(self.local_u)

    @property
    def u(self) -> np.ndarray:
        """World-space u vectors (m,3)."""
        return self.frames.to_world(self.local_u)

    @property
    def v(self) -> np.ndarray:
        """World-space v vectors (m,3)."""
        return self.frames.to_world(self.local_v)

    @classmethod
    def from_world(cls, frames: FaceFrames, u: np.ndarray, v: np.ndarray, singularities=None) -> FrameField:
        """Project world vectors into each face's tangent plane and store them locally."""
        return cls(frames, frames.to_local(np.asarray(u, float)), frames.to_local(np.asarray(v, float)), list(singularities or []))

    def scaled(self, factor: float) -> FrameField:
        return FrameField(self.frames, self.local_u * factor, self.local_v * factor, list(self.singularities), dict(self.provenance))

    def to_json(self) -> dict:
        obj = {
            "schema": SCHEMA,
            "num_faces": self.num_faces,
            "u": np.round(self.u, 9).tolist(),
            "v": np.round(self.v, 9).tolist(),
            "local_u": np.round(self.local_u, 9).tolist(),
            "local_v": np.round(self.local_v, 9).tolist(),
        }
        if self.singularities:
            obj["singularities"] = self.singularities
        if self.provenance:
            obj["provenance"] = self.provenance
        return obj

    @classmethod
    def from_json(cls, obj: dict, frames: FaceFrames, num_vertices: int | None = None) -> FrameField:
        """Read a field for the mesh whose frames (and, for the singularity records, vertex count) are given;
        world vectors are authoritative.

        Every part is checked (types, counts, finite values, at most MAX_PARALLEL_SHARE parallel
        frames, singularity records), so a field from outside gets ``invalid_field`` or ``field_mismatch`` with a
        sentence rather than whatever numpy says.
        """
        if not isinstance(obj, dict):
            raise MeshError("invalid_field", "The frame field must be a JSON object.")
        if obj.get("schema") != SCHEMA:
            raise MeshError("invalid_field", f"The frame field's 'schema' must be '{SCHEMA}'.")
        for key in ("u", "v"):
            if key not in obj:
                raise MeshError("invalid_field", f"The frame field lacks the key '{key}'.")
        u, v = _vector_rows(obj["u"], "u"), _vector_rows(obj["v"], "v")
        if v.shape != u.shape:
            raise MeshError("invalid_field", f"The frame field's 'u' has {len(u)} rows but 'v' has {len(v)}.")
        declared = obj.get("num_faces", len(u))
        if isinstance(declared, bool) or not isinstance(declared, int) or declared != len(u):
            raise MeshError("invalid_field", f"'num_faces' must be the integer {len(u)} (the rows of 'u'), not {str(declared)[:40]}.")
        if len(u) != len(frames):
            raise MeshError(
                "field_mismatch",
                f"The frame field has {len(u)} frames but the mesh has {len(frames)} faces.",
            )
        result = cls.from_world(frames, u, v, _singularity_records(obj.get("singularities", []), num_vertices))
        parallel = result.parallel_frames()
        if len(parallel) > MAX_PARALLEL_SHARE * len(u):
            raise MeshError("invalid_field", f"{len(parallel)} of {len(u)} frames have u parallel to v or a zero-length vector "
                                             f"(first at face {int(parallel[0])}); a frame needs two independent directions.")
        return result

    def parallel_frames(self) -> np.ndarray:
        """Faces whose (u, v), in the tangent plane, span less than PARALLEL_SINE of a right angle."""
        lu = np.linalg.norm(self.local_u, axis=1)
        lv = np.linalg.norm(self.local_v, axis=1)
        cross = np.abs(self.local_u[:, 0] * self.local_v[:, 1] - self.local_u[:, 1] * self.local_v[:, 0])
        return np.nonzero(~(cross > PARALLEL_SINE * lu * lv) | (lu == 0) | (lv == 0))[0]


def _vector_rows(value, key: str) -> np.ndarray:
    """A JSON list of [x, y, z] numbers -> (m,3) finite float64, else MeshError."""
    sentence = f"The frame field's '{key}' must be a list of [x, y, z] numbers"
    if not isinstance(value, list):
        raise MeshError("invalid_field", sentence + ".")
    try:
        rows = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise MeshError("invalid_field", sentence + ".") from None
    if rows.ndim != 2 or rows.shape[1] != 3:
        raise MeshError("invalid_field", sentence + ".")
    if not np.isfinite(rows).all():
        raise MeshError("invalid_field", f"The frame field's '{key}' contains NaN or infinite values.")
    return rows


def _singularity_records(value, num_vertices: int | None) -> list[dict]:
    """The optional 'singularities' list: objects with a 'vertex' id of the mesh (below ``num_vertices`` where
    that is known) and a finite numeric 'index'."""
    def valid(r) -> bool:
        if not isinstance(r, dict):
            return False
        vertex, index = r.get("vertex"), r.get("index")
        return (isinstance(vertex, int) and not isinstance(vertex, bool) and 0 <= vertex < (num_vertices or 2**63)
                and isinstance(index, (int, float)) and not isinstance(index, bool) and math.isfinite(index))

    if not isinstance(value, list) or not all(valid(r) for r in value):
        mesh = f" (0 to {num_vertices - 1})" if num_vertices else ""
        raise MeshError("invalid_field", "The frame field's 'singularities' must be a list of objects with a 'vertex' "
                                         f"id of the mesh{mesh} and a finite numeric 'index'.")
    return value


def parse_json_text(text: bytes | str, what: str) -> object:
    """JSON text -> object; invalid, non-UTF-8 or absurdly nested text is a MeshError naming ``what``."""
    try:
        return json.loads(text)
    except (ValueError, UnicodeDecodeError):
        raise MeshError("invalid_field", f"The {what} is not valid JSON.") from None
    except RecursionError:
        raise MeshError("invalid_field", f"The {what} is nested too deeply to be a frame field.") from None


def save_json(ff: FrameField, path: str | Path) -> None:
    Path(path).write_text(json.dumps(ff.to_json()))


def _read_json_file(path: str | Path):
    """Parsed JSON of a field file; a missing or broken file is a MeshError naming it."""
    try:
        text = Path(path).read_bytes()
    except FileNotFoundError:
        raise MeshError("not_found", f"Field file '{path}' does not exist.") from None
    except IsADirectoryError:
        raise MeshError("not_found", f"'{path}' is a folder, not a field file.") from None
    except OSError as exc:
        raise MeshError("not_found", f"Field file '{path}' cannot be read: {exc.strerror}.") from None
    return parse_json_text(text, f"field file '{path}'")


def load_json(path: str | Path, frames: FaceFrames, num_vertices: int | None = None) -> FrameField:
    """The field file at ``path`` for the mesh with these face frames and vertex count (:meth:`FrameField.from_json`)."""
    return FrameField.from_json(_read_json_file(path), frames, num_vertices)


def read_world_vectors(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(u, v) world vectors of a field JSON file, without needing its mesh."""
    obj = _read_json_file(path)
    if not isinstance(obj, dict) or obj.get("schema") != SCHEMA or "u" not in obj or "v" not in obj:
        raise MeshError("invalid_field", f"Field file '{path}' is not a '{SCHEMA}' object with 'u' and 'v'.")
    u, v = np.asarray(obj["u"], dtype=np.float64), np.asarray(obj["v"], dtype=np.float64)
    if u.ndim != 2 or u.shape[1] != 3 or v.shape != u.shape:
        raise MeshError("invalid_field", f"Field file '{path}': 'u' and 'v' must be equal-length lists of [x, y, z].")
    return u, v


# ----------------------------------------------------------------------------- metrics

PAPER_MARKS_DEG = (4.35, 10.97)


def line_angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between the lines spanned by a and b (π-symmetric), in degrees, in [0, 90]."""
    na = np.linalg.norm(a, axis=-1)
    nb = np.linalg.norm(b, axis=-1)
    cos = np.abs((a * b).sum(-1)) / np.maximum(na * nb, 1e-300)
    return np.degrees(np.arccos(np.clip(cos, 0.0, 1.0)))


def matched_errors(u: np.ndarray, v: np.ndarray, gu: np.ndarray, gv: np.ndarray) -> dict[str, np.ndarray]:
    """Per-face angle and size errors of (u, v) against (gu, gv) under frame symmetry.

    The ordering (u,v)~(gu,gv) or (v,u)~(gu,gv) with the smaller mean angle is used
    for every error of that face. Works on 2D or 3D vectors.
    """
    a_same = 0.5 * (line_angle_deg(u, gu) + line_angle_deg(v, gv))
    a_swap = 0.5 * (line_angle_deg(v, gu) + line_angle_deg(u, gv))
    lu, lv = np.linalg.norm(u, axis=1), np.linalg.norm(v, axis=1)
    glu, glv = np.linalg.norm(gu, axis=1), np.linalg.norm(gv, axis=1)
    gl_u, gl_v = np.maximum(glu, 1e-300), np.maximum(glv, 1e-300)
    abs_same = 0.5 * (np.abs(lu - glu) + np.abs(lv - glv))
    abs_swap = 0.5 * (np.abs(lv - glu) + np.abs(lu - glv))
    rel_same = 0.5 * (np.abs(lu - glu) / gl_u + np.abs(lv - glv) / gl_v)
    rel_swap = 0.5 * (np.abs(lv - glu) / gl_u + np.abs(lu - glv) / gl_v)
    # ties in angle (up to rounding) are broken by size, so the result is symmetric
    tie = np.abs(a_swap - a_same) <= 1e-9
    swap = np.where(tie, rel_swap < rel_same, a_swap < a_same)
    return {
        "angle_deg": np.minimum(a_same, a_swap),
        "rel_size": np.where(swap, rel_swap, rel_same),
        "abs_size": np.where(swap, abs_swap, abs_same),
    }


def summarize_errors(err: dict[str, np.ndarray]) -> dict[str, float]:
    """Table-1 style summary of :func:`matched_errors`."""
    ang = err["angle_deg"]
    return {
        "mean_angle_deg": float(ang.mean()),
        "std_angle_deg": float(ang.std()),
        "median_angle_deg": float(np.median(ang)),
        "pct_below_4_35": float(100.0 * (ang < PAPER_MARKS_DEG[0]).mean()),
        "pct_below_10_97": float(100.0 * (ang < PAPER_MARKS_DEG[1]).mean()),
        "mean_rel_size": float(err["rel_size"].mean()),
        "mean_abs_size": float(err["abs_size"].mean()),
    }


def compare(u: np.ndarray, v: np.ndarray, gu: np.ndarray, gv: np.ndarray) -> dict[str, float]:
    """Paper Table 1 metrics of a predicted field against ground truth."""
    if u.shape != gu.shape or v.shape != gv.shape:
        raise MeshError("field_mismatch", f"The fields have {len(u)} and {len(gu)} frames; they must match.")
    return summarize_errors(matched_errors(u, v, gu, gv))
