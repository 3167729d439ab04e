"""Split a cross field's poles (singular vertices of index ±1 or more) into quarter cones around them.

A quad mesh has no vertex of valence 0 or 8, so a pole must become four cones of index ±¼ (for
index ±1; 4|k| cones for index k). Where smoothness can move them apart itself (free data around the
pole) the curvature field does so by re-solving; this is for the poles that stay. A flat disk whose
rim the field must follow (the cap of a cylinder, the base of a cone) is the typical case: the
smoothest 4th-power field on it is r⁴·e^{4iφ}, one zero of order four at the centre, and no data can
be freed there. Each unit of index is sent to a vertex on a ring around the pole, at half the
geodesic distance to the nearest vertex whose faces are held (a boundary or a crease), the units
spread 90° apart in the pole's tangent plane (where a fan of long triangles leaves no free vertex on
that ring, to the pole's nearest neighbours); :func:`core.fields.cones.relocate_cones` then turns the
frames to match. For a field that will be mirror-averaged, the cones are placed in mirror pairs: the
directions are measured from the plane's normal (or a fixed direction parallel to the plane), a set
of angles π/4 + kπ/2 that the reflection maps onto itself, and a pole on the plane is left to the
symmetric layout, which builds half the mesh and takes it on its border.
"""
from __future__ import annotations

import numpy as np
from scipy.sparse.csgraph import dijkstra

from core.fields.cones import interior_graph, relocate_cones
from core.fields.frame_field import FrameField
from core.mesh import TriMesh
from core.mesh.mirror_plane import MirrorPlane

#: the cones go this share of the way from the pole to the nearest held vertex
RING_SHARE = 0.5
#: ... to a vertex whose geodesic distance from the pole is within this factor of that radius
RING_TOLERANCE = 0.4


def split_poles(mesh: TriMesh, ff: FrameField, poles: list[int], pole_index4: list[int], held_faces: np.ndarray,
                max_radius: float, mirror: MirrorPlane | None = None) -> FrameField:
    """``ff`` with each pole vertex (``poles``, index ``pole_index4``/4) spread into |index4| quarter cones.

    Inputs: ``held_faces`` (m,) bool, the faces whose directions are prescribed (boundary or crease
    tangents); the cones are placed off them. ``max_radius``: the ring's radius where no held vertex
    is nearer (mesh units). ``mirror``: the plane the field will be averaged in, or None. Outputs: the turned field (its ``singularities`` list
    empty, for the caller to fill). A pole with no free vertex on its ring is left as it is.
    """
    V, F = mesh.vertices, mesh.faces
    graph = interior_graph(V, mesh.topology.edges, mesh.boundary_vertices, len(V))
    held = np.zeros(len(V), dtype=bool)
    held[F[held_faces].ravel()] = True
    frames = mesh.frames
    targets: list[int] = []
    target_index4: list[int] = []
    reach = 0.0
    for pole, index4 in zip(poles, pole_index4):
        if mirror is not None and abs(float(mirror.signed_distance(V[pole][None])[0])) < 0.5 * max_radius:
            continue
        distance = dijkstra(graph, indices=pole)
        to_held = distance[held & np.isfinite(distance)]
        radius = min(RING_SHARE * float(to_held.min()), max_radius) if len(to_held) else max_radius
        ring = np.nonzero((np.abs(distance - radius) < RING_TOLERANCE * radius) & ~held)[0]
        if len(ring) < abs(index4):
            radius = float(distance[distance > 0].min())
            ring = np.nonzero((distance > 0) & (distance < 1.5 * radius))[0]
            if len(ring) < abs(index4):
                continue
        around = np.nonzero((F == pole).any(axis=1))[0]
        normal = frames.n[around].sum(axis=0)
        normal /= np.linalg.norm(normal)
        x = _reference_direction(frames.x[around[0]] if mirror is None else mirror.normal, normal)
        y = np.cross(normal, x)
        offset = V[ring] - V[pole]
        angle = np.arctan2(offset @ y, offset @ x)
        for j in range(abs(index4)):
            wanted = np.pi / 4 + j * 2 * np.pi / abs(index4)
            miss = radius * np.abs(np.angle(np.exp(1j * (angle - wanted)))) + np.abs(distance[ring] - radius)
            miss[np.isin(ring, targets)] = np.inf  # one cone a vertex: two poles may share a ring (a cone's apex and base)
            if np.isinf(miss).all():
                break
            targets.append(int(ring[np.argmin(miss)]))
            target_index4.append(int(np.sign(index4)))
        reach = max(reach, 2.0 * radius)
    if not targets:
        return ff
    out, _ = relocate_cones(mesh, ff, np.asarray(targets), np.asarray(target_index4), reach)
    return out


def _reference_direction(direction: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Unit projection of ``direction`` onto the plane of ``normal``; where it is nearly parallel to
    ``normal``, a fixed axis perpendicular to ``direction`` projected instead (the same for a pole and its mirror twin)."""
    projected = direction - normal * (direction @ normal)
    if np.linalg.norm(projected) < 0.5 * np.linalg.norm(direction):
        axis = np.eye(3)[np.argmin(np.abs(direction))]
        fixed = np.cross(direction, axis)
        projected = fixed - normal * (fixed @ normal)
    return projected / np.linalg.norm(projected)
