"""Mesh bytes in and out of the job API, with no bpy: upload files, the result's OBJ, irregular vertices, frames.

Plain Python lists of tuples, so the add-on's logic runs (and is tested) outside Blender.
"""
from __future__ import annotations

import math
import struct
from collections import defaultdict
from collections.abc import Sequence

Vec3 = tuple[float, float, float]


def obj_bytes(vertices: Sequence[Sequence[float]], faces: Sequence[Sequence[int]]) -> bytes:
    """OBJ text of vertices and (0-based) polygons."""
    lines = ["# quadfield blender add-on"]
    lines += [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in vertices]
    lines += ["f " + " ".join(str(i + 1) for i in face) for face in faces]
    return ("\n".join(lines) + "\n").encode()


def ply_bytes(vertices: Sequence[Sequence[float]], triangles: Sequence[Sequence[int]]) -> bytes:
    """Binary little-endian PLY of vertices (float32, Blender's own precision) and triangles."""
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment quadfield blender add-on\n"
        f"element vertex {len(vertices)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(triangles)}\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode()
    coords = struct.pack(f"<{3 * len(vertices)}f", *(c for v in vertices for c in v))
    faces = struct.pack("<" + "B3i" * len(triangles), *(x for t in triangles for x in (3, *t)))
    return header + coords + faces


def mesh_file(vertices: Sequence[Sequence[float]], triangles: Sequence[Sequence[int]], fmt: str = "ply") -> tuple[str, bytes]:
    """(file name, bytes) of a triangle mesh in the upload format ``fmt`` (ply or obj)."""
    if fmt == "ply":
        return "mesh.ply", ply_bytes(vertices, triangles)
    if fmt == "obj":
        return "mesh.obj", obj_bytes(vertices, triangles)
    raise ValueError(f"Upload format must be 'ply' or 'obj', not {fmt!r}.")


def parse_obj(data: bytes | str) -> tuple[list[Vec3], list[tuple[int, ...]]]:
    """Vertices and 0-based polygons of OBJ text (``f a/t/n`` and negative indices understood)."""
    text = data.decode() if isinstance(data, bytes) else data
    vertices: list[Vec3] = []
    faces: list[tuple[int, ...]] = []
    for line in text.splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            vertices.append((float(parts[1]), float(parts[2]), float(parts[3])))
        elif parts[0] == "f":
            refs = (int(p.split("/")[0]) for p in parts[1:])
            faces.append(tuple(r - 1 if r > 0 else len(vertices) + r for r in refs))
    return vertices, faces


def irregular_vertices(faces: Sequence[Sequence[int]]) -> list[int]:
    """Vertices whose valence breaks the grid: interior valence != 4, boundary valence not 2 or 3.

    The rule of the service's quality report (``irregular_vertices``), so the counts agree.
    """
    uses: dict[tuple[int, int], int] = defaultdict(int)
    for face in faces:
        for a, b in zip(face, (*face[1:], face[0])):
            uses[(a, b) if a < b else (b, a)] += 1
    valence: dict[int, int] = defaultdict(int)
    boundary: set[int] = set()
    for (a, b), count in uses.items():
        valence[a] += 1
        valence[b] += 1
        if count == 1:
            boundary.update((a, b))
    return sorted(v for v, n in valence.items() if (n not in (2, 3) if v in boundary else n != 4))


def centroids(vertices: Sequence[Sequence[float]], faces: Sequence[Sequence[int]]) -> list[Vec3]:
    out = []
    for face in faces:
        k = len(face)
        out.append(tuple(sum(vertices[i][c] for i in face) / k for c in range(3)))
    return out


def face_frames(quad_vertices: Sequence[Vec3], quads: Sequence[Sequence[int]],
                tri_vertices: Sequence[Vec3], triangles: Sequence[Sequence[int]],
                u: Sequence[Vec3], v: Sequence[Vec3]) -> tuple[list[Vec3], list[Vec3]]:
    """Per quad, the frame (u, v) of the input triangle nearest to its centroid.

    The field has one frame per triangle of the job's input (``GET /v1/jobs/{id}/input``, same order); the quad
    mesh lies on that surface, so the nearest triangle's frame is the frame the quad followed.
    """
    if len(u) != len(triangles) or len(v) != len(triangles):
        raise ValueError(f"The field has {len(u)} frames for {len(triangles)} input triangles.")
    grid = PointGrid(centroids(tri_vertices, triangles))
    nearest = [grid.nearest(c) for c in centroids(quad_vertices, quads)]
    return [tuple(u[i]) for i in nearest], [tuple(v[i]) for i in nearest]


class PointGrid:
    """Nearest-point queries on a uniform grid of cells about one point wide on a surface sample."""

    def __init__(self, points: Sequence[Vec3]):
        if not points:
            raise ValueError("No points to search.")
        lo = [min(p[c] for p in points) for c in range(3)]
        hi = [max(p[c] for p in points) for c in range(3)]
        diagonal = math.dist(lo, hi)
        self.points = points
        self.cell = diagonal / math.sqrt(len(points)) or 1.0
        self.cells: dict[tuple[int, int, int], list[int]] = defaultdict(list)
        for i, p in enumerate(points):
            self.cells[self._key(p)].append(i)
        self.max_ring = int(diagonal / self.cell) + 2

    def _key(self, p: Sequence[float]) -> tuple[int, int, int]:
        return (math.floor(p[0] / self.cell), math.floor(p[1] / self.cell), math.floor(p[2] / self.cell))

    def nearest(self, q: Sequence[float]) -> int:
        """Index of the point nearest to ``q``: rings of cells outward until no closer point can remain."""
        kx, ky, kz = self._key(q)
        best, best_d2 = -1, math.inf
        for ring in range(self.max_ring + 1):
            for key in _ring(kx, ky, kz, ring):
                for i in self.cells.get(key, ()):
                    p = self.points[i]
                    d2 = (p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 + (p[2] - q[2]) ** 2
                    if d2 < best_d2:
                        best, best_d2 = i, d2
            # every point of ring r + 1 or beyond is at least r cells from q
            if best >= 0 and best_d2 <= (ring * self.cell) ** 2:
                break
        if best < 0:  # q far outside the points' box
            best = min(range(len(self.points)), key=lambda i: math.dist(self.points[i], q))
        return best


def _ring(kx: int, ky: int, kz: int, r: int):
    """Cells at Chebyshev distance exactly ``r`` from (kx, ky, kz)."""
    for dx in range(-r, r + 1):
        for dy in range(-r, r + 1):
            if max(abs(dx), abs(dy)) == r:
                for dz in range(-r, r + 1):
                    yield kx + dx, ky + dy, kz + dz
            else:
                yield kx + dx, ky + dy, kz - r
                if r:
                    yield kx + dx, ky + dy, kz + r
