"""Triangle meshes: reading and validating files, the TriMesh record, quad meshes, remeshing.

The names most callers need are importable from here: ``from core.mesh import load, TriMesh, MeshError``.
"""
from core.errors import MeshError
from core.mesh.loading import SUPPORTED_FORMATS, detect_format, load, read_obj_polygons, validate
from core.mesh.trimesh import (
    EdgeTopology,
    FaceFrames,
    TriMesh,
    boundary_vertex_mask,
    edge_topology,
    face_frames,
    median_edge_length,
    unique_pairs,
)

__all__ = [
    "MeshError", "SUPPORTED_FORMATS", "detect_format", "load", "read_obj_polygons", "validate",
    "EdgeTopology", "FaceFrames", "TriMesh", "boundary_vertex_mask", "edge_topology", "face_frames", "median_edge_length",
    "unique_pairs",
]
