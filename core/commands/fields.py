"""`quadfield gt-field`, `quadfield field` and `quadfield compare-fields`: frame fields from the command line."""
from __future__ import annotations

import argparse
import json

from core.commands.learned_options import METHOD_HELP, add_axes_and_cones


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("gt-field", help="ground-truth frame field of a triangle mesh from an expert quad mesh (paper §3.1)")
    p.add_argument("--quad", required=True, help="quad mesh (OBJ with quads)")
    p.add_argument("--tri", required=True, help="triangle mesh of the same surface")
    p.add_argument("--group", default=None, help="OBJ group of the quad mesh to use (e.g. body)")
    p.add_argument("-o", "--output", required=True, help="output field JSON")
    p.set_defaults(func=_cmd_gt_field)

    p = sub.add_parser("field", help="infer a frame field for a mesh")
    p.add_argument("input", help="triangle mesh (OBJ, PLY, STL, OFF, GLB)")
    p.add_argument("-o", "--output", required=True, help="output field JSON")
    p.add_argument("--method", choices=["auto", "learned", "curvature"], default="auto", help=METHOD_HELP)
    p.add_argument("--checkpoint", default=None, help="network checkpoint (default models/default.pt)")
    add_axes_and_cones(p)
    p.add_argument("--edge-length", type=float, default=None, help="target edge length for the curvature method")
    p.set_defaults(func=_cmd_field)

    p = sub.add_parser("compare-fields", help="paper Table-1 metrics of a field against ground truth")
    p.add_argument("pred", help="predicted field JSON")
    p.add_argument("gt", help="ground-truth field JSON")
    p.set_defaults(func=_cmd_compare)


def _cmd_gt_field(args) -> int:
    from core.fields.frame_field import save_json
    from core.fields.gt import gt_field
    from core.mesh import load, read_obj_polygons
    from core.mesh.quadmesh import polygons_to_quads

    verts, polys, _ = read_obj_polygons(args.quad, groups={args.group} if args.group else None)
    qv, qf = polygons_to_quads(verts, polys)
    tri = load(args.tri)
    save_json(gt_field(tri.vertices, tri.faces, qv, qf), args.output)
    return 0


def _cmd_field(args) -> int:
    from core.fields.frame_field import save_json
    from core.mesh import load
    from core.pipeline import FieldRequest, compute_field

    mesh = load(args.input)
    request = FieldRequest(args.method, args.checkpoint, args.edge_length, up=args.up, forward=args.forward, cones=not args.no_cones)
    from core.commands.quad import print_provenance

    field = compute_field(mesh, request)
    print_provenance(field.provenance)
    save_json(field, args.output)
    return 0


def _cmd_compare(args) -> int:
    from core.fields.frame_field import compare, read_world_vectors

    u, v = read_world_vectors(args.pred)
    gu, gv = read_world_vectors(args.gt)
    print(json.dumps(compare(u, v, gu, gv), indent=2))
    return 0
