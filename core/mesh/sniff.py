"""Cheap structural checks of a mesh file before it is parsed: its face count and whether it is whole.

A full parse costs seconds and gigabytes for a large file; the header or a byte count
says in milliseconds whether the file can hold what it claims, and whether it has more
faces than a limit. The API runs only this; the worker that parses runs it first too,
so a truncated or lying file gets ``unparsable`` with a sentence instead of whatever the
parser library says.
"""
from __future__ import annotations

import json
import re
import struct
from dataclasses import dataclass

from core.errors import MeshError

#: smallest bytes one face / vertex can take in a file of each kind (for "the file cannot hold that many")
_MIN_ASCII_FACE = len(b"3 0 0 0\n")
_MIN_ASCII_VERTEX = len(b"0 0 0\n")
_MIN_BINARY_FACE = 4  # a uchar count and three uchar indices
_PLY_SIZES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2, "int16": 2, "uint16": 2,
              "int": 4, "uint": 4, "int32": 4, "uint32": 4, "float": 4, "float32": 4, "double": 8, "float64": 8}


@dataclass(frozen=True)
class Sniffed:
    """What the bytes say before parsing: the format and a lower bound on the triangle count (None: unknown)."""

    format: str
    min_faces: int | None


def sniff(data: bytes, file_type: str, max_faces: int | None = None) -> Sniffed:
    """Check the file's structure and face count without parsing it.

    Raises MeshError ``empty_file``, ``unparsable`` (truncated, or a header that claims more
    than the file can hold) or ``too_many_faces`` (more faces than ``max_faces``).
    """
    if len(data) == 0 or not data.strip():
        raise MeshError("empty_file", "The mesh file is empty.")
    counter = {"obj": _obj_faces, "ply": _ply_faces, "stl": _stl_faces, "off": _off_faces, "glb": _glb_faces}.get(file_type)
    faces = counter(data) if counter else None
    if faces == 0 and file_type != "obj":  # an OBJ without faces may be broken too: its parser says which
        raise MeshError("no_faces", "The mesh has no faces (a point cloud or an empty mesh cannot be quadrangulated).")
    if faces is not None and max_faces is not None and faces > max_faces:
        raise MeshError("too_many_faces", f"The mesh has at least {faces} faces; the limit is {max_faces}.")
    return Sniffed(file_type, faces)


def _obj_faces(data: bytes) -> int:
    """Face lines of an OBJ (each gives at least one triangle); counted with bytes.count, no split."""
    try:
        data[:65536].decode("utf-8")
    except UnicodeDecodeError as exc:
        if exc.start < 65536 - 4:  # not just a character cut at the end of the sample
            raise _unparsable("OBJ", "it is not text") from None
    counted = data.count(b"\nf ") + data.count(b"\nf\t") + (1 if re.match(rb"[ \t]*f[ \t]", data) else 0)
    if counted == 0 and re.search(rb"(?m)^[ \t]*f[ \t]", data) is not None:
        return 1  # only indented face lines: at least one face, the parser counts them
    return counted


def _unparsable(kind: str, why: str) -> MeshError:
    return MeshError("unparsable", f"Could not parse the {kind} file: {why}.")


def _ply_faces(data: bytes) -> int:
    end = data.find(b"end_header", 0, 65536)
    if not data.startswith(b"ply") or end < 0:
        raise _unparsable("PLY", "it does not start with a 'ply' header ending in 'end_header'")
    body = len(data) - data.find(b"\n", end) - 1
    fmt, elements, current = None, [], None
    for raw in data[:end].decode("ascii", errors="replace").splitlines():
        parts = raw.split()
        if not parts:
            continue
        if parts[0] == "format" and len(parts) >= 2:
            fmt = parts[1]
        elif parts[0] == "element" and len(parts) == 3:
            if not parts[2].isdigit():
                raise _unparsable("PLY", f"the header's element count '{parts[2]}' is not a number")
            current = [parts[1], int(parts[2]), 0, False]
            elements.append(current)
        elif parts[0] == "property" and current is not None:
            if parts[1] == "list":
                current[3] = True
            else:
                current[2] += _PLY_SIZES.get(parts[1], 1)
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise _unparsable("PLY", "its header names no known format (ascii, binary_little_endian, binary_big_endian)")
    ascii_ = fmt == "ascii"
    need = 0
    for name, count, row_bytes, has_list in elements:
        if ascii_:
            need += count * (_MIN_ASCII_FACE if has_list else _MIN_ASCII_VERTEX if name == "vertex" else 2)
        else:
            need += count * (row_bytes + (_MIN_BINARY_FACE if has_list else 0))
    counts = {e[0]: e[1] for e in elements}
    if need > body + (1 if ascii_ else 0):
        raise _unparsable("PLY", f"its header claims {counts.get('vertex', 0)} vertices and {counts.get('face', 0)} faces, "
                                 f"which need at least {need} bytes, but the file holds {body} after the header (truncated?)")
    return counts.get("face", 0)


def _stl_faces(data: bytes) -> int:
    if len(data) >= 84:
        (count,) = struct.unpack_from("<I", data, 80)
        if 84 + 50 * count == len(data):
            return count
    if data.lstrip()[:5].lower() == b"solid":
        tail = data.rstrip()[-4096:].lower()
        if b"endsolid" not in tail:
            raise _unparsable("STL", "the ASCII STL does not end with 'endsolid' (truncated?)")
        return data.count(b"endfacet")
    if len(data) < 84:
        raise _unparsable("STL", f"a binary STL has an 84-byte header, but the file has {len(data)} bytes")
    raise _unparsable("STL", f"the binary STL's header says {count} triangles, which take {84 + 50 * count} bytes, "
                             f"but the file has {len(data)} (truncated, or not an STL)")


def _off_faces(data: bytes) -> int | None:
    tokens = re.sub(rb"#[^\n]*", b"", data[:4096]).split()
    if not tokens or not tokens[0].endswith(b"OFF"):
        raise _unparsable("OFF", "it does not start with 'OFF'")
    if tokens[0] != b"OFF":
        return None  # COFF, NOFF, 4OFF ...: the parser decides
    counts = tokens[1:3]
    if len(counts) < 2 or not all(t.isdigit() for t in counts):
        raise _unparsable("OFF", "the header's vertex and face counts are missing or not numbers")
    vertices, faces = int(counts[0]), int(counts[1])
    need = vertices * _MIN_ASCII_VERTEX + faces * _MIN_ASCII_FACE
    if need > len(data):
        raise _unparsable("OFF", f"its header claims {vertices} vertices and {faces} faces, which need at least {need} bytes, "
                                 f"but the file has {len(data)} (truncated?)")
    return faces


_GLTF_COMPONENT_BYTES = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
_GLTF_TYPE_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def _glb_faces(data: bytes) -> int | None:
    """Triangles the GLB's index accessors declare (None when it has none, or is not a GLB: the parser decides).

    An accessor that claims more elements than its buffer view's bytes can hold makes the file unparsable.
    """
    if len(data) < 20 or data[:4] != b"glTF":
        return None
    length, kind = struct.unpack_from("<I4s", data, 12)
    if kind != b"JSON" or 20 + length > len(data):
        raise _unparsable("GLB", "its JSON chunk is missing or longer than the file (truncated?)")
    try:
        doc = json.loads(data[20:20 + length])
        accessors, views = doc.get("accessors") or [], doc.get("bufferViews") or []
        for acc in accessors:
            view = acc.get("bufferView")
            if isinstance(view, int) and 0 <= view < len(views):
                need = int(acc["count"]) * _GLTF_TYPE_COMPONENTS.get(acc.get("type"), 1) * _GLTF_COMPONENT_BYTES.get(acc.get("componentType"), 1)
                if need > int(views[view].get("byteLength", 0)):
                    raise _unparsable("GLB", f"an accessor claims {int(acc['count'])} elements, {need} bytes, but its buffer "
                                             f"view holds {int(views[view].get('byteLength', 0))}")
        indices = [p.get("indices") for m in doc.get("meshes") or [] for p in m.get("primitives") or []]
        counts = [int(accessors[i]["count"]) for i in indices if isinstance(i, int) and 0 <= i < len(accessors)]
    except (ValueError, TypeError, KeyError, AttributeError, RecursionError):
        raise _unparsable("GLB", "its JSON chunk is not a valid glTF document") from None
    return sum(counts) // 3 if counts else None
