"""The validated triangle mesh and what is derived from it: per-face frames, edge topology.

Everything downstream (fields, network, quadrangulator, service) works on a
:class:`TriMesh`: float64 vertices, int64 triangles, manifold edges, no NaNs. What
several stages need (frames, edge topology, boundary vertices) is computed once and
cached on the mesh, so it is not rebuilt as the mesh travels through the pipeline.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np


@dataclass
class TriMesh:
    """A validated triangle mesh plus a report of what loading repaired."""

    vertices: np.ndarray
    faces: np.ndarray
    report: dict = field(default_factory=dict)

    @property
    def num_faces(self) -> int:
        return int(len(self.faces))

    @cached_property
    def frames(self) -> FaceFrames:
        """Per-face reference frames (computed once; the mesh is not changed after loading)."""
        return face_frames(self.vertices, self.faces)

    @cached_property
    def topology(self) -> EdgeTopology:
        """Unique edges and the faces on each side (computed once)."""
        return edge_topology(self.faces)

    @cached_property
    def boundary_vertices(self) -> np.ndarray:
        """(n,) bool: vertices on a boundary edge."""
        return boundary_vertex_mask(self.topology, len(self.vertices))

    def bbox_diagonal(self) -> float:
        return float(np.linalg.norm(self.vertices.max(0) - self.vertices.min(0)))

    def to_trimesh(self):
        import trimesh

        return trimesh.Trimesh(self.vertices, self.faces, process=False)


@dataclass
class FaceFrames:
    """Per-face orthonormal frames: barycenter p, x along edge v0->v1, normal n, y = n × x."""

    p: np.ndarray
    x: np.ndarray
    y: np.ndarray
    n: np.ndarray
    area: np.ndarray

    def __len__(self) -> int:
        return len(self.p)

    def take(self, index: np.ndarray) -> FaceFrames:
        """Frames of the faces in ``index`` (fancy indexing)."""
        return FaceFrames(self.p[index], self.x[index], self.y[index], self.n[index], self.area[index])

    def to_local(self, vectors: np.ndarray) -> np.ndarray:
        """World (m,3) vectors -> (m,2) coordinates in (x, y); the normal part is dropped."""
        return np.stack([(vectors * self.x).sum(1), (vectors * self.y).sum(1)], axis=1)

    def to_world(self, local: np.ndarray) -> np.ndarray:
        """(m,2) coordinates in (x, y) -> (m,3) tangent vectors."""
        return local[:, :1] * self.x + local[:, 1:2] * self.y


def face_frames(vertices: np.ndarray, faces: np.ndarray) -> FaceFrames:
    """Reference frame of every triangle (DESIGN.md, "Frame field conventions")."""
    v0, v1, v2 = (vertices[faces[:, i]] for i in range(3))
    e = v1 - v0
    cross = np.cross(e, v2 - v0)
    double_area = np.linalg.norm(cross, axis=1)
    n = cross / np.maximum(double_area, 1e-300)[:, None]
    x = e / np.maximum(np.linalg.norm(e, axis=1), 1e-300)[:, None]
    y = np.cross(n, x)
    return FaceFrames(p=(v0 + v1 + v2) / 3.0, x=x, y=y, n=n, area=0.5 * double_area)


def median_edge_length(vertices: np.ndarray, faces: np.ndarray) -> float:
    """The median length of the faces' edges, for faces (m,k) of any size k (each interior edge counted twice)."""
    T = np.asarray(vertices)[np.asarray(faces)]
    return float(np.median(np.linalg.norm(T - np.roll(T, 1, axis=1), axis=2)))


def unique_pairs(pairs: np.ndarray, return_inverse: bool = False, return_counts: bool = False):
    """``np.unique(pairs, axis=0, ...)`` for (k,2) non-negative integer rows, ~20x faster.

    One int64 key per row (a·n + b) sorts exactly like the rows, so the result and its
    order are the same as np.unique's.
    """
    pairs = np.asarray(pairs, dtype=np.int64)
    n = np.int64(pairs.max() + 1) if len(pairs) else np.int64(1)
    res = np.unique(pairs[:, 0] * n + pairs[:, 1], return_inverse=return_inverse, return_counts=return_counts)
    keys, extra = (res[0], list(res[1:])) if isinstance(res, tuple) else (res, [])
    if return_inverse:
        extra[0] = extra[0].reshape(-1)
    rows = np.stack([keys // n, keys % n], axis=1)
    return (rows, *extra) if extra else rows


@dataclass(frozen=True)
class EdgeTopology:
    """Unique undirected edges of a triangle mesh and, per edge, its one or two faces.

    ``edges`` (E,2) sorted vertex pairs; ``edge_faces`` (E,2): slot 0 the face that runs
    the edge low->high, slot 1 the face that runs it high->low, -1 where absent
    (boundary); ``face_edges`` (m,3): edge k of face f joins corners k and k+1.
    """

    edges: np.ndarray
    edge_faces: np.ndarray
    face_edges: np.ndarray

    @property
    def boundary_edges(self) -> np.ndarray:
        """Ids of the edges with one face."""
        return np.nonzero((self.edge_faces < 0).any(axis=1))[0]

    @property
    def interior(self) -> np.ndarray:
        """(E,) bool: the edges with two faces."""
        return (self.edge_faces >= 0).all(axis=1)


def edge_topology(faces: np.ndarray) -> EdgeTopology:
    """The :class:`EdgeTopology` of triangles ``faces`` (m,3)."""
    m = len(faces)
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    und = np.sort(directed, axis=1)
    edges, edge_id = unique_pairs(und, return_inverse=True)
    edge_faces = np.full((len(edges), 2), -1, dtype=np.int64)
    face_of = np.repeat(np.arange(m), 3)
    forward = directed[:, 0] == und[:, 0]
    # the face that traverses the edge low->high goes in slot 0, the other in slot 1
    edge_faces[edge_id[forward], 0] = face_of[forward]
    edge_faces[edge_id[~forward], 1] = face_of[~forward]
    return EdgeTopology(edges, edge_faces, edge_id.reshape(m, 3))


def edge_face_counts(faces: np.ndarray) -> np.ndarray:
    """How many of the triangles ``faces`` (m,3) use each of their unique edges: 2 inside a manifold, 1 on a boundary."""
    _, counts = unique_pairs(np.sort(np.asarray(faces, np.int64)[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), return_counts=True)
    return counts


def boundary_vertex_mask(topo: EdgeTopology, num_vertices: int) -> np.ndarray:
    """(n,) bool: vertices on a boundary edge, from :func:`edge_topology`'s result."""
    mask = np.zeros(num_vertices, dtype=bool)
    mask[topo.edges[(topo.edge_faces < 0).any(axis=1)].ravel()] = True
    return mask
