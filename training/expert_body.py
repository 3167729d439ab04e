"""The MakeHuman expert body as the tests and benchmarks use it: Q (the expert quad mesh) and T (a remesh).

Read in place from the CC0 MakeHuman data beside the repository (``../shared/makehuman``):
the base mesh's body group, one Catmull–Clark step for Q, and an isotropic remesh of the
twice-subdivided body for a triangle mesh T of the same surface.
"""
from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np

from core.mesh import read_obj_polygons
from core.mesh.quadmesh import polygons_to_quads, triangulate_quads
from core.mesh.remesh import isotropic_remesh
from core.mesh.subdivide import catmull_clark

MAKEHUMAN = Path(__file__).resolve().parents[2] / "shared" / "makehuman"
BASE_OBJ = MAKEHUMAN / "3dobjs" / "base.obj"


@cache
def body_quads() -> tuple[np.ndarray, np.ndarray]:
    """MakeHuman hm08 body group: 13380 vertices (k,3), 13378 quads (q,4), closed (decimetres)."""
    V, P, _ = read_obj_polygons(BASE_OBJ, groups={"body"})
    return polygons_to_quads(V, P)


@cache
def body_q() -> tuple[np.ndarray, np.ndarray]:
    """The body after one Catmull–Clark step (53512 quads): the expert mesh Q."""
    return catmull_clark(*body_quads(), steps=1)


@cache
def body_triangles(target_faces: int = 40000) -> tuple[np.ndarray, np.ndarray]:
    """An isotropic remesh of Q' (two Catmull–Clark steps) with about ``target_faces`` triangles: T."""
    V2, Q2 = catmull_clark(*body_quads(), steps=2)
    return isotropic_remesh(V2, triangulate_quads(Q2), target_faces)
