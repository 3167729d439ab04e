"""Inference: checkpoint loading, resampling, transfer to the input's faces, CLI, shipped model."""
import json
from pathlib import Path

import numpy as np
import pytest
import torch
from meshes import grid, sphere, torus

from core.fields.smoothing import smooth_frames
from core.learned.config import named_config
from core.learned.infer import (
    DEFAULT_CHECKPOINT,
    SMOOTHING_PASSES,
    SMOOTHING_WEIGHT,
    learned_field,
    load_checkpoint,
    predict,
    resample_for_network,
    transfer,
)
from core.learned.network import FrameFieldNet
from core.mesh import MeshError, TriMesh, face_frames, validate
from core.mesh.rotation import axis_rotation, turned_onto

torch.set_num_threads(1)


def save_random_checkpoint(path: Path, target_faces: int) -> FrameFieldNet:
    from training.train import TrainOptions, save_checkpoint

    torch.manual_seed(0)
    model = FrameFieldNet(named_config("small", target_faces=target_faces))
    save_checkpoint(path, model, {"mean_angle_deg": 1.0}, "abc", TrainOptions(data="none"), 1, 1)
    return model


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory):
    path = tmp_path_factory.mktemp("ck") / "model.pt"
    save_random_checkpoint(path, target_faces=800)
    return path


def test_load_checkpoint_returns_model_and_metadata(ckpt):
    model, meta = load_checkpoint(ckpt)
    assert not model.training
    assert meta["manifest_sha256"] == "abc" and meta["metrics"]["mean_angle_deg"] == 1.0
    assert meta["config"]["target_faces"] == 800 and meta["parameters"] > 0
    assert "state_dict" not in meta


def test_bad_checkpoints_are_clear_errors(tmp_path):
    with pytest.raises(MeshError) as e:
        load_checkpoint(tmp_path / "missing.pt")
    assert e.value.code == "checkpoint_not_found"
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(MeshError) as e:
        load_checkpoint(junk)
    assert e.value.code == "invalid_checkpoint"
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(3)}, foreign)
    with pytest.raises(MeshError) as e:
        load_checkpoint(foreign)
    assert e.value.code == "invalid_checkpoint"


def test_any_resolution_gets_a_frame_per_input_face(ckpt):
    V, F = torus(40, 20)  # 1600 faces: resampled to about 800 and transferred back
    mesh = validate(V, F)
    ff = learned_field(mesh, ckpt)
    assert ff.num_faces == mesh.num_faces
    assert np.isfinite(ff.local_u).all() and np.isfinite(ff.local_v).all()
    # world vectors lie in each input face's tangent plane
    n = mesh.frames.n
    assert np.abs((ff.u * n).sum(1)).max() < 1e-9 and np.linalg.norm(ff.u, axis=1).min() > 0


def test_near_resolution_inputs_are_used_as_they_are(ckpt):
    V, F = torus(28, 14)  # 784 faces, within the tolerance of 800
    mesh = validate(V, F)
    model, _ = load_checkpoint(ckpt)
    u, v = predict(model, mesh.vertices, mesh.faces)
    axes = {"up": (0, 1, 0), "forward": (0, 0, 1)}  # the network's own: no turn
    raw = learned_field(mesh, ckpt, smoothing_passes=0, **axes)
    assert np.allclose(raw.u, u) and np.allclose(raw.v, v)
    ff = learned_field(mesh, ckpt, **axes)  # the same predictions, smoothed on the same faces
    su, sv = smooth_frames(mesh.vertices, mesh.faces, u, v, SMOOTHING_PASSES, SMOOTHING_WEIGHT)
    assert np.allclose(ff.u, su) and np.allclose(ff.v, sv)


def test_prediction_scales_with_the_mesh(ckpt):
    model, _ = load_checkpoint(ckpt)
    V, F = sphere(2)
    V = V + np.random.default_rng(0).normal(0, 0.01, V.shape)  # no exact ties in the spiral start
    u1, v1 = predict(model, V, F)
    u2, v2 = predict(model, 10.0 * V + 3.0, F)
    assert np.allclose(u2, 10.0 * u1, rtol=1e-4, atol=1e-6) and np.allclose(v2, 10.0 * v1, rtol=1e-4, atol=1e-6)


def test_transfer_takes_the_closest_face():
    # coarse 4×4 grid of unit cells whose frame's direction encodes the cell column; a finer grid of the same square
    V, F = grid(4, 4, quads=False)
    angle = 0.2 * np.floor(face_frames(V, F).p[:, 0])
    src_u = np.stack([np.cos(angle), np.sin(angle), np.zeros_like(angle)], 1)
    src_v = np.stack([-np.sin(angle), np.cos(angle), np.zeros_like(angle)], 1)
    fine = TriMesh(grid(8, 8, quads=False)[0] * 0.5, grid(8, 8, quads=False)[1])
    ff = transfer(V, F, src_u, src_v, fine)
    assert np.allclose(np.arctan2(ff.u[:, 1], ff.u[:, 0]), 0.2 * np.floor(fine.frames.p[:, 0]))
    assert np.allclose(ff.u[:, 2], 0.0) and np.allclose(np.linalg.norm(ff.u, axis=1), 1.0)


def test_transfer_skips_a_closer_face_that_faces_the_other_way():
    # a thin slab: its top sheet (facing +z, u along x) and bottom sheet (facing -z, u along y); a
    # target sheet facing -z lies nearer the top sheet, as a fine finger's underside can lie nearer the
    # upper side of its coarse resample: it must take the bottom sheet's frame, not a projected-away one
    V, F = grid(4, 4, quads=False)
    top = V + [0.0, 0.0, 0.01]
    bottom = V - [0.0, 0.0, 0.01]
    src_V = np.concatenate([top, bottom])
    src_F = np.concatenate([F, F[:, ::-1] + len(V)])
    src_u = np.where(np.arange(len(src_F))[:, None] < len(F), [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    target = TriMesh(V * 0.999 + [0.002, 0.002, 0.005], F[:, ::-1].copy())
    assert np.all(target.frames.n[:, 2] < -0.99)
    ff = transfer(src_V, src_F, src_u, src_u, target)
    assert np.allclose(ff.u, [0.0, 1.0, 0.0])


def test_transfer_keeps_the_frame_length_on_a_tilted_target():
    # the source square lies flat, the target is the same square tilted 30° about x: a projection
    # would shorten the y-vector to cos 30°, the turn keeps its length and lays it in the target plane
    V, F = grid(4, 4, quads=False)
    tilt = axis_rotation(np.array([1.0, 0.0, 0.0]), np.radians(30.0))
    target = TriMesh(V @ tilt.T, F)
    src_v = np.tile([0.0, 1.0, 0.0], (len(F), 1))
    ff = transfer(V, F, src_v, src_v, target)
    assert np.allclose(np.linalg.norm(ff.u, axis=1), 1.0)
    assert np.allclose(ff.u, tilt @ [0.0, 1.0, 0.0])


def test_transfer_interpolates_the_size_and_keeps_a_constant_one():
    # sizes growing as exp(0.1 x) over a coarse grid: inside it, a finer grid's faces get the size
    # at their own centres (linear in log size), not the size of the coarse face they lie on
    V, F = grid(8, 8, quads=False)
    src = face_frames(V, F)
    size = np.exp(0.1 * src.p[:, 0])
    u, v = np.zeros((len(F), 3)), np.zeros((len(F), 3))
    u[:, 0], v[:, 1] = size, size
    fine_V, fine_F = grid(16, 16, quads=False)
    fine = TriMesh(fine_V * 0.5, fine_F)
    ff = transfer(V, F, u, v, fine)
    got = np.sqrt(np.linalg.norm(np.cross(ff.u, ff.v), axis=1))
    inside = np.all((fine.frames.p[:, :2] > 1.0) & (fine.frames.p[:, :2] < 7.0), axis=1)
    assert np.allclose(got[inside], np.exp(0.1 * fine.frames.p[inside, 0]), rtol=1e-9)
    assert np.allclose(ff.u[:, 1:], 0.0) and np.allclose(ff.v[:, [0, 2]], 0.0)  # directions as they were
    constant = transfer(V, F, np.tile([2.0, 0.0, 0.0], (len(F), 1)), np.tile([0.0, 3.0, 0.0], (len(F), 1)), fine)
    assert np.allclose(constant.u, [2.0, 0.0, 0.0]) and np.allclose(constant.v, [0.0, 3.0, 0.0])


def test_transfer_sizes_a_nearly_degenerate_frame_as_the_quadrangulator_reads_it():
    # one coarse face's v almost parallel to its u (the quadrangulator turns such a v square to u, keeping its
    # length): its size is |u| |v|, not the sliver |u × v|, so neither it nor its neighbours change size
    V, F = grid(8, 8, quads=False)
    u, v = np.tile([1.0, 0.0, 0.0], (len(F), 1)), np.tile([0.0, 1.0, 0.0], (len(F), 1))
    src = face_frames(V, F)
    odd = int(np.argmin(np.linalg.norm(src.p[:, :2] - [4.3, 4.6], axis=1)))
    v[odd] = [np.cos(0.01), np.sin(0.01), 0.0]
    fine_V, fine_F = grid(16, 16, quads=False)
    ff = transfer(V, F, u, v, TriMesh(fine_V * 0.5, fine_F))
    assert np.allclose(np.linalg.norm(ff.u, axis=1), 1.0) and np.allclose(np.linalg.norm(ff.v, axis=1), 1.0)


def test_turned_onto_keeps_length_and_lands_in_the_target_plane():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(50, 3))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b = rng.normal(size=(50, 3))
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    b[0] = -a[0]  # opposite normals: projected instead
    t = np.cross(a, rng.normal(size=(50, 3)))  # tangent to a
    out = turned_onto(t, a, b)
    assert np.allclose(np.einsum("ij,ij->i", out, b), 0.0, atol=1e-12)
    assert np.allclose(np.linalg.norm(out[1:], axis=1), np.linalg.norm(t[1:], axis=1))
    assert np.allclose(turned_onto(t, a, a), t)
    # the same turn for every vector of a face: angles between tangent vectors are kept
    s = np.cross(a, rng.normal(size=(50, 3)))
    cos = lambda x, y: np.einsum("ij,ij->i", x, y) / np.linalg.norm(x, axis=1) / np.linalg.norm(y, axis=1)
    assert np.allclose(cos(turned_onto(t, a, b), turned_onto(s, a, b))[1:], cos(t, s)[1:])


def test_shipped_checkpoint_loads_and_is_small():
    assert DEFAULT_CHECKPOINT.is_file(), "models/default.pt must be committed"
    assert DEFAULT_CHECKPOINT.stat().st_size <= 25 * 2**20
    ckpt = torch.load(DEFAULT_CHECKPOINT, weights_only=True)
    assert ckpt["format"] == "quadfield.checkpoint/1" and "metrics" in ckpt and ckpt["manifest_sha256"]
    model, meta = load_checkpoint()
    assert meta["path"] == str(DEFAULT_CHECKPOINT.resolve())


def test_cli_field_learned_with_the_default_checkpoint(tmp_path):
    from core.cli import main
    from core.mesh.quadmesh import write_obj

    V, F = torus(30, 15)
    write_obj(tmp_path / "t.obj", V, F)
    with pytest.raises(SystemExit) as e:
        main([ "field", str(tmp_path / "t.obj"), "-o", str(tmp_path / "f.json"), "--method", "learned"])
    assert e.value.code == 0
    obj = json.loads((tmp_path / "f.json").read_text())
    assert obj["schema"] == "quadfield.frame_field/1" and obj["num_faces"] == len(F)


def test_cli_reports_a_missing_checkpoint_in_one_line(tmp_path, capsys):
    from core.cli import main
    from core.mesh.quadmesh import write_obj

    V, F = torus(12, 6)  # method auto gives a torus the curvature field: a named checkpoint is checked all the same
    write_obj(tmp_path / "t.obj", V, F)
    with pytest.raises(SystemExit) as e:
        main(["field", str(tmp_path / "t.obj"), "-o", str(tmp_path / "f.json"), "--checkpoint", str(tmp_path / "nope.pt")])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "checkpoint_not_found" in err and "\n" not in err


def test_a_two_triangle_plane_is_resampled_to_the_network_resolution():
    """All four vertices lie on the boundary, where the remesher moves nothing: long edges are
    bisected first, so the network sees a plane of thousands of triangles, not two."""
    square = validate(np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]), np.array([[0, 1, 2], [0, 2, 3]]))
    V, F = resample_for_network(square, 8000)
    assert 4000 <= len(F) <= 16000
    assert np.allclose(V[:, 2], 0.0) and V[:, :2].min() >= -1e-9 and V[:, :2].max() <= 1 + 1e-9
    edges = np.linalg.norm(V[F] - V[np.roll(F, -1, axis=1)], axis=2)
    assert edges.max() < 4 * edges.mean()


@pytest.mark.slow
def test_up_and_forward_turn_a_mesh_to_the_networks_axes():
    """A z-up copy of a mesh with up=(0, 0, 1) gets the y-up mesh's field, turned with it; so does
    a z-up copy facing -y (Blender's axes) with forward=(0, -1, 0)."""
    from core.mesh.rotation import canonical_rotation, rotation_to_y

    V, F = torus(80, 50)  # 8000 faces: used as it is, no resampling
    # jittered: on the exact torus many spirals start at a tie between vertices, which rounding then decides
    V = V + np.random.default_rng(0).normal(scale=1e-3, size=V.shape)
    to_z = rotation_to_y([0.0, 0.0, 1.0]).T  # y -> z
    assert np.allclose(to_z @ [0.0, 1.0, 0.0], [0.0, 0.0, 1.0])
    upright = learned_field(validate(V, F), up=(0, 1, 0), forward=(0, 0, 1))  # (its smoothing turns with the mesh too)
    z_up = learned_field(validate(V @ to_z.T, F), up=(0, 0, 1), forward=to_z @ [0.0, 0.0, 1.0])
    assert np.allclose(z_up.u, upright.u @ to_z.T, atol=1e-6) and np.allclose(z_up.v, upright.v @ to_z.T, atol=1e-6)
    # Blender's convention: z-up, facing -y
    blender = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # x -> x, y -> z, z -> -y
    assert np.allclose(canonical_rotation([0, 0, 1], [0, -1, 0]) @ blender, np.eye(3))
    turned = learned_field(validate(V @ blender.T, F), up=(0, 0, 1), forward=(0, -1, 0))
    assert np.allclose(turned.u, upright.u @ blender.T, atol=1e-6)
    with pytest.raises(MeshError, match="parallel"):
        canonical_rotation([0, 0, 1], [0, 0, -3])
    for up in ([0, 1, 0], [0, -2, 0], [1, 1, 1]):
        R = rotation_to_y(up)
        assert np.allclose(R @ R.T, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)
        assert np.allclose(R @ (np.asarray(up) / np.linalg.norm(up)), [0, 1, 0])
    with pytest.raises(MeshError):
        rotation_to_y([0, 0, 0])


@pytest.mark.slow
def test_a_finer_input_gets_its_transferred_patches_evened_out():
    from core.mesh import edge_topology

    mesh = validate(*torus(160, 64))  # 20480 faces: resampled to 8000, the field transferred back
    ef = edge_topology(mesh.faces).edge_faces
    ef = ef[(ef >= 0).all(1)]

    def roughness(ff):  # mean angle between neighbouring faces' frames (matched)
        from core.fields.frame_field import matched_errors

        return matched_errors(ff.u[ef[:, 0]], ff.v[ef[:, 0]], ff.u[ef[:, 1]], ff.v[ef[:, 1]])["angle_deg"].mean()

    raw = learned_field(mesh, smoothing_passes=0)
    assert roughness(learned_field(mesh)) < 0.5 * roughness(raw)
