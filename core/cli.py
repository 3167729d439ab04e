"""The ``quadfield`` command line.

Core commands are registered here; the training and service packages add theirs
through the ``quadfield.commands`` entry-point group (see pyproject.toml), so core
never imports them. Every command is ``register(subparsers)`` adding parsers whose
``func(args) -> int`` runs it. Errors print one line and exit non-zero.
"""
from __future__ import annotations

import argparse
import json
import sys
from importlib.metadata import entry_points
from pathlib import Path

from core.mesh import MeshError


class CliError(Exception):
    """A usage problem worth one line to the user."""


def _register_core(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("gt-field", help="ground-truth frame field of a triangle mesh from an expert quad mesh (paper §3.1)")
    p.add_argument("--quad", required=True, help="quad mesh (OBJ with quads)")
    p.add_argument("--tri", required=True, help="triangle mesh of the same surface")
    p.add_argument("--group", default=None, help="OBJ group of the quad mesh to use (e.g. body)")
    p.add_argument("-o", "--output", required=True, help="output field JSON")
    p.set_defaults(func=_cmd_gt_field)

    p = sub.add_parser("field", help="infer a frame field for a mesh")
    p.add_argument("input", help="triangle mesh (OBJ, PLY, STL, OFF, GLB)")
    p.add_argument("-o", "--output", required=True, help="output field JSON")
    p.add_argument("--method", choices=["curvature", "learned"], default="learned")
    p.add_argument("--checkpoint", default=None, help="network checkpoint (default models/default.pt)")
    p.add_argument("--up", type=float, nargs=3, default=None, metavar=("X", "Y", "Z"),
                   help="the mesh's up direction for --method learned (default y; a z-up scan: 0 0 1)")
    p.add_argument("--forward", type=float, nargs=3, default=None, metavar=("X", "Y", "Z"),
                   help="the direction the body faces, for --method learned (default z)")
    p.add_argument("--edge-length", type=float, default=None, help="target edge length for the curvature method")
    p.set_defaults(func=_cmd_field)

    p = sub.add_parser("compare-fields", help="paper Table-1 metrics of a field against ground truth")
    p.add_argument("pred", help="predicted field JSON")
    p.add_argument("gt", help="ground-truth field JSON")
    p.set_defaults(func=_cmd_compare)

    try:
        from core.quadrangulate.cli import register as register_quad
    except ImportError:
        return
    register_quad(sub)


def compute_field(mesh, method: str, checkpoint: str | None = None, edge_length: float | None = None, up=None, forward=None):
    """Frame field of a loaded mesh by the named method, with its singular vertices (shared by CLI
    and service)."""
    if method == "curvature":
        from core.curvature import curvature_field

        return curvature_field(mesh, edge_length=edge_length)  # it finds its singularities anyway
    if method != "learned":
        raise CliError(f"unknown field method '{method}'")
    from core.infer import learned_field
    from core.quadrangulate.singularities import field_singularities

    ff = learned_field(mesh, checkpoint=checkpoint, up=up, forward=forward)
    ff.singularities = field_singularities(mesh, ff)
    return ff


def _cmd_gt_field(args) -> int:
    from core.field import save_json
    from core.gt import gt_field
    from core.mesh import load, read_obj_polygons
    from core.quadmesh import polygons_to_quads

    verts, polys, _ = read_obj_polygons(args.quad, groups={args.group} if args.group else None)
    qv, qf = polygons_to_quads(verts, polys)
    tri = load(args.tri)
    save_json(gt_field(tri.vertices, tri.faces, qv, qf), args.output)
    return 0


def _cmd_field(args) -> int:
    from core.field import save_json
    from core.mesh import load

    mesh = load(args.input)
    save_json(compute_field(mesh, args.method, args.checkpoint, args.edge_length, up=args.up, forward=args.forward), args.output)
    return 0


def _cmd_compare(args) -> int:
    from core.field import compare, read_world_vectors

    u, v = read_world_vectors(args.pred)
    gu, gv = read_world_vectors(args.gt)
    print(json.dumps(compare(u, v, gu, gv), indent=2))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="quadfield", description="Learned frame fields and quad meshes.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _register_core(sub)
    for ep in entry_points(group="quadfield.commands"):
        try:
            ep.load()(sub)
        except ImportError:  # a package whose optional parts are missing adds no commands
            continue
    return parser


def main(argv: list[str] | None = None) -> None:
    args = build_parser().parse_args(argv)
    try:
        code = args.func(args)
    except MeshError as exc:
        print(f"quadfield: error: [{exc.code}] {exc.detail}", file=sys.stderr)
        sys.exit(2)
    except (CliError, FileNotFoundError, ValueError) as exc:
        print(f"quadfield: error: {exc}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        sys.exit(130)
    sys.exit(code or 0)


if __name__ == "__main__":
    main()
