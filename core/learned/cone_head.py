"""The cone head: where the expert would put irregular vertices, from the frame network's per-face features.

An expert's layout is decided at a few hundred vertices of valence 3 (index +¼) and 5 (index −¼); the
frame network predicts each face's frame well but puts the field's own cones several expert edges off.
This head reads the frame network's features of each face (:meth:`FrameFieldNet.with_features`, kept
frozen) with those of the faces around it (:mod:`core.learned.cone_context`) and predicts, for each sign s
of index ¼:

* ``logit_s``: whether a cone of that sign lies within :data:`NEAR` (normalised units) of the face's
  barycenter;
* ``offset_s``: where the nearest one is, in the face's (x, y) frame, in units of :data:`OFFSET_UNIT`.

Each face that says "near" votes at barycenter + offset with its probability; votes that gather within
``radius`` of the strongest are one cone, kept where their probabilities sum to ``mass`` or more
(:func:`detect_cones`). Lengths are in the network's normalisation (unit area), so the radii do not depend
on the mesh's units. Votes from several passes over the same mesh (the mesh's own and its mirror image's,
:mod:`core.learned.passes`) are pooled, each pass's at the weight 1 / passes.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
import torch
from scipy.spatial import cKDTree
from torch import nn

from core.errors import MeshError
from core.learned.checkpoint_file import checkpoint_key, read_checkpoint
from core.learned.cone_context import BLOCKS, cone_inputs

CONE_HEAD_FORMAT = "quadfield.cone_head/2"
#: a face is "near" a cone of a sign when one lies within this distance of its barycenter
NEAR = 0.02
#: offsets are regressed for faces within this distance of the nearest cone of the sign
OFFSET_REACH = 0.03
#: the head's offset outputs are in this unit (normalised lengths; 8k faces are about 0.017 wide)
OFFSET_UNIT = 0.01
#: the signs of the head's outputs, in order: index ¼ × this
SIGNS = (1, -1)
#: principal components of the frame network's features that the neighbourhood blocks gather
CONTEXT_COMPONENTS = 64


@dataclass(frozen=True)
class Detection:
    """How votes become cones: the probability a face must exceed to vote, the radius (normalised units)
    within which votes are one cone, and the sum of probabilities a cone needs."""

    threshold: float = 0.5
    radius: float = 0.008
    mass: float = 1.0

    def to_json(self) -> dict:
        return {"threshold": self.threshold, "radius": self.radius, "mass": self.mass}


@dataclass
class Cones:
    """Predicted cones: positions (c, 3) and index × 4 (c,) ints."""

    positions: np.ndarray
    index4: np.ndarray

    def __len__(self) -> int:
        return len(self.index4)


class ConeHead(nn.Module):
    """Per-face inputs (m, c + 5k) -> (m, 6): two logits (index +¼, −¼), then the two offsets (x, y).

    ``features``: c, the frame network's feature columns; ``components``: k, the projection the
    neighbourhood blocks gather (:func:`core.learned.cone_context.cone_inputs`), held as buffers."""

    def __init__(self, features: int, components: int = CONTEXT_COMPONENTS, width: int = 256):
        super().__init__()
        in_features = features + BLOCKS * components
        self.net = nn.Sequential(nn.Linear(in_features, width), nn.ReLU(), nn.Linear(width, width), nn.ReLU(),
                                 nn.Linear(width, 2 + 2 * len(SIGNS)))
        self.register_buffer("feature_mean", torch.zeros(in_features))
        self.register_buffer("feature_std", torch.ones(in_features))
        self.register_buffer("context_mean", torch.zeros(features, dtype=torch.float64))
        self.register_buffer("context_projection", torch.zeros(features, components, dtype=torch.float64))

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        return self.net((inputs.float() - self.feature_mean) / self.feature_std)

    def inputs(self, features: np.ndarray, p: np.ndarray, x: np.ndarray, y: np.ndarray, faces: np.ndarray) -> np.ndarray:
        """:func:`core.learned.cone_context.cone_inputs` with this head's projection: (m, c + 5k)."""
        return cone_inputs(features, p, x, y, faces, self.context_mean.cpu().numpy(), self.context_projection.cpu().numpy())


@dataclass
class HeadOutputs:
    """The head's outputs on one pass over a mesh: ``out`` (m, 6), the faces' barycenters ``p`` and frame axes
    ``x``, ``y`` (m, 3 each) in mesh units, and ``scale``, the normalised unit in mesh units (the square root of
    the mesh's area)."""

    out: np.ndarray
    p: np.ndarray
    x: np.ndarray
    y: np.ndarray
    scale: float

    def transformed(self, A: np.ndarray) -> HeadOutputs:
        """The same outputs with the points and axes mapped by the orthogonal (3, 3) ``A`` (row vectors times ``A``)."""
        return HeadOutputs(self.out, self.p @ A, self.x @ A, self.y @ A, self.scale)

    def votes(self, sign_column: int, threshold: float) -> tuple[np.ndarray, np.ndarray]:
        """(positions (k, 3) in mesh units, probabilities (k,)) of the faces voting for a cone of ``SIGNS[sign_column]``."""
        prob = 1.0 / (1.0 + np.exp(-self.out[:, sign_column]))
        faces = np.nonzero(prob > threshold)[0]
        o = self.out[faces, 2 + 2 * sign_column: 4 + 2 * sign_column] * (OFFSET_UNIT * self.scale)
        return self.p[faces] + o[:, :1] * self.x[faces] + o[:, 1:] * self.y[faces], prob[faces]


def detect_cones(passes: list[HeadOutputs], detection: Detection) -> Cones:
    """Cones (positions in mesh units) from the head's outputs on one or more passes over the same mesh.

    Greedy voting over the pooled votes, each weighted by its probability / len(passes): the strongest
    remaining vote and every remaining vote within ``detection.radius`` of it are one cone at their
    weighted mean, kept when the weights sum to ``detection.mass``.
    """
    radius = detection.radius * passes[0].scale
    positions, index4 = [], []
    for k, sign in enumerate(SIGNS):
        cast = [one.votes(k, detection.threshold) for one in passes]
        votes = np.concatenate([c[0] for c in cast])
        weight = np.concatenate([c[1] for c in cast]) / len(passes)
        if len(votes) == 0:
            continue
        tree = cKDTree(votes)
        used = np.zeros(len(votes), dtype=bool)
        for i in np.argsort(-weight):
            if used[i]:
                continue
            group = np.asarray(tree.query_ball_point(votes[i], radius), np.int64)
            group = group[~used[group]]
            used[group] = True
            w = weight[group]
            if w.sum() >= detection.mass:
                positions.append((votes[group] * w[:, None]).sum(0) / w.sum())
                index4.append(sign)
    return Cones(np.asarray(positions, np.float64).reshape(-1, 3), np.asarray(index4, np.int64))


DEFAULT_CONE_HEAD = Path(__file__).resolve().parents[2] / "models" / "cones.pt"


@dataclass
class ConeModel:
    """A trained cone head with how its votes become cones and how far the field's cones may travel to them.

    ``reach`` and the detection radii are normalised lengths (multiples of the square root of the surface
    area); ``hold`` is :func:`core.fields.cones.relocate_cones`' weight of the given directions;
    ``backbone`` the fingerprint of the frame network whose features it reads."""

    head: ConeHead
    detection: Detection
    reach: float
    hold: float
    backbone: str
    meta: dict = field(default_factory=dict)


def backbone_fingerprint(model: nn.Module) -> str:
    """SHA-256 over a network's parameters: the frame network a cone head was trained on."""
    digest = hashlib.sha256()
    for name, tensor in sorted(model.state_dict().items()):
        digest.update(name.encode())
        digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return digest.hexdigest()


def load_cone_head(path: str | Path | None = None) -> ConeModel:
    """The cone head of ``path`` (default models/cones.pt)."""
    return _load(*checkpoint_key(path, DEFAULT_CONE_HEAD, "Cone head"))


@lru_cache(maxsize=4)
def _load(path: str, _mtime: int, _size: int) -> ConeModel:
    ckpt = read_checkpoint(path, CONE_HEAD_FORMAT)
    try:
        head = ConeHead(int(ckpt["features"]), int(ckpt["components"]), int(ckpt["width"]))
        head.load_state_dict(ckpt["state_dict"])
        detection = Detection(**ckpt["detection"])
        reach, hold, backbone = float(ckpt["reach"]), float(ckpt["hold"]), str(ckpt["backbone"])
    except (KeyError, ValueError, RuntimeError, TypeError) as exc:
        raise MeshError("invalid_checkpoint", f"'{path}' does not match the cone head: {str(exc).splitlines()[0][:200]}") from None
    head.eval()
    meta = {k: v for k, v in ckpt.items() if k != "state_dict"}
    meta["path"] = path
    return ConeModel(head, detection, reach, hold, backbone, meta)
