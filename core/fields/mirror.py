"""Mirror-consistent frame fields: a field averaged with its own mirror image, and a field on a half mesh.

The mirror image of face f's partner σ(f) (the face whose barycenter is nearest to f's reflected
barycenter) is a second estimate of f's frame: reflected, it lands in f's tangent plane with its
handedness reversed. Of its eight signed orderings, the four with f's handedness are the frame's
quarter turns; the one nearest to f's frame (by the directions of u and v) is averaged with it. For
the learned field this averages the network's estimates for the left and the right side, so the
result is mirror-consistent and less noisy; for a field that is already symmetric it changes little.
"""
from __future__ import annotations

import numpy as np

from core.fields.frame_field import FrameField
from core.mesh.halve import HalfMesh
from core.mesh.mirror_plane import MirrorPlane
from core.mesh.trimesh import TriMesh


def _unit(a: np.ndarray) -> np.ndarray:
    return a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-300)


def _cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def mirror_averaged(mesh: TriMesh, ff: FrameField, plane: MirrorPlane) -> FrameField:
    """The mean of ``ff`` and its mirror image in ``plane``, face by face.

    Inputs: ``mesh`` (m faces), ``ff`` on it, ``plane``. Outputs: a FrameField on the same faces
    (provenance kept, with ``mirror_averaged`` set; singularities left for the caller to recompute).
    """
    from scipy.spatial import cKDTree

    frames = mesh.frames
    partner = cKDTree(frames.p).query(plane.reflect(frames.p))[1]
    mu = frames.to_local(plane.reflect_vectors(ff.u[partner]))
    mv = frames.to_local(plane.reflect_vectors(ff.v[partner]))
    u, v = ff.local_u, ff.local_v
    candidates = np.stack([
        np.stack(pair) for pair in ((mu, mv), (mv, -mu), (-mu, -mv), (-mv, mu), (mv, mu), (mu, -mv), (-mv, -mu), (-mu, mv))
    ])  # (8, 2, m, 2)
    same_hand = np.sign(_cross2(candidates[:, 0], candidates[:, 1])) == np.sign(_cross2(u, v))[None]
    closeness = (_unit(candidates[:, 0]) * _unit(u)[None]).sum(-1) + (_unit(candidates[:, 1]) * _unit(v)[None]).sum(-1)
    best = np.argmax(np.where(same_hand, closeness, -np.inf), axis=0)
    faces = np.arange(len(u))
    a, b = candidates[best, 0, faces], candidates[best, 1, faces]
    return FrameField(frames, 0.5 * (u + a), 0.5 * (v + b), provenance={**ff.provenance, "mirror_averaged": True})


def restricted(ff: FrameField, half: HalfMesh) -> FrameField:
    """``ff`` on the faces of a half mesh: each face takes the frame of the face it was cut from."""
    return FrameField.from_world(half.mesh.frames, ff.u[half.parent_face], ff.v[half.parent_face])
