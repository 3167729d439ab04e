"""`quadfield quad IN -o OUT.obj [--field F.json | --method auto|learned|curvature] [--target-faces N | --scale S]`
and `quadfield score QUADS.obj --expert EXPERT.obj` (layout score, JSON)."""
from __future__ import annotations

import argparse
import json

from core.commands.learned_options import METHOD_HELP, add_axes_and_cones
from core.mesh.mirror_plane import SYMMETRY_MODES


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("quad", help="quadrangulate a triangle mesh along a frame field (OBJ output keeps quads)")
    p.add_argument("input", help="triangle mesh (OBJ, PLY, STL, OFF, GLB)")
    p.add_argument("-o", "--output", required=True, help="output quad mesh (.obj)")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--field", default=None, help="frame field JSON for this mesh (quadfield.frame_field/1)")
    src.add_argument("--method", choices=["auto", "learned", "curvature"], default=None,
                     help="compute the field: " + METHOD_HELP)
    p.add_argument("--checkpoint", default=None, help="network checkpoint for --method learned")
    add_axes_and_cones(p)
    size = p.add_mutually_exclusive_group()
    size.add_argument("--target-faces", type=int, default=None, help="about this many quads")
    size.add_argument("--scale", type=float, default=None, help="multiply the field's edge lengths by S")
    p.add_argument("--symmetry", choices=SYMMETRY_MODES, default="auto",
                   help="mirror symmetry of the quad mesh: auto (find the mesh's mirror plane; enforced when there is one), "
                        "x, y or z (the plane's normal; enforced) or none (default auto)")
    p.add_argument("--time-limit", type=float, default=None, help="seconds allowed per stage")
    p.add_argument("--report", default=None, help="write the quadrangulation report (JSON) here")
    p.set_defaults(func=_cmd_quad)

    p = sub.add_parser("score", help="layout score of a quad mesh against the expert's quad mesh of the same surface (JSON)")
    p.add_argument("input", help="quad mesh to score (OBJ with quads)")
    p.add_argument("--expert", required=True, help="the expert's quad mesh (OBJ with quads), same units and pose")
    p.add_argument("--expert-group", default=None, help="OBJ group of the expert mesh to use (e.g. body)")
    p.set_defaults(func=_cmd_score)


def _cmd_quad(args) -> int:
    from core.fields.frame_field import load_json
    from core.mesh import MeshError, load
    from core.mesh.quadmesh import write_obj
    from core.pipeline import FieldRequest, QuadRequest, run

    if not str(args.output).lower().endswith(".obj"):
        raise MeshError("invalid_parameter", "The output must be an .obj file (OBJ keeps quads).")
    mesh = load(args.input)
    given = load_json(args.field, mesh.frames, len(mesh.vertices)) if args.field else None
    out = run(mesh, FieldRequest(args.method or "auto", args.checkpoint, up=args.up, forward=args.forward, cones=not args.no_cones),
              QuadRequest(args.scale, args.target_faces, args.time_limit, quality=False, symmetry=args.symmetry), given_field=given)
    write_obj(args.output, out.vertices, out.quads)
    if args.report:
        with open(args.report, "w") as fh:
            json.dump(out.report, fh, indent=1)
    print_provenance(out.field.provenance)
    print_symmetry(out.report["symmetry"])
    refined = out.report.get("refined")
    if refined:
        print(f"made on the mesh split 4-to-1 {refined['levels']} time(s), {refined['faces']} triangles: {refined['reason']}")
    checks, sizes = out.report["checks"], out.report["sizes"]
    print(f"sizes from {sizes['from']} (scale {sizes['scale']:.3g}): {sizes['expected_quads']:.0f} quads expected")
    print(
        f"{out.report['faces']} quads, {out.report['vertices']} vertices, "
        f"{len(out.report['singularities'])} singularities, {out.report['flipped_triangles']} flipped triangles, "
        f"closed={checks['closed']} manifold={checks['manifold_edges']} -> {args.output}"
    )
    return 0


def print_provenance(provenance: dict) -> None:
    """The method used, the axes and cones of a learned field, and a warning where auto fell back to curvature."""
    import sys

    if provenance.get("fallback"):
        print(f"warning: {provenance['fallback']}", file=sys.stderr)
    axes = provenance.get("axes")
    if provenance.get("method") == "learned" and axes:
        fmt = lambda d: " ".join(f"{x:.3g}" for x in d)  # noqa: E731
        print(f"field learned; axes {axes['source']}: up {fmt(axes['up'])}, forward {fmt(axes['forward'])} "
              f"(body likeness {axes['body_likeness']:.2f})" + _self_agreement(provenance))
    elif provenance.get("method"):
        print(f"field {provenance['method']}")
    cones = provenance.get("cones")
    if cones and cones.get("placed"):
        print(f"cones from the cone head: {cones['predicted']} predicted, {cones['moved']} units of index 1/4 moved")
    elif cones:
        print(f"the network's own cones: {cones['reason']}")


def _self_agreement(provenance: dict) -> str:
    d = provenance.get("self_disagreement_deg")
    return "" if d is None else f"; the network's frames move {d:.2f}° when the mesh is turned a little"


def print_symmetry(symmetry: dict) -> None:
    """The mirror plane enforced, or why none was (nothing when symmetry was not asked for)."""
    plane = symmetry["plane"]
    if plane:
        n = " ".join(f"{x:.3g}" for x in plane["normal"])
        print(f"mirror-symmetric in the plane n·x = {plane['offset']:.4g}, n = {n} (residual {symmetry['residual']:.4f})")
    elif symmetry["requested"] != "none":
        print(symmetry["reason"])


def _read_quads(path: str, group: str | None = None):
    from core.mesh import read_obj_polygons
    from core.mesh.quadmesh import polygons_to_quads

    vertices, polygons, _ = read_obj_polygons(path, groups={group} if group else None)
    return polygons_to_quads(vertices, polygons)


def _cmd_score(args) -> int:
    from core.quality.layout_score import layout_score

    score = layout_score(*_read_quads(args.input), *_read_quads(args.expert, args.expert_group))
    print(json.dumps(score.to_json(), indent=2))
    return 0
