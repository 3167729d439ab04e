"""Rotations: about an axis (Rodrigues), the turns that bring a mesh to the network's axes, and the
angle between and the mean of rotations."""
from __future__ import annotations

import numpy as np

from core.errors import MeshError


def axis_rotation(axis: np.ndarray, radians: float) -> np.ndarray:
    """The rotation (3×3) by ``radians`` about the unit vector ``axis`` (right-handed)."""
    x, y, z = np.asarray(axis, np.float64)
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(radians) * K + (1.0 - np.cos(radians)) * K @ K


def unit_direction(name: str, value) -> np.ndarray:
    """``value`` as a unit 3-vector, or a MeshError naming the parameter ``name``."""
    a = np.asarray(value, np.float64).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)) or not np.any(a):
        raise MeshError("invalid_parameter", f"'{name}' must be a non-zero direction of three numbers, not {value!r}.")
    a = a / np.abs(a).max()  # (so that the norm cannot overflow)
    return a / np.linalg.norm(a)


def rotation_to_y(up) -> np.ndarray:
    """The rotation (3×3) that takes direction ``up`` to +y by the shortest turn."""
    a = unit_direction("up", up)
    y = np.array([0.0, 1.0, 0.0])
    axis, c = np.cross(a, y), float(a @ y)
    if np.linalg.norm(axis) < 1e-12:  # already up, or upside down: half a turn about x
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    return axis_rotation(axis / np.linalg.norm(axis), float(np.arctan2(np.linalg.norm(axis), c)))


def canonical_rotation(up=None, forward=None) -> np.ndarray:
    """The rotation that turns a mesh with these ``up`` and ``forward`` directions to the network's
    own: y-up, facing +z (MakeHuman's axes). ``None`` keeps the network's direction."""
    R = np.eye(3) if up is None else rotation_to_y(up)
    if forward is None:
        return R
    f = R @ unit_direction("forward", forward)
    f[1] = 0.0  # its heading in the horizontal plane
    if np.linalg.norm(f) < 1e-6:
        raise MeshError("invalid_parameter", f"'forward' {list(forward)} must not be parallel to 'up'.")
    yaw = axis_rotation(np.array([0.0, 1.0, 0.0]), -float(np.arctan2(f[0], f[2])))  # the heading to +z
    return yaw @ R


def rotation_angles_deg(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Angles (degrees) of the rotations taking each of ``B`` to each of ``A`` (broadcast over leading axes)."""
    cos = (np.einsum("...ij,...ij->...", A, B) - 1.0) / 2.0
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def chordal_mean(rotations: np.ndarray) -> np.ndarray:
    """The rotation nearest (Frobenius) to the mean of (k, 3, 3) rotations."""
    U, _, Vt = np.linalg.svd(rotations.mean(axis=0))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ D @ Vt


def turned_onto(vectors: np.ndarray, normals_from: np.ndarray, normals_to: np.ndarray) -> np.ndarray:
    """Each vector turned by the shortest rotation that takes its unit normal ``normals_from`` to ``normals_to``.

    Inputs: ``vectors``, ``normals_from``, ``normals_to`` (n, 3); the normals of unit length.
    Output: (n, 3), each vector's length kept. A tangent vector of one plane lands in the tangent
    plane of the other, where a projection would shorten it by the cosine of the tilt. With
    ``w = a × b`` and ``c = a · b`` (Rodrigues): ``v' = c v + w × v + w (w · v) / (1 + c)``. Where
    the normals are (nearly) opposite the shortest turn is undefined, and the vector is projected
    onto the target plane instead.
    """
    v = np.asarray(vectors, np.float64)
    a, b = np.asarray(normals_from, np.float64), np.asarray(normals_to, np.float64)
    w = np.cross(a, b)
    c = np.einsum("ij,ij->i", a, b)
    ok = c > -0.99
    inv = np.where(ok, 1.0 / np.where(ok, 1.0 + c, 1.0), 0.0)
    out = c[:, None] * v + np.cross(w, v) + w * (np.einsum("ij,ij->i", w, v) * inv)[:, None]
    flat = v[~ok] - b[~ok] * np.einsum("ij,ij->i", v[~ok], b[~ok])[:, None]
    out[~ok] = flat
    return out
