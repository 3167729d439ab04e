"""Meshes and bad inputs shared by the service tests."""
from __future__ import annotations

import json
import struct

import numpy as np
from meshes import torus

from core.mesh.quadmesh import obj_text


def obj_bytes(V, F) -> bytes:
    return obj_text(V, F).encode()


def small_torus(n_major: int = 16, n_minor: int = 8) -> bytes:
    """A 256-triangle torus: quick to quadrangulate."""
    return obj_bytes(*torus(n_major, n_minor, quads=False))


def absurd_glb() -> bytes:
    """A structurally valid GLB whose accessor claims 10^9 vertices in a 36-byte buffer."""
    binary = np.zeros((3, 3), np.float32).tobytes()
    gltf = {
        "asset": {"version": "2.0"},
        "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [{"byteLength": len(binary)}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": len(binary)}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 1_000_000_000, "type": "VEC3"},
            {"bufferView": 0, "componentType": 5125, "count": 3_000_000_000, "type": "SCALAR"},
        ],
    }
    text = json.dumps(gltf).encode()
    text += b" " * (-len(text) % 4)
    total = 12 + 8 + len(text) + 8 + len(binary)
    return (struct.pack("<4sII", b"glTF", 2, total) + struct.pack("<I4s", len(text), b"JSON") + text
            + struct.pack("<I4s", len(binary), b"BIN\0") + binary)


def gltf_with_uri(uri: str) -> bytes:
    """A glTF whose buffer points at a server file: must not be read."""
    return json.dumps({
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "buffers": [{"byteLength": 36, "uri": uri}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"}],
    }).encode()


def truncated_ascii_ply() -> bytes:
    return (b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
            b"element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n")


def lying_ply(faces: int = 2_000_000_000) -> bytes:
    """A binary PLY whose header claims ``faces`` faces but which holds one."""
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
              f"property float z\nelement face {faces}\nproperty list uchar int vertex_indices\nend_header\n").encode()
    return header + np.eye(3, dtype="<f4").tobytes() + struct.pack("<B3i", 3, 0, 1, 2)


def binary_stl(triangles: int, claimed: int | None = None) -> bytes:
    body = b"".join(struct.pack("<12fH", 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, i % 7, 0) for i in range(triangles))
    return b"\0" * 80 + struct.pack("<I", triangles if claimed is None else claimed) + body


def truncated_ascii_stl() -> bytes:
    return b"solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nfacet normal 0 0 1\nouter"


def huge_coordinates_obj() -> bytes:
    return b"v 1e307 0 0\nv 0 1e307 0\nv 0 0 1e307\nv 1e307 1e307 1e307\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n"


def repeated_face_obj(lines: int) -> bytes:
    """The attacker's OBJ: three vertices and the same face over and over."""
    return b"v 0 0 0\nv 1 0 0\nv 0 1 0\n" + b"f 1 2 3\n" * lines


def nonmanifold_obj() -> bytes:
    # three triangles sharing the edge 0-1
    return b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nf 1 2 3\nf 2 1 4\nf 1 2 5\n"


#: (name, filename, content, expected status, expected error code)
BAD_INPUTS = [
    ("empty", "m.obj", b"", 400, "empty_file"),
    ("whitespace", "m.obj", b"  \n\n", 400, "empty_file"),
    ("random_obj", "m.obj", bytes(range(256)) * 8, 400, "unparsable"),
    ("random_ply", "m.ply", bytes(range(256)) * 8, 400, "unparsable"),
    ("random_stl", "m.stl", b"\x07" * 2000, 400, "unparsable"),
    ("random_off", "m.off", bytes(range(255, -1, -1)) * 8, 400, "unparsable"),
    ("random_glb", "m.glb", bytes(range(256)) * 8, 400, "unparsable"),
    ("garbage_obj_numbers", "m.obj", b"v 1 2 x\nf 1 2 3\n", 400, "unparsable"),
    ("nan_vertices", "m.obj", b"v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", 422, "non_finite"),
    ("inf_vertices", "m.obj", b"v inf 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", 422, "non_finite"),
    ("missing_vertex", "m.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", 422, "bad_index"),
    ("index_beyond_int64", "m.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999999\n", 422, "bad_index"),
    ("non_manifold", "m.obj", nonmanifold_obj(), 422, "non_manifold"),
    ("zero_faces", "m.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", 422, "no_faces"),
    ("degenerate_only", "m.obj", b"v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n", 422, "no_faces"),
    ("gltf_external_uri", "m.gltf", gltf_with_uri("/etc/passwd"), 400, "unparsable"),
    ("wrong_extension", "m.xyz", small_torus(), 415, "unsupported_format"),
    ("no_extension", "mesh", small_torus(), 415, "unsupported_format"),
    ("absurd_glb", "m.glb", absurd_glb(), 400, "unparsable"),
    ("truncated_ascii_ply", "m.ply", truncated_ascii_ply(), 400, "unparsable"),
    ("lying_ply_header", "m.ply", lying_ply(), 400, "unparsable"),
    ("truncated_binary_stl", "m.stl", binary_stl(4, claimed=9)[:-20], 400, "unparsable"),
    ("truncated_ascii_stl", "m.stl", truncated_ascii_stl(), 400, "unparsable"),
    ("off_without_counts", "m.off", b"OFF\nthree two\n", 400, "unparsable"),
    ("binary_obj", "m.obj", b"v 0 0 0\n" + bytes(range(128, 256)) * 4, 400, "unparsable"),
    ("huge_coordinates", "m.obj", huge_coordinates_obj(), 422, "coordinates_out_of_range"),
    ("repeated_faces_past_limit", "m.obj", repeated_face_obj(6000), 413, "too_many_faces"),
    ("glb_json_past_end", "m.glb", b"glTF" + struct.pack("<II", 2, 99) + struct.pack("<I4s", 500, b"JSON") + b"{}", 400, "unparsable"),
]
