"""core.fields.frame_field: JSON round trip, symmetric metrics."""
import json

import numpy as np
import pytest
from meshes import torus

from core.fields.frame_field import SCHEMA, FrameField, compare, load_json, save_json
from core.mesh import MeshError, face_frames


@pytest.fixture
def field():
    V, F = torus(24, 12)
    fr = face_frames(V, F)
    rng = np.random.default_rng(1)
    return FrameField(fr, rng.normal(size=(len(F), 2)), rng.normal(size=(len(F), 2)))


def test_json_round_trip(field, tmp_path):
    path = tmp_path / "f.json"
    save_json(field, path)
    obj = json.loads(path.read_text())
    assert obj["schema"] == SCHEMA and obj["num_faces"] == field.num_faces
    assert np.asarray(obj["u"]).shape == (field.num_faces, 3)
    back = load_json(path, field.frames)
    assert np.allclose(back.local_u, field.local_u, atol=1e-8)
    assert np.allclose(back.v, field.v, atol=1e-8)


def test_json_face_count_mismatch_is_named(field):
    obj = field.to_json()
    obj["u"], obj["v"], obj["num_faces"] = obj["u"][:-1], obj["v"][:-1], field.num_faces - 1
    with pytest.raises(MeshError) as err:
        FrameField.from_json(obj, field.frames)
    assert err.value.code == "field_mismatch"


@pytest.mark.parametrize("record", [{"vertex": 10**9, "index": 1}, {"vertex": 2**70, "index": 1}, {"vertex": -5, "index": 1},
                                    {"vertex": 0, "index": float("nan")}, {"vertex": 0, "index": True}, {"index": 1}])
def test_a_singularity_record_outside_the_mesh_or_not_finite_is_refused(field, record):
    obj = field.to_json()
    obj["singularities"] = [record]
    with pytest.raises(MeshError, match="'singularities'") as err:
        FrameField.from_json(obj, field.frames, num_vertices=24 * 12)
    assert err.value.code == "invalid_field"
    obj["singularities"] = [{"vertex": 24 * 12 - 1, "index": -0.25}]
    assert FrameField.from_json(obj, field.frames, num_vertices=24 * 12).singularities == obj["singularities"]


def test_a_folder_is_not_a_field_file(field, tmp_path):
    with pytest.raises(MeshError, match="is a folder") as err:
        load_json(tmp_path, field.frames)
    assert err.value.code == "not_found"


def test_world_vectors_are_tangent(field):
    assert np.allclose((field.u * field.frames.n).sum(1), 0, atol=1e-12)


def test_metrics_zero_for_identical_and_invariant_under_symmetry(field):
    u, v = field.u, field.v
    m = compare(u, v, u, v)
    assert m["mean_angle_deg"] < 1e-5 and m["mean_rel_size"] < 1e-12 and m["pct_below_4_35"] == 100.0
    rng = np.random.default_rng(2)
    su = rng.choice([-1.0, 1.0], size=(len(u), 1))
    sv = rng.choice([-1.0, 1.0], size=(len(u), 1))
    pu, pv = field.frames.to_world(rng.normal(size=(len(u), 2))), field.frames.to_world(rng.normal(size=(len(u), 2)))
    base = compare(pu, pv, u, v)
    for a, b in [(pv, pu), (-pu, pv), (su * pv, sv * pu)]:
        assert compare(a, b, u, v) == pytest.approx(base)


def test_metrics_known_values():
    gu = np.array([[1.0, 0, 0]] * 4)
    gv = np.array([[0, 2.0, 0]] * 4)
    rot = np.radians(10.0)
    u = np.array([[np.cos(rot), np.sin(rot), 0]] * 4) * 1.5
    v = np.array([[-np.sin(rot), np.cos(rot), 0]] * 4) * 2.0
    m = compare(u, v, gu, gv)
    assert m["mean_angle_deg"] == pytest.approx(10.0)
    assert m["pct_below_10_97"] == 100.0 and m["pct_below_4_35"] == 0.0
    assert m["mean_rel_size"] == pytest.approx(0.25)  # (0.5/1 + 0/2) / 2
    assert m["mean_abs_size"] == pytest.approx(0.25)
