"""`quadfield train-orientation`: data, training and checkpoint of the orientation estimator.

Data: surface samples (:func:`core.mesh.sampling.surface_samples`) of MakeHuman bodies of
training subjects, in the bodies' own axes (y-up, facing +z, the pelvis's axes), with where the
pelvis (the midpoint of the hip joints) lies among them: in the dataset's standard poses, in its
wider ``--wide-poses`` blends, and in random limb poses (:func:`random_limb_pose`: arms, legs,
head and a bent spine turned about random axes), so that the networks learn the body's axes
rather than where the limbs and the torso happen to be. Validation bodies come from the val
split's subjects and poses.

Training: the coarse network sees each body in its principal axes
(:func:`core.learned.orientation.principal_frame` of the drawn samples) with one of the four
sign choices and a jitter of at most :data:`COARSE_JITTER_DEG`; the fine network and the pelvis
locator see it turned by a rotation of at most :data:`FINE_MAX_DEG`, the pelvis network only the
samples near its pelvis (:func:`core.learned.orientation.pelvis_crop`, the crop's centre off by
about :data:`LOCATOR_JITTER`). The rotation networks regress the turn back to the body's own axes
(squared Frobenius distance), the locator the pelvis (squared distance). The checkpoint also holds
a bank of training bodies for the body likeness and the validation bodies' distances from it
(:mod:`core.learned.orientation`).
"""
from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from multiprocessing import get_context
from pathlib import Path

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from core.errors import MeshError
from core.learned.orientation import (
    LIKENESS_POINTS,
    NETWORKS,
    ORIENTATION_FORMAT,
    SIGN_FLIPS,
    OrientationModel,
    axes_of_samples,
    networks_in,
    pelvis_crop,
    principal_frame,
    turn,
)
from core.learned.orientation_network import OrientationConfig, PelvisLocator
from core.mesh.quadmesh import triangulate_quads
from core.mesh.rotation import rotation_angles_deg
from core.mesh.sampling import normalised_surface_samples
from training.random_pose import random_limb_pose, random_pose_digest

#: samples stored per body; each training step draws the network's count from them
DATA_POINTS = 2048
FINE_MAX_DEG = 30.0
COARSE_JITTER_DEG = 10.0
#: how far (RMS radii) the pelvis network's crops are centred off the true pelvis, as the locator's are
LOCATOR_JITTER = 0.05
BANK_SIZE = 256


@dataclass
class OrientationTrainOptions:
    makehuman: str
    out: str = "models/orientation.pt"
    cache: str = "data/orientation"
    bodies: int = 1200
    wide_bodies: int = 1200
    random_pose_bodies: int = 2400
    val_bodies: int = 160
    coarse_steps: int = 3000
    fine_steps: int = 2000
    locator_steps: int = 2000
    pelvis_steps: int = 3000
    batch: int = 32
    lr: float = 1e-3
    seed: int = 0
    threads: int = 1
    processes: int = 2
    #: take the networks this checkpoint has, train the others, and rebuild the bank and the calibration
    networks_from: str | None = None
    #: networks (of core.learned.orientation.NETWORKS) to train anew even where ``networks_from`` has them
    retrain: tuple[str, ...] = ()


_MODEL = None

def _init_worker(makehuman: str) -> None:
    global _MODEL
    from training.makehuman import load_model

    _MODEL = load_model(makehuman)


def _body_samples(job: tuple) -> tuple[np.ndarray, np.ndarray]:
    from training.dataset import SampleSpec, sample_pose, sample_shape

    split, subject, pose_index, seed, pose_kind, sample_seed = job
    spec = SampleSpec(split, subject, pose_index, seed, "wide" if pose_kind == "wide" else "standard")
    pose = random_limb_pose(np.random.default_rng(sample_seed)) if pose_kind == "random" else sample_pose(_MODEL, spec)[1]
    V, Q, pelvis = _MODEL.posed_body_and_pelvis(sample_shape(_MODEL, spec), pose)
    samples, centre, scale = normalised_surface_samples(V, triangulate_quads(Q), DATA_POINTS, seed=sample_seed)
    return samples.astype(np.float32), ((pelvis - centre) / scale).astype(np.float32)


@dataclass(frozen=True)
class PointSets:
    """Bodies' surface samples and where their pelvises are among them."""

    #: (n, DATA_POINTS, 6) samples in the bodies' own axes, centred and scaled (core.mesh.sampling.surface_samples)
    samples: np.ndarray
    #: (n, 3) the midpoint of each body's hip joints, in the same coordinates
    pelvis: np.ndarray


def point_sets(makehuman: str, split: str, count: int, seed: int, pose_kind: str, processes: int) -> PointSets:
    """The first ``count`` bodies that ``training.dataset.plan`` draws, in their planned poses
    (``pose_kind`` "standard" or "wide") or in random limb poses ("random")."""
    from training.dataset import plan

    n = {"train": (count, 0, 0), "val": (0, count, 0), "test": (0, 0, count)}[split]
    specs = [s for s in plan(*n, seed=seed, poses="wide" if pose_kind == "wide" else "standard") if s.split == split]
    jobs = [(s.split, s.subject, s.pose_index, s.seed, pose_kind, 1000 * seed + k) for k, s in enumerate(specs)]
    with get_context("spawn").Pool(processes, initializer=_init_worker, initargs=(makehuman,)) as pool:
        bodies = pool.map(_body_samples, jobs, chunksize=8)
    return PointSets(np.stack([b[0] for b in bodies]), np.stack([b[1] for b in bodies]))


def cached_point_sets(options: OrientationTrainOptions) -> tuple[PointSets, PointSets]:
    """(training bodies, validation bodies), built once into ``options.cache``."""
    cache = Path(options.cache)
    cache.mkdir(parents=True, exist_ok=True)
    parts = []
    for name, split, count, seed, pose_kind in (("train", "train", options.bodies, 0, "standard"),
                                                ("train-wide", "train", options.wide_bodies, 1, "wide"),
                                                (f"train-random-{random_pose_digest()}", "train", options.random_pose_bodies, 2,
                                                 "random"),
                                                ("val", "val", options.val_bodies, 0, "standard")):
        path = cache / f"{name}-{count}.npz"
        if not path.is_file():
            t = time.perf_counter()
            sets = point_sets(options.makehuman, split, count, seed, pose_kind, options.processes)
            np.savez(path, samples=sets.samples, pelvis=sets.pelvis)
            print(f"built {path} in {time.perf_counter() - t:.0f} s", flush=True)
        with np.load(path) as f:
            parts.append(PointSets(f["samples"], f["pelvis"]))
    train = PointSets(np.concatenate([p.samples for p in parts[:3]]), np.concatenate([p.pelvis for p in parts[:3]]))
    return train, parts[3]


def random_rotations(n: int, max_deg: float | None, rng: np.random.Generator) -> np.ndarray:
    """(n, 3, 3): uniform over SO(3) when ``max_deg`` is None, else a uniform axis and an angle uniform in [0, max_deg]."""
    if max_deg is None:
        return Rotation.random(n, random_state=rng).as_matrix()
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    return Rotation.from_rotvec(axis * np.radians(rng.uniform(0.0, max_deg, size=(n, 1)))).as_matrix()


def _picks(n: int, points: int, size: int, rng: np.random.Generator) -> np.ndarray:
    return np.stack([rng.choice(n, size=points, replace=False) for _ in range(size)])


def batch(data: np.ndarray, points: int, coarse: bool, size: int, rng: np.random.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """(inputs (size, points, 6) turned by rotations R, targets R^T) from random bodies and samples:
    R is a jittered, randomly signed principal frame for the coarse network, a rotation of at
    most FINE_MAX_DEG for the fine one."""
    bodies = rng.integers(len(data), size=size)
    x = data[bodies[:, None], _picks(data.shape[1], points, size, rng)]
    if coarse:
        frames = np.stack([principal_frame(b[:, :3]) for b in x])
        R = random_rotations(size, COARSE_JITTER_DEG, rng) @ SIGN_FLIPS[rng.integers(4, size=size)] @ frames
    else:
        R = random_rotations(size, FINE_MAX_DEG, rng)
    return torch.as_tensor(turn(x, R), dtype=torch.float32), torch.as_tensor(np.swapaxes(R, 1, 2).copy(), dtype=torch.float32)


def locator_batch(sets: PointSets, points: int, size: int, rng: np.random.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """(inputs (size, points, 6) turned by rotations R of at most FINE_MAX_DEG, targets: R @ pelvis)."""
    bodies = rng.integers(len(sets.samples), size=size)
    x = sets.samples[bodies[:, None], _picks(sets.samples.shape[1], points, size, rng)]
    R = random_rotations(size, FINE_MAX_DEG, rng)
    target = np.einsum("bij,bj->bi", R, sets.pelvis[bodies])
    return torch.as_tensor(turn(x, R), dtype=torch.float32), torch.as_tensor(target, dtype=torch.float32)


def pelvis_batch(sets: PointSets, points: int, size: int, rng: np.random.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """(inputs (size, points, 6): the samples near the pelvis of bodies turned by rotations R of at
    most FINE_MAX_DEG, the crop's centre off the pelvis by LOCATOR_JITTER, drawn with repetition; targets R^T)."""
    bodies = rng.integers(len(sets.samples), size=size)
    R = random_rotations(size, FINE_MAX_DEG, rng)
    turned = turn(sets.samples[bodies], R)
    centres = np.einsum("bij,bj->bi", R, sets.pelvis[bodies]) + rng.normal(scale=LOCATOR_JITTER, size=(size, 3))
    crops = []
    for body, centre in zip(turned, centres):
        crop = pelvis_crop(body, centre)
        crops.append(crop[rng.integers(len(crop), size=points)] if len(crop) else np.zeros((points, 6)))
    return torch.as_tensor(np.stack(crops), dtype=torch.float32), torch.as_tensor(np.swapaxes(R, 1, 2).copy(), dtype=torch.float32)


def train_net(net: torch.nn.Module, draw: Callable[[np.random.Generator], tuple[torch.Tensor, torch.Tensor]], steps: int,
              lr: float, seed: int, label: str) -> torch.nn.Module:
    """``net`` trained by Adam with cosine decay of the learning rate on batches ``draw(rng)``
    (squared error, summed over each target)."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps)
    t, running = time.perf_counter(), 0.0
    for step in range(1, steps + 1):
        x, target = draw(rng)
        loss = ((net(x) - target) ** 2).flatten(1).sum(dim=1).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        running += loss.item()
        if step % 250 == 0:
            print(f"  {label} step {step}/{steps}: loss {running / 250:.4f} ({time.perf_counter() - t:.0f} s)", flush=True)
            running = 0.0
    return net.eval()


def locator_error(locator: PelvisLocator, sets: PointSets, points: int) -> float:
    """Mean distance (RMS radii) of the located pelvis from the true one, the bodies in their own axes."""
    with torch.no_grad():
        found = locator(torch.as_tensor(sets.samples[:, :points], dtype=torch.float32)).double().numpy()
    return float(np.linalg.norm(found - sets.pelvis, axis=1).mean())


def validation_turns(bodies: int) -> np.ndarray:
    """(bodies, 3, 3, 3): the three uniformly random rotations each validation body is estimated under, the same in
    every run (body k's from seed 10 000 + k)."""
    return np.stack([random_rotations(3, None, np.random.default_rng(10_000 + k)) for k in range(bodies)])


def estimate_errors(model: OrientationModel, samples: np.ndarray, turns: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Estimate each body turned by each of its rotations: (bodies, turns) up-axis and whole-rotation errors
    (degrees) and body distances."""
    shape = turns.shape[:2]
    up_err, rot_err, distances = np.empty(shape), np.empty(shape), np.empty(shape)
    for k, body in enumerate(samples):
        for r, R in enumerate(turns[k]):
            est = axes_of_samples(model, turn(body, R))
            truth = R.T  # the turned mesh's own axes back to the network's
            up_err[k, r] = np.degrees(np.arccos(np.clip(est.rotation[1] @ truth[1], -1, 1)))
            rot_err[k, r] = float(rotation_angles_deg(est.rotation, truth))
            distances[k, r] = est.body_distance
    return up_err, rot_err, distances


def up_errors(model: OrientationModel, samples: np.ndarray, turns: np.ndarray) -> dict:
    """:func:`estimate_errors` summed up: up-axis and whole-rotation errors (degrees), and the body distances."""
    up_err, rot_err, distances = (a.ravel() for a in estimate_errors(model, samples, turns))
    return {"estimates": len(up_err), "up_mean_deg": float(up_err.mean()), "up_p98_deg": float(np.percentile(up_err, 98)),
            "up_within_10_deg": float((up_err <= 10).mean()), "rotation_median_deg": float(np.median(rot_err)),
            "rotation_p98_deg": float(np.percentile(rot_err, 98)), "distances": distances.tolist()}


def networks_of(path: str, config: OrientationConfig) -> tuple[dict[str, torch.nn.Module], dict]:
    """The networks an orientation checkpoint has (of :data:`core.learned.orientation.NETWORKS`) and
    the options they were trained with (its bank and calibration are not read)."""
    ckpt = torch.load(path, map_location="cpu", weights_only=True)
    return networks_in(ckpt, config), dict(ckpt.get("options", {}))


def train_orientation(options: OrientationTrainOptions) -> dict:
    """Build (or reuse) the data, train the networks (or take those ``options.networks_from`` has, but for
    ``options.retrain``), calibrate the likeness on the validation bodies and write the checkpoint."""
    unknown = sorted(set(options.retrain) - set(NETWORKS))
    if unknown:
        raise MeshError("invalid_parameter", f"Unknown orientation network(s) {', '.join(unknown)} to retrain; "
                        f"use {', '.join(NETWORKS)}.")
    torch.set_num_threads(max(1, options.threads))
    train, val = cached_point_sets(options)
    config = OrientationConfig()
    trained_with = {k: v for k, v in asdict(options).items() if k not in ("makehuman", "out", "cache", "networks_from", "retrain")}
    nets: dict[str, torch.nn.Module] = {}
    if options.networks_from:
        nets, trained_with = networks_of(options.networks_from, config)
        nets = {key: net for key, net in nets.items() if key not in options.retrain}
    draws = {
        "coarse": (lambda rng: batch(train.samples, config.points, True, options.batch, rng), options.coarse_steps),
        "fine": (lambda rng: batch(train.samples, config.points, False, options.batch, rng), options.fine_steps),
        "locator": (lambda rng: locator_batch(train, config.points, options.batch, rng), options.locator_steps),
        "pelvis": (lambda rng: pelvis_batch(train, config.points, options.batch, rng), options.pelvis_steps),
    }
    for k, (key, (draw, steps)) in enumerate(draws.items()):
        if key not in nets:
            torch.manual_seed(options.seed + k)  # initial weights from the seed alone, not from what was loaded before
            nets[key] = train_net(NETWORKS[key](config), draw, steps, options.lr, options.seed + k, key)
            trained_with[f"{key}_steps"] = steps
    picks = np.random.default_rng(options.seed).choice(len(train.samples), min(BANK_SIZE, len(train.samples)), replace=False)
    bank = train.samples[picks, :LIKENESS_POINTS, :3]
    uncalibrated = OrientationModel(config, nets["coarse"], nets["fine"], bank, np.zeros(1), {}, nets["locator"], nets["pelvis"])
    metrics = up_errors(uncalibrated, val.samples[:, :LIKENESS_POINTS], validation_turns(len(val.samples)))
    val_distances = np.sort(np.asarray(metrics.pop("distances")))
    metrics["val_distance_median"] = float(np.median(val_distances))
    metrics["val_distance_max"] = float(val_distances[-1])
    metrics["pelvis_locator_error"] = locator_error(nets["locator"], val, config.points)
    out = Path(options.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.save({
        "format": ORIENTATION_FORMAT,
        "config": config.to_dict(),
        **{key: net.state_dict() for key, net in nets.items()},
        "bank": torch.as_tensor(bank, dtype=torch.float16),
        "val_distances": torch.as_tensor(val_distances, dtype=torch.float32),
        "val_metrics": metrics,
        "options": trained_with,
    }, out)
    print(json.dumps({"checkpoint": str(out), "val": metrics}, indent=2), flush=True)
    return metrics
