"""core.fields.smoothing: neighbour averaging of per-face frames under the frame's symmetries."""
import numpy as np
from meshes import grid, torus

from core.fields.frame_field import line_angle_deg, matched_errors
from core.fields.smoothing import smooth_frames
from core.mesh import face_frames


def _scrambled(u, v, rng):
    """The same frames written with random symmetries: u/v swapped, either one negated."""
    swap = rng.random(len(u)) < 0.5
    su, sv = np.where(swap[:, None], v, u), np.where(swap[:, None], u, v)
    return su * rng.choice([-1.0, 1.0], (len(u), 1)), sv * rng.choice([-1.0, 1.0], (len(u), 1))


def test_a_constant_frame_field_is_kept_whatever_symmetric_form_each_face_uses():
    V, F = grid(12, 10, quads=False)
    u = np.tile([0.3, 0.1, 0.0], (len(F), 1))
    v = np.tile([-0.05, 0.2, 0.0], (len(F), 1))  # not orthogonal, not unit: direction and size
    su, sv = _scrambled(u, v, np.random.default_rng(0))
    out_u, out_v = smooth_frames(V, F, su, sv, passes=3, weight=0.5)
    err = matched_errors(out_u, out_v, u, v)
    assert err["angle_deg"].max() < 1e-5 and err["rel_size"].max() < 1e-9  # (arccos resolves ~1e-6°)


def test_smoothing_removes_per_face_noise():
    V, F = grid(20, 20, quads=False)
    rng = np.random.default_rng(1)
    u = np.tile([1.0, 0.0, 0.0], (len(F), 1))
    v = np.tile([0.0, 1.0, 0.0], (len(F), 1))
    noise = np.radians(8.0) * rng.standard_normal(len(F))
    c, s = np.cos(noise)[:, None], np.sin(noise)[:, None]
    nu, nv = _scrambled(u * c + v * s, -u * s + v * c, rng)
    before = matched_errors(nu, nv, u, v)["angle_deg"].mean()
    after = matched_errors(*smooth_frames(V, F, nu, nv, passes=2, weight=0.5), u, v)["angle_deg"].mean()
    assert after < 0.6 * before


def test_frames_are_carried_across_edges_on_a_curved_surface():
    # on a torus, the direction around the tube's axis is parallel: smoothing keeps it tangent and in place
    V, F = torus(64, 32)
    fr = face_frames(V, F)
    around = np.stack([-fr.p[:, 1], fr.p[:, 0], np.zeros(len(F))], 1)
    around -= (around * fr.n).sum(1, keepdims=True) * fr.n
    around /= np.linalg.norm(around, axis=1, keepdims=True)
    across = np.cross(fr.n, around)
    u, v = smooth_frames(V, F, 0.1 * around, 0.1 * across, passes=2, weight=0.5)
    assert np.abs((u * fr.n).sum(1)).max() < 1e-9  # stays in each face's plane
    assert line_angle_deg(u, around).max() < 0.5


def test_smoothing_turns_with_the_mesh_even_where_a_frame_is_degenerate():
    # a face whose u and v (nearly) share a line makes the u/v ordering a tie; both orderings are
    # blended by how well they match, so the result is continuous and turns exactly with the mesh
    V, F = torus(32, 16)
    rng = np.random.default_rng(3)
    u, v = rng.standard_normal((len(F), 3)), rng.standard_normal((len(F), 3))
    v[::7] = -u[::7] + 1e-9 * rng.standard_normal((len(F[::7]), 3))
    n = face_frames(V, F).n
    u -= (u * n).sum(1, keepdims=True) * n
    v -= (v * n).sum(1, keepdims=True) * n
    R = np.linalg.qr(rng.standard_normal((3, 3)))[0]
    a_u, a_v = smooth_frames(V, F, u, v, passes=2, weight=0.5)
    b_u, b_v = smooth_frames(V @ R.T, F, u @ R.T, v @ R.T, passes=2, weight=0.5)
    assert np.allclose(b_u, a_u @ R.T, atol=1e-9) and np.allclose(b_v, a_v @ R.T, atol=1e-9)
