"""MakeHuman body model (training/makehuman.py): shape blending, skeleton, skinning, poses."""
from __future__ import annotations

import numpy as np
import pytest
from meshes import MAKEHUMAN, body_quads
from scipy.spatial import cKDTree

from core.mesh.quadmesh import quad_edges
from core.mesh.subdivide import catmull_clark
from training.dataset import plan, sample_pose, sample_shape
from training.makehuman import AGE_KNOTS, knot_weights, load_model

pytestmark = pytest.mark.usefixtures("makehuman_body")

NEUTRAL = dict(gender=0.5, age=0.5, muscle=0.5, weight=0.5, height=0.5, proportions=0.5,
               ethnic=dict(african=1 / 3, asian=1 / 3, caucasian=1 / 3), details={})


@pytest.fixture(scope="module")
def model():
    return load_model(str(MAKEHUMAN))


def _edge_ratios(posed, rest, quads):
    """Q edge lengths (one Catmull-Clark step) posed over rest."""
    PV, QF = catmull_clark(posed, quads, 1)
    RV, _ = catmull_clark(rest, quads, 1)
    e, _ = quad_edges(QF)
    return np.linalg.norm(PV[e[:, 0]] - PV[e[:, 1]], axis=1) / np.linalg.norm(RV[e[:, 0]] - RV[e[:, 1]], axis=1)


def test_knot_weights_interpolate_neighbouring_categories():
    assert knot_weights(0.5, AGE_KNOTS) == {"young": 1.0}
    w = knot_weights(0.75, AGE_KNOTS)
    assert set(w) == {"young", "old"} and abs(w["young"] - 0.5) < 1e-12 and abs(sum(w.values()) - 1) < 1e-12


def test_body_group_matches_base_obj_and_macro_weights_sum_to_one(model):
    V, Q = body_quads()
    assert len(model.body_index) == len(V) == 13380 and np.array_equal(model.body_quads, Q)
    tw = model.target_weights(dict(NEUTRAL, gender=0.3, age=0.8, muscle=0.2, weight=0.9))
    assert abs(sum(w for t, w in tw.items() if "universal-" in t) - 1.0) < 1e-9
    assert abs(sum(w for t, w in tw.items() if t.split("/")[-1].split("-")[0] in ("african", "asian", "caucasian")) - 1.0) < 1e-9


def test_shape_sliders_change_the_body(model):
    small = model.shaped_vertices(dict(NEUTRAL, height=0.0))[model.body_index]
    tall = model.shaped_vertices(dict(NEUTRAL, height=1.0))[model.body_index]
    assert np.ptp(tall[:, 1]) > 1.05 * np.ptp(small[:, 1])
    heavy = model.shaped_vertices(dict(NEUTRAL, weight=1.0))[model.body_index]
    thin = model.shaped_vertices(dict(NEUTRAL, weight=0.0))[model.body_index]
    assert _volume(heavy, model.body_quads) > 1.2 * _volume(thin, model.body_quads)
    woman = dict(NEUTRAL, gender=0.0)
    big = model.shaped_vertices(dict(woman, breast_size=1.0))[model.body_index]
    flat = model.shaped_vertices(dict(woman, breast_size=0.0))[model.body_index]
    chest = lambda V: V[(V[:, 1] > 2) & (V[:, 1] < 6), 2].max()  # frontmost point of the torso
    assert chest(big) > chest(flat) + 0.3


def _volume(V, quads):
    from core.mesh.quadmesh import triangulate_quads

    t = V[triangulate_quads(quads)]
    return abs(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum()) / 6


def test_skeleton_follows_the_shaped_mesh(model):
    tall = model.skeleton(model.shaped_vertices(dict(NEUTRAL, height=1.0)))
    small = model.skeleton(model.shaped_vertices(dict(NEUTRAL, height=0.0)))
    i = tall.index()
    leg = lambda s: np.linalg.norm(s.heads[i["lowerleg01.L"]] - s.heads[i["foot.L"]])
    assert leg(tall) > 1.05 * leg(small)
    frames = tall.frames
    assert np.allclose(np.einsum("bij,bik->bjk", frames, frames), np.eye(3), atol=1e-9)


def test_rest_pose_is_the_shaped_body(model):
    posed, quads, rest = model.posed_body(NEUTRAL, {"source": "rest"})
    assert np.abs(posed - rest).max() < 1e-9


def test_the_pelvis_is_between_the_hips_and_moves_with_the_pose(model):
    posed, _, pelvis = model.posed_body_and_pelvis(NEUTRAL, {"source": "rest"})
    low, high = posed.min(axis=0), posed.max(axis=0)
    assert abs(pelvis[0]) < 1e-6  # on the mirror plane of the symmetric body
    assert 0.4 < (pelvis[1] - low[1]) / (high[1] - low[1]) < 0.6  # at hip height
    assert low[2] < pelvis[2] < high[2]
    turned = {"source": "bones", "turns": {"root": [0.0, 0.0, np.pi / 2]}}  # the whole body on its side
    posed_t, _, pelvis_t = model.posed_body_and_pelvis(NEUTRAL, turned)
    # the root stays and its child bones turn about their heads: the pelvis keeps its place among the vertices
    nearest = np.argsort(np.linalg.norm(posed - pelvis, axis=1))[:50]
    assert np.abs(np.linalg.norm(posed_t[nearest] - pelvis_t, axis=1) - np.linalg.norm(posed[nearest] - pelvis, axis=1)).max() < 1e-6


def test_tpose_raises_the_arms_to_shoulder_height(model):
    posed, _, rest = model.posed_body(NEUTRAL, {"source": "bvh", "file": "poses/tpose.bvh", "frame": 0})
    skel = model.skeleton(model.shaped_vertices(NEUTRAL))
    wrist = skel.heads[skel.index()["wrist.L"]]
    hand = np.linalg.norm(rest - wrist, axis=1) < 0.3
    shoulder_y = skel.heads[skel.index()["upperarm01.L"]][1]
    assert abs(posed[hand, 1].mean() - shoulder_y) < 0.6 < abs(rest[hand, 1].mean() - shoulder_y)


def test_mirrored_pose_unit_is_the_mirror_image(model):
    """On the symmetric neutral body, unit@mirror poses the body as the x-mirror of unit."""
    _, _, rest = model.posed_body(NEUTRAL, {"source": "rest"})
    mirror = cKDTree(rest).query(rest * [-1, 1, 1])[1]
    unit = "UpperArmForwardLeft"
    left, _, _ = model.posed_body(NEUTRAL, {"source": "units", "blend": {unit: 0.8}})
    right, _, _ = model.posed_body(NEUTRAL, {"source": "units", "blend": {unit + "@mirror": 0.8}})
    assert np.abs(left - rest).max() > 1.0  # the unit really moves the arm
    assert np.abs(right[mirror] * [-1, 1, 1] - left).max() < 0.05


@pytest.mark.slow
@pytest.mark.parametrize("index", range(0, 60, 6))
def test_training_poses_keep_edge_lengths_plausible(model, index):
    """Posing (LBS) stretches or squeezes Q edges only within plausible bounds.

    Linear blend skinning squeezes a few edges in creases (finger and toe joints, armpits,
    groin) as skin folds there; at least 99.7 % of the edges stay within 0.5-2 of their rest
    length and none collapses or stretches beyond 0.02-50.
    """
    spec = plan(60, 0, 0, seed=0)[index]
    _, pose = sample_pose(model, spec)
    posed, quads, rest = model.posed_body(sample_shape(model, spec), pose)
    r = _edge_ratios(posed, rest, quads)
    assert 0.02 < r.min() and r.max() < 50
    assert np.mean((r > 0.5) & (r < 2.0)) > 0.997
    assert np.abs(posed - rest).max() > 0.5 or pose["source"] == "bvh"  # something moved
