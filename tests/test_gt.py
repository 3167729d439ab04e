"""core.fields.gt: the paper §3.1 ground truth, checked against an independent per-face computation."""
import numpy as np
from meshes import torus
from scipy.spatial import Delaunay

from core.fields.frame_field import matched_errors
from core.fields.gt import gt_field
from core.mesh import validate
from core.mesh.quadmesh import triangulate_quads
from core.mesh.remesh import isotropic_remesh
from core.mesh.subdivide import catmull_clark


def _distorted_grid(nx=6, ny=5):
    """Planar grid of non-parallelogram quads (bilinear distortion), so all four distances matter."""
    i, j = np.meshgrid(np.arange(nx + 1), np.arange(ny + 1), indexing="ij")
    x = i + 0.35 * j + 0.08 * i * j
    y = j + 0.05 * i * i
    V = np.stack([x, y, np.zeros_like(x)], -1).reshape(-1, 3).astype(float)
    idx = lambda a, b: a * (ny + 1) + b
    a, b = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    Q = np.stack([idx(a, b), idx(a + 1, b), idx(a + 1, b + 1), idx(a, b + 1)], -1).reshape(-1, 4)
    return V, Q


def _line_distance_2d(p, a, b):
    d = b - a
    return abs(d[0] * (p[1] - a[1]) - d[1] * (p[0] - a[0])) / np.hypot(*d)


def _direct_frame(p, quad):
    """§3.1 written out for one point inside one planar quad, in plain Python."""
    q0, q1, q2, q3 = (np.asarray(c[:2]) for c in quad)
    e1, e2, e3, e4 = q1 - q0, q2 - q1, q2 - q3, q3 - q0
    d1, d2 = _line_distance_2d(p, q0, q1), _line_distance_2d(p, q1, q2)
    d3, d4 = _line_distance_2d(p, q3, q2), _line_distance_2d(p, q0, q3)
    u = d3 / (d1 + d3) * e1 + d1 / (d1 + d3) * e3
    v = d4 / (d2 + d4) * e2 + d2 / (d2 + d4) * e4
    return u, v


def _inside(p, quad):
    def cross(a, b):
        return a[0] * b[1] - a[1] * b[0]

    return all(cross(quad[(k + 1) % 4][:2] - quad[k][:2], p - quad[k][:2]) >= -1e-12 for k in range(4))


def test_split_quads_follow_the_formula_exactly():
    V, Q = _distorted_grid()
    T = triangulate_quads(Q)
    ff = gt_field(V, T, V, Q)
    for f, tri in enumerate(T):
        p = V[tri].mean(0)[:2]
        u, v = _direct_frame(p, V[Q[f // 2]])
        assert np.allclose(ff.u[f, :2], u, atol=1e-12) and np.allclose(ff.v[f, :2], v, atol=1e-12)


def test_retriangulated_grid_matches_the_formula_at_every_barycenter():
    V, Q = _distorted_grid()
    rng = np.random.default_rng(3)
    inner = V[:, :2].min(0) + rng.random((400, 2)) * (V[:, :2].max(0) - V[:, :2].min(0))
    pts = np.concatenate([V[:, :2], inner])
    tri = Delaunay(pts).simplices
    P3 = np.concatenate([pts, np.zeros((len(pts), 1))], 1)
    bary = P3[tri].mean(1)
    quads_of = [next((k for k, q in enumerate(Q) if _inside(b[:2], V[q])), None) for b in bary]
    keep = np.array([k is not None for k in quads_of])
    ff = gt_field(P3, tri[keep], V, Q)
    for f, k in enumerate(np.array(quads_of, dtype=object)[keep]):
        u, v = _direct_frame(bary[keep][f][:2], V[Q[k]])
        assert np.allclose(ff.u[f, :2], u, atol=1e-9) and np.allclose(ff.v[f, :2], v, atol=1e-9)


def test_remeshed_torus_stays_within_one_degree_of_the_grid_directions():
    V, Q = torus(48, 24, quads=True)
    Vq, Qq = catmull_clark(V, Q, steps=1)
    V2, Q2 = catmull_clark(Vq, Qq, steps=1)
    Vt, Ft = isotropic_remesh(V2, triangulate_quads(Q2), 12000)
    mesh = validate(Vt, Ft)
    ff = gt_field(mesh.vertices, mesh.faces, Vq, Qq)
    p, n = ff.frames.p, ff.frames.n
    phi = np.stack([-p[:, 1], p[:, 0], np.zeros(len(p))], 1)
    phi -= (phi * n).sum(1, keepdims=True) * n
    phi /= np.linalg.norm(phi, axis=1, keepdims=True)
    # the expert mesh's edge lengths: 2π(R + r cosθ)/96 along φ and 2π r/48 along θ
    rho = np.hypot(p[:, 0], p[:, 1])
    expected_u = phi * (2 * np.pi * rho / 96)[:, None]
    expected_v = np.cross(n, phi) * (2 * np.pi * 0.7 / 48)
    err = matched_errors(ff.u, ff.v, expected_u, expected_v)
    assert err["angle_deg"].mean() < 1.0
    assert np.median(err["rel_size"]) < 0.03
    assert np.allclose((ff.u * n).sum(1), 0, atol=1e-9)
