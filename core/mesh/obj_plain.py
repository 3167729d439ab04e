"""A vectorised reader for the plainest OBJ files: ``v x y z`` and ``f a b c`` lines after a comment header.

That is what core.mesh.quadmesh.obj_text writes and what most exporters write for a bare triangle
mesh. The general reader (core.mesh.loading.read_obj_polygons) walks the file line by line in
Python; this one splits it once and converts whole columns with the same number parsing, so it
gives the same arrays several times faster. Anything else (other tags, later comments, polygons,
slashes, relative or missing indices, blank lines, other line breaks) gives None, and the general
reader reads the file and words its errors.
"""
from __future__ import annotations

import numpy as np

#: the bytes a plain file may hold: numbers, the two tags, spaces, tabs and line breaks
_ALLOWED = np.zeros(256, dtype=bool)
_ALLOWED[np.frombuffer(b"0123456789+-.eEvf \t\r\n", dtype=np.uint8)] = True


def plain_triangles(data: bytes) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices (n,3) float64, faces (m,3) int64, 0-based) of a plain OBJ file, else None."""
    data = _without_header(data)
    codes = np.frombuffer(data, dtype=np.uint8)
    if len(codes) == 0 or not _ALLOWED[codes].all() or data.count(b"\r") != data.count(b"\r\n"):
        return None
    lines = data.count(b"\n") + (0 if data.endswith(b"\n") else 1)
    if not (_tokens_per_line(codes, lines) == 4).all():  # four tokens on every line, no blank lines
        return None
    tokens = data.split()
    table = np.array(tokens).reshape(-1, 4)
    is_vertex, is_face = table[:, 0] == b"v", table[:, 0] == b"f"
    if not (is_vertex | is_face).all():
        return None
    try:
        vertices = table[is_vertex, 1:].astype(np.float64)
        faces = table[is_face, 1:].astype(np.int64) - 1
    except (ValueError, OverflowError):
        return None
    if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
        return None
    return vertices.reshape(-1, 3), faces.reshape(-1, 3)


def _without_header(data: bytes) -> bytes:
    """The file after its leading comment lines (``#`` ...)."""
    start = 0
    while data.startswith(b"#", start):
        end = data.find(b"\n", start)
        if end < 0:
            return b""
        start = end + 1
    return data[start:]


def _tokens_per_line(codes: np.ndarray, lines: int) -> np.ndarray:
    """(lines,) the number of whitespace-separated tokens on each line of the bytes ``codes``."""
    space = (codes == ord(" ")) | (codes == ord("\t")) | (codes == ord("\n")) | (codes == ord("\r"))
    starts = ~space & np.concatenate([[True], space[:-1]])
    line_of = np.cumsum(codes == ord("\n"))
    return np.bincount(line_of[starts], minlength=lines)[:lines]
