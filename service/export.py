"""Quad mesh export: OBJ (quads kept) and binary glTF.

The GLB holds one mesh with two primitives over the same positions: the quads
split into triangles (so every viewer shows a surface) and a LINES primitive of
the quad edges (so every viewer shows the quad wireframe, not the diagonals).
The quad face list itself travels in the mesh's ``extras``.
"""
from __future__ import annotations

import json
import struct

import numpy as np

from core.mesh import MeshError
from core.mesh.quadmesh import obj_text, quad_edges, triangulate_quads

MEDIA_TYPES = {"obj": "model/obj", "glb": "model/gltf-binary"}
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
FLOAT, UNSIGNED_INT = 5126, 5125
TRIANGLES, LINES = 4, 1


def to_obj(vertices: np.ndarray, quads: np.ndarray) -> bytes:
    return obj_text(vertices, quads).encode("ascii")


def to_glb(vertices: np.ndarray, quads: np.ndarray) -> bytes:
    vertices = np.asarray(vertices, np.float32).reshape(-1, 3)
    quads = np.asarray(quads, np.int64).reshape(-1, 4)
    if len(quads) == 0:
        raise MeshError("empty_result", "The quad mesh has no faces, so there is nothing to export.")
    triangles = triangulate_quads(quads).astype(np.uint32).ravel()
    lines = quad_edges(quads)[0].astype(np.uint32).ravel()

    blobs = [vertices.tobytes(), triangles.tobytes(), lines.tobytes()]
    views, offset = [], 0
    binary = b""
    for blob, target in zip(blobs, (ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER)):
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(blob), "target": target})
        padded = blob + b"\0" * (-len(blob) % 4)
        binary += padded
        offset += len(padded)
    accessors = [
        {"bufferView": 0, "componentType": FLOAT, "count": len(vertices), "type": "VEC3",
         "min": vertices.min(0).tolist(), "max": vertices.max(0).tolist()},
        {"bufferView": 1, "componentType": UNSIGNED_INT, "count": int(triangles.size), "type": "SCALAR"},
        {"bufferView": 2, "componentType": UNSIGNED_INT, "count": int(lines.size), "type": "SCALAR"},
    ]
    gltf = {
        "asset": {"version": "2.0", "generator": "quadfield"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": "quadmesh"}],
        "meshes": [{
            "name": "quadmesh",
            "primitives": [
                {"attributes": {"POSITION": 0}, "indices": 1, "mode": TRIANGLES, "material": 0},
                {"attributes": {"POSITION": 0}, "indices": 2, "mode": LINES, "material": 1},
            ],
            "extras": {"quadfield": {"num_quads": int(len(quads)), "quads": quads.tolist(),
                                     "note": "triangles 2i and 2i+1 come from quad i"}},
        }],
        "materials": [
            {"name": "surface", "doubleSided": True,
             "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0}},
            {"name": "quad_edges", "pbrMetallicRoughness": {"baseColorFactor": [0.05, 0.05, 0.05, 1.0], "metallicFactor": 0.0}},
        ],
        "buffers": [{"byteLength": len(binary)}],
        "bufferViews": views,
        "accessors": accessors,
    }
    text = json.dumps(gltf, separators=(",", ":")).encode("utf-8")
    text += b" " * (-len(text) % 4)
    total = 12 + 8 + len(text) + 8 + len(binary)
    return b"".join([
        struct.pack("<4sII", b"glTF", 2, total),
        struct.pack("<I4s", len(text), b"JSON"), text,
        struct.pack("<I4s", len(binary), b"BIN\0"), binary,
    ])


def export(vertices: np.ndarray, quads: np.ndarray, fmt: str) -> bytes:
    if fmt == "obj":
        return to_obj(vertices, quads)
    if fmt == "glb":
        return to_glb(vertices, quads)
    raise MeshError("unsupported_format", f"Unsupported output format '{fmt}'; use obj or glb.")
