"""Sharp feature edges: chains of interior edges along a crease (a cube's edges).

A cross field that crosses a crease makes quads that cut the corner off, so the curvature
field follows creases like boundaries, and the quadrangulator puts an integer iso-line on
every crease the field is aligned with. Only straight-running chains of sharp edges count: those of
at least MIN_CHAIN_EDGES edges, and shorter ones that run from corner to corner (vertices where three
or more sharp edges meet: a coarse box or prism, whose every crease is one edge) or from a corner to the
boundary, between flat faces (every other edge of theirs within FLAT_EDGE_DEG of flat), on a faceted
mesh (FACETED_SHARE of its interior edges flat or sharp, as a CAD tessellation's are; a decimated body
has corners at its fingertips too). The isolated or zig-zagging sharp edges of a remeshed bevel or of
noise are neither.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from core.mesh.trimesh import EdgeTopology, FaceFrames

#: an interior edge is sharp when its two face normals differ by more than this
FEATURE_ANGLE_DEG = 60.0
#: a crease chain continues through a vertex when its two sharp edges turn by less than this
CHAIN_TURN_DEG = 30.0
#: creases are chains of at least this many sharp edges (or shorter ones from corner to corner between flat faces)
MIN_CHAIN_EDGES = 5
#: a face is flat beside a crease when each of its edges is sharp or bends by less than this
FLAT_EDGE_DEG = 1.0
#: a mesh is faceted when at least this share of its interior edges is flat or sharp
FACETED_SHARE = 0.9


def is_faceted(mesh) -> bool:
    """Whether at least FACETED_SHARE of the mesh's (a TriMesh) interior edges are flat or sharp (a CAD tessellation)."""
    topo = mesh.topology
    ef = topo.edge_faces
    interior = topo.interior
    if not interior.any():
        return False
    cos = (mesh.frames.n[ef[interior, 0]] * mesh.frames.n[ef[interior, 1]]).sum(1)
    return _faceted(_flat_or_sharp(cos, FEATURE_ANGLE_DEG))


def _faceted(flat_or_sharp: np.ndarray) -> bool:
    """Whether at least FACETED_SHARE of the interior edges (``flat_or_sharp`` of theirs) are flat or sharp."""
    return bool(flat_or_sharp.mean() >= FACETED_SHARE)


def _flat_or_sharp(cos: np.ndarray, angle_deg: float) -> np.ndarray:
    """Per interior edge with face-normal cosine ``cos``: within FLAT_EDGE_DEG of flat, or sharper than ``angle_deg``."""
    return (cos > np.cos(np.radians(FLAT_EDGE_DEG))) | (cos < np.cos(np.radians(angle_deg)))


def sharp_edges(vertices: np.ndarray, topo: EdgeTopology, frames: FaceFrames, angle_deg: float = FEATURE_ANGLE_DEG) -> np.ndarray:
    """Ids (into ``topo.edges``) of the crease edges: sharp interior edges in straight chains.

    ``topo`` is :func:`core.mesh.edge_topology` of the faces ``frames`` was built from.
    """
    return crease_chains(vertices, topo, frames, angle_deg=angle_deg)[0]


def crease_chains(vertices: np.ndarray, topo: EdgeTopology, frames: FaceFrames, min_cornered_length: float = 0.0,
                  angle_deg: float = FEATURE_ANGLE_DEG) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(crease edge ids, chain label of each, whether each one's chain runs from corner to corner): see
    :func:`sharp_edges`. A chain shorter than MIN_CHAIN_EDGES counts only where it runs from corner to corner
    and is at least ``min_cornered_length`` long (a crease under a quad or two long needs no iso-line of its own)."""
    ef = topo.edge_faces
    interior = np.nonzero(topo.interior)[0]
    cos = (frames.n[ef[interior, 0]] * frames.n[ef[interior, 1]]).sum(1)
    sharp = interior[cos < np.cos(np.radians(angle_deg))]
    bend_ok = np.ones(len(ef), dtype=bool)  # per edge: sharp, flat or on the boundary
    bend_ok[interior] = _flat_or_sharp(cos, angle_deg)
    if len(sharp) == 0:
        return sharp, sharp, np.zeros(0, dtype=bool)
    e = topo.edges[sharp]
    k = len(sharp)
    vert = e.ravel()
    eid = np.repeat(np.arange(k), 2)
    other = e[:, ::-1].ravel()
    order = np.argsort(vert, kind="stable")
    vert, eid, other = vert[order], eid[order], other[order]
    starts = np.flatnonzero(np.r_[True, vert[1:] != vert[:-1]])
    counts = np.diff(np.r_[starts, len(vert)])
    pairs = starts[counts == 2]
    p = vert[pairs]
    d0 = vertices[other[pairs]] - vertices[p]
    d1 = vertices[other[pairs + 1]] - vertices[p]
    cos_turn = -(d0 * d1).sum(1) / np.maximum(np.linalg.norm(d0, axis=1) * np.linalg.norm(d1, axis=1), 1e-300)
    straight = cos_turn > np.cos(np.radians(CHAIN_TURN_DEG))
    a, b = eid[pairs][straight], eid[pairs + 1][straight]
    graph = sp.coo_matrix((np.ones(len(a)), (a, b)), shape=(k, k))
    _, label = csgraph.connected_components(graph, directed=False)
    degree = np.zeros(len(vertices), np.int64)
    degree[vert[starts]] = counts
    boundary = np.zeros(len(vertices), dtype=bool)
    boundary[topo.edges[(ef < 0).any(axis=1)].ravel()] = True
    flat_sides = bend_ok[topo.face_edges[ef[sharp]]].all(axis=(1, 2))  # per sharp edge: both faces flat
    length = np.linalg.norm(vertices[e[:, 1]] - vertices[e[:, 0]], axis=1)
    faceted = _faceted(bend_ok[interior])
    cornered = (faceted & _corner_to_corner(e, label, degree, boundary) & (np.bincount(label, weights=~flat_sides) == 0)
                & (np.bincount(label, weights=length) >= min_cornered_length))
    keep = (np.bincount(label)[label] >= MIN_CHAIN_EDGES) | cornered[label]
    return sharp[keep], label[keep], cornered[label[keep]]


def _corner_to_corner(e: np.ndarray, label: np.ndarray, degree: np.ndarray, boundary: np.ndarray) -> np.ndarray:
    """Per chain: True where its ends are corners (``degree``, the vertex's count of sharp edges, 3 or more) or
    ``boundary`` vertices (the crease runs into a boundary: a half cut at a mirror plane), at least one a corner; a
    closed loop has no ends and is not cornered. ``e`` (k,2) the sharp edges, ``label`` their chains."""
    chain = np.repeat(label, 2)
    key = chain * len(degree) + e.ravel()
    keys, count = np.unique(key, return_counts=True)
    ends = keys[count == 1]  # a chain's vertex that only one of its edges has
    end_chain, end_vertex = ends // len(degree), ends % len(degree)
    chains = int(label.max()) + 1
    corner = degree[end_vertex] >= 3
    n_ends = np.bincount(end_chain, minlength=chains)
    n_corners = np.bincount(end_chain[corner], minlength=chains)
    n_held = np.bincount(end_chain[corner | boundary[end_vertex]], minlength=chains)
    return (n_corners > 0) & (n_held == n_ends)


def edge_directions(vertices: np.ndarray, topo: EdgeTopology, frames: FaceFrames, edge_ids: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(k,2) direction of each edge in the (x, y) basis of the matching face."""
    e = topo.edges[edge_ids]
    d = vertices[e[:, 1]] - vertices[e[:, 0]]
    return np.stack([(d * frames.x[faces]).sum(1), (d * frames.y[faces]).sum(1)], axis=1)
