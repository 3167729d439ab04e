"""Field-guided quadrangulation: frame field -> seamless integer-grid map -> pure quad mesh.

Stages (DESIGN.md "Quadrangulation"): target Jacobians (jacobian), matchings and singular
vertices (matching), cut graph and combing (cutgraph), the seamless system (seamless, energy),
greedy integer rounding (rounding), quad extraction (extract), clean-up and checks (cleanup).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from core.fields.frame_field import FrameField
from core.mesh import MeshError, TriMesh

__all__ = ["QuadResult", "quadrangulate"]

#: a quad mesh covering less than this share of the input's area is a failed map, not a result (a good one covers
#: 0.89-1.0 of it: quads cut the corners of coarse inputs)
MIN_COVERED_AREA = 0.5
#: ... or, for a closed input, when the holes the filling could not close hold more than this share of its edges
#: (two per quad): a map folded in many places, not an odd hole or two
MAX_OPEN_EDGE_SHARE = 1e-3


@dataclass
class QuadResult:
    """Quad mesh (vertices (k,3), quads (q,4)) and a report of every stage."""

    vertices: np.ndarray
    quads: np.ndarray
    report: dict = field(default_factory=dict)


def quadrangulate(
    mesh: TriMesh,
    field: FrameField,
    *,
    scale: float | None = None,
    target_faces: int | None = None,
    time_limit: float | None = None,
) -> QuadResult:
    """Quad mesh of ``mesh`` following ``field``.

    Without ``scale`` / ``target_faces`` the field's own vector lengths are the target edge
    lengths; ``scale`` multiplies them; ``target_faces`` picks the multiplier that gives about
    that many quads. ``time_limit`` (seconds) applies to every stage separately.
    """
    from core.fields.singularities import singularity_records
    from core.mesh.quadmesh import irregular_vertices, quad_area
    from core.quadrangulate.cleanup import check_parametrization, clean
    from core.quadrangulate.extract import extract_quads
    from core.quadrangulate.parametrize import StageClock, parametrize

    clock = StageClock(time_limit)
    param = parametrize(mesh, field, scale=scale, target_faces=target_faces, clock=clock)
    clock.start("extract")
    param.report["grid"] = check_parametrization(param.uv, param.report["expected_quads"], param.index4)
    extracted = extract_quads(mesh.vertices, mesh.faces, param.uv)
    clock.stop()
    if len(extracted.quads) == 0:
        raise MeshError(
            "no_quads",
            "The parametrization gave no quads; the target edge length is probably larger than the mesh "
            f"(expected about {param.report['expected_quads']:.2g} quads). Use a smaller scale or more target faces.",
        )
    clock.start("cleanup")
    vertices, quads, checks = clean(mesh.vertices, mesh.faces, extracted.vertices, extracted.quads)
    clock.stop()
    covered = quad_area(vertices, quads) / max(float(mesh.frames.area.sum()), 1e-300)
    if covered < MIN_COVERED_AREA:
        raise MeshError(
            "parametrization_failed",
            f"The quad mesh covers only {100 * covered:.0f} % of the surface's area ({len(quads)} quads, about "
            f"{param.report['expected_quads']:.0f} expected): the map folded where it could not follow the field.",
        )
    _refuse_open(mesh, len(quads), checks["holes"]["holes_left"], param.report["expected_quads"])
    irregular = irregular_vertices(quads, len(vertices))
    report = {
        "faces": int(len(quads)),
        "vertices": int(len(vertices)),
        "irregular_vertices": {str(k): int(len(ids)) for k, ids in sorted(irregular.items())},
        "singularities": singularity_records(mesh.vertices, param.singular, param.index4),
        "flipped_triangles": int(param.report["flipped_triangles"]),
        "sizes": {
            # which sizes made the quads: the field's own lengths, a target count, or a scale on the field's lengths
            "from": "target_faces" if target_faces is not None else "scale" if scale is not None else "field",
            "scale": float(param.report["scale"]),
            "target_faces": target_faces,
            "expected_quads": float(param.report["expected_quads"]),
            "quads": int(len(quads)),
        },
        "timings": dict(clock.timings),
        "parametrization": param.report,
        "extraction": {k: v for k, v in extracted.report.items() if k != "seconds"},
        "checks": checks,
    }
    return QuadResult(vertices=vertices, quads=quads, report=report)


def _refuse_open(mesh: TriMesh, num_quads: int, holes_left: list[dict], expected_quads: float) -> None:
    """``parametrization_failed`` where a closed input's quad mesh keeps more open edges than MAX_OPEN_EDGE_SHARE."""
    open_edges = sum(hole["size"] for hole in holes_left)
    if len(mesh.topology.boundary_edges) or open_edges <= MAX_OPEN_EDGE_SHARE * 2 * num_quads:
        return
    raise MeshError(
        "parametrization_failed",
        f"The quad mesh of this closed surface keeps {len(holes_left)} holes ({open_edges} edges) that could not be "
        f"closed ({num_quads} quads, about {expected_quads:.0f} expected): the map folded where it could not follow the field.",
    )
