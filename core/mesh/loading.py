"""Read a mesh file (OBJ, PLY, STL, OFF, GLB/glTF), validate and normalise it into a :class:`TriMesh`.

Bad input raises :class:`MeshError` with a machine-readable ``code`` and a
sentence a person can act on; what is safe to repair is repaired and counted.
"""
from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from core.errors import MeshError
from core.mesh.obj_plain import plain_triangles
from core.mesh.polygon_triangles import polygon_triangles
from core.mesh.sniff import sniff
from core.mesh.trimesh import TriMesh, edge_face_counts, face_frames, unique_pairs

SUPPORTED_FORMATS = ("obj", "ply", "stl", "off", "glb", "gltf")
DEFAULT_MAX_FACES = 2_000_000
#: largest coordinate magnitude accepted: squared lengths and areas of larger meshes overflow float64
MAX_COORDINATE = 1e100
#: zero-area faces are dropped silently only while they are at most this share of all faces
MAX_DEGENERATE_FRACTION = 0.01


def detect_format(name: str | None) -> str:
    """File extension (or format name) -> one of SUPPORTED_FORMATS, else MeshError."""
    if not name:
        raise MeshError("unsupported_format", "No file format given; use one of: " + ", ".join(SUPPORTED_FORMATS) + ".")
    ext = Path(name).suffix.lower().lstrip(".") or name.lower().lstrip(".")
    if ext not in SUPPORTED_FORMATS:
        raise MeshError(
            "unsupported_format",
            f"Unsupported mesh format '{ext}'; use one of: {', '.join(SUPPORTED_FORMATS)}.",
        )
    return ext


def load(
    source: str | Path | bytes,
    file_type: str | None = None,
    *,
    max_faces: int | None = DEFAULT_MAX_FACES,
) -> TriMesh:
    """Read a mesh from a path, or from bytes plus a format name, and validate it."""
    if isinstance(source, (str, Path)):
        path = Path(source)
        if path.is_dir():
            raise MeshError("not_found", f"'{path}' is a folder, not a mesh file.")
        if not path.is_file():
            raise MeshError("not_found", f"Mesh file '{path}' does not exist.")
        file_type = detect_format(file_type or path.name)
        data = path.read_bytes()
    else:
        file_type = detect_format(file_type)
        data = bytes(source)
    sniffed = sniff(data, file_type, max_faces)
    vertices, faces = _parse(data, file_type)
    if len(faces) == 0 and sniffed.min_faces:
        raise MeshError("unparsable", f"Could not parse the {file_type.upper()} file: it declares {sniffed.min_faces} faces but none could be read.")
    return validate(vertices, faces, max_faces=max_faces)


def _parse(data: bytes, file_type: str) -> tuple[np.ndarray, np.ndarray]:
    if file_type == "obj":
        return _parse_obj(data)
    import trimesh  # for the other formats only: importing it costs about a second

    try:
        loaded = trimesh.load(io.BytesIO(data), file_type=file_type, process=False, force="mesh")
    except Exception:  # trimesh raises many types for broken files; their messages name its internals
        raise MeshError("unparsable", f"Could not parse the {file_type.upper()} file: it is truncated or not a valid "
                        f"{file_type.upper()} file.") from None
    vertices = np.asarray(getattr(loaded, "vertices", np.zeros((0, 3))), dtype=np.float64)
    faces = np.asarray(getattr(loaded, "faces", np.zeros((0, 3))), dtype=np.int64)
    return vertices, faces.reshape(-1, 3) if faces.size else np.zeros((0, 3), np.int64)


def _parse_obj(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """OBJ reader that keeps polygons (fan-triangulated) and reports bad indices precisely."""
    plain = plain_triangles(data)
    if plain is not None:
        return plain
    vertices, polygons, _ = read_obj_polygons(data)
    return vertices, triangulate_polygons(polygons, vertices)


def read_obj_polygons(
    source: str | Path | bytes, groups: set[str] | None = None
) -> tuple[np.ndarray, list[list[int]], list[str]]:
    """Parse an OBJ into (vertices, polygons as 0-based index lists, group name per polygon).

    With ``groups`` only polygons of those groups are returned; the vertex list is
    always complete, so indices stay those of the file.
    """
    text = Path(source).read_bytes() if isinstance(source, (str, Path)) else source
    try:
        lines = text.decode("utf-8-sig", errors="strict").splitlines()  # -sig: a byte-order mark is not part of line 1
    except UnicodeDecodeError:
        raise MeshError("unparsable", "Could not parse the OBJ file: it is not text.") from None
    verts: list[list[float]] = []
    polys: list[list[int]] = []
    poly_groups: list[str] = []
    group = "default"
    for lineno, line in enumerate(lines, 1):
        parts = line.split()
        if not parts:
            continue
        tag = parts[0]
        try:
            if tag == "v":
                verts.append([float(parts[1]), float(parts[2]), float(parts[3])])
            elif tag == "f":
                idx = []
                for token in parts[1:]:
                    i = int(token.split("/")[0])
                    idx.append(i - 1 if i > 0 else len(verts) + i)
                if len(idx) < 3:
                    raise ValueError("a face needs at least three vertices")
                if groups is None or group in groups:
                    polys.append(idx)
                    poly_groups.append(group)
            elif tag == "g" or tag == "o":
                group = parts[1] if len(parts) > 1 else "default"
        except (ValueError, IndexError):
            raise MeshError("unparsable", f"Could not parse the OBJ file at line {lineno}: '{line.strip()[:60]}' is not a "
                            f"valid '{tag}' line.") from None
    return np.asarray(verts, dtype=np.float64).reshape(-1, 3), polys, poly_groups


def triangulate_polygons(polygons: list[list[int]], vertices: np.ndarray) -> np.ndarray:
    """Triangles of the polygons (:func:`core.mesh.polygon_triangles.polygon_triangles`: a fan where convex, ear
    clipping where concave); an index outside the vertex list is a MeshError."""
    n = len(vertices)
    bad = sum(1 for p in polygons if min(p) < 0 or max(p) >= n)  # Python ints: an index beyond int64 is counted too
    if bad:
        raise MeshError("bad_index", f"{bad} face(s) reference vertices that do not exist (the file has {n} vertices).")
    return polygon_triangles(polygons, vertices)


def validate(
    vertices: np.ndarray,
    faces: np.ndarray,
    *,
    max_faces: int | None = DEFAULT_MAX_FACES,
) -> TriMesh:
    """Check and normalise a triangle soup: finite, indexed, manifold, not degenerate.

    Repairs that are safe are done and counted in ``report``: duplicate vertices
    merged, unreferenced vertices dropped, a few zero-area faces removed, winding
    made consistent.
    """
    vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    report: dict = {"input_vertices": int(len(vertices)), "input_faces": int(len(faces))}
    _check_soup(vertices, faces, max_faces)
    # tolerances are relative to the mesh's own size and position, so a small mesh far from the origin is
    # judged like one at it
    low = vertices.min(axis=0)
    span = float((vertices.max(axis=0) - low).max()) or 1.0
    vertices, faces = _merge_duplicate_vertices(vertices, faces, low, span, report)
    faces = _drop_degenerate_faces((vertices - low) / span, faces, report)
    faces = _drop_duplicate_faces(faces, report)
    nonmanifold = int((edge_face_counts(faces) > 2).sum())
    if nonmanifold:
        raise MeshError(
            "non_manifold",
            f"The mesh has {nonmanifold} non-manifold edge(s) shared by more than two faces.",
        )
    vertices, faces = _drop_unreferenced_vertices(vertices, faces, report)
    faces, flipped = _orient_consistently(faces)
    if flipped < 0:
        raise MeshError("non_orientable", "The mesh is not orientable (e.g. a Möbius strip).")
    report["reoriented_faces"] = flipped
    report["vertices"] = int(len(vertices))
    report["faces"] = int(len(faces))
    return TriMesh(vertices=vertices, faces=faces, report=report)


def _check_soup(vertices: np.ndarray, faces: np.ndarray, max_faces: int | None) -> None:
    """Refuse what no repair can use: no faces, too many, indices outside the vertices, coordinates that are not
    finite or whose lengths and areas overflow."""
    if len(faces) == 0:
        raise MeshError("no_faces", "The mesh has no faces (a point cloud or an empty mesh cannot be quadrangulated).")
    if max_faces is not None and len(faces) > max_faces:
        raise MeshError("too_many_faces", f"The mesh has {len(faces)} faces; the limit is {max_faces}.")
    if faces.min() < 0 or faces.max() >= len(vertices):
        bad = int(((faces < 0) | (faces >= len(vertices))).any(axis=1).sum())
        raise MeshError("bad_index", f"{bad} face(s) reference vertices that do not exist (the mesh has {len(vertices)} vertices).")
    if not np.isfinite(vertices).all():
        bad = int((~np.isfinite(vertices)).any(axis=1).sum())
        raise MeshError("non_finite", f"{bad} vertex coordinate(s) are NaN or infinite.")
    extent = float(np.abs(vertices).max())
    if extent > MAX_COORDINATE or 0 < extent < 1 / MAX_COORDINATE:
        raise MeshError("coordinates_out_of_range", f"Vertex coordinates reach {extent:.3g} in magnitude; lengths and areas "
                        f"overflow or underflow outside {1 / MAX_COORDINATE:.0e} to {MAX_COORDINATE:.0e}. Rescale the mesh.")


def _merge_duplicate_vertices(vertices: np.ndarray, faces: np.ndarray, low: np.ndarray, span: float,
                              report: dict) -> tuple[np.ndarray, np.ndarray]:
    """Vertices equal to within 1e-9 of the mesh's size merged (STL and some exporters split every corner)."""
    keys = np.round((vertices - low) / (span * 1e-9)).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    report["merged_vertices"] = int(len(vertices) - len(first))
    return vertices[first], inverse.reshape(-1)[faces]


def _drop_degenerate_faces(unit: np.ndarray, faces: np.ndarray, report: dict) -> np.ndarray:
    """Faces that collapsed to an edge or a point, or have zero area, dropped where they are few; ``unit``: the
    vertices in units of the mesh's size, so tiny and huge meshes are judged alike."""
    collapsed = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])
    relative_area = face_frames(unit, faces).area
    scale = float(np.linalg.norm(unit.max(0) - unit.min(0)))
    degenerate = collapsed | (relative_area <= scale**2 * 1e-14)
    n_deg = int(degenerate.sum())
    if n_deg:
        if n_deg > MAX_DEGENERATE_FRACTION * len(faces) and n_deg > 2:
            raise MeshError(
                "degenerate",
                f"{n_deg} of {len(faces)} faces have zero area; too many to drop safely.",
            )
        faces = faces[~degenerate]
    report["removed_degenerate_faces"] = n_deg
    if len(faces) == 0:
        raise MeshError("no_faces", "The mesh has no faces with non-zero area.")
    return faces


def _drop_duplicate_faces(faces: np.ndarray, report: dict) -> np.ndarray:
    """Exact repeats of a face (the same three vertices) dropped: they make edges non-manifold."""
    _, keep = np.unique(np.sort(faces, axis=1), axis=0, return_index=True)
    report["removed_duplicate_faces"] = int(len(faces) - len(keep))
    return faces[np.sort(keep)]


def _drop_unreferenced_vertices(vertices: np.ndarray, faces: np.ndarray, report: dict) -> tuple[np.ndarray, np.ndarray]:
    """Vertices no face uses dropped, the faces renumbered."""
    used = np.unique(faces)
    report["removed_unreferenced_vertices"] = int(len(vertices) - len(used))
    remap = np.full(len(vertices), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return vertices[used], remap[faces]


def _orient_consistently(faces: np.ndarray) -> tuple[np.ndarray, int]:
    """Flip faces so that every interior edge is traversed in opposite directions.

    Breadth-first over face adjacency per connected component, keeping each
    component's majority orientation; returns the number of flipped faces, or -1
    when the surface is not orientable.
    """
    from collections import deque

    m = len(faces)
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    _, edge_id = unique_pairs(np.sort(directed, axis=1), return_inverse=True)
    order = np.argsort(edge_id, kind="stable")
    pair = np.nonzero(edge_id[order][1:] == edge_id[order][:-1])[0]
    h0, h1 = order[pair], order[pair + 1]
    f0, f1 = h0 // 3, h1 // 3
    # same direction along the shared edge => the two faces disagree in orientation
    disagree = (directed[h0, 0] == directed[h1, 0]).astype(np.int8)
    if not disagree.any():
        return faces, 0
    src = np.concatenate([f0, f1])
    dst = np.concatenate([f1, f0])
    flag = np.concatenate([disagree, disagree])
    by_src = np.argsort(src, kind="stable")
    dst, flag = dst[by_src].tolist(), flag[by_src].tolist()
    start = np.searchsorted(src[by_src], np.arange(m + 1)).tolist()
    flip = [-1] * m
    components = []
    for root in range(m):
        if flip[root] >= 0:
            continue
        flip[root] = 0
        members = [root]
        queue = deque([root])
        while queue:
            f = queue.popleft()
            for k in range(start[f], start[f + 1]):
                g, want = dst[k], flip[f] ^ flag[k]
                if flip[g] < 0:
                    flip[g] = want
                    members.append(g)
                    queue.append(g)
                elif flip[g] != want:
                    return faces, -1
        components.append(members)
    sel = np.asarray(flip, dtype=bool)
    for members in components:
        idx = np.asarray(members)
        if sel[idx].sum() * 2 > len(idx):
            sel[idx] = ~sel[idx]
    out = faces.copy()
    out[sel] = out[sel][:, [0, 2, 1]]
    return out, int(sel.sum())
