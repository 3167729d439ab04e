"""Cheap structural checks of a mesh file before it is parsed: its face count and whether it is whole.

A full parse costs seconds and gigabytes for a large file; the header or a byte count
says in milliseconds whether the file can hold what it claims, and whether it has more
faces than a limit. The API runs only this, on the uploaded file in chunks, so its memory
does not grow with the upload; the worker that parses runs it first too, so a truncated or
lying file gets ``unparsable`` with a sentence instead of whatever the parser library says.
"""
from __future__ import annotations

import io
import json
import re
import struct
from dataclasses import dataclass
from typing import BinaryIO

from core.errors import MeshError

#: smallest bytes one face / vertex can take in a file of each kind (for "the file cannot hold that many")
_MIN_ASCII_FACE = len(b"3 0 0 0\n")
_MIN_ASCII_VERTEX = len(b"0 0 0\n")
_MIN_BINARY_FACE = 4  # a uchar count and three uchar indices
_PLY_SIZES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2, "int16": 2, "uint16": 2,
              "int": 4, "uint": 4, "int32": 4, "uint32": 4, "float": 4, "float32": 4, "double": 8, "float64": 8}


class ByteSource:
    """A file's bytes, in memory or in a seekable binary file, read in bounded chunks."""

    CHUNK = 8 << 20

    def __init__(self, data: bytes | BinaryIO):
        self._file = io.BytesIO(data) if isinstance(data, (bytes, bytearray, memoryview)) else data
        self._file.seek(0, io.SEEK_END)
        self.size = self._file.tell()

    def read(self, start: int, n: int) -> bytes:
        self._file.seek(max(0, start))
        return self._file.read(max(0, n))

    def head(self, n: int) -> bytes:
        return self.read(0, n)

    def tail(self, n: int) -> bytes:
        return self.read(self.size - n, n)

    def windows(self, overlap: int):
        """(window, carried) per chunk: the chunk with the last ``overlap`` bytes before it, and how many those are."""
        carried = b""
        for start in range(0, self.size, self.CHUNK):
            window = carried + self.read(start, self.CHUNK)
            yield window, len(carried)
            carried = window[-overlap:] if overlap else b""

    def count(self, *patterns: bytes) -> int:
        """Occurrences of the patterns (none may overlap itself), counted chunk by chunk."""
        overlap = max(len(p) for p in patterns) - 1
        total = 0
        for window, carried in self.windows(overlap):
            total += sum(window.count(p) - window[:carried].count(p) for p in patterns)
        return total

    def search(self, pattern: re.Pattern, overlap: int = 256) -> bool:
        """Whether the regular expression matches somewhere (matches up to ``overlap`` bytes long)."""
        return any(pattern.search(window) for window, _ in self.windows(overlap))

    def is_blank(self) -> bool:
        return all(window.isspace() for window, _ in self.windows(0))


@dataclass(frozen=True)
class Sniffed:
    """What the bytes say before parsing: the format and a lower bound on the triangle count (None: unknown)."""

    format: str
    min_faces: int | None


def sniff(data: bytes | BinaryIO, file_type: str, max_faces: int | None = None) -> Sniffed:
    """Check the file's structure and face count without parsing it (``data``: bytes or a seekable binary file).

    Raises MeshError ``empty_file``, ``unparsable`` (truncated, or a header that claims more
    than the file can hold) or ``too_many_faces`` (more faces than ``max_faces``).
    """
    src = ByteSource(data)
    if src.size == 0 or src.is_blank():
        raise MeshError("empty_file", "The mesh file is empty.")
    counter = {"obj": _obj_faces, "ply": _ply_faces, "stl": _stl_faces, "off": _off_faces, "glb": _glb_faces}.get(file_type)
    faces = counter(src) if counter else None
    if faces == 0 and file_type != "obj":  # an OBJ without faces may be broken too: its parser says which
        raise MeshError("no_faces", "The mesh has no faces (a point cloud or an empty mesh cannot be quadrangulated).")
    if faces is not None and max_faces is not None and faces > max_faces:
        raise MeshError("too_many_faces", f"The mesh has at least {faces} faces; the limit is {max_faces}.")
    return Sniffed(file_type, faces)


_INDENTED_FACE = re.compile(rb"(?m)^[ \t]*f[ \t]")


def _obj_faces(src: ByteSource) -> int:
    """Face lines of an OBJ (each gives at least one triangle); counted chunk by chunk, never split into lines."""
    try:
        src.head(65536).decode("utf-8")
    except UnicodeDecodeError as exc:
        if exc.start < 65536 - 4:  # not just a character cut at the end of the sample
            raise _unparsable("OBJ", "it is not text") from None
    counted = src.count(b"\nf ", b"\nf\t") + (1 if re.match(rb"[ \t]*f[ \t]", src.head(256)) else 0)
    if counted == 0 and src.search(_INDENTED_FACE):
        return 1  # only indented face lines: at least one face, the parser counts them
    return counted


def _unparsable(kind: str, why: str) -> MeshError:
    return MeshError("unparsable", f"Could not parse the {kind} file: {why}.")


def _ply_faces(src: ByteSource) -> int:
    head = src.head(65536)
    end = head.find(b"end_header")
    if not head.startswith(b"ply") or end < 0:
        raise _unparsable("PLY", "it does not start with a 'ply' header ending in 'end_header'")
    newline = head.find(b"\n", end)
    body = src.size - (newline if newline >= 0 else len(head)) - 1
    fmt, elements, current = None, [], None
    for raw in head[:end].decode("ascii", errors="replace").splitlines():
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


def _stl_faces(src: ByteSource) -> int:
    head = src.head(4096)
    if src.size >= 84:
        (count,) = struct.unpack_from("<I", head, 80)
        if 84 + 50 * count == src.size:
            return count
    if head.lstrip()[:5].lower() == b"solid":
        if b"endsolid" not in src.tail(4096).lower():
            raise _unparsable("STL", "the ASCII STL does not end with 'endsolid' (truncated?)")
        return src.count(b"endfacet")
    if src.size < 84:
        raise _unparsable("STL", f"a binary STL has an 84-byte header, but the file has {src.size} bytes")
    raise _unparsable("STL", f"the binary STL's header says {count} triangles, which take {84 + 50 * count} bytes, "
                             f"but the file has {src.size} (truncated, or not an STL)")


def _off_faces(src: ByteSource) -> int | None:
    tokens = re.sub(rb"#[^\n]*", b"", src.head(4096)).split()
    if not tokens or not tokens[0].endswith(b"OFF"):
        raise _unparsable("OFF", "it does not start with 'OFF'")
    if tokens[0] != b"OFF":
        return None  # COFF, NOFF, 4OFF ...: the parser decides
    counts = tokens[1:3]
    if len(counts) < 2 or not all(t.isdigit() for t in counts):
        raise _unparsable("OFF", "the header's vertex and face counts are missing or not numbers")
    vertices, faces = int(counts[0]), int(counts[1])
    need = vertices * _MIN_ASCII_VERTEX + faces * _MIN_ASCII_FACE
    if need > src.size:
        raise _unparsable("OFF", f"its header claims {vertices} vertices and {faces} faces, which need at least {need} bytes, "
                                 f"but the file has {src.size} (truncated?)")
    return faces


_GLTF_COMPONENT_BYTES = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
_GLTF_TYPE_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def _glb_faces(src: ByteSource) -> int | None:
    """Triangles the GLB's index accessors declare (None when it has none, or is not a GLB: the parser decides).

    An accessor that claims more elements than its buffer view's bytes can hold makes the file unparsable.
    """
    head = src.head(20)
    if src.size < 20 or head[:4] != b"glTF":
        return None
    length, kind = struct.unpack_from("<I4s", head, 12)
    if kind != b"JSON" or 20 + length > src.size:
        raise _unparsable("GLB", "its JSON chunk is missing or longer than the file (truncated?)")
    try:
        doc = json.loads(src.read(20, length))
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
