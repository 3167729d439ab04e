"""Singular vertices of a frame field, found as the quadrangulator finds them (stage 2).

Written into the field JSON's optional ``singularities`` list, so a field from
``quadfield field`` or the service's field endpoints already says where its irregular
vertices will be.
"""
from __future__ import annotations

import numpy as np

from core.fields import matching
from core.fields.frame_field import FrameField
from core.fields.frame_matrices import frame_matrices
from core.mesh import TriMesh


def singularity_records(vertices: np.ndarray, singular: np.ndarray, index4: np.ndarray) -> list[dict]:
    """The JSON form: vertex id, index (a multiple of 1/4), valence of the quad vertex, position."""
    return [
        {"vertex": int(v), "index": float(k) / 4.0, "valence": int(4 - k), "position": vertices[v].round(9).tolist()}
        for v, k in zip(np.asarray(singular).tolist(), np.asarray(index4).tolist())
    ]


def field_singularities(mesh: TriMesh, ff: FrameField) -> list[dict]:
    """Interior vertices where the field's index (accumulated matchings + angle defect) is not 0."""
    frames = mesh.frames
    topo = mesh.topology
    A, _ = frame_matrices(frames.to_local(ff.u), frames.to_local(ff.v))
    m = matching.compute_matchings(mesh.vertices, frames, topo, A)
    boundary_vertex = mesh.boundary_vertices
    index4, _ = matching.vertex_indices(mesh.vertices, mesh.faces, topo, A, m, boundary_vertex)
    singular = np.nonzero(index4)[0]
    return singularity_records(mesh.vertices, singular, index4[singular])
