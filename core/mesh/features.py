"""Sharp feature edges: chains of interior edges along a crease (a cube's edges).

A cross field that crosses a crease makes quads that cut the corner off, so the curvature
field follows creases like boundaries, and the quadrangulator puts an integer iso-line on
every crease the field is aligned with. Only straight-running chains of sharp edges count:
the isolated or zig-zagging sharp edges of a remeshed bevel or of noise are not creases.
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
#: creases are chains of at least this many sharp edges
MIN_CHAIN_EDGES = 5


def sharp_edges(vertices: np.ndarray, topo: EdgeTopology, frames: FaceFrames, angle_deg: float = FEATURE_ANGLE_DEG) -> np.ndarray:
    """Ids (into ``topo.edges``) of the crease edges: sharp interior edges in straight chains.

    ``topo`` is :func:`core.mesh.edge_topology` of the faces ``frames`` was built from.
    """
    return crease_chains(vertices, topo, frames, angle_deg)[0]


def crease_chains(vertices: np.ndarray, topo: EdgeTopology, frames: FaceFrames, angle_deg: float = FEATURE_ANGLE_DEG) -> tuple[np.ndarray, np.ndarray]:
    """(crease edge ids, chain label of each): see :func:`sharp_edges`."""
    ef = topo.edge_faces
    interior = np.nonzero((ef >= 0).all(axis=1))[0]
    cos = (frames.n[ef[interior, 0]] * frames.n[ef[interior, 1]]).sum(1)
    sharp = interior[cos < np.cos(np.radians(angle_deg))]
    if len(sharp) == 0:
        return sharp, sharp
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
    keep = np.bincount(label)[label] >= MIN_CHAIN_EDGES
    return sharp[keep], label[keep]


def edge_directions(vertices: np.ndarray, topo: EdgeTopology, frames: FaceFrames, edge_ids: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(k,2) direction of each edge in the (x, y) basis of the matching face."""
    e = topo.edges[edge_ids]
    d = vertices[e[:, 1]] - vertices[e[:, 0]]
    return np.stack([(d * frames.x[faces]).sum(1), (d * frames.y[faces]).sum(1)], axis=1)
