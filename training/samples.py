"""Training samples: the dataset manifest, per-sample network inputs, augmentation.

A dataset directory holds one .npz per sample and ``manifest.json`` with
``{"splits": {"train": [...], "val": [...], "test": [...]}}`` (paths relative to the
directory). While a dataset is still being built it has no manifest yet; then the
finished ``SPLIT/*.npz`` files are used (the builder writes them atomically). Each sample's spirals, normals and frames are computed once and kept
in memory; the targets are the ground-truth local (u, v) divided by the mesh's
normalisation scale, i.e. in the units the network predicts.
"""
from __future__ import annotations

import hashlib
import json
import math
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from core.learned.network import MeshInput, prepare
from core.learned.spirals import spirals
from core.mesh.rotation import axis_rotation

SPLITS = ("train", "val", "test")


@dataclass
class Sample:
    name: str
    mesh: MeshInput
    target: torch.Tensor  # (m,4) normalised local (u, v)
    subject: str
    faces: np.ndarray | None = None


def manifest_path(data_dir: str | Path) -> Path:
    return Path(data_dir) / "manifest.json"


def manifest_hash(data_dir: str | Path) -> str:
    """SHA-256 of the manifest file's bytes (stored in checkpoints).

    Without a manifest (a dataset still being built): "files:" + the SHA-256 of the
    sorted list of sample paths found.
    """
    path = manifest_path(data_dir)
    if path.is_file():
        return hashlib.sha256(path.read_bytes()).hexdigest()
    listing = "\n".join(sorted(str(f.relative_to(data_dir)) for s in SPLITS for f in _finished(Path(data_dir), s)))
    return "files:" + hashlib.sha256(listing.encode()).hexdigest()


def _finished(data_dir: Path, split: str) -> list[Path]:
    return sorted(f for f in (data_dir / split).glob("*.npz") if ".tmp" not in f.name)


def split_files(data_dir: str | Path, split: str) -> list[Path]:
    """The split's sample files that exist now (the dataset may still be growing)."""
    path = manifest_path(data_dir)
    if not path.is_file():
        if not Path(data_dir).is_dir():
            raise FileNotFoundError(f"dataset directory {data_dir} does not exist")
        return _finished(Path(data_dir), split)
    splits = json.loads(path.read_text()).get("splits", {})
    if split not in splits:
        raise ValueError(f"the manifest {path} has no '{split}' split (it has {sorted(splits)})")
    files = [Path(data_dir) / rel for rel in splits[split]]
    return [f for f in files if f.is_file()]


def load_sample(path: str | Path, spiral_length: int, spiral_reference=None) -> Sample:
    """Read one .npz and prepare its network input and normalised targets."""
    with np.load(path, allow_pickle=False) as z:
        V = np.asarray(z["tri_vertices"], np.float64)
        F = np.asarray(z["tri_faces"], np.int64)
        gu = np.asarray(z["gt_local_u"], np.float64)
        gv = np.asarray(z["gt_local_v"], np.float64)
        subject = str(z["subject"]) if "subject" in z.files else ""
    mesh = prepare(V, F, spiral_length, spiral_reference)
    target = torch.as_tensor(np.concatenate([gu, gv], 1) / mesh.scale, dtype=torch.float32)
    return Sample(Path(path).stem, mesh, target, subject, F)


class SampleCache:
    """Samples prepared on first use and kept in memory."""

    def __init__(self, spiral_length: int, spiral_reference=None):
        self.spiral_length = spiral_length
        self.spiral_reference = spiral_reference
        self._cache: dict[Path, Sample] = {}

    def get(self, path: Path) -> Sample:
        if path not in self._cache:
            self._cache[path] = load_sample(path, self.spiral_length, self.spiral_reference)
        return self._cache[path]

    def try_get(self, path: Path) -> Sample | None:
        """Like :meth:`get`, but a sample that vanished or is unreadable is skipped with a warning."""
        try:
            return self.get(path)
        except (OSError, KeyError, ValueError, zipfile.BadZipFile) as exc:
            print(f"warning: skipping sample {path}: {exc}", file=sys.stderr)
            return None


def random_rotation(max_degrees: float, generator: torch.Generator) -> torch.Tensor:
    """Rotation about a uniformly random axis by an angle uniform in [-max, max] degrees."""
    axis = torch.randn(3, generator=generator, dtype=torch.float64)
    axis = axis / axis.norm().clamp_min(1e-12)
    angle = math.radians(max_degrees) * (2 * torch.rand((), generator=generator, dtype=torch.float64).item() - 1)
    return torch.as_tensor(axis_rotation(axis.numpy(), angle)).float()


def augment(sample: Sample, max_degrees: float, generator: torch.Generator, spiral_reference=None) -> MeshInput:
    """A random rigid rotation of the whole mesh.

    Frames rotate with the mesh, so the targets' local coordinates stay valid as they
    are (rotating the world GT vectors and re-expressing them gives the same numbers).
    A uniform scale needs no augmentation: :func:`core.learned.network.prepare` normalises the
    mesh to unit area, so the network never sees the input's scale.

    With a ``spiral_reference``, the spirals are recomputed to start along the reference
    direction *after* the rotation, as :func:`core.learned.network.prepare` does for a tilted
    input at inference; keeping the unrotated spirals would teach the network a spiral
    order that tilted test bodies never have.
    """
    if max_degrees <= 0:
        return sample.mesh
    R = random_rotation(max_degrees, generator)
    mesh = sample.mesh.rotated(R)
    if spiral_reference is None or sample.faces is None:
        return mesh
    reference = R.double().T.numpy() @ np.asarray(spiral_reference, np.float64)
    V = sample.mesh.positions.numpy().astype(np.float64)
    vs, ts = spirals(sample.faces, len(V), int(sample.mesh.vertex_spirals.shape[1]), V, reference)
    mesh.vertex_spirals = torch.as_tensor(vs)
    mesh.triangle_spirals = torch.as_tensor(ts)
    return mesh
