"""`quadfield train-orientation` end to end on a handful of bodies: data with pelvises, four networks, a
checkpoint the estimator loads, and --networks-from keeping what a checkpoint has but for --retrain."""
import numpy as np
import pytest
import torch

from core.errors import MeshError
from core.learned.orientation import load_orientation_model
from training.orientation import OrientationTrainOptions, cached_point_sets, train_orientation


@pytest.mark.slow
def test_train_orientation_writes_a_loadable_checkpoint_and_keeps_given_networks(makehuman_body, tmp_path):
    options = OrientationTrainOptions(
        makehuman=str(makehuman_body.parents[1]), out=str(tmp_path / "a.pt"), cache=str(tmp_path / "cache"),
        bodies=4, wide_bodies=4, random_pose_bodies=4, val_bodies=4, coarse_steps=2, fine_steps=2, locator_steps=2,
        pelvis_steps=2, batch=4, processes=1)
    metrics = train_orientation(options)
    assert metrics["estimates"] == 12 and 0.0 <= metrics["up_within_10_deg"] <= 1.0
    assert metrics["pelvis_locator_error"] >= 0.0

    train, val = cached_point_sets(options)
    assert train.samples.shape[0] == 12 and train.pelvis.shape == (12, 3) and val.samples.shape[0] == 4
    # the pelvis lies within the body: inside the samples' bounding box, near the centroid
    low, high = train.samples[..., :3].min(axis=1), train.samples[..., :3].max(axis=1)
    assert ((train.pelvis > low) & (train.pelvis < high)).all() and np.linalg.norm(train.pelvis, axis=1).max() < 1.0

    model = load_orientation_model(options.out)
    assert model.locator is not None and model.pelvis is not None and len(model.bank) == 12

    kept = OrientationTrainOptions(**{**options.__dict__, "out": str(tmp_path / "b.pt"), "networks_from": options.out})
    train_orientation(kept)
    a, b = torch.load(options.out, weights_only=True), torch.load(kept.out, weights_only=True)
    for key in ("coarse", "fine", "locator", "pelvis"):
        assert all(torch.equal(a[key][k], b[key][k]) for k in a[key])

    again = OrientationTrainOptions(**{**kept.__dict__, "out": str(tmp_path / "c.pt"), "retrain": ("fine", "pelvis"), "seed": 5})
    train_orientation(again)
    c = torch.load(again.out, weights_only=True)
    for key in ("coarse", "locator"):
        assert all(torch.equal(a[key][k], c[key][k]) for k in a[key])
    for key in ("fine", "pelvis"):
        assert not all(torch.equal(a[key][k], c[key][k]) for k in a[key])
    # the retrained networks start from the seed's weights, whatever the given checkpoint held before
    partial = {key: value for key, value in a.items() if key not in ("fine", "pelvis")}
    torch.save(partial, tmp_path / "partial.pt")
    same = OrientationTrainOptions(**{**again.__dict__, "out": str(tmp_path / "d.pt"), "networks_from": str(tmp_path / "partial.pt")})
    train_orientation(same)
    d = torch.load(same.out, weights_only=True)
    for key in ("fine", "pelvis"):
        assert all(torch.equal(c[key][k], d[key][k]) for k in c[key])
    with pytest.raises(MeshError) as err:
        train_orientation(OrientationTrainOptions(**{**kept.__dict__, "retrain": ("tail",)}))
    assert err.value.code == "invalid_parameter"
