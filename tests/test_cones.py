"""Cone placement: prescribed cones come out where they were put; the cone head's voting and training."""
import numpy as np
import pytest
import torch
from meshes import cube, sphere

from core.fields.cones import relocate_cones
from core.fields.frame_field import FrameField
from core.fields.singularities import field_singularities
from core.learned.cone_head import OFFSET_UNIT, Detection, HeadOutputs, detect_cones, load_cone_head
from core.learned.infer import learned_field, load_checkpoint
from core.learned.network import prepare
from core.mesh import TriMesh

torch.set_num_threads(1)


def combed_sphere(subdivisions: int = 4) -> tuple[TriMesh, FrameField]:
    """An icosphere with the field of a constant direction projected onto it: its cones sit at the two poles."""
    mesh = TriMesh(*sphere(subdivisions))
    n = mesh.frames.n
    u = np.array([1.0, 0.0, 0.0]) - n * n[:, :1]
    u = 0.05 * u / np.linalg.norm(u, axis=1, keepdims=True)
    return mesh, FrameField.from_world(mesh.frames, u, np.cross(n, u))


def cube_corner_vertices(mesh: TriMesh) -> np.ndarray:
    corners = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)]) / np.sqrt(3)
    return np.argmin(np.linalg.norm(mesh.vertices[None] - corners[:, None], axis=2), axis=1)


def cones_of(mesh: TriMesh, ff: FrameField) -> dict[int, float]:
    return {r["vertex"]: r["index"] for r in field_singularities(mesh, ff)}


@pytest.mark.parametrize("hold", [0.3, 1.0])
def test_prescribed_cones_come_out_where_they_were_put(hold):
    mesh, ff = combed_sphere()
    targets = cube_corner_vertices(mesh)
    before = cones_of(mesh, ff)
    assert not set(before) & set(targets.tolist()) and sum(before.values()) == 2.0  # all near the poles, none at a corner
    moved, move = relocate_cones(mesh, ff, targets, np.ones(8, np.int64), reach=10.0, hold=hold)
    assert cones_of(mesh, moved) == {int(t): 0.25 for t in targets}
    assert move.left == 0 and move.moved >= len(targets)
    # lengths and skew stay: only directions turn
    np.testing.assert_allclose(np.linalg.norm(moved.local_u, axis=1), np.linalg.norm(ff.local_u, axis=1))
    np.testing.assert_allclose(np.linalg.norm(moved.local_v, axis=1), np.linalg.norm(ff.local_v, axis=1))


def test_cones_already_in_place_leave_the_field_as_it_is():
    mesh, ff = combed_sphere()
    placed, _ = relocate_cones(mesh, ff, cube_corner_vertices(mesh), np.ones(8, np.int64), reach=10.0)
    cones = cones_of(mesh, placed)
    again, move = relocate_cones(mesh, placed, np.array(list(cones)), np.ones(len(cones), np.int64), reach=10.0)
    assert move.moved == 0
    np.testing.assert_allclose(again.local_u, placed.local_u, atol=1e-9)


def test_cones_out_of_reach_stay_where_they_are():
    mesh, ff = combed_sphere()
    before = cones_of(mesh, ff)
    moved, move = relocate_cones(mesh, ff, cube_corner_vertices(mesh), np.ones(8, np.int64), reach=0.05)
    assert move.moved == 0 and cones_of(mesh, moved) == before


def pointing_outputs(n: int = 40, seed: int = 0, cone=(0.002, -0.003, 0.0)) -> HeadOutputs:
    """Head outputs of ``n`` faces in the plane z = 0, each saying a +1/4 cone is near and pointing at ``cone``."""
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(n, 3)) * 0.01 * [1, 1, 0]
    out = np.full((n, 6), -10.0)
    out[:, 0] = 5.0
    out[:, 2:4] = (np.asarray(cone) - p)[:, :2] / OFFSET_UNIT
    return HeadOutputs(out, p, np.tile([1.0, 0.0, 0.0], (n, 1)), np.tile([0.0, 1.0, 0.0], (n, 1)), 1.0)


def test_votes_near_a_point_make_one_cone_there():
    found = detect_cones([pointing_outputs()], Detection(threshold=0.5, radius=0.004, mass=1.0))
    assert len(found) == 1 and found.index4.tolist() == [1]
    np.testing.assert_allclose(found.positions[0], [0.002, -0.003, 0.0], atol=1e-12)
    weak = detect_cones([pointing_outputs()], Detection(threshold=0.5, radius=0.004, mass=100.0))
    assert len(weak) == 0  # 40 votes of probability ~1 do not reach a mass of 100


def test_votes_scale_with_the_mesh_units():
    one = pointing_outputs()
    big = HeadOutputs(one.out, one.p * 100.0, one.x, one.y, 100.0)  # the same mesh in centimetres
    found = detect_cones([big], Detection(threshold=0.5, radius=0.004, mass=1.0))
    np.testing.assert_allclose(found.positions, [[0.2, -0.3, 0.0]], atol=1e-10)


def test_pooled_passes_weigh_each_vote_by_the_number_of_passes():
    one = pointing_outputs(n=3)  # 3 votes of probability 0.993
    silent = HeadOutputs(np.full((3, 6), -10.0), one.p, one.x, one.y, 1.0)  # a pass where no face votes
    detection = Detection(threshold=0.5, radius=0.004, mass=2.5)
    assert len(detect_cones([one], detection)) == 1
    assert len(detect_cones([one, one], detection)) == 1  # the same votes twice, each at half weight: the same mass
    assert len(detect_cones([one, silent], detection)) == 0  # 3 votes at half weight: 1.49
    assert len(detect_cones([one, silent], Detection(threshold=0.5, radius=0.004, mass=1.4))) == 1
    far = pointing_outputs(n=3, seed=1, cone=(0.5, 0.0, 0.0))
    pooled = detect_cones([one, far], Detection(threshold=0.5, radius=0.004, mass=1.4))
    np.testing.assert_allclose(sorted(pooled.positions[:, 0]), [0.002, 0.5], atol=1e-12)


def test_features_pass_gives_the_same_frames():
    model, _ = load_checkpoint()
    V, F = cube(10, quads=False)
    mi = prepare(V, F, model.config.spiral_length, model.config.spiral_reference)
    with torch.no_grad():
        frames, features = model.with_features(mi)
        torch.testing.assert_close(frames, model(mi))
    assert features.shape == (len(F), model.head[0].in_features + model.head[2].out_features)


def test_learned_field_says_whether_it_placed_cones():
    fine = TriMesh(*cube(32, quads=False))  # 12 288 faces: finer than the network's 8000
    off = learned_field(fine, up=[0, 1, 0], forward=[0, 0, 1], cones=False)
    assert off.provenance["cones"] == {"placed": False, "reason": "not asked for"}
    on = learned_field(fine, up=[0, 1, 0], forward=[0, 0, 1])
    cones = on.provenance["cones"]
    assert cones["placed"] is True and cones["moved"] >= 0
    assert set(cones_of(fine, on)) != set(cones_of(fine, off)) or cones["moved"] == 0
    coarse = TriMesh(*cube(12, quads=False))  # at the network's resolution: its vertices cannot hold the cones
    kept = learned_field(coarse, up=[0, 1, 0], forward=[0, 0, 1])
    assert kept.provenance["cones"]["placed"] is False and "not finer" in kept.provenance["cones"]["reason"]
    np.testing.assert_array_equal(kept.local_u, learned_field(coarse, up=[0, 1, 0], forward=[0, 0, 1], cones=False).local_u)


def write_cube_sample(path, n_tri: int, n_quad: int, size: float, seed: int):
    """A cube (triangles) with its expert: a quad cube of the same surface, 8 valence-3 corners."""
    R = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))[0] * 0.2  # small turn
    R = np.linalg.qr(np.eye(3) + R)[0]
    tv, tf = cube(n_tri, quads=False)
    qv, qf = cube(n_quad)
    np.savez(path, tri_vertices=(tv * size) @ R.T, tri_faces=tf, quad_vertices=(qv * size) @ R.T, quad_faces=qf)


def test_train_cones_writes_a_head_the_field_uses(tmp_path):
    from training.cone_head import DETECTIONS, ConeTrainOptions, train_cones

    for i, (n, size) in enumerate([(14, 1.0), (16, 1.3), (12, 0.8)]):
        (tmp_path / "train").mkdir(exist_ok=True)
        write_cube_sample(tmp_path / "train" / f"s{i}.npz", n, 6, size, i)
    (tmp_path / "val").mkdir()
    write_cube_sample(tmp_path / "val" / "v0.npz", 15, 6, 1.1, 9)
    out = tmp_path / "cones.pt"
    metrics = train_cones(ConeTrainOptions(data=(str(tmp_path / "train"),), val_data=str(tmp_path / "val"),
                                           out=str(out), steps=60, batch=256))
    for key in ("recall_2", "precision_2", "recall_4", "precision_4"):
        assert 0.0 <= metrics[key] <= 1.0
    head = load_cone_head(out)
    assert head.detection in DETECTIONS
    mesh = TriMesh(*cube(32, quads=False))
    ff = learned_field(mesh, up=[0, 1, 0], forward=[0, 0, 1], cone_checkpoint=out)
    assert ff.provenance["cones"]["placed"] is True


def test_a_mirror_averaged_field_keeps_the_networks_cones():
    from meshes import mirror_blob

    from core.pipeline import FieldRequest, QuadRequest, run

    mesh = TriMesh(*mirror_blob())
    out = run(mesh, FieldRequest("learned", up=[0, 1, 0], forward=[0, 0, 1]), QuadRequest(symmetry="auto", quality=False))
    assert out.report["symmetry"]["enforced"]
    assert out.field.provenance["cones"] == {"placed": False, "reason": "the field is mirror-averaged for a symmetric quad mesh"}


def test_the_rows_cache_is_read_only_for_the_backbone_that_wrote_it(tmp_path):
    from core.learned.infer import load_checkpoint
    from training.cone_head import training_rows

    write_cube_sample(tmp_path / "s0.npz", 14, 6, 1.0, 0)
    files, cache = [tmp_path / "s0.npz"], tmp_path / "rows.npz"
    model, _ = load_checkpoint()
    X = training_rows(model, files, np.random.default_rng(0), str(cache), components=8).inputs
    with np.load(cache) as z:
        stored = dict(z)
    np.savez(cache, **{**stored, "inputs": stored["inputs"] + 1.0})
    again = training_rows(model, files, np.random.default_rng(0), str(cache), components=8).inputs
    assert torch.equal(again, X + 1.0)  # same backbone: the cached rows
    np.savez(cache, **{**stored, "inputs": stored["inputs"] + 1.0, "backbone": np.array("another network")})
    fresh = training_rows(model, files, np.random.default_rng(0), str(cache), components=8).inputs
    assert torch.equal(fresh, X)  # another backbone: computed anew
    other = training_rows(model, files, np.random.default_rng(0), str(cache), components=4).inputs
    assert other.shape[1] == X.shape[1] - 5 * 4  # fewer components: computed anew
