"""The mirror plane of a near-symmetric mesh: principal axes as starting planes, refined by a reflection ICP.

A plane n·x = d reflects a point p to p − 2 (n·p − d) n. For each starting plane the fit alternates two
steps: reflect surface samples, find where the reflections meet the surface (nearest dense sample, then
onto its tangent plane), and refit the plane to the pairs (sample, foot): n is the dominant direction of
their differences, d the mean of n·(their midpoints). The worst tenth of the pairs is left out of each
refit, so a small asymmetric part does not tilt the plane. The plane whose reflections lie closest to
the surface wins; it counts as a symmetry plane when that mean distance, in RMS radii of the surface,
is at most :data:`SYMMETRY_RESIDUAL`.

Starting planes: the three principal axes of the surface through its centroid (the normal of any
mirror plane of a shape is one of them) and the three coordinate axes, for shapes whose principal
axes are not unique (a cube, a sphere).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.errors import MeshError
from core.mesh.sampling import surface_centroid, world_surface_samples
from core.mesh.trimesh import TriMesh

#: a mean reflection distance up to this many RMS radii of the surface counts as mirror symmetry
SYMMETRY_RESIDUAL = 0.004
#: the values of ``--symmetry``: find the plane, a coordinate axis as the plane's normal, or none
SYMMETRY_MODES = ("auto", "x", "y", "z", "none")
#: a piece's reflection counts as found when its vertices lie within this many of its median edge lengths of the mesh's
PIECE_MIRROR_EDGES = 2.0
#: samples reflected, and the denser samples their reflections are matched to
PROBE_SAMPLES = 2048
TARGET_SAMPLES = 16384
#: ICP steps from every starting plane, then further steps from the best of them
START_ITERATIONS = 4
ICP_ITERATIONS = 10
#: share of the pairs (the farthest) left out of each refit
TRIM_SHARE = 0.1
#: starting normals closer than this to an earlier one are not tried again
DUPLICATE_START_DEG = 5.0


@dataclass(frozen=True)
class MirrorPlane:
    """The plane n·x = offset (n a unit vector) and its reflection."""

    normal: np.ndarray
    offset: float

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """(k,) n·p − offset for points (k,3)."""
        return np.asarray(points, np.float64) @ self.normal - self.offset

    def reflect(self, points: np.ndarray) -> np.ndarray:
        """(k,3) the mirror images of points (k,3)."""
        points = np.asarray(points, np.float64)
        return points - 2.0 * self.signed_distance(points)[:, None] * self.normal

    def reflect_vectors(self, vectors: np.ndarray) -> np.ndarray:
        """(k,3) the mirror images of direction vectors (k,3) (no offset)."""
        vectors = np.asarray(vectors, np.float64)
        return vectors - 2.0 * (vectors @ self.normal)[:, None] * self.normal

    def to_json(self) -> dict:
        """Rounded to 9 decimals; + 0.0 turns a rounded -0.0 into 0.0, so no printer shows "-0"."""
        return {"normal": [round(float(x), 9) + 0.0 for x in self.normal], "offset": round(float(self.offset), 9) + 0.0}


@dataclass(frozen=True)
class PlaneFit:
    """The best plane found, its residual (mean reflection distance in RMS radii), and whether it counts."""

    best: MirrorPlane
    residual: float
    symmetric: bool

    @property
    def plane(self) -> MirrorPlane | None:
        """The plane when the mesh counts as mirror-symmetric (or the plane was given), else None."""
        return self.best if self.symmetric else None


class _Surface:
    """Dense surface samples with normals and a k-d tree, to find where reflected points meet the surface."""

    def __init__(self, mesh: TriMesh):
        from scipy.spatial import cKDTree

        dense = world_surface_samples(mesh.vertices, mesh.faces, TARGET_SAMPLES, seed=11)
        self.points, self.normals = dense[:, :3], dense[:, 3:]
        self.tree = cKDTree(self.points)
        self.probes = world_surface_samples(mesh.vertices, mesh.faces, PROBE_SAMPLES, seed=12)[:, :3]
        self.centroid = surface_centroid(mesh.vertices, mesh.faces)
        self.radius = max(float(np.sqrt(((self.probes - self.centroid) ** 2).sum(axis=1).mean())), 1e-300)

    def feet(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Where points (k,3) meet the surface (on the nearest sample's tangent plane), that plane's
        normals, and the points' distances to it."""
        _, nearest = self.tree.query(points)
        n = self.normals[nearest]
        height = ((points - self.points[nearest]) * n).sum(axis=1)
        return points - height[:, None] * n, n, np.abs(height)


def _refit(plane: MirrorPlane, probes: np.ndarray, feet: np.ndarray, foot_normals: np.ndarray, fixed_normal: bool) -> MirrorPlane:
    """One Gauss–Newton step on the point-to-plane distances n_q·(M p − q) of the pairs nearest to the surface.

    With s = n·p − d, turning n by δ (tangent to the unit sphere) and moving d by ε changes M p by
    −2 ((δ·p) n + s δ) + 2 ε n, which gives the Jacobian of each distance.
    """
    n, d = plane.normal, plane.offset
    residual = ((plane.reflect(probes) - feet) * foot_normals).sum(axis=1)
    keep = np.abs(residual) <= np.quantile(np.abs(residual), 1.0 - TRIM_SHARE)
    p, nq, r = probes[keep], foot_normals[keep], residual[keep]
    s = p @ n - d
    columns = [2.0 * (nq @ n)]  # d(distance)/dε
    if not fixed_normal:
        t1 = np.cross(n, np.eye(3)[int(np.argmin(np.abs(n)))])
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(n, t1)
        for t in (t1, t2):
            columns.append(-2.0 * ((p @ t) * (nq @ n) + s * (nq @ t)))
    J = np.stack(columns, axis=1)
    step, *_ = np.linalg.lstsq(J, -r, rcond=None)
    if not fixed_normal:
        n = n + step[1] * t1 + step[2] * t2
        n /= np.linalg.norm(n)
    return MirrorPlane(n, float(d + step[0]))


def _fit_from(surface: _Surface, plane: MirrorPlane, fixed_normal: bool, iterations: int) -> tuple[MirrorPlane, float]:
    """``iterations`` ICP steps from ``plane``: the plane reached and its residual."""
    for _ in range(iterations):
        feet, foot_normals, _ = surface.feet(plane.reflect(surface.probes))
        plane = _refit(plane, surface.probes, feet, foot_normals, fixed_normal)
    _, _, distance = surface.feet(plane.reflect(surface.probes))
    return plane, float(distance.mean()) / surface.radius


def _starting_normals(surface: _Surface) -> list[np.ndarray]:
    centred = surface.probes - surface.centroid
    _, axes = np.linalg.eigh(centred.T @ centred)
    starts: list[np.ndarray] = []
    for n in [*axes.T, *np.eye(3)]:
        if all(abs(float(n @ m)) < np.cos(np.radians(DUPLICATE_START_DEG)) for m in starts):
            starts.append(n / np.linalg.norm(n))
    return starts


def find_mirror_plane(mesh: TriMesh, axis: str = "auto") -> PlaneFit:
    """The mesh's mirror plane.

    Inputs: ``mesh``; ``axis`` "auto" (search; the plane counts when its residual is at most
    :data:`SYMMETRY_RESIDUAL`) or "x", "y", "z" (the plane's normal is that axis, only its offset is
    fitted, and it counts whatever the residual).
    Outputs: a :class:`PlaneFit` with the plane, its residual and whether it counts.
    """
    if axis not in ("auto", "x", "y", "z"):
        raise MeshError("invalid_parameter", f"Unknown symmetry '{axis}'; use one of {', '.join(SYMMETRY_MODES)}.")
    surface = _Surface(mesh)
    through_centroid = lambda n: MirrorPlane(n, float(surface.centroid @ n))  # noqa: E731
    if axis != "auto":
        plane, residual = _fit_from(surface, through_centroid(np.eye(3)["xyz".index(axis)]), True, START_ITERATIONS + ICP_ITERATIONS)
        return PlaneFit(plane, residual, True)
    starts = [_fit_from(surface, through_centroid(n), False, START_ITERATIONS) for n in _starting_normals(surface)]
    plane, residual = _fit_from(surface, min(starts, key=lambda fit: fit[1])[0], False, ICP_ITERATIONS)
    return PlaneFit(plane, residual, residual <= SYMMETRY_RESIDUAL)


def unmirrored_pieces(mesh: TriMesh, plane: MirrorPlane) -> int:
    """How many of the mesh's pieces (vertex-connected) have no mirror image in it: reflected, half or more of
    their vertices lie farther than :data:`PIECE_MIRROR_EDGES` of their own median edge lengths from every
    vertex of the mesh. The plane's residual is an area mean, so a piece too small to weigh in it (a small
    part beside a large one) is checked here: a symmetric layout keeps one half and would lose it."""
    from scipy.spatial import cKDTree

    from core.mesh.quadmesh import face_components
    from core.mesh.trimesh import median_edge_length

    count, label = face_components(mesh.faces, len(mesh.vertices))
    if count <= 1:
        return 0
    distance = cKDTree(mesh.vertices).query(plane.reflect(mesh.vertices))[0]
    missing = 0
    for piece in range(count):
        faces = mesh.faces[label == piece]
        missing += int(np.median(distance[np.unique(faces)]) > PIECE_MIRROR_EDGES * median_edge_length(mesh.vertices, faces))
    return missing
