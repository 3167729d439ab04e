"""Pure quad meshes as numpy arrays: OBJ I/O, edges, valences, topology checks."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from core.errors import MeshError
from core.mesh.trimesh import unique_pairs


def polygons_to_quads(vertices: np.ndarray, polygons: list[list[int]]) -> tuple[np.ndarray, np.ndarray]:
    """Keep only the referenced vertices of a pure-quad polygon list; (V, Q (k,4))."""
    if any(len(p) != 4 for p in polygons):
        raise MeshError("not_quads", "The quad mesh contains faces that are not quads.")
    if not polygons:
        raise MeshError("no_faces", "The quad mesh has no faces.")
    quads = np.asarray(polygons, dtype=np.int64)
    used, inverse = np.unique(quads, return_inverse=True)
    return np.asarray(vertices, float)[used], inverse.reshape(-1, 4)


def quad_edges(quads: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique undirected edges (E,2) and, per edge, how many quads use it."""
    e = np.sort(np.stack([quads, np.roll(quads, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    return unique_pairs(e, return_counts=True)


def boundary_vertices(quads: np.ndarray, num_vertices: int) -> np.ndarray:
    """(n,) whether each vertex is on an edge of one quad."""
    return _boundary_of(*quad_edges(quads), num_vertices)


def valences(quads: np.ndarray, num_vertices: int) -> np.ndarray:
    """Number of edges at each vertex."""
    return _valences_of(quad_edges(quads)[0], num_vertices)


def _boundary_of(edges: np.ndarray, counts: np.ndarray, num_vertices: int) -> np.ndarray:
    mask = np.zeros(num_vertices, dtype=bool)
    mask[edges[counts == 1].ravel()] = True
    return mask


def _valences_of(edges: np.ndarray, num_vertices: int) -> np.ndarray:
    return np.bincount(edges.ravel(), minlength=num_vertices)


def irregular_vertices(quads: np.ndarray, num_vertices: int) -> dict[int, np.ndarray]:
    """Interior vertices with valence != 4 and boundary vertices with valence not in (2, 3), by valence."""
    edges, counts = quad_edges(quads)  # once, for the valences and the boundary
    val = _valences_of(edges, num_vertices)
    bnd = _boundary_of(edges, counts, num_vertices)
    used = np.zeros(num_vertices, dtype=bool)
    used[quads.ravel()] = True
    irregular = used & np.where(bnd, (val != 3) & (val != 2), val != 4)
    return {int(k): np.nonzero(irregular & (val == k))[0] for k in np.unique(val[irregular])}


def topology_report(quads: np.ndarray, num_vertices: int) -> dict:
    """Manifoldness, closedness, orientation consistency, Euler characteristic and connected pieces."""
    directed = np.stack([quads, np.roll(quads, -1, axis=1)], axis=2).reshape(-1, 2)
    edges, counts = quad_edges(quads)
    _, dcounts = unique_pairs(directed, return_counts=True)
    used = np.unique(quads)
    return {
        "manifold_edges": bool((counts <= 2).all()),
        "closed": bool((counts == 2).all()),
        "consistently_oriented": bool((dcounts == 1).all()),
        "boundary_edges": int((counts == 1).sum()),
        "euler_characteristic": int(len(used) - len(edges) + len(quads)),
        "components": face_components(quads, num_vertices)[0],
    }


def face_components(faces: np.ndarray, num_vertices: int) -> tuple[int, np.ndarray]:
    """Vertex-connected pieces of a face list (k, n): (count, piece label 0..count-1 per face)."""
    import scipy.sparse as sp
    from scipy.sparse import csgraph

    faces = np.asarray(faces, np.int64)
    if len(faces) == 0:
        return 0, np.zeros(0, np.int64)
    rows = np.repeat(faces[:, 0], faces.shape[1] - 1)
    graph = sp.coo_matrix((np.ones(len(rows)), (rows, faces[:, 1:].ravel())), shape=(num_vertices, num_vertices))
    _, label = csgraph.connected_components(graph, directed=False)
    pieces, face_label = np.unique(label[faces[:, 0]], return_inverse=True)
    return int(len(pieces)), face_label.reshape(-1)


def write_obj(path: str | Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Write polygons as they are (``f a b c d`` for quads), 1-based."""
    Path(path).write_text(obj_text(vertices, faces))


def obj_text(vertices: np.ndarray, faces: np.ndarray) -> str:
    """OBJ text of vertices (k,3) and faces (q,n), 1-based; one %-format call per block, not one per line."""
    vertices = np.asarray(vertices, float).reshape(-1, 3)
    faces = np.asarray(faces, np.int64)
    width = faces.shape[1] if faces.ndim == 2 and len(faces) else 0
    v_text = ("v %.9g %.9g %.9g\n" * len(vertices)) % tuple(vertices.ravel().tolist())
    f_text = (("f" + " %d" * width + "\n") * len(faces)) % tuple((faces + 1).ravel().tolist()) if width else ""
    return "# quadfield\n" + v_text + f_text


def triangulate_quads(quads: np.ndarray) -> np.ndarray:
    """Split every quad along its 0-2 diagonal: (2k,3), triangles 2i and 2i+1 come from quad i."""
    return np.stack([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]], axis=1).reshape(-1, 3)


def quad_area(vertices: np.ndarray, quads: np.ndarray) -> float:
    """Total area of the quads (q,4) on ``vertices`` (k,3), each as its two triangles (:func:`triangulate_quads`)."""
    p = vertices[triangulate_quads(quads)]
    return 0.5 * float(np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum())
