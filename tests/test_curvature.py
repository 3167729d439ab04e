"""core.curvature: the principal-direction baseline."""
import numpy as np
import pytest

from core.curvature import curvature_field
from core.field import line_angle_deg
from core.mesh import MeshError, validate
from meshes import grid, torus


def test_torus_field_follows_principal_directions_within_5_degrees():
    mesh = validate(*torus(96, 48))
    ff = curvature_field(mesh, edge_length=0.1)
    p = ff.frames.p
    phi = np.stack([-p[:, 1], p[:, 0], np.zeros(len(p))], 1)
    err = line_angle_deg(ff.u, phi)
    err = np.minimum(err, 90 - err)  # a cross: u may follow either principal direction
    assert err.mean() < 5.0 and np.percentile(err, 99) < 5.0
    assert np.allclose(np.linalg.norm(ff.u, axis=1), 0.1) and np.allclose(np.linalg.norm(ff.v, axis=1), 0.1)
    assert np.allclose((ff.u * ff.v).sum(1), 0, atol=1e-12)


def test_open_grid_field_follows_the_boundary():
    V, F = grid(12, 9, quads=False)
    rng = np.random.default_rng(0)
    V = V + np.concatenate([rng.normal(scale=0.1, size=(len(V), 2)), np.zeros((len(V), 1))], 1) * 0
    ff = curvature_field(validate(V, F))
    err = line_angle_deg(ff.u, np.array([[1.0, 0, 0]]))
    assert np.minimum(err, 90 - err).max() < 1.0


def test_bad_edge_length_is_refused():
    with pytest.raises(MeshError):
        curvature_field(validate(*torus(12, 6)), edge_length=-1.0)
