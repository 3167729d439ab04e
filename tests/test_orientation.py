"""The orientation estimator: surface samples, rotations, the shipped model on bodies and non-bodies,
axes resolution, and method=auto's fallback to the curvature field."""
import numpy as np
import pytest
import torch
from meshes import body_quads, torus

from core.learned.orientation import (
    LIKENESS_THRESHOLD,
    MIN_AGREEMENT,
    PELVIS_RADIUS,
    Axes,
    largest_piece,
    pelvis_crop,
    resolve_axes,
    vote,
)
from core.learned.orientation_network import rotation_from_vectors
from core.mesh import TriMesh, validate
from core.mesh.quadmesh import triangulate_quads
from core.mesh.rotation import canonical_rotation, chordal_mean, rotation_angles_deg
from core.mesh.sampling import surface_samples
from training.nonbodies import NON_BODIES


def random_rotation(seed: int) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.random(random_state=seed).as_matrix()


def test_surface_samples_ignore_position_scale_and_tessellation():
    V, F = torus(48, 24)
    a = surface_samples(V, F, 4000)
    assert a.shape == (4000, 6)
    assert np.allclose(np.sqrt((a[:, :3] ** 2).sum(1).mean()), 1.0)
    assert np.allclose(np.linalg.norm(a[:, 3:], axis=1), 1.0)
    assert np.array_equal(a, surface_samples(V, F, 4000))  # a fixed draw
    b = surface_samples(7.0 * V + 3.0, F, 4000)
    assert np.allclose(a, b, atol=1e-9)
    fine = surface_samples(*torus(96, 48), 4000)  # another tessellation: the same distribution
    assert abs(np.abs(fine[:, 2]).mean() - np.abs(a[:, 2]).mean()) < 0.02


def test_six_numbers_give_proper_rotations_and_votes_average_them():
    a, b = torch.randn(50, 3), torch.randn(50, 3)
    R = rotation_from_vectors(a, b).numpy()
    assert np.allclose(R @ np.swapaxes(R, 1, 2), np.eye(3), atol=1e-5)
    assert np.allclose(np.linalg.det(R), 1.0, atol=1e-5)
    from scipy.spatial.transform import Rotation

    base = random_rotation(1)
    wobble = Rotation.from_rotvec(np.radians(3.0) * np.eye(3)[[0, 0, 1, 1]] * [[1], [-1], [1], [-1]]).as_matrix()
    agreeing = wobble @ base  # four turns within 6° of each other
    scattered = np.stack([random_rotation(10 + k) for k in range(3)])
    assert rotation_angles_deg(scattered[:, None], agreeing[None]).min() > 20.0
    R, share = vote(np.concatenate([agreeing, scattered]))
    assert share == pytest.approx(4 / 7) and rotation_angles_deg(R, base) < 0.1
    assert rotation_angles_deg(chordal_mean(np.stack([base, base])), base) < 1e-6


def test_the_pelvis_crop_keeps_the_samples_near_the_centre_relative_to_it():
    samples = surface_samples(*torus(48, 24), 2000)
    centre = samples[7, :3] + 0.01
    crop = pelvis_crop(samples, centre)
    near = np.linalg.norm(samples[:, :3] - centre, axis=1) <= PELVIS_RADIUS
    assert 0 < len(crop) == near.sum() < len(samples)
    assert np.allclose(crop[:, :3] + centre, samples[near, :3]) and np.array_equal(crop[:, 3:], samples[near, 3:])
    assert np.linalg.norm(crop[:, :3], axis=1).max() <= PELVIS_RADIUS


@pytest.fixture(scope="module")
def body(makehuman_body) -> TriMesh:
    V, Q = body_quads()
    return validate(V, triangulate_quads(Q))


@pytest.mark.slow
def test_the_shipped_model_finds_a_turned_bodys_axes(body):
    for seed in range(6):
        R = random_rotation(seed)
        est = resolve_axes(TriMesh(body.vertices @ R.T, body.faces))
        truth = R.T  # the turned mesh back to the network's axes
        up_error = np.degrees(np.arccos(np.clip(est.up @ truth[1], -1, 1)))
        assert up_error < 10.0 and rotation_angles_deg(est.rotation, truth) < 15.0
        assert est.body_likeness > LIKENESS_THRESHOLD and est.agreement == 1.0  # all four sign choices agree


@pytest.mark.slow
def test_the_pelvis_network_finds_the_axes_under_a_torso_that_leans_back(makehuman_body):
    """A split leap with the arms overhead and the spine bent back 40° over an upright pelvis: the
    pelvis's up axis comes within 12°, where the whole-body networks alone follow the torso (over 15°)."""
    from dataclasses import replace

    from core.learned.orientation import LIKENESS_POINTS, axes_of_samples, load_orientation_model
    from training.makehuman import load_model

    turns = {bone: [np.radians(-10.0), 0.0, 0.0] for bone in ("spine04", "spine03", "spine02", "spine01")}
    turns.update({"upperarm01.L": [0.0, 0.0, np.radians(130.0)], "upperarm01.R": [0.0, 0.0, np.radians(-130.0)],
                  "upperleg01.L": [np.radians(-80.0), 0.0, 0.0], "upperleg01.R": [np.radians(50.0), 0.0, 0.0]})
    neutral = dict(gender=0.5, age=0.5, muscle=0.5, weight=0.5, height=0.5, proportions=0.5,
                   ethnic=dict(african=1 / 3, asian=1 / 3, caucasian=1 / 3), details={})
    V, Q, _ = load_model(str(makehuman_body.parents[1])).posed_body(neutral, {"source": "bones", "turns": turns})
    R = random_rotation(3)
    samples = surface_samples(V @ R.T, triangulate_quads(Q), LIKENESS_POINTS)
    model = load_orientation_model()
    up_error = lambda m: np.degrees(np.arccos(np.clip(axes_of_samples(m, samples).up @ R[:, 1], -1, 1)))  # noqa: E731
    assert model.locator is not None and up_error(model) < 12.0
    assert up_error(replace(model, locator=None, pelvis=None)) > 15.0


@pytest.mark.slow
def test_separate_pieces_follow_the_largest_one(body):
    from meshes import cube

    c, t = cube(8, quads=False)
    on_a_box = TriMesh(np.vstack([body.vertices, c * [6.0, 0.5, 3.0] + [0.0, -8.7, 0.0]]),
                       np.vstack([body.faces, t + len(body.vertices)]))
    assert np.array_equal(largest_piece(on_a_box), body.faces)
    alone, with_box = resolve_axes(body), resolve_axes(on_a_box)
    assert np.allclose(alone.rotation, with_box.rotation) and alone.agreement == with_box.agreement


@pytest.mark.slow
@pytest.mark.parametrize("shape", ["cube", "sphere"])
def test_shapes_far_from_any_body_are_below_the_threshold(shape):
    """(The likeness does not reach every non-body: a torus, a chair or a quadruped lies as near the training
    bodies as the validation split's most unusual poses; docs/network.md#body-likeness has the table.)"""
    assert resolve_axes(validate(*NON_BODIES[shape]())).body_likeness < LIKENESS_THRESHOLD


def test_given_axes_win(body):
    R = random_rotation(3)
    turned = TriMesh(body.vertices @ R.T, body.faces)
    up, forward = R[:, 1], R[:, 2]  # the turned body's own up and facing directions
    given = resolve_axes(turned, up=up, forward=forward)
    assert given.source == "given" and np.allclose(given.rotation, canonical_rotation(up, forward))
    assert given.body_likeness > LIKENESS_THRESHOLD
    half = resolve_axes(turned, up=up)
    assert half.source == "given up, estimated forward" and np.allclose(half.rotation[1], up)
    assert rotation_angles_deg(half.rotation, R.T) < 15.0
    other = resolve_axes(turned, forward=forward)
    assert other.source == "given forward, estimated up"
    assert np.degrees(np.arccos(np.clip(other.rotation[2] @ forward, -1, 1))) < 15.0
    # the vote's agreement is the shape's, whatever axes the request declares
    assert given.agreement == half.agreement == other.agreement == resolve_axes(turned).agreement


@pytest.mark.slow
def test_auto_uses_curvature_on_a_non_body_and_says_so(body):
    from core.pipeline import FieldRequest, compute_field

    mesh = validate(*NON_BODIES["sphere"]())
    auto = compute_field(mesh, FieldRequest("auto"))
    assert auto.provenance["method"] == "curvature" and auto.provenance["requested"] == "auto"
    assert "body likeness" in auto.provenance["fallback"] and auto.provenance["axes"]["body_likeness"] < LIKENESS_THRESHOLD
    forced = compute_field(mesh, FieldRequest("learned"))
    assert forced.provenance["method"] == "learned" and "fallback" not in forced.provenance
    on_body = compute_field(body, FieldRequest("auto"))
    assert on_body.provenance["method"] == "learned" and on_body.provenance["axes"]["source"] == "estimated"
    assert on_body.to_json()["provenance"]["axes"]["up"] == pytest.approx([0, 1, 0], abs=0.2)


def _axes(likeness: float, agreement: float) -> Axes:
    return Axes(np.eye(3), "estimated", likeness, 0.1, agreement)


def test_auto_falls_back_where_the_mesh_is_unlike_a_body_or_no_two_votes_agree():
    from core.pipeline import _unknown_to_networks

    assert _unknown_to_networks(_axes(0.5, 1.0)) is None
    assert _unknown_to_networks(_axes(0.5, MIN_AGREEMENT)) is None  # two of four agree: the network is used
    far = _unknown_to_networks(_axes(LIKENESS_THRESHOLD / 2, 1.0))
    assert far is not None and "body likeness" in far
    torn = _unknown_to_networks(_axes(0.5, 0.25))
    assert torn is not None and "no two of their four votes agree" in torn and "method=learned" in torn
