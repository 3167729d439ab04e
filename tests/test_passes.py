"""The networks' passes over a mesh and its mirror image: the mirror keeps the mesh outward-facing, and the
combined prediction turns with the mesh, so mirroring the input mirrors the output."""
import numpy as np
import torch
from meshes import l_prism
from scipy.spatial import cKDTree

from core.fields.frame_field import matched_errors
from core.learned.cone_head import Detection, detect_cones, load_cone_head
from core.learned.infer import load_checkpoint, predict
from core.learned.passes import MIRROR, mirrored, network_pass, network_passes
from core.mesh import TriMesh

torch.set_num_threads(1)


def lopsided_prism() -> tuple[np.ndarray, np.ndarray]:
    """An L prism remeshed finely enough for the network's spirals, with no mirror symmetry of its own."""
    from core.mesh.remesh import isotropic_remesh

    V, F = l_prism()
    return isotropic_remesh(np.asarray(V, np.float64) * [1.0, 1.3, 0.7], np.asarray(F, np.int64), 3000)


def signed_volume(V: np.ndarray, F: np.ndarray) -> float:
    return float(np.einsum("ij,ij->i", V[F[:, 0]], np.cross(V[F[:, 1]], V[F[:, 2]])).sum() / 6.0)


def test_the_mirror_image_faces_outwards_as_the_mesh_does():
    V, F = lopsided_prism()
    mV, mF = mirrored(V, F)
    assert signed_volume(V, F) > 0
    np.testing.assert_allclose(signed_volume(mV, mF), signed_volume(V, F), rtol=1e-12)
    np.testing.assert_allclose(TriMesh(mV, mF).frames.n @ MIRROR, TriMesh(V, F).frames.n, atol=1e-12)


def test_without_the_mirror_the_prediction_is_the_single_pass():
    model, _ = load_checkpoint()
    V, F = lopsided_prism()
    one = network_pass(model, None, V, F, "cpu")
    u, v = predict(model, V, F, mirror=False)
    np.testing.assert_array_equal(u, one.u)
    np.testing.assert_array_equal(v, one.v)


def test_mirroring_the_input_mirrors_the_frames():
    model, _ = load_checkpoint()
    V, F = lopsided_prism()
    u, v = predict(model, V, F)
    mu, mv = predict(model, *mirrored(V, F))
    assert matched_errors(mu @ MIRROR, mv @ MIRROR, u, v)["angle_deg"].max() < 1e-3
    single = network_pass(model, None, V, F, "cpu")
    moved = matched_errors(u, v, single.u, single.v)["angle_deg"]
    assert moved.mean() > 0.1  # the mirrored pass is an estimate of its own, not a copy of the first


def test_mirroring_the_input_mirrors_the_cone_votes():
    model, _ = load_checkpoint()
    head = load_cone_head().head
    V, F = lopsided_prism()
    passes = network_passes(model, head, V, F, "cpu")
    assert [p.head.out.shape for p in passes] == [(len(F), 6)] * 2
    loose = Detection(threshold=0.05, radius=0.006, mass=0.05)  # a prism has no expert cones: take weak votes too
    found = detect_cones([p.head for p in passes], loose)
    again = detect_cones([p.head for p in network_passes(model, head, *mirrored(V, F), "cpu")], loose)
    assert len(found) > 0 and sorted(again.index4) == sorted(found.index4)
    back = again.positions @ MIRROR
    assert cKDTree(found.positions).query(back)[0].max() < 1e-9 and cKDTree(back).query(found.positions)[0].max() < 1e-9
