"""`quadfield train-orientation`: data, training and checkpoint of the orientation estimator.

Data: surface samples (:func:`core.learned.orientation.surface_samples`) of MakeHuman bodies of
training subjects, in the bodies' own axes (y-up, facing +z): in the dataset's standard poses, in
its wider ``--wide-poses`` blends, and in random limb poses (:func:`random_limb_pose`: arms, legs,
spine and head turned about random axes), so that the networks learn the torso, pelvis and head
rather than where the limbs happen to be. Validation bodies come from the val split's subjects
and poses.

Training: the coarse network sees each body in its principal axes
(:func:`core.learned.orientation.principal_frame` of the drawn samples) with one of the four
sign choices and a jitter of at most :data:`COARSE_JITTER_DEG`; the fine network sees it turned
by a rotation of at most :data:`FINE_MAX_DEG`. Both regress the turn back to the body's own axes
(squared Frobenius distance). The checkpoint also holds a bank of training bodies for the body
likeness and the validation bodies' distances from it (:mod:`core.learned.orientation`).
"""
from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from multiprocessing import get_context
from pathlib import Path

import numpy as np
import torch

from core.learned.orientation import (
    LIKENESS_POINTS,
    ORIENTATION_FORMAT,
    SIGN_FLIPS,
    OrientationModel,
    axes_of_samples,
    principal_frame,
    turn,
)
from core.learned.orientation_network import OrientationConfig, OrientationNet
from core.mesh.quadmesh import triangulate_quads
from core.mesh.rotation import rotation_angles_deg
from core.mesh.sampling import surface_samples

#: samples stored per body; each training step draws the network's count from them
DATA_POINTS = 2048
FINE_MAX_DEG = 30.0
COARSE_JITTER_DEG = 10.0
BANK_SIZE = 256


@dataclass
class OrientationTrainOptions:
    makehuman: str
    out: str = "models/orientation.pt"
    cache: str = "data/orientation"
    bodies: int = 1200
    wide_bodies: int = 1200
    random_pose_bodies: int = 1200
    val_bodies: int = 160
    coarse_steps: int = 3000
    fine_steps: int = 2000
    batch: int = 32
    lr: float = 1e-3
    seed: int = 0
    threads: int = 1
    processes: int = 2
    #: take the networks from this checkpoint and only rebuild the bank and the calibration
    networks_from: str | None = None


_MODEL = None

#: bone -> largest turn (degrees) of a random limb pose, about a uniformly random axis
LIMB_TURNS_DEG = {
    **{f"{bone}.{side}": limit for bone, limit in (("upperarm01", 150.0), ("lowerarm01", 120.0), ("upperleg01", 70.0),
                                                    ("lowerleg01", 100.0)) for side in "LR"},
    "spine03": 25.0, "spine01": 25.0, "neck01": 30.0, "head": 30.0,
}


def random_limb_pose(rng: np.random.Generator) -> dict:
    """A ``bones`` pose (training.makehuman.MakeHuman.posed_body): every bone of
    :data:`LIMB_TURNS_DEG` turned about a uniformly random axis by a uniform angle up to its limit."""
    turns = {}
    for bone, limit in LIMB_TURNS_DEG.items():
        axis = rng.normal(size=3)
        turns[bone] = (axis / np.linalg.norm(axis) * np.radians(rng.uniform(0.0, limit))).tolist()
    return {"source": "bones", "turns": turns}


def _init_worker(makehuman: str) -> None:
    global _MODEL
    from training.makehuman import load_model

    _MODEL = load_model(makehuman)


def _body_samples(job: tuple) -> np.ndarray:
    from training.dataset import SampleSpec, sample_pose, sample_shape

    split, subject, pose_index, seed, pose_kind, sample_seed = job
    spec = SampleSpec(split, subject, pose_index, seed, pose_kind == "wide")
    pose = random_limb_pose(np.random.default_rng(sample_seed)) if pose_kind == "random" else sample_pose(_MODEL, spec)[1]
    V, Q, _ = _MODEL.posed_body(sample_shape(_MODEL, spec), pose)
    return surface_samples(V, triangulate_quads(Q), DATA_POINTS, seed=sample_seed).astype(np.float32)


def point_sets(makehuman: str, split: str, count: int, seed: int, pose_kind: str, processes: int) -> np.ndarray:
    """(count, DATA_POINTS, 6) samples of the first ``count`` bodies that ``training.dataset.plan`` draws,
    in their planned poses (``pose_kind`` "standard" or "wide") or in random limb poses ("random")."""
    from training.dataset import plan

    n = {"train": (count, 0, 0), "val": (0, count, 0), "test": (0, 0, count)}[split]
    specs = [s for s in plan(*n, seed=seed, wide_poses=pose_kind == "wide") if s.split == split]
    jobs = [(s.split, s.subject, s.pose_index, s.seed, pose_kind, 1000 * seed + k) for k, s in enumerate(specs)]
    with get_context("spawn").Pool(processes, initializer=_init_worker, initargs=(makehuman,)) as pool:
        return np.stack(pool.map(_body_samples, jobs, chunksize=8))


def cached_point_sets(options: OrientationTrainOptions) -> tuple[np.ndarray, np.ndarray]:
    """(training samples, validation samples), built once into ``options.cache``."""
    cache = Path(options.cache)
    cache.mkdir(parents=True, exist_ok=True)
    parts = {}
    for name, split, count, seed, pose_kind in (("train", "train", options.bodies, 0, "standard"),
                                                ("train-wide", "train", options.wide_bodies, 1, "wide"),
                                                ("train-random", "train", options.random_pose_bodies, 2, "random"),
                                                ("val", "val", options.val_bodies, 0, "standard")):
        path = cache / f"{name}-{count}.npy"
        if not path.is_file():
            t = time.perf_counter()
            np.save(path, point_sets(options.makehuman, split, count, seed, pose_kind, options.processes))
            print(f"built {path} in {time.perf_counter() - t:.0f} s", flush=True)
        parts[name] = np.load(path)
    return np.concatenate([parts["train"], parts["train-wide"], parts["train-random"]]), parts["val"]


def random_rotations(n: int, max_deg: float | None, rng: np.random.Generator) -> np.ndarray:
    """(n, 3, 3): uniform over SO(3) when ``max_deg`` is None, else a uniform axis and an angle uniform in [0, max_deg]."""
    from scipy.spatial.transform import Rotation

    if max_deg is None:
        return Rotation.random(n, random_state=rng).as_matrix()
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    return Rotation.from_rotvec(axis * np.radians(rng.uniform(0.0, max_deg, size=(n, 1)))).as_matrix()


def batch(data: np.ndarray, points: int, coarse: bool, size: int, rng: np.random.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """(inputs (size, points, 6) turned by rotations R, targets R^T) from random bodies and samples:
    R is a jittered, randomly signed principal frame for the coarse network, a rotation of at
    most FINE_MAX_DEG for the fine one."""
    bodies = rng.integers(len(data), size=size)
    picks = np.stack([rng.choice(data.shape[1], size=points, replace=False) for _ in range(size)])
    x = data[bodies[:, None], picks]
    if coarse:
        frames = np.stack([principal_frame(b[:, :3]) for b in x])
        R = random_rotations(size, COARSE_JITTER_DEG, rng) @ SIGN_FLIPS[rng.integers(4, size=size)] @ frames
    else:
        R = random_rotations(size, FINE_MAX_DEG, rng)
    return torch.as_tensor(turn(x, R), dtype=torch.float32), torch.as_tensor(np.swapaxes(R, 1, 2).copy(), dtype=torch.float32)


def train_net(data: np.ndarray, config: OrientationConfig, coarse: bool, steps: int, options: OrientationTrainOptions,
              seed: int) -> OrientationNet:
    """One network trained by Adam with cosine decay of the learning rate."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    net = OrientationNet(config)
    opt = torch.optim.Adam(net.parameters(), lr=options.lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps)
    t, running = time.perf_counter(), 0.0
    for step in range(1, steps + 1):
        x, target = batch(data, config.points, coarse, options.batch, rng)
        loss = ((net(x) - target) ** 2).sum(dim=(1, 2)).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        running += loss.item()
        if step % 250 == 0:
            print(f"  {'coarse' if coarse else 'fine'} step {step}/{steps}: loss {running / 250:.4f} "
                  f"({time.perf_counter() - t:.0f} s)", flush=True)
            running = 0.0
    return net.eval()


def up_errors(model: OrientationModel, samples: np.ndarray, turns: np.ndarray) -> dict:
    """Estimate each body turned by each rotation: up-axis and whole-rotation errors (degrees), body distances."""
    up_err, rot_err, distances = [], [], []
    for k, body in enumerate(samples):
        for R in turns[k]:
            est = axes_of_samples(model, turn(body, R))
            truth = R.T  # the turned mesh's own axes back to the network's
            up_err.append(np.degrees(np.arccos(np.clip(est.rotation[1] @ truth[1], -1, 1))))
            rot_err.append(float(rotation_angles_deg(est.rotation, truth)))
            distances.append(est.body_distance)
    up_err, rot_err = np.asarray(up_err), np.asarray(rot_err)
    return {"estimates": len(up_err), "up_mean_deg": float(up_err.mean()), "up_p98_deg": float(np.percentile(up_err, 98)),
            "up_within_10_deg": float((up_err <= 10).mean()), "rotation_median_deg": float(np.median(rot_err)),
            "rotation_p98_deg": float(np.percentile(rot_err, 98)), "distances": distances}


def networks_of(path: str, config: OrientationConfig) -> tuple[OrientationNet, OrientationNet, dict]:
    """The coarse and fine networks of an orientation checkpoint and the options they were trained
    with (its bank and calibration are not read)."""
    ckpt = torch.load(path, map_location="cpu", weights_only=True)
    nets = []
    for key in ("coarse", "fine"):
        net = OrientationNet(config)
        net.load_state_dict(ckpt[key])
        nets.append(net.eval())
    return nets[0], nets[1], dict(ckpt.get("options", {}))


def train_orientation(options: OrientationTrainOptions) -> dict:
    """Build (or reuse) the data, train both networks (or take them from ``options.networks_from``),
    calibrate the likeness on the validation bodies and write the checkpoint."""
    torch.set_num_threads(max(1, options.threads))
    train, val = cached_point_sets(options)
    config = OrientationConfig()
    trained_with = {k: v for k, v in asdict(options).items() if k not in ("makehuman", "out", "cache", "networks_from")}
    if options.networks_from:
        coarse, fine, trained_with = networks_of(options.networks_from, config)
    else:
        coarse = train_net(train, config, True, options.coarse_steps, options, options.seed)
        fine = train_net(train, config, False, options.fine_steps, options, options.seed + 1)
    bank = train[np.random.default_rng(options.seed).choice(len(train), BANK_SIZE, replace=False), :LIKENESS_POINTS, :3]
    uncalibrated = OrientationModel(config, coarse, fine, bank, np.zeros(1), {})
    turns = np.stack([random_rotations(3, None, np.random.default_rng(10_000 + k)) for k in range(len(val))])
    metrics = up_errors(uncalibrated, val[:, :LIKENESS_POINTS], turns)
    val_distances = np.sort(np.asarray(metrics.pop("distances")))
    metrics["val_distance_median"] = float(np.median(val_distances))
    metrics["val_distance_max"] = float(val_distances[-1])
    out = Path(options.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.save({
        "format": ORIENTATION_FORMAT,
        "config": config.to_dict(),
        "coarse": coarse.state_dict(),
        "fine": fine.state_dict(),
        "bank": torch.as_tensor(bank, dtype=torch.float16),
        "val_distances": torch.as_tensor(val_distances, dtype=torch.float32),
        "val_metrics": metrics,
        "options": trained_with,
    }, out)
    print(json.dumps({"checkpoint": str(out), "val": metrics}, indent=2), flush=True)
    return metrics
