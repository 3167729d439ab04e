"""Training dataset builder: samples, decorrelation, splits, resumability, CLI."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from meshes import MAKEHUMAN

from core.mesh import MeshError, face_frames
from core.mesh.quadmesh import triangulate_quads
from core.mesh.subdivide import catmull_clark
from training.dataset import (
    HELD_OUT,
    REVERSIBLE_UNITS,
    build_dataset,
    distance_to,
    in_region,
    is_closed_manifold,
    plan,
    sample_pose,
    sample_shape,
    stale_samples,
    surviving_edges,
)
from training.makehuman import load_model

pytestmark = pytest.mark.usefixtures("makehuman_body")

FACES = 3000
KEYS = {
    "tri_vertices": np.float32, "tri_faces": np.int32, "gt_local_u": np.float32, "gt_local_v": np.float32,
    "gt_u": np.float32, "gt_v": np.float32, "quad_vertices": np.float32, "quad_faces": np.int32,
}
STRINGS = {"subject", "shape_params", "pose_source", "pose_params", "units"}


@pytest.fixture(scope="module")
def model():
    return load_model(str(MAKEHUMAN))


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("ds")
    summary = build_dataset(MAKEHUMAN, out, 1, 1, 1, FACES, workers=1, seed=3, progress=False)
    assert summary["failed"] == [] and summary["built"] == 3
    return out


def _samples(out: Path):
    man = json.loads((out / "manifest.json").read_text())
    return [(rel, np.load(out / rel)) for split in ("train", "val", "test") for rel in man["splits"][split]]


@pytest.mark.slow
def test_samples_have_the_agreed_keys_and_face_count(built):
    samples = _samples(built)
    assert len(samples) == 3
    for _, d in samples:
        assert set(d.files) == set(KEYS) | STRINGS
        for k, dtype in KEYS.items():
            assert d[k].dtype == dtype, k
        m = len(d["tri_faces"])
        assert abs(m - FACES) <= 0.02 * FACES
        assert d["gt_u"].shape == (m, 3) and d["gt_local_u"].shape == (m, 2)
        assert str(d["units"]) == "decimetre"
        json.loads(str(d["shape_params"])), json.loads(str(d["pose_params"]))
        assert is_closed_manifold(d["tri_faces"].astype(np.int64))


@pytest.mark.slow
def test_no_edge_of_q_or_q_prime_survives(built):
    for _, d in _samples(built):
        TV, TF = d["tri_vertices"].astype(float), d["tri_faces"].astype(np.int64)
        QV, QF = d["quad_vertices"].astype(float), d["quad_faces"].astype(np.int64)
        Q2V, Q2F = catmull_clark(QV, QF, 1)
        assert surviving_edges(TV, TF, QV, QF) == 0
        assert surviving_edges(TV, TF, Q2V, Q2F) == 0


@pytest.mark.slow
def test_surviving_edges_finds_edges_that_survive(model):
    """The check can fail: a triangulation of Q' keeps all of Q's (and Q''s) edges."""
    from meshes import body_quads

    V, Q = catmull_clark(*body_quads(), steps=1)
    part = Q[:400]
    assert surviving_edges(V, triangulate_quads(part), V, Q) > 1000


@pytest.mark.slow
def test_triangles_stay_close_to_q_and_field_is_tangent(built):
    for _, d in _samples(built):
        TV, TF = d["tri_vertices"].astype(float), d["tri_faces"].astype(np.int64)
        QV, QF = d["quad_vertices"].astype(float), d["quad_faces"].astype(np.int64)
        diag = np.linalg.norm(QV.max(0) - QV.min(0))
        assert distance_to(TV, QV, QF).max() < 0.005 * diag
        n = face_frames(TV, TF).n
        for key in ("gt_u", "gt_v"):
            vec = d[key].astype(float)
            length = np.linalg.norm(vec, axis=1)
            assert length.min() > 0
            assert np.abs((vec * n).sum(1)).max() < 1e-4 * length.max()
        # local and world agree
        frames = face_frames(TV, TF)
        assert np.allclose(frames.to_world(d["gt_local_u"].astype(float)), d["gt_u"], atol=1e-5)


@pytest.mark.slow
def test_rerun_writes_nothing_new(built):
    before = {p: p.stat().st_mtime_ns for p in built.rglob("*") if p.is_file()}
    summary = build_dataset(MAKEHUMAN, built, 1, 1, 1, FACES, workers=1, seed=3, progress=False)
    after = {p: p.stat().st_mtime_ns for p in built.rglob("*") if p.is_file()}
    assert summary["built"] == 0 and summary["skipped"] == 3
    assert before == after


@pytest.mark.slow
def test_a_sample_with_another_pose_is_stale(built, model, tmp_path):
    """A sample written under an older plan (another pose) is found and would be rebuilt."""
    specs = plan(1, 1, 1, seed=3)
    assert stale_samples(model, built, specs) == set()
    rel = specs[0].relpath
    with np.load(built / rel) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["pose_params"] = np.array(json.dumps({"source": "units", "blend": {}}))
    (tmp_path / rel).parent.mkdir(parents=True)
    np.savez(tmp_path / rel, **arrays)
    assert stale_samples(model, tmp_path, specs) == {rel}


@pytest.mark.slow
def test_manifest_splits_share_no_subject(built):
    man = json.loads((built / "manifest.json").read_text())
    assert set(man) >= {"version", "faces", "seed", "split_rule", "splits", "subjects", "counts"}
    assert man["counts"] == {"train": 1, "val": 1, "test": 1} and man["faces"] == FACES
    by_split = {s: {str(np.load(built / rel)["subject"]) for rel in rels} for s, rels in man["splits"].items()}
    assert not (by_split["train"] & by_split["val"]) and not (by_split["train"] & by_split["test"])
    assert not (by_split["val"] & by_split["test"])
    assert all(man["subjects"][s]["split"] == split for split, subs in by_split.items() for s in subs)


def test_split_rule_holds_on_a_large_plan(model):
    specs = plan(120, 40, 40, seed=0)
    subjects = {s: {x.subject for x in specs if x.split == s} for s in ("train", "val", "test")}
    assert not (subjects["train"] & subjects["val"]) and not (subjects["train"] & subjects["test"])
    sources = {s: set() for s in subjects}
    for spec in specs:
        shape = sample_shape(model, spec)
        if spec.split == "train":
            assert not any(in_region(shape, r) for r in HELD_OUT.values())
        else:
            assert in_region(shape, HELD_OUT[spec.split])
        sources[spec.split].add(sample_pose(model, spec)[0])
    assert not (sources["train"] & sources["val"]) and not (sources["train"] & sources["test"])
    assert len(sources["train"]) >= 2


def test_no_subject_repeats_a_pose(model):
    """Single-frame BVH files (dance1, benchmark, tpose) are drawn at most once per subject."""
    specs = plan(120, 40, 40, seed=0)
    seen: dict[str, set[str]] = {}
    bvh = 0
    for spec in specs:
        label, pose = sample_pose(model, spec)
        key = json.dumps(pose, sort_keys=True)
        assert key not in seen.setdefault(spec.subject, set()), f"{spec.relpath} repeats a pose of {spec.subject}"
        seen[spec.subject].add(key)
        bvh += label.startswith("bvh:")
    assert bvh > 20


def test_wide_poses_run_only_shoulder_hip_spine_and_neck_units_backwards(model):
    weights = lambda specs: [(k.split("@")[0], w) for s in specs for k, w in sample_pose(model, s)[1].get("blend", {}).items()]
    standard, wide = weights(plan(60, 0, 0, seed=0)), weights(plan(60, 0, 0, seed=0, poses="wide"))
    assert min(w for _, w in standard) > 0
    reversed_units = {u for u, w in wide if w < 0}
    assert reversed_units and all(u.startswith(REVERSIBLE_UNITS) for u in reversed_units)
    assert any(u.startswith("UpperArm") for u in reversed_units)


def test_subject_shape_is_shared_by_its_poses(model):
    specs = [s for s in plan(12, 0, 0, seed=1) if s.subject == "train-s0001"]
    shapes = {json.dumps(sample_shape(model, s), sort_keys=True) for s in specs}
    poses = {json.dumps(sample_pose(model, s)[1], sort_keys=True) for s in specs}
    assert len(specs) == 6 and len(shapes) == 1 and len(poses) == 6


def test_a_larger_plan_extends_a_smaller_one(model):
    small, large = plan(12, 4, 4, seed=2), plan(30, 8, 8, seed=2)
    assert {s.relpath for s in small} <= {s.relpath for s in large}
    by_path = {s.relpath: s for s in large}
    for s in small:
        assert sample_shape(model, s) == sample_shape(model, by_path[s.relpath])
        assert sample_pose(model, s) == sample_pose(model, by_path[s.relpath])


def test_random_poses_turn_every_limb_within_its_limit(model):
    """A ``random`` plan gives every sample its own random limb pose, drawn again the same way."""
    from scipy.spatial.transform import Rotation

    from training.random_pose import LIMB_TURNS_DEG

    specs = plan(12, 4, 0, seed=3, poses="random")
    drawn = [sample_pose(model, s) for s in specs]
    assert all(label == "bones:random" and pose["source"] == "bones" for label, pose in drawn)
    assert len({json.dumps(pose, sort_keys=True) for _, pose in drawn}) == len(specs)
    assert drawn == [sample_pose(model, s) for s in specs]
    for _, pose in drawn:
        for bone, limit in LIMB_TURNS_DEG.items():
            assert np.degrees(Rotation.from_rotvec(pose["turns"][bone]).magnitude()) <= limit + 1e-9


def test_an_unknown_pose_range_is_refused(tmp_path):
    with pytest.raises(MeshError) as err:
        build_dataset(MAKEHUMAN, tmp_path / "d", 1, 0, 0, 8000, poses="crazy")
    assert err.value.code == "invalid_parameter"


def test_a_share_of_random_poses_spread_the_legs_in_a_split():
    """About a third of the random poses turn the two upper legs by the same angle in opposite senses (a split):
    legs turned by more than 30° about nearly opposite axes, which independent random turns give about one pose in
    eighteen, come in about one pose in four."""
    from training.random_pose import SPLIT_SHARE, random_limb_pose

    def split_like(turns) -> bool:
        left, right = np.asarray(turns["upperleg01.L"]), np.asarray(turns["upperleg01.R"])
        lengths = np.linalg.norm(left), np.linalg.norm(right)
        return min(lengths) > np.radians(30.0) and left @ right / (lengths[0] * lengths[1]) < -0.8

    share = np.mean([split_like(random_limb_pose(np.random.default_rng(seed))["turns"]) for seed in range(600)])
    assert SPLIT_SHARE / 2 < share < SPLIT_SHARE
