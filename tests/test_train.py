"""Training loop: checkpoints, logs, learning, growing datasets, torchrun/DDP."""
import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from meshes import torus

from core.fields.gt import gt_field
from core.learned.network import prepare
from training.samples import augment, load_sample, manifest_hash, split_files
from training.train import TrainOptions, train

torch.set_num_threads(1)


def write_sample(path: Path, n_major: int, n_minor: int, R: float, subject: str):
    """A torus triangulated at one resolution with GT from a coarser quad torus of the same surface."""
    qv, qf = torus(16, 8, R=R, quads=True)
    tv, tf = torus(n_major, n_minor, R=R)
    ff = gt_field(tv, tf, qv, qf)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, tri_vertices=tv.astype(np.float32), tri_faces=tf.astype(np.int32),
             gt_local_u=ff.local_u.astype(np.float32), gt_local_v=ff.local_v.astype(np.float32),
             gt_u=ff.u.astype(np.float32), gt_v=ff.v.astype(np.float32), subject=subject)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("ds")
    specs = {"train": [(20, 10, 2.0, "train-s0000"), (22, 11, 2.2, "train-s0001"), (18, 9, 1.8, "train-s0002")],
             "val": [(21, 10, 2.1, "val-s0000")], "test": [(19, 10, 1.9, "test-s0000")]}
    splits = {}
    for split, items in specs.items():
        splits[split] = []
        for k, (a, b, R, subject) in enumerate(items):
            rel = f"{split}/{subject}-p{k:02d}.npz"
            write_sample(root / rel, a, b, R, subject)
            splits[split].append(rel)
    (root / "manifest.json").write_text(json.dumps({"splits": splits}))
    return root


def test_training_writes_checkpoints_and_logs(dataset, tmp_path):
    out = tmp_path / "run"
    best = train(TrainOptions(data=str(dataset), out=str(out), epochs=2, epoch_steps=3, lr=1e-3, faces_per_step=200, progress=False))
    for name in ("best.pt", "last.pt", "log.csv", "log.json", "steps.csv", "options.json"):
        assert (out / name).is_file(), name
    log = json.loads((out / "log.json").read_text())
    assert [r["epoch"] for r in log] == [1, 2] and log[-1]["step"] == 6
    assert (out / "log.csv").read_text().count("\n") == 3
    ckpt = torch.load(out / "best.pt", weights_only=True)
    assert ckpt["manifest_sha256"] == hashlib.sha256((dataset / "manifest.json").read_bytes()).hexdigest()
    assert ckpt["config"]["vertex_widths"] == [16, 32, 64]
    assert ckpt["metrics"]["mean_angle_deg"] == pytest.approx(best["mean_angle_deg"])
    assert set(ckpt["state_dict"]) and all(isinstance(v, torch.Tensor) for v in ckpt["state_dict"].values())
    assert log[0]["lr"] == pytest.approx(1e-3 * 0.95)


def test_extra_datasets_add_training_samples(dataset, tmp_path):
    extra = tmp_path / "extra"
    write_sample(extra / "train/train-s0000-p00.npz", 20, 10, 2.0, "train-s0000")
    (extra / "manifest.json").write_text(json.dumps({"splits": {"train": ["train/train-s0000-p00.npz"]}}))
    out = tmp_path / "run"
    train(TrainOptions(data=str(dataset), extra_data=(str(extra),), out=str(out), epochs=1, epoch_steps=2, faces_per_step=100, progress=False))
    log = json.loads((out / "log.json").read_text())
    assert log[0]["train_samples"] == 3 + 1
    ckpt = torch.load(out / "last.pt", weights_only=True)
    assert ckpt["manifest_sha256"] == manifest_hash(dataset) + "+" + manifest_hash(extra)


@pytest.mark.slow
def test_training_learns(dataset, tmp_path):
    log_dir = tmp_path / "learn"
    train(TrainOptions(data=str(dataset), out=str(log_dir), epochs=3, epoch_steps=25, lr=2e-3, lr_decay=1.0, faces_per_step=400, progress=False))
    log = json.loads((log_dir / "log.json").read_text())
    assert log[-1]["train_loss"] < 0.8 * log[0]["train_loss"]
    assert log[-1]["val_loss"] < log[0]["val_loss"]


def test_ablation_and_init(dataset, tmp_path):
    a = tmp_path / "a"
    train(TrainOptions(data=str(dataset), out=str(a), epochs=1, epoch_steps=2, lr=1e-3, faces_per_step=100, no_global=True, progress=False))
    ckpt = torch.load(a / "last.pt", weights_only=True)
    assert ckpt["config"]["use_global"] is False and not any(k.startswith("global_net") for k in ckpt["state_dict"])
    b = tmp_path / "b"
    train(TrainOptions(data=str(dataset), out=str(b), epochs=1, epoch_steps=1, lr=0.0, faces_per_step=100, no_global=True,
                       init=str(a / "last.pt"), progress=False))
    after = torch.load(b / "last.pt", weights_only=True)["state_dict"]
    assert all(torch.equal(after[k], v) for k, v in ckpt["state_dict"].items())
    c = tmp_path / "c"
    train(TrainOptions(data=str(dataset), out=str(c), epochs=1, epoch_steps=1, lr=0.0, faces_per_step=100, no_global=True,
                       init=str(a / "last.pt"), head_widths=(300, 150), progress=False))
    wide = torch.load(c / "last.pt", weights_only=True)
    assert wide["config"]["head_widths"] == [300, 150]
    assert torch.equal(wide["state_dict"]["head.0.weight"][:256], ckpt["state_dict"]["head.0.weight"])


def test_targets_are_normalised_local_gt(dataset):
    path = split_files(dataset, "train")[0]
    s = load_sample(path, 20)
    with np.load(path) as z:
        expected = np.concatenate([z["gt_local_u"], z["gt_local_v"]], 1) / s.mesh.scale
    assert np.allclose(s.target.numpy(), expected, atol=1e-6)


def test_rotation_augmentation_matches_a_rotated_input(dataset):
    """An augmented sample is exactly what inference prepares for the rotated mesh,
    spiral order included (spirals start "up" in the rotated world)."""
    path = split_files(dataset, "train")[0]
    up = (0.0, 1.0, 0.0)
    s = load_sample(path, 20, up)
    gen = torch.Generator().manual_seed(3)
    aug = augment(s, 90.0, gen, up)
    R = (aug.positions.T.double() @ torch.linalg.pinv(s.mesh.positions.T.double())).numpy()
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-4) and abs(np.linalg.det(R) - 1) < 1e-4
    assert np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))) > 1.0
    with np.load(path) as z:
        V = z["tri_vertices"].astype(np.float64)
    direct = prepare(V @ R.T, s.faces, 20, up)
    assert not torch.equal(direct.vertex_spirals, s.mesh.vertex_spirals)
    assert torch.equal(aug.vertex_spirals, direct.vertex_spirals)
    assert torch.equal(aug.triangle_spirals, direct.triangle_spirals)
    assert torch.allclose(aug.positions, direct.positions, atol=1e-4)


def test_growing_dataset_without_manifest(dataset, tmp_path):
    from training.train import _split_for_training

    grow = tmp_path / "grow"
    for f in split_files(dataset, "train"):
        (grow / "train").mkdir(parents=True, exist_ok=True)
        (grow / "train" / f.name).write_bytes(f.read_bytes())
    (grow / "train" / "train-s0009-p00.tmp123.npz").write_bytes(b"half written")
    assert len(split_files(grow, "train")) == 3 and split_files(grow, "val") == []
    assert manifest_hash(grow).startswith("files:")
    tr, va = _split_for_training(str(grow))
    assert [f.name for f in va] == ["train-s0002-p02.npz"] and len(tr) == 2


def _torchrun_train(dataset, out: Path, *options: str, timeout: float = 300) -> None:
    """`quadfield train` on 2 CPU ranks (gloo) under torchrun; it must end with status 0 within ``timeout``."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2", "-m", "core.cli",
           "train", "--data", str(dataset), "--out", str(out), *options, "--lr", "1e-3", "--faces-per-step", "100", "--no-progress"]
    proc = subprocess.run(cmd, cwd=Path(__file__).resolve().parents[1], env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stderr[-2000:]


@pytest.mark.slow
def test_torchrun_trains_with_ddp_on_cpu(dataset, tmp_path):
    out = tmp_path / "ddp"
    _torchrun_train(dataset, out, "--epochs", "1", "--epoch-steps", "2")
    assert json.loads((out / "options.json").read_text())["world_size"] == 2
    log = json.loads((out / "log.json").read_text())
    assert log[-1]["step"] == 2
    torch.load(out / "best.pt", weights_only=True)


@pytest.mark.slow
def test_torchrun_stops_every_rank_at_max_steps(dataset, tmp_path):
    """--max-steps inside a later epoch: every rank leaves the epoch loop, none waits in an all-reduce."""
    out = tmp_path / "ddp-max"
    _torchrun_train(dataset, out, "--epochs", "4", "--epoch-steps", "2", "--max-steps", "3", timeout=240)
    log = json.loads((out / "log.json").read_text())
    assert [r["step"] for r in log] == [2, 3]


def test_evaluate_writes_metrics_for_both_methods(dataset, tmp_path):
    from training.evaluate import evaluate

    run = tmp_path / "run"
    train(TrainOptions(data=str(dataset), out=str(run), epochs=1, epoch_steps=2, lr=1e-3, faces_per_step=100, progress=False))
    out = tmp_path / "eval"
    result = evaluate(run / "best.pt", dataset, "test", out)
    assert {p.name for p in out.iterdir()} == {"metrics.json", "metrics.md", "angle_cdf.png"}
    saved = json.loads((out / "metrics.json").read_text())
    assert saved["samples"] == 1 and saved["subjects"] == ["test-s0000"]
    for method in ("learned", "curvature"):
        s = saved["summary"][method]
        assert 0.0 <= s["mean_angle_deg"] <= 90.0 and 0.0 <= s["pct_below_4_35"] <= 100.0
    assert saved["share_below_4_35_vs_baseline"] == pytest.approx(
        saved["summary"]["learned"]["pct_below_4_35"] / saved["summary"]["curvature"]["pct_below_4_35"])
    assert "| learned |" in result["markdown"] and "| curvature |" in result["markdown"]
    assert (out / "angle_cdf.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_evaluate_with_tilt_turns_mesh_and_gt_together(dataset, tmp_path):
    """The curvature baseline is geometric, so a tilted copy scores the same; the tilt is exact."""
    from core.mesh import TriMesh
    from training.evaluate import evaluate, tilted

    run = tmp_path / "run"
    train(TrainOptions(data=str(dataset), out=str(run), epochs=1, epoch_steps=1, lr=1e-3, faces_per_step=100, progress=False))
    upright = evaluate(run / "best.pt", dataset, "test", tmp_path / "a")
    tilt = evaluate(run / "best.pt", dataset, "test", tmp_path / "b", tilt_deg=30.0, yaw_deg=90.0)
    assert tilt["tilt_deg"] == 30.0 and tilt["yaw_deg"] == 90.0
    for key in ("mean_angle_deg", "pct_below_4_35"):
        assert tilt["summary"]["curvature"][key] == pytest.approx(upright["summary"]["curvature"][key], abs=1e-3)
    mesh = TriMesh(np.eye(3), np.array([[0, 1, 2]]))
    turned, gu, _ = tilted(mesh, np.array([[0.0, 1.0, 0.0]]), np.array([[1.0, 0.0, 0.0]]), 30.0, seed=3)
    assert np.degrees(np.arccos(gu[0, 1])) == pytest.approx(30.0)
    assert np.allclose(turned.vertices[1], gu[0])  # the mesh turned like the vectors


@pytest.mark.slow
def test_evaluate_with_random_rotations_reports_the_estimated_up_axis(dataset, tmp_path):
    """Every mesh turned by random rotations, axes undeclared: one row per rotation with the up-axis
    error against the rotation's own up, and the summary of those errors."""
    from training.evaluate import evaluate, random_turn

    run = tmp_path / "run"
    train(TrainOptions(data=str(dataset), out=str(run), epochs=1, epoch_steps=1, lr=1e-3, faces_per_step=100, progress=False))
    result = evaluate(run / "best.pt", dataset, "test", tmp_path / "r", baseline=False, random_rotations=3)
    rows = result["per_sample"]
    assert result["samples"] == 1 and len(rows) == 3  # one sample, three turns of it
    assert [r["rotation"] for r in rows] == [np.round(random_turn(0, k), 6).tolist() for k in range(3)]
    errors = [r["up_error_deg"] for r in rows]
    assert result["orientation"]["estimates"] == 3
    assert result["orientation"]["up_mean_deg"] == pytest.approx(np.mean(errors))
    assert result["orientation"]["up_within_10_deg"] == pytest.approx(np.mean(np.asarray(errors) <= 10.0))
    assert "up-axis error" in result["markdown"]


@pytest.mark.slow
def test_evaluate_with_estimated_axes_scores_the_undeclared_field(dataset, tmp_path):
    """--estimate-axes: the upright meshes' axes are left to the estimator, so the learned row is the
    field a user who names no axes gets."""
    from core.fields.frame_field import matched_errors
    from core.learned.infer import learned_field
    from training.evaluate import _load, evaluate
    from training.samples import split_files

    run = tmp_path / "run"
    train(TrainOptions(data=str(dataset), out=str(run), epochs=1, epoch_steps=1, lr=1e-3, faces_per_step=100, progress=False))
    result = evaluate(run / "best.pt", dataset, "test", tmp_path / "e", baseline=False, layout=False, estimate_axes=True)
    mesh, gu, gv, _ = _load(split_files(dataset, "test")[0])
    ff = learned_field(mesh, run / "best.pt")
    assert ff.provenance["axes"]["source"] == "estimated" and result["estimate_axes"] is True
    expected = matched_errors(ff.u, ff.v, gu, gv)["angle_deg"].mean()
    assert result["summary"]["learned"]["mean_angle_deg"] == pytest.approx(expected)
