"""Small meshes generated in code for the tests, and (from training.expert_body) the MakeHuman body."""
from __future__ import annotations

import numpy as np

from training.expert_body import BASE_OBJ, MAKEHUMAN, body_q, body_quads, body_triangles

__all__ = ["BASE_OBJ", "MAKEHUMAN", "body_q", "body_quads", "body_triangles", "cube", "grid", "l_prism", "mirror_blob", "sphere", "torus"]


def l_prism():
    """An L-shaped outline extruded by 0.5 as a CAD exporter writes it: 20 triangles, its caps cut into four each.
    Returns (V (12, 3), F (20, 3))."""
    import trimesh

    outline = np.array([(0, 0), (2, 0), (2, 0.7), (0.7, 0.7), (0.7, 2), (0, 2)], float)
    cap = np.array([(0, 1, 2), (0, 2, 3), (0, 3, 5), (3, 4, 5)])
    prism = trimesh.creation.extrude_triangulation(outline, cap, 0.5)
    return np.asarray(prism.vertices), np.asarray(prism.faces)


def torus(n_major: int = 48, n_minor: int = 24, R: float = 2.0, r: float = 0.7, quads: bool = False):
    """Torus around z; grid quads (or their triangles) aligned with the principal directions."""
    i, j = np.meshgrid(np.arange(n_major), np.arange(n_minor), indexing="ij")
    phi, theta = 2 * np.pi * i / n_major, 2 * np.pi * j / n_minor
    V = np.stack([(R + r * np.cos(theta)) * np.cos(phi), (R + r * np.cos(theta)) * np.sin(phi), r * np.sin(theta)], -1).reshape(-1, 3)
    idx = lambda a, b: (a % n_major) * n_minor + (b % n_minor)
    Q = np.stack([idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)], -1).reshape(-1, 4)
    return (V, Q) if quads else (V, np.concatenate([Q[:, [0, 1, 2]], Q[:, [0, 2, 3]]]))


def grid(nx: int = 10, ny: int = 8, shear: float = 0.0, quads: bool = True):
    """Planar (optionally sheared) grid in z = 0 with boundary."""
    i, j = np.meshgrid(np.arange(nx + 1), np.arange(ny + 1), indexing="ij")
    V = np.stack([i + shear * j, j * 1.0, np.zeros_like(i, dtype=float)], -1).reshape(-1, 3).astype(float)
    idx = lambda a, b: a * (ny + 1) + b
    a, b = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    Q = np.stack([idx(a, b), idx(a + 1, b), idx(a + 1, b + 1), idx(a, b + 1)], -1).reshape(-1, 4)
    return (V, Q) if quads else (V, np.concatenate([Q[:, [0, 1, 2]], Q[:, [0, 2, 3]]]))


def cube(n: int = 8, quads: bool = True):
    """Unit cube surface, n×n quads per side, closed, 8 valence-3 corners."""
    V, Q = _cube_grid(n)
    return (V, Q) if quads else (V, np.concatenate([Q[:, [0, 1, 2]], Q[:, [0, 2, 3]]]))


def _cube_grid(n: int):
    verts: dict[tuple, int] = {}
    quads = []
    def vid(p):
        key = tuple(np.round(p * 2 * n).astype(int))
        if key not in verts:
            verts[key] = len(verts)
        return verts[key]
    for axis in range(3):
        for side in (0, 1):
            a1, a2 = [k for k in range(3) if k != axis]
            for i in range(n):
                for j in range(n):
                    corners = []
                    for di, dj in ((0, 0), (1, 0), (1, 1), (0, 1)):
                        p = np.zeros(3)
                        p[axis] = side
                        p[a1], p[a2] = (i + di) / n, (j + dj) / n
                        corners.append(vid(p))
                    if (side == 1) == (axis == 1):
                        corners = corners[::-1]
                    quads.append(corners)
    V = np.zeros((len(verts), 3))
    for key, k in verts.items():
        V[k] = np.asarray(key) / (2 * n)
    V -= 0.5
    Q = np.asarray(quads)
    # orient outward: flip if the first quad's normal points inward
    c = V[Q].mean(1)
    nrm = np.cross(V[Q[:, 1]] - V[Q[:, 0]], V[Q[:, 2]] - V[Q[:, 0]])
    flip = (nrm * c).sum(1) < 0
    Q[flip] = Q[flip][:, ::-1]
    return V, Q


def sphere(subdivisions: int = 3):
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=subdivisions)
    return np.asarray(s.vertices, float), np.asarray(s.faces, np.int64)


def mirror_blob(subdivisions: int = 4, lopsided: float = 0.0, remesh_faces: int | None = 4000):
    """A closed egg with a nose (at +z, high on +y) whose only mirror plane is x = 0, remeshed so that its
    triangles are not themselves symmetric; ``lopsided`` > 0 adds a bump on the +x side only."""
    from core.mesh.remesh import isotropic_remesh

    V, F = sphere(subdivisions)
    V = V * np.array([1.0, 1.6, 0.8])
    V[:, 2] += 0.5 * np.exp(-((V[:, 0] / 0.35) ** 2 + ((V[:, 1] - 0.6) / 0.4) ** 2)) * (V[:, 2] > 0)
    if lopsided:
        V[:, 0] += lopsided * np.exp(-(((V[:, 0] - 1.0) / 0.4) ** 2 + (V[:, 1] / 0.5) ** 2))
    if remesh_faces:
        V, F = isotropic_remesh(V, F, remesh_faces)
    return np.asarray(V, float), np.asarray(F, np.int64)
