"""The classical baseline: a smooth cross field that follows principal curvature directions.

Principal directions (libigl) are noisy where curvature is nearly umbilic, so the field
is the smoothest 4-RoSy field that follows them where curvature is strongly anisotropic
(and follows boundary tangents on open meshes and crease tangents on sharp edges): a sparse least-squares problem on the
complex 4th-power representation z_f = exp(4iθ_f), solved by sparse Cholesky (its real twin). Both
vectors have the target edge length, except where the surface turns sharply: there quads are made small
enough that one straddling the turn stays close to the surface (:func:`chord_limited_sizes`).
"""
from __future__ import annotations

import igl
import numpy as np
import scipy.sparse as sp

from core.fields.frame_field import FrameField
from core.fields.pole_split import split_poles as spread_poles
from core.fields.singularities import field_singularities
from core.linalg.cholesky import Factor
from core.mesh import EdgeTopology, FaceFrames, MeshError, TriMesh
from core.mesh.features import crease_chains, edge_directions, is_faceted, sharp_edges
from core.mesh.mirror_plane import MirrorPlane

#: an edge length beyond this many bounding-box diagonals is refused (no quad is that long; the sizes overflow)
MAX_EDGE_LENGTH_DIAGONALS = 100.0
#: weight of following principal directions relative to smoothness, where anisotropy is high
CURVATURE_WEIGHT = 1.0
#: weight of following the boundary or crease tangent in faces along a boundary or crease
BOUNDARY_WEIGHT = 100.0
#: a face follows its boundary/crease tangents only where they agree: |mean of exp(4iθ)| above this
TANGENT_COHERENCE = 0.9
#: anisotropy |k1 - k2| times the mean edge length (radians of turning per edge) that counts as fully
#: confident at least; without this floor a nearly umbilic surface (a noisy sphere) would trust its noise
MIN_ANISOTROPY = 0.1
#: tiny pull towards each face's x axis so the problem is never singular (flat regions)
REGULARIZER = 1e-6
#: a quad straddling a sharp turn may leave the surface by at most this share of the bounding-box diagonal
CHORD_TOLERANCE = 0.004
#: sizes shrink near sharp turns to at most this factor of the target edge length, no further
MIN_SIZE_FACTOR = 0.25
#: neighbouring faces' sizes differ by at most this factor (a gentle gradation the parametrization can follow)
SIZE_GRADATION = 1.3
#: re-solves that free the curvature data around singularities of index ±1 or more
MAX_SPLIT_ROUNDS = 4
#: radius (in target edge lengths) of the ring a pole that stays is split onto, where no boundary or crease is nearer
POLE_RING_EDGES = 3.0
#: where the field crosses a mirror plane more than this far (median) from the plane's line, it is solved again
#: following that line: mirror-averaged, a cross beyond 22.5° from the line turns to 45°, a cross that is its own
#: mirror image too but meets the half's border on the plane through a row of 3/5 pairs
MAX_PLANE_OFFSET_DEG = 22.5
#: the default edge length gives at least this many quads around the surface's typical cross-section
QUADS_AROUND_A_TUBE = 8
#: a vertex within this share of the bounding-box diagonal of a mirror plane lies on it
PLANE_TOLERANCE = 1e-9
#: radius (in mean input edge lengths) of the first freed region; it doubles with each round
SPLIT_RADIUS = 3.0


def default_edge_length(mesh: TriMesh) -> float:
    """The mean edge length of the input: quads as fine as its triangles, so the quad mesh keeps
    the input's detail (about half as many quads as triangles)."""
    e = mesh.vertices[mesh.faces[:, [1, 2, 0]]] - mesh.vertices[mesh.faces]
    return float(np.linalg.norm(e, axis=2).mean())


def _angles_in_frames(frames: FaceFrames, directions: np.ndarray) -> np.ndarray:
    """Angle of each (m,3) direction in its face's (x, y) basis."""
    return np.arctan2((directions * frames.y).sum(1), (directions * frames.x).sum(1))


def principal_curvature(mesh: TriMesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per vertex (libigl): the first principal direction (n,3) and the two principal curvatures (n,), (n,)."""
    try:
        pd1, _, pv1, pv2, _ = igl.principal_curvature(mesh.vertices, mesh.faces)
    except Exception:  # libigl fails on some tiny or degenerate inputs; its messages name its internals
        raise MeshError("curvature_failed", "Principal curvature could not be computed on this mesh (too few or too "
                        "degenerate triangles around some vertex); upload a field, or a finer, cleaner mesh.") from None
    return np.nan_to_num(np.asarray(pd1, float)), np.nan_to_num(np.asarray(pv1, float)), np.nan_to_num(np.asarray(pv2, float))


def default_size(mesh: TriMesh, curvature: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> float:
    """The curvature field's edge length when none is asked for: the mean input edge length
    (:func:`default_edge_length`), but small enough for QUADS_AROUND_A_TUBE quads around the surface's typical cross-section
    (an eighth of the circle of the area-weighted median radius of curvature) on a mesh that is not faceted: the
    long triangles of a coarse tube (a 50:1 capsule's one-band side) would otherwise ask for quads as wide as it.
    A faceted mesh (core.mesh.features.FACETED_SHARE) has its curvature at its edges, not across its faces."""
    h = default_edge_length(mesh)
    if is_faceted(mesh):
        return h
    _, pv1, pv2 = principal_curvature(mesh) if curvature is None else curvature
    k = np.maximum(np.abs(pv1), np.abs(pv2))
    area = np.zeros(len(mesh.vertices))
    np.add.at(area, mesh.faces.ravel(), np.repeat(mesh.frames.area / 3.0, 3))
    order = np.argsort(k)
    cumulative = np.cumsum(area[order])
    k_median = float(k[order][np.searchsorted(cumulative, 0.5 * cumulative[-1])])
    if not k_median > 0:
        return h
    return min(h, 2.0 * np.pi / QUADS_AROUND_A_TUBE / k_median)


def principal_targets(mesh: TriMesh, frames: FaceFrames,
                      curvature: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per face: unit 4th-power target from principal directions, and its confidence in [0, 1].

    The confidence grows with the anisotropy |k1 - k2|, relative to the mesh's own 75th
    percentile but never to less than :data:`MIN_ANISOTROPY` per mean edge length. ``curvature``:
    :func:`principal_curvature` of the mesh, where already computed.
    """
    pd1, pv1, pv2 = principal_curvature(mesh) if curvature is None else curvature
    aniso = np.abs(pv1 - pv2)
    z = np.zeros(len(frames), dtype=np.complex128)
    for c in range(3):
        vid = mesh.faces[:, c]
        theta = _angles_in_frames(frames, pd1[vid])
        z += aniso[vid] * np.exp(4j * theta)
    magnitude = np.abs(z) / 3.0
    scale = max(np.percentile(magnitude, 75), MIN_ANISOTROPY / default_edge_length(mesh))
    confidence = np.clip(magnitude / max(scale, 1e-300), 0.0, 1.0) ** 2
    target = np.where(np.abs(z) > 0, z / np.maximum(np.abs(z), 1e-300), 1.0)
    return target, confidence


def smooth_cross_field(
    mesh: TriMesh,
    frames: FaceFrames,
    topo: EdgeTopology,
    target: np.ndarray,
    weight: np.ndarray,
) -> np.ndarray:
    """Per-face angle θ_f of the smoothest cross field close to ``target`` (4th powers) with ``weight``.

    ``topo`` is ``mesh.topology``.
    """
    edges, ef = topo.edges, topo.edge_faces
    interior = topo.interior
    e_int, f, g = edges[interior], ef[interior, 0], ef[interior, 1]
    d = mesh.vertices[e_int[:, 1]] - mesh.vertices[e_int[:, 0]]
    alpha_f = np.arctan2((d * frames.y[f]).sum(1), (d * frames.x[f]).sum(1))
    alpha_g = np.arctan2((d * frames.y[g]).sum(1), (d * frames.x[g]).sum(1))
    # the cross relative to the shared edge must agree on both sides
    w_edge = np.sqrt((d * d).sum(1) / (frames.area[f] + frames.area[g] + 1e-300))
    rows = np.arange(len(f))
    m = len(frames)
    smooth = sp.coo_matrix(
        (
            np.concatenate([w_edge * np.exp(-4j * alpha_f), -w_edge * np.exp(-4j * alpha_g)]),
            (np.concatenate([rows, rows]), np.concatenate([f, g])),
        ),
        shape=(len(f), m),
    ).tocsr()
    w_data = np.sqrt(np.maximum(weight, 0.0) + REGULARIZER)
    data = sp.diags(w_data)
    A = sp.vstack([smooth, data]).tocsc()
    b = np.concatenate([np.zeros(len(f), np.complex128), w_data * np.where(weight > 0, target, 1.0)])
    H = (A.conj().T @ A).tocsr()
    rhs = A.conj().T @ b
    # the Hermitian system as its real symmetric positive definite twin [[Re, -Im], [Im, Re]]: sparse Cholesky
    re, im = H.real, H.imag
    twin = sp.bmat([[re, -im], [im, re]], format="csr")
    x = Factor(twin).solve(np.concatenate([rhs.real, rhs.imag]))
    return np.angle(x[:m] + 1j * x[m:]) / 4.0


def tangent_targets(frames: FaceFrames, faces: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """4th-power targets from (k,2) tangent ``directions`` in the listed ``faces`` (averaged per face)."""
    target = np.ones(len(frames), np.complex128)
    z = np.zeros(len(frames), np.complex128)
    np.add.at(z, faces, np.exp(4j * np.arctan2(directions[:, 1], directions[:, 0])))
    count = np.bincount(faces, minlength=len(frames))
    # a face whose edges ask for different crosses (where creases meet at a corner) is left free
    mask = np.abs(z) > TANGENT_COHERENCE * count
    target[mask] = z[mask] / np.abs(z[mask])
    return target, mask


def constrained_directions(mesh: TriMesh, frames: FaceFrames, topo: EdgeTopology) -> tuple[np.ndarray, np.ndarray]:
    """(faces, directions) the field must follow: boundary edges in their face, crease lines in both faces."""
    ef = topo.edge_faces
    boundary = np.nonzero((ef < 0).any(axis=1))[0]
    b_faces = ef[boundary].max(axis=1)
    creases = sharp_edges(mesh.vertices, topo, frames)
    c_faces = np.concatenate([ef[creases, 0], ef[creases, 1]])
    faces = np.concatenate([b_faces, c_faces])
    return faces, edge_directions(mesh.vertices, topo, frames, np.concatenate([boundary, creases, creases]), faces)


def plane_directions(mesh: TriMesh, frames: FaceFrames, plane: MirrorPlane) -> tuple[np.ndarray, np.ndarray]:
    """(faces, directions) of the faces the mirror plane crosses, each along its line through the face.

    The symmetric quad mesh is the quad mesh of one half, whose cut along the plane must be an iso-line
    (see MAX_PLANE_OFFSET_DEG: a sphere cut at its equator). A face crosses the plane where it has vertices
    on both sides, or an edge in it (within PLANE_TOLERANCE of the diagonal); faces lying in the plane have
    no such line and are left out.
    """
    d = plane.signed_distance(mesh.vertices)[mesh.faces]
    tolerance = PLANE_TOLERANCE * mesh.bbox_diagonal()
    on = np.abs(d) <= tolerance
    line = np.cross(np.broadcast_to(plane.normal, frames.n.shape), frames.n)
    length = np.linalg.norm(line, axis=1)
    crossing = ((d < -tolerance).any(axis=1) & (d > tolerance).any(axis=1)) | (on.sum(axis=1) == 2)
    faces = np.nonzero(crossing & (length > 1e-6))[0]
    t = line[faces] / length[faces, None]
    return faces, np.stack([(t * frames.x[faces]).sum(1), (t * frames.y[faces]).sum(1)], axis=1)


def chord_limited_sizes(mesh: TriMesh, frames: FaceFrames, topo: EdgeTopology, h: float) -> np.ndarray:
    """Per-face edge length: ``h``, or less next to edges where the surface turns sharply.

    A quad whose vertices lie a half edge length s/2 on either side of an edge with turning
    (dihedral) angle β cuts the corner at a distance (s/2)·sin(β/2). Where no edge chain follows
    such a turn (a bevel the remesher zigzagged, a crease the field cannot line up with), only
    small quads keep the quad mesh within :data:`CHORD_TOLERANCE` of the diagonal; elsewhere the
    size stays ``h``. Sizes grow away from the turn by at most :data:`SIZE_GRADATION` per face.
    """
    ef = topo.edge_faces
    inner = topo.interior
    f, g = ef[inner, 0], ef[inner, 1]
    cos_turn = np.clip((frames.n[f] * frames.n[g]).sum(axis=1), -1.0, 1.0)
    half_turn_sin = np.sqrt(np.maximum(0.5 * (1.0 - cos_turn), 0.0))  # sin(β/2)
    limit = 2.0 * CHORD_TOLERANCE * mesh.bbox_diagonal() / np.maximum(half_turn_sin, 1e-12)
    size = np.full(len(frames), np.log(h))
    np.minimum.at(size, f, np.log(limit))
    np.minimum.at(size, g, np.log(limit))
    size = np.maximum(size, np.log(MIN_SIZE_FACTOR * h))
    step = np.log(SIZE_GRADATION)
    while True:  # grade: each face at most one step above its smallest neighbour
        graded = size.copy()
        np.minimum.at(graded, f, size[g] + step)
        np.minimum.at(graded, g, size[f] + step)
        if np.array_equal(graded, size):
            return np.exp(size)
        size = graded


def thin_strips(mesh: TriMesh, frames: FaceFrames, topo: EdgeTopology) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(faces, widths, directions (k,2)) of the triangles that span a strip between two creases: a crease edge and,
    opposite it, a vertex of another crease (the rim of a thin disc, the wall of a coarse plate), with the
    distance between the two and the crease edge's direction in the face's frame.

    Both creases get integer iso-lines; where the strip is narrower than the quads, the iso-lines round onto one
    and the strip folds, unless the field's size across it is its width (:func:`_sized_field`).
    """
    V, F = mesh.vertices, mesh.faces
    creases, chain, _ = crease_chains(V, topo, frames)
    if len(creases) == 0:
        return np.zeros(0, np.int64), np.zeros(0), np.zeros((0, 2))
    vertex_chain = np.full(len(V), -1, np.int64)
    for side in (0, 1):
        ends = topo.edges[creases, side]
        clash = (vertex_chain[ends] >= 0) & (vertex_chain[ends] != chain)
        vertex_chain[ends] = np.where(clash, -2, chain)  # -2: a corner of several creases
    faces, widths, edge_ids = [], [], []
    for side in (0, 1):
        f = topo.edge_faces[creases, side]
        a, b = V[topo.edges[creases, 0]], V[topo.edges[creases, 1]]
        opposite = F[f].sum(axis=1) - topo.edges[creases].sum(axis=1)
        held = (vertex_chain[opposite] != -1) & (vertex_chain[opposite] != chain)
        d = (b - a) / np.linalg.norm(b - a, axis=1, keepdims=True)
        r = V[opposite] - a
        faces.append(f[held])
        widths.append(np.linalg.norm(r - (r * d).sum(1, keepdims=True) * d, axis=1)[held])
        edge_ids.append(creases[held])
    faces, widths, edge_ids = np.concatenate(faces), np.concatenate(widths), np.concatenate(edge_ids)
    return faces, widths, edge_directions(V, topo, frames, edge_ids, faces)


def _sized_field(frames: FaceFrames, theta: np.ndarray, size: np.ndarray,
                 strips: tuple[np.ndarray, np.ndarray, np.ndarray]) -> FrameField:
    """The cross of angles ``theta`` with edge length ``size``; across each of the ``strips`` (:func:`thin_strips`),
    the vector closer to perpendicular to the strip is shortened to the strip's width where that is smaller."""
    u = size[:, None] * np.stack([np.cos(theta), np.sin(theta)], axis=1)
    v = size[:, None] * np.stack([-np.sin(theta), np.cos(theta)], axis=1)
    if len(strips[0]):
        faces, widths, along = strips
        narrow = widths < size[faces]
        faces, widths, along = faces[narrow], widths[narrow], along[narrow]
        u_across = np.abs((u[faces] * along).sum(1)) < np.abs((v[faces] * along).sum(1))
        across = np.where(u_across[:, None], u[faces], v[faces])
        short = across * (widths / np.linalg.norm(across, axis=1))[:, None]
        u[faces[u_across]] = short[u_across]
        v[faces[~u_across]] = short[~u_across]
    return FrameField(frames, u, v)


def curvature_field(mesh: TriMesh, edge_length: float | None = None, split_poles: bool = True,
                    mirror: MirrorPlane | None = None) -> FrameField:
    """Cross field aligned with principal curvature directions, sized by ``edge_length`` (smaller at sharp turns).

    Principal directions of a surface of revolution circle its poles (the caps of a capsule),
    an index +1 singularity that no quad mesh can have. Where the field has such singularities
    (index ±1 or more), the curvature data around them is dropped and the field re-solved:
    smoothness alone splits a +1 into four +1/4 (valence-3) singularities. Poles that stay (a flat cap
    whose rim the field follows) are split by :func:`core.fields.pole_split.split_poles` unless
    ``split_poles`` is False; in mirror pairs where the field will be averaged in the plane ``mirror``. With a
    plane, a field that crosses it more than MAX_PLANE_OFFSET_DEG from its trace is solved again following the trace
    (:func:`plane_directions`). Strips between two creases narrower than the quads get their width as the size across
    (:func:`thin_strips`). The field carries the singular vertices found by the pole check (``FrameField.singularities``).
    """
    if edge_length is not None and not (np.isfinite(edge_length) and edge_length > 0):
        raise MeshError("invalid_parameter", f"The edge length must be a positive number, not {edge_length}.")
    if edge_length is not None:
        diagonal = float(np.linalg.norm(mesh.vertices.max(axis=0) - mesh.vertices.min(axis=0)))
        if edge_length > MAX_EDGE_LENGTH_DIAGONALS * diagonal:
            raise MeshError("invalid_parameter", f"The edge length {edge_length:g} is more than {MAX_EDGE_LENGTH_DIAGONALS:g} "
                            f"times the mesh's diagonal ({diagonal:.3g}); no quad of the mesh can be that long.")
    curvature = principal_curvature(mesh)
    h = float(edge_length) if edge_length is not None else default_size(mesh, curvature)
    frames = mesh.frames
    faces, directions = constrained_directions(mesh, frames, mesh.topology)
    strips = thin_strips(mesh, frames, mesh.topology)
    field = _followed_field(mesh, h, faces, directions, strips, split_poles, mirror, curvature)
    if mirror is None:
        return field
    on_plane, along_plane = plane_directions(mesh, frames, mirror)
    if len(on_plane) == 0 or np.median(cross_offset_deg(field.local_u[on_plane], along_plane)) <= MAX_PLANE_OFFSET_DEG:
        return field
    free = ~np.isin(on_plane, faces)
    return _followed_field(mesh, h, np.concatenate([faces, on_plane[free]]), np.concatenate([directions, along_plane[free]]),
                           strips, split_poles, mirror, curvature)


def cross_offset_deg(local_u: np.ndarray, along: np.ndarray) -> np.ndarray:
    """Per face: how far the cross of ``local_u`` (k,2) is turned from the one along ``along`` (k,2), 0° to 45°."""
    cos = np.abs((local_u * along).sum(1)) / np.maximum(np.linalg.norm(local_u, axis=1) * np.linalg.norm(along, axis=1), 1e-300)
    turn = np.degrees(np.arccos(np.clip(cos, 0.0, 1.0)))
    return np.minimum(turn, 90.0 - turn)


def _followed_field(mesh: TriMesh, h: float, faces: np.ndarray, directions: np.ndarray,
                    strips: tuple[np.ndarray, np.ndarray, np.ndarray], split_poles: bool, mirror: MirrorPlane | None,
                    curvature: tuple[np.ndarray, np.ndarray, np.ndarray]) -> FrameField:
    """The sized cross field that follows principal directions (``curvature``: :func:`principal_curvature`) and the
    tangent ``directions`` in ``faces``, narrow across the ``strips`` (:func:`thin_strips`), its poles freed and
    split (:func:`curvature_field`)."""
    frames, topo = mesh.frames, mesh.topology
    target, confidence = principal_targets(mesh, frames, curvature)
    weight = CURVATURE_WEIGHT * confidence
    b_target, b_mask = tangent_targets(frames, faces, directions)
    target = np.where(b_mask, b_target, target)
    weight = np.where(b_mask, BOUNDARY_WEIGHT, weight)
    centroids = mesh.vertices[mesh.faces].mean(axis=1)
    radius = SPLIT_RADIUS * default_edge_length(mesh)
    size = chord_limited_sizes(mesh, frames, topo, h)
    for _ in range(MAX_SPLIT_ROUNDS + 1):
        field = _sized_field(frames, smooth_cross_field(mesh, frames, topo, target, weight), size, strips)
        field.singularities = field_singularities(mesh, field)
        poles = [s for s in field.singularities if abs(s["index"]) >= 1]
        if not poles:
            return field
        near = np.zeros(len(frames), dtype=bool)
        for p in poles:
            near |= np.linalg.norm(centroids - np.asarray(p["position"]), axis=1) < radius
        weight = np.where(near & ~b_mask, 0.0, weight)
        radius *= 2.0
    if not split_poles:
        return field
    field = spread_poles(mesh, field, [p["vertex"] for p in poles], [round(4 * p["index"]) for p in poles], b_mask,
                        POLE_RING_EDGES * h, mirror)
    field.singularities = field_singularities(mesh, field)
    return field
