"""The cone head's neighbourhood inputs: shapes, invariance under a rigid turn, and what the blocks measure."""
import numpy as np
import pytest
from meshes import cube

from core.learned.cone_context import BLOCKS, cone_inputs, face_neighbours, principal_projection
from core.mesh.trimesh import face_frames


def _frames(V, F):
    fr = face_frames(V, F)
    return fr.p, fr.x, fr.y


def test_face_neighbours_of_a_closed_mesh_are_three_per_face():
    V, F = cube(6, quads=False)
    A = face_neighbours(F)
    assert (A != A.T).nnz == 0 and A.diagonal().sum() == 0
    np.testing.assert_array_equal(np.asarray(A.sum(axis=1)).ravel(), 3)


def test_inputs_keep_the_features_and_add_five_blocks():
    V, F = cube(6, quads=False)
    rng = np.random.default_rng(0)
    features = rng.normal(size=(len(F), 10))
    mean, projection = principal_projection(features, 4)
    out = cone_inputs(features, *_frames(V, F), F, mean, projection)
    assert out.shape == (len(F), 10 + BLOCKS * 4) and out.dtype == np.float32
    np.testing.assert_allclose(out[:, :10], features, rtol=1e-6, atol=1e-6)


def test_inputs_do_not_change_when_the_mesh_is_turned():
    V, F = cube(6, quads=False)
    rng = np.random.default_rng(1)
    features = rng.normal(size=(len(F), 6))
    R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    mean, projection = np.zeros(6), np.eye(6)
    a = cone_inputs(features, *_frames(V, F), F, mean, projection)
    b = cone_inputs(features, *_frames(V @ R.T + 5.0, F), F, mean, projection)
    np.testing.assert_allclose(a, b, atol=1e-5)


def test_gradients_point_where_a_feature_grows():
    V, F = cube(16, quads=False)
    p, x, y = _frames(V, F)
    direction = np.array([0.3, 1.0, -0.2]) / np.linalg.norm([0.3, 1.0, -0.2])
    features = (p @ direction)[:, None]  # one feature, growing along `direction`
    out = cone_inputs(features, p, x, y, F, np.zeros(1), np.eye(1))
    r1, gx, gy = out[:, 1], out[:, 4], out[:, 5]
    along_x, along_y = x @ direction, y @ direction
    # faces whose three rings stay on their side of the cube (the fold at an edge bends the offsets)
    inside = np.sort(np.abs(p), axis=1)[:, 1] < 0.5 - 3.5 / 16
    strong = inside & (np.abs(along_x) > 0.3)
    assert strong.sum() > 20 and (np.sign(gx[strong]) == np.sign(along_x[strong])).all()
    strong = inside & (np.abs(along_y) > 0.3)
    assert strong.sum() > 20 and (np.sign(gy[strong]) == np.sign(along_y[strong])).all()
    constant = cone_inputs(np.ones((len(F), 1)), p, x, y, F, np.zeros(1), np.eye(1))
    np.testing.assert_allclose(constant[:, 1:4], 1.0, atol=1e-6)  # ring means of a constant: the constant
    assert np.abs(r1 - features[:, 0]).max() < 0.2


def test_a_projection_needs_as_many_rows_as_components():
    with pytest.raises(ValueError, match="at least 8 feature rows, got 5"):
        principal_projection(np.ones((5, 10)), 8)
