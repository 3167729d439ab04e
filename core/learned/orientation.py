"""Which way a mesh's body is up and facing, and how much it looks like the bodies the networks know.

The frame-field network was trained on y-up bodies facing +z. When a request does not declare
its axes, :func:`resolve_axes` finds them with the orientation networks
(:mod:`core.learned.orientation_network`), in four steps on fixed surface samples of the mesh's
largest piece (:func:`largest_piece`):

1. Coarse: the samples are turned into their principal axes (:func:`principal_frame`), whose
   signs are ambiguous, so each of the four sign choices of a proper rotation is tried: the
   coarse network (trained on bodies in their principal axes, with random signs) predicts the
   turn from there to the network's axes, one vote per sign choice. Since the principal axes
   turn with the mesh, so does the estimate.
2. Fine: the fine network (trained on rotations up to 30°) corrects each vote,
   :data:`FINE_STEPS` times.
3. Pelvis: the body's axes are its pelvis's, and limbs and a bent spine move everything else, so
   the pelvis locator finds the pelvis in each vote's axes, and the pelvis network corrects the
   vote from the samples within :data:`PELVIS_RADIUS` of it alone, :data:`PELVIS_STEPS` times.
   Then the four refined votes vote: the largest group within :data:`AGREE_DEG` of each other is
   averaged (chordal mean), and ``agreement`` is that group's share. Where no two agree, the vote
   whose samples lie nearest the bank of step 4 wins (a body turned upside down is far from every
   upright one). Every validation body in a pose-unit blend gives 1 or 0.5; bodies in poses the
   networks never saw give 0.25–1, and shapes that are no bodies mostly 0.25 (no two agree). It
   is a property of the shape, not of the axes a request declares, so it is measured on every
   request (:data:`MIN_AGREEMENT`).
4. Likeness: :data:`LIKENESS_POINTS` samples in the estimated axes are compared to a bank of
   training bodies in their own axes; ``body_distance`` is the symmetric Chamfer distance (mean
   nearest-sample distance both ways, in RMS radii of the body) to the nearest of them, and
   ``body_likeness`` is the share of the validation bodies (turned at random, their axes
   estimated the same way) that are at least as far from the bank: about 0.5 for a typical
   body, 0 for a mesh farther than every validation body.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import torch

from core.errors import MeshError
from core.learned.checkpoint_file import checkpoint_key
from core.learned.orientation_network import OrientationConfig, OrientationNet, PelvisLocator, PointNet
from core.mesh import TriMesh
from core.mesh.rotation import chordal_mean, rotation_angles_deg
from core.mesh.sampling import surface_samples

DEFAULT_ORIENTATION_CHECKPOINT = Path(__file__).resolve().parents[2] / "models" / "orientation.pt"
ORIENTATION_FORMAT = "quadfield.orientation/1"
#: how many surface samples the likeness compares (the networks take the first ones)
LIKENESS_POINTS = 2048
#: bank bodies compared in full after a first pass on every fourth of their samples
BANK_SHORTLIST = 10
#: the proper sign changes of a principal frame's axes
SIGN_FLIPS = np.array([np.diag(d) for d in ((1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1))], dtype=np.float64)
AGREE_DEG = 20.0
FINE_STEPS = 2
#: radius (RMS radii of the body) of the samples around the located pelvis that the pelvis network sees
PELVIS_RADIUS = 0.7
PELVIS_STEPS = 2
#: a crop with fewer samples (the locator lost the pelvis: no body) leaves the estimate as it is
PELVIS_MIN_SAMPLES = 32
#: a checkpoint's networks by key: the coarse and fine rotations (steps 1, 2), the pelvis locator and network (step 3)
NETWORKS = {"coarse": OrientationNet, "fine": OrientationNet, "locator": PelvisLocator, "pelvis": OrientationNet}
#: below this body likeness (farther from the training bodies than 98 % of the validation bodies),
#: method=auto uses the curvature field instead of the network
LIKENESS_THRESHOLD = 0.02
#: below this vote agreement (no two of the four sign choices agree: a shape or a pose the networks
#: have no answer for), method=auto uses the curvature field instead of the network
MIN_AGREEMENT = 0.5


@dataclass(frozen=True)
class OrientationModel:
    """The loaded coarse and fine networks, the bank of training bodies and the validation bodies' distances."""

    config: OrientationConfig
    coarse: OrientationNet
    fine: OrientationNet
    #: (M, LIKENESS_POINTS, 3) training bodies' samples in their own axes (centred, scaled)
    bank: np.ndarray
    #: the validation bodies' body distances, sorted
    val_distances: np.ndarray
    meta: dict
    #: the pelvis locator and the pelvis network (step 3); a checkpoint without them skips the step
    locator: PelvisLocator | None = None
    pelvis: OrientationNet | None = None

    def likeness(self, distance: float) -> float:
        """Share of the validation bodies at least as far from the bank as ``distance``."""
        return float(1.0 - np.searchsorted(self.val_distances, distance, side="left") / len(self.val_distances))


def load_orientation_model(path: str | Path | None = None) -> OrientationModel:
    """The orientation networks, bank and calibration (default checkpoint models/orientation.pt)."""
    return _load(*checkpoint_key(path, DEFAULT_ORIENTATION_CHECKPOINT, "Orientation"))


@lru_cache(maxsize=2)
def _load(path: str, _mtime: int, _size: int) -> OrientationModel:
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
        if not isinstance(ckpt, dict) or ckpt.get("format") != ORIENTATION_FORMAT:
            raise ValueError(f"not a {ORIENTATION_FORMAT} checkpoint")
        config = OrientationConfig.from_dict(ckpt["config"])
        nets = networks_in(ckpt, config)
        if "coarse" not in nets or "fine" not in nets or ("locator" in nets) != ("pelvis" in nets):
            raise ValueError("the coarse and fine networks, and the pelvis locator and network together, are needed")
        bank = ckpt["bank"].float().numpy()
        val_distances = np.sort(ckpt["val_distances"].double().numpy())
    except Exception as exc:  # torch.load's pickle/zip errors, missing keys, shape mismatches
        raise MeshError("invalid_checkpoint", f"'{path}' is not a loadable orientation checkpoint: "
                        f"{str(exc).splitlines()[0][:200]}") from None
    meta = {k: v for k, v in ckpt.items() if k not in (*NETWORKS, "bank", "val_distances")}
    return OrientationModel(config, nets["coarse"], nets["fine"], bank, val_distances, meta, nets.get("locator"),
                            nets.get("pelvis"))


def networks_in(ckpt: dict, config: OrientationConfig) -> dict[str, PointNet]:
    """The networks of :data:`NETWORKS` that a loaded checkpoint holds, in evaluation mode."""
    nets = {}
    for key, kind in NETWORKS.items():
        if key in ckpt:
            nets[key] = kind(config)
            nets[key].load_state_dict(ckpt[key])
            nets[key].eval()
    return nets


def turn(samples: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(..., P, 6) samples with points and normals turned by (..., 3, 3) rotations."""
    out = np.empty_like(samples)
    out[..., :3] = samples[..., :3] @ np.swapaxes(R, -1, -2)
    out[..., 3:] = samples[..., 3:] @ np.swapaxes(R, -1, -2)
    return out


def principal_frame(points: np.ndarray) -> np.ndarray:
    """(3, 3) proper rotation whose rows are the principal axes of (P, 3) centred points, largest
    spread first, each axis signed so that the points' third moment along it is positive."""
    w, E = np.linalg.eigh(points.T @ points)
    P = E[:, np.argsort(w)[::-1]].T
    skew = ((points @ P.T) ** 3).sum(axis=0)
    P[:2] *= np.where(skew[:2] < 0, -1.0, 1.0)[:, None]
    P[2] *= np.sign(np.linalg.det(P))
    return P


def _predict(net: PointNet, samples: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        return net(torch.as_tensor(samples, dtype=torch.float32)).double().numpy()


def vote(rotations: np.ndarray) -> tuple[np.ndarray, float]:
    """(mean of the largest group of (k, 3, 3) rotations that agree within AGREE_DEG, its share)."""
    close = rotation_angles_deg(rotations[:, None], rotations[None, :]) <= AGREE_DEG
    best = int(np.argmax(close.sum(axis=1)))
    group = close[best]
    return chordal_mean(rotations[group]), float(group.mean())


def chamfer_to_bank(points: np.ndarray, bank: np.ndarray) -> float:
    """Symmetric Chamfer distance of (P, 3) points to the nearest of (M, Q, 3) point sets; the
    :data:`BANK_SHORTLIST` nearest by a first pass (every fourth bank sample to the points) are
    compared in full. The first pass runs on torch's threads (a job alone on an idle machine gets every core)."""
    from scipy.spatial import cKDTree

    tree = cKDTree(points)
    coarse = tree.query(bank[:, ::4].reshape(-1, 3), workers=torch.get_num_threads())[0].reshape(len(bank), -1).mean(axis=1)
    best = np.inf
    for i in np.argsort(coarse)[:BANK_SHORTLIST]:
        there = tree.query(bank[i])[0].mean()
        back = cKDTree(bank[i]).query(points)[0].mean()
        best = min(best, 0.5 * (there + back))
    return float(best)


def pelvis_crop(samples: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """The (k, 6) samples within :data:`PELVIS_RADIUS` of ``centre``, their points taken relative to it."""
    near = np.linalg.norm(samples[:, :3] - centre, axis=1) <= PELVIS_RADIUS
    crop = samples[near].copy()
    crop[:, :3] -= centre
    return crop


def refined(model: OrientationModel, samples: np.ndarray, R: np.ndarray) -> np.ndarray:
    """The estimate ``R`` corrected by the fine network, then by the pelvis network (steps 2 and 3)."""
    first = samples[: model.config.points]
    for _ in range(FINE_STEPS):
        R = _predict(model.fine, turn(first, R)[None])[0] @ R
    if model.locator is not None:
        for _ in range(PELVIS_STEPS):
            turned = turn(samples, R)
            crop = pelvis_crop(turned, _predict(model.locator, turned[None, : model.config.points])[0])
            if len(crop) < PELVIS_MIN_SAMPLES:
                break
            R = _predict(model.pelvis, crop[None])[0] @ R
    return R


def rotation_of_samples(model: OrientationModel, samples: np.ndarray) -> tuple[np.ndarray, float]:
    """(the turn to the network's axes, the refined votes' agreement) of (P, 6) samples (steps 1 to
    3); the coarse and fine networks take the first ``config.points`` of them, the pelvis network
    those near the pelvis."""
    first = samples[: model.config.points]
    Q = SIGN_FLIPS @ principal_frame(first[:, :3])
    votes = _predict(model.coarse, turn(np.broadcast_to(first, (len(Q), *first.shape)), Q)) @ Q
    candidates = np.stack([refined(model, samples, R) for R in votes])
    R, agreement = vote(candidates)
    if agreement < MIN_AGREEMENT:
        R = candidates[int(np.argmin([chamfer_to_bank(turn(samples, C)[:, :3], model.bank) for C in candidates]))]
    return R, agreement


@dataclass(frozen=True)
class Axes:
    """The turn a learned field is computed in, where it came from, and the mesh's body likeness."""

    #: (3, 3): mesh -> the network's axes (rows: the mesh's right, up and forward directions)
    rotation: np.ndarray
    #: "given", "estimated", "given up, estimated forward" or "given forward, estimated up"
    source: str
    body_likeness: float
    #: symmetric Chamfer distance to the nearest training body, in RMS radii
    body_distance: float
    #: the refined votes' agreement (share of the four sign choices in the largest group), measured
    #: whether or not the axes were given
    agreement: float

    @property
    def up(self) -> np.ndarray:
        return self.rotation[1]

    @property
    def forward(self) -> np.ndarray:
        return self.rotation[2]

    def to_json(self) -> dict:
        return {"up": np.round(self.rotation[1], 6).tolist(), "forward": np.round(self.rotation[2], 6).tolist(),
                "source": self.source, "agreement": self.agreement, "body_likeness": round(self.body_likeness, 4),
                "body_distance": round(self.body_distance, 4)}


def largest_piece(mesh: TriMesh) -> np.ndarray:
    """(k, 3) the faces of the mesh's piece (vertex-connected) with the largest area: the body of a
    mesh that also has eyeballs, a plinth or props."""
    return mesh.faces[largest_piece_mask(mesh)]


def largest_piece_mask(mesh: TriMesh) -> np.ndarray:
    """(f,) bool: which faces belong to :func:`largest_piece`."""
    from core.mesh.quadmesh import face_components

    count, label = face_components(mesh.faces, len(mesh.vertices))
    if count <= 1:
        return np.ones(mesh.num_faces, bool)
    return label == np.argmax(np.bincount(label, weights=mesh.frames.area))


def resolve_axes(mesh: TriMesh, up=None, forward=None, checkpoint: str | Path | None = None) -> Axes:
    """The axes a learned field uses (see :func:`axes_of_samples`), from :data:`LIKENESS_POINTS`
    fixed surface samples of the mesh's largest piece (:func:`largest_piece`); the other pieces
    follow its turn."""
    model = load_orientation_model(checkpoint)
    return axes_of_samples(model, surface_samples(mesh.vertices, largest_piece(mesh), LIKENESS_POINTS), up, forward)


def axes_of_samples(model: OrientationModel, samples: np.ndarray, up=None, forward=None) -> Axes:
    """The given axes win, the rest is estimated from (LIKENESS_POINTS, 6) samples (the networks take the first ones).

    With only ``up`` given, the estimated facing direction is turned into the plane across it
    (or, where it is nearly parallel to ``up``, the shortest turn to ``up`` is used); with only
    ``forward`` given, the estimated up direction is kept and ``forward`` turned into the plane
    across it (:func:`core.mesh.rotation.canonical_rotation`). The body likeness is measured once,
    in the axes used; the vote's agreement always (the estimate runs even where both axes are given).
    """
    from core.mesh.rotation import canonical_rotation, unit_direction

    estimate, agreement = rotation_of_samples(model, samples)
    if up is not None and forward is not None:
        R, source = canonical_rotation(up, forward), "given"
    elif up is None and forward is None:
        R, source = estimate, "estimated"
    elif up is None:
        R, source = canonical_rotation(estimate[1], forward), "given forward, estimated up"
    else:
        heading = estimate[2] if abs(estimate[2] @ unit_direction("up", up)) < 0.99 else None
        R, source = canonical_rotation(up, heading), "given up, estimated forward"
    distance = chamfer_to_bank(turn(samples, R)[:, :3], model.bank)
    return Axes(R, source, model.likeness(distance), distance, agreement)
