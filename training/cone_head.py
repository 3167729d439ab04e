"""`quadfield train-cones`: the cone head (core.learned.cone_head) on the frozen frame network.

Data: every training sample's triangle mesh T'' through the frame network
(:meth:`core.learned.network.FrameFieldNet.with_features`), the features gathered around each face
(:func:`core.learned.cone_context.cone_inputs`, with the principal directions of the features of the
first :attr:`ConeTrainOptions.projection_samples` training samples), and per face where the expert's
irregular vertices are (valence 3: index +¼, valence 5: −¼, from the sample's quad mesh Q): for
each sign the distance from the face's barycenter to the nearest one and its offset in the
face's (x, y) frame, in the network's normalisation. Faces within :data:`KEEP_NEAR` of a cone are
all kept; of the others a share :data:`FAR_SHARE`, drawn at random.

Training: the "near" logits by binary cross-entropy (near: within
:data:`core.learned.cone_head.NEAR`), the offsets by L1 where the face lies within
:data:`core.learned.cone_head.OFFSET_REACH` of its cone, the two summed.

Choosing the detection: the validation meshes' cones are detected as inference detects them (the votes
of the mesh's own pass and its mirror image's pooled, :mod:`core.learned.passes`) with each setting of
:data:`DETECTIONS` and scored against their experts' irregular vertices (recall and precision
within 2 and 4 expert median edge lengths, in 3D); the best mean F1 within 2 edges is kept.
"""
from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from scipy.spatial import cKDTree

from core.learned.cone_context import cone_inputs, principal_projection
from core.learned.cone_head import (
    CONE_HEAD_FORMAT,
    CONTEXT_COMPONENTS,
    NEAR,
    OFFSET_REACH,
    OFFSET_UNIT,
    SIGNS,
    ConeHead,
    Detection,
    HeadOutputs,
    backbone_fingerprint,
    detect_cones,
)
from core.learned.infer import load_checkpoint
from core.learned.network import prepare
from core.learned.passes import network_passes
from core.mesh.quadmesh import irregular_vertices

#: faces this close (normalised units) to a cone of either sign are all training rows
KEEP_NEAR = 0.03
#: ... and this share of the others
FAR_SHARE = 0.15
#: the detection settings tried on the validation split
DETECTIONS = tuple(Detection(t, r, m) for t in (0.5, 0.6) for r in (0.005, 0.006, 0.008) for m in (1.0, 1.25, 1.5))
#: weight of the offsets' L1 (in normalised units) against the logits' cross-entropy
OFFSET_WEIGHT = 30.0
#: expert median edge lengths within which a detected cone counts as found
MATCH_EDGES = (2.0, 4.0)


@dataclass
class ConeTrainOptions:
    data: tuple[str, ...]
    val_data: str
    out: str = "models/cones.pt"
    checkpoint: str | None = None
    steps: int = 6000
    batch: int = 4096
    lr: float = 1e-3
    width: int = 256
    reach: float = 0.02
    hold: float = 0.3
    threads: int = 1
    seed: int = 0
    #: principal components the neighbourhood blocks gather, and the training samples they are found on
    components: int = CONTEXT_COMPONENTS
    projection_samples: int = 40
    #: .npz file holding the training rows: read when it exists, else written after they are built
    rows_cache: str | None = None


@dataclass
class ExpertCones:
    """A sample's expert cones in the network's normalisation, and the expert's median edge length there."""

    positions: np.ndarray  # (c, 3)
    index4: np.ndarray  # (c,)
    edge: float


def sample_files(folder: str | Path) -> list[Path]:
    """The sample files of a dataset split folder (e.g. data/mh8k/train), in name order."""
    files = sorted(Path(folder).glob("*.npz"))
    if not files:
        raise FileNotFoundError(f"no samples (*.npz) in '{folder}'")
    return files


def expert_cones(quad_vertices: np.ndarray, quad_faces: np.ndarray, center: np.ndarray, scale: float) -> ExpertCones:
    irregular = irregular_vertices(quad_faces, len(quad_vertices))
    ids = [irregular.get(4 - sign, np.zeros(0, np.int64)) for sign in SIGNS]
    positions = (quad_vertices[np.concatenate(ids)] - center) / scale
    index4 = np.concatenate([np.full(len(i), sign) for i, sign in zip(ids, SIGNS)])
    edge = float(np.median(np.linalg.norm(quad_vertices[quad_faces[:, 0]] - quad_vertices[quad_faces[:, 1]], axis=1))) / scale
    return ExpertCones(positions, index4, edge)


def cone_targets(p: np.ndarray, x: np.ndarray, y: np.ndarray, cones: ExpertCones) -> np.ndarray:
    """(m, 3·signs): per sign, the distance to the nearest expert cone and its offset (x, y) in the face's frame."""
    cols = []
    for sign in SIGNS:
        C = cones.positions[cones.index4 == sign]
        if len(C) == 0:  # no cone of this sign anywhere: never near, no offset to learn
            cols += [np.full(len(p), np.inf), np.zeros(len(p)), np.zeros(len(p))]
            continue
        dist, j = cKDTree(C).query(p)
        off = C[j] - p
        cols += [dist, (off * x).sum(1), (off * y).sum(1)]
    return np.stack(cols, 1).astype(np.float32)


@dataclass
class SamplePass:
    """One sample through the frame network, in the network's normalisation: per-face features (m, c) float32, the
    faces (m, 3), their barycenters and frame axes (m, 3 each), and the expert's cones."""

    features: np.ndarray
    faces: np.ndarray
    p: np.ndarray
    x: np.ndarray
    y: np.ndarray
    cones: ExpertCones


def read_sample(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A sample's triangle mesh (vertices, faces) and the expert's quad mesh (vertices, quads)."""
    with np.load(path, allow_pickle=False) as z:
        return (np.asarray(z["tri_vertices"], np.float64), np.asarray(z["tri_faces"], np.int64),
                np.asarray(z["quad_vertices"], np.float64), np.asarray(z["quad_faces"], np.int64))


@torch.no_grad()
def sample_pass(model, path: Path) -> SamplePass:
    """One sample through the frame network (:class:`SamplePass`)."""
    V, F, QV, QF = read_sample(path)
    mi = prepare(V, F, model.config.spiral_length, model.config.spiral_reference)
    _, features = model.with_features(mi)
    as_np = lambda t: t.numpy().astype(np.float64)
    return SamplePass(features.numpy(), F, as_np(mi.p), as_np(mi.x), as_np(mi.y), expert_cones(QV, QF, mi.center, mi.scale))


def fit_projection(model, files: list[Path], components: int) -> tuple[np.ndarray, np.ndarray]:
    """(mean (c,), projection (c, k)): the leading principal directions of every 8th face's features on ``files``."""
    samples = np.concatenate([sample_pass(model, f).features[::8] for f in files])
    return principal_projection(samples, components)


def sample_rows(model, path: Path, rng: np.random.Generator, mean: np.ndarray, projection: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(head inputs (k, c + 5k) float16, targets (k, 6)) of one sample's faces within KEEP_NEAR of a cone and
    of a FAR_SHARE of the rest."""
    sample = sample_pass(model, path)
    targets = cone_targets(sample.p, sample.x, sample.y, sample.cones)
    near = (targets[:, 0::3] < KEEP_NEAR).any(axis=1)
    keep = np.nonzero(near | (rng.random(len(sample.p)) < FAR_SHARE))[0]
    inputs = cone_inputs(sample.features, sample.p, sample.x, sample.y, sample.faces, mean, projection)
    return inputs[keep].astype(np.float16), targets[keep]


def cone_loss(out: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    loss = out.new_zeros(())
    for k in range(len(SIGNS)):
        dist, offset = targets[:, 3 * k], targets[:, 3 * k + 1: 3 * k + 3]
        loss = loss + torch.nn.functional.binary_cross_entropy_with_logits(out[:, k], (dist < NEAR).float())
        near = dist < OFFSET_REACH
        if near.any():
            predicted = out[near, 2 + 2 * k: 4 + 2 * k] * OFFSET_UNIT
            loss = loss + OFFSET_WEIGHT * (predicted - offset[near]).abs().sum(1).mean()
    return loss


def match_scores(found: np.ndarray, found_index4: np.ndarray, cones: ExpertCones) -> list[tuple[float, float]]:
    """(recall, precision) of detected cones against the expert's, sign by sign, within each MATCH_EDGES."""
    scores = []
    for edges in MATCH_EDGES:
        radius = edges * cones.edge
        hit_expert = hit_found = 0
        for sign in SIGNS:
            a, b = found[found_index4 == sign], cones.positions[cones.index4 == sign]
            if len(a) and len(b):
                hit_expert += int((cKDTree(a).query(b)[0] < radius).sum())
                hit_found += int((cKDTree(b).query(a)[0] < radius).sum())
        scores.append((hit_expert / max(len(cones.index4), 1), hit_found / max(len(found_index4), 1)))
    return scores


def val_outputs(model, head: ConeHead, files: list[Path]) -> list[tuple[list[HeadOutputs], ExpertCones]]:
    """Per validation mesh: the head's outputs on its passes (:func:`core.learned.passes.network_passes`) and the
    expert's cones, in mesh units."""
    rows = []
    for path in files:
        V, F, QV, QF = read_sample(path)
        passes = network_passes(model, head, V, F, "cpu")
        rows.append(([one.head for one in passes], expert_cones(QV, QF, np.zeros(3), 1.0)))
    return rows


def detection_metrics(rows, detection: Detection) -> dict:
    """Mean recall / precision within 2 and 4 expert edges, their F1 within 2, and cones per mesh."""
    scores, counts = [], []
    for passes, cones in rows:
        found = detect_cones(passes, detection)
        scores.append(match_scores(found.positions, found.index4, cones))
        counts.append(len(found))
    s = np.asarray(scores).mean(axis=0)  # (radii, 2)
    f1 = 2 * s[0, 0] * s[0, 1] / max(s[0, 0] + s[0, 1], 1e-12)
    return {"recall_2": float(s[0, 0]), "precision_2": float(s[0, 1]), "recall_4": float(s[1, 0]),
            "precision_4": float(s[1, 1]), "f1_2": float(f1), "cones": float(np.mean(counts))}


@dataclass
class TrainingRows:
    """All training samples' kept faces: head inputs (r, c + 5k) float16, targets (r, 6), and the projection
    (mean (c,), projection (c, k)) the inputs were gathered with."""

    inputs: torch.Tensor
    targets: torch.Tensor
    mean: np.ndarray
    projection: np.ndarray


def training_rows(model, files: list[Path], rng: np.random.Generator, cache: str | None, components: int = CONTEXT_COMPONENTS,
                  projection_samples: int = 40) -> TrainingRows:
    """The :class:`TrainingRows` of ``files``; from ``cache`` when it holds the same files read by the same frame
    network with as many components (its features change with every retrained backbone)."""
    names, backbone = np.array([str(f) for f in files]), np.array(backbone_fingerprint(model))
    if cache and Path(cache).is_file():
        with np.load(cache, allow_pickle=False) as z:
            if (np.array_equal(z["files"], names) and "backbone" in z.files and str(z["backbone"]) == str(backbone)
                    and "projection" in z.files and z["projection"].shape[1] == components):
                return TrainingRows(torch.from_numpy(z["inputs"]), torch.from_numpy(z["targets"]), z["mean"], z["projection"])
    mean, projection = fit_projection(model, files[:projection_samples], components)
    parts = [sample_rows(model, f, rng, mean, projection) for f in files]
    X, T = np.concatenate([x for x, _ in parts]), np.concatenate([t for _, t in parts])
    if cache:
        Path(cache).parent.mkdir(parents=True, exist_ok=True)
        np.savez(cache, inputs=X, targets=T, files=names, backbone=backbone, mean=mean, projection=projection)
    return TrainingRows(torch.from_numpy(X), torch.from_numpy(T), mean, projection)


def train_cones(options: ConeTrainOptions) -> dict:
    """Build the rows, train the head, choose the detection on val, write the checkpoint; returns its metrics."""
    torch.set_num_threads(options.threads)
    torch.manual_seed(options.seed)
    rng = np.random.default_rng(options.seed)
    model, meta = load_checkpoint(options.checkpoint)
    t0 = time.perf_counter()
    files = [f for folder in options.data for f in sample_files(folder)]
    rows = training_rows(model, files, rng, options.rows_cache, options.components, options.projection_samples)
    X, T = rows.inputs, rows.targets
    print(json.dumps({"samples": len(files), "rows": len(X), "seconds": round(time.perf_counter() - t0, 1)}), flush=True)
    head = ConeHead(rows.projection.shape[0], options.components, options.width)
    head.context_mean.copy_(torch.from_numpy(rows.mean))
    head.context_projection.copy_(torch.from_numpy(rows.projection))
    sample = X[torch.randperm(len(X))[:200_000]].float()
    head.feature_mean.copy_(sample.mean(0))
    head.feature_std.copy_(sample.std(0) + 1e-3)
    opt = torch.optim.Adam(head.parameters(), options.lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, options.steps)
    for step in range(options.steps):
        idx = torch.randint(0, len(X), (options.batch,))
        loss = cone_loss(head(X[idx]), T[idx])
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        if step % 500 == 0 or step == options.steps - 1:
            print(json.dumps({"step": step, "loss": round(loss.item(), 4), "seconds": round(time.perf_counter() - t0, 1)}), flush=True)
    head.eval()
    val_rows = val_outputs(model, head, sample_files(options.val_data))
    tried = [(d, detection_metrics(val_rows, d)) for d in DETECTIONS]
    detection, metrics = max(tried, key=lambda dm: dm[1]["f1_2"])
    ckpt = {
        "format": CONE_HEAD_FORMAT, "state_dict": head.state_dict(), "features": int(rows.projection.shape[0]),
        "components": options.components, "width": options.width,
        "detection": detection.to_json(), "reach": options.reach, "hold": options.hold,
        "backbone": backbone_fingerprint(model), "backbone_path": str(meta["path"]),
        "val_metrics": metrics, "detections_tried": [{**d.to_json(), **m} for d, m in tried],
        "options": {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(options).items()},
        "samples": len(files), "rows": int(len(X)),
    }
    Path(options.out).parent.mkdir(parents=True, exist_ok=True)
    torch.save(ckpt, options.out)
    print(json.dumps({"detection": detection.to_json(), "val": metrics, "out": options.out}), flush=True)
    return metrics

