"""Check the add-on inside Blender: install the zip, quadrangulate a generated mesh, print a JSON report.

Runs in Blender (``blender -b --factory-startup --python clients/blender_check.py -- --zip Z --url U``) or in a
Python with the bpy module (``python clients/blender_check.py --zip Z --url U``). The scene gets a cube moved,
turned and scaled away from the origin with a subdivision modifier, so world space and the evaluated mesh are
both exercised; then ``bpy.ops.object.quadfield_quadrangulate()`` runs to the end (scripts and background mode
take the synchronous path). Set BLENDER_USER_SCRIPTS / BLENDER_USER_CONFIG to keep the install out of $HOME.
"""
from __future__ import annotations

import argparse
import json
import math
import sys

import bpy
from mathutils import Vector


def arguments() -> argparse.Namespace:
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--zip", required=True)
    parser.add_argument("--url", required=True)
    parser.add_argument("--key", default="")
    parser.add_argument("--method", default="curvature")
    parser.add_argument("--target", type=int, default=300)
    parser.add_argument("--frame-field", action="store_true")
    parser.add_argument("--report", help="write the JSON report here as well as to stdout")
    return parser.parse_args(argv)


def install(zip_path: str) -> None:
    bpy.ops.preferences.addon_install(filepath=zip_path, overwrite=True)
    bpy.ops.preferences.addon_enable(module="quadfield_blender")


def source_object() -> bpy.types.Object:
    """A cube rounded by a subdivision modifier (8 valence-3 corners), moved, turned and stretched."""
    bpy.ops.mesh.primitive_cube_add(location=(3.0, -1.0, 0.5), rotation=(math.radians(30), 0.0, math.radians(45)))
    obj = bpy.context.active_object
    obj.scale = (1.5, 1.0, 0.75)
    obj.modifiers.new("subdivide", "SUBSURF").levels = 3
    bpy.context.view_layer.update()
    return obj


def world_box(obj: bpy.types.Object) -> list[list[float]]:
    evaluated = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    points = [evaluated.matrix_world @ Vector(corner) for corner in evaluated.bound_box]
    return [[min(p[c] for p in points) for c in range(3)], [max(p[c] for p in points) for c in range(3)]]


def quadrangulate(args: argparse.Namespace, source: bpy.types.Object) -> dict:
    prefs = bpy.context.preferences.addons["quadfield_blender"].preferences
    prefs.server_url, prefs.api_key = args.url, args.key
    settings = bpy.context.scene.quadfield
    settings.method, settings.target_quads, settings.frame_field = args.method, args.target, args.frame_field
    before = set(bpy.data.objects)
    try:
        bpy.ops.object.quadfield_quadrangulate()
    except RuntimeError as exc:  # an operator's ERROR report reaches a script as RuntimeError
        return {"error": str(exc)}
    (obj,) = set(bpy.data.objects) - before
    group = obj.vertex_groups["irregular"]
    in_group = sum(1 for v in obj.data.vertices for g in v.groups if g.group == group.index)
    import bmesh  # the bpy module only offers it once bpy is imported

    topology = bmesh.new()
    topology.from_mesh(obj.data)
    closed_manifold = all(len(e.link_faces) == 2 for e in topology.edges)
    topology.free()
    return {
        "name": obj.name,
        "job": obj.get("quadfield_job"),
        "vertices": len(obj.data.vertices),
        "polygon_sizes": sorted({len(p.vertices) for p in obj.data.polygons}),
        "polygons": len(obj.data.polygons),
        "vertex_groups": [g.name for g in obj.vertex_groups],
        "irregular": in_group,
        "closed_manifold": closed_manifold,
        "attributes": {a.name: [a.data_type, a.domain] for a in obj.data.attributes if a.name.startswith("frame_")},
        "matrix_equal": all(math.isclose(a, b, abs_tol=1e-6) for ra, rb in zip(obj.matrix_world, source.matrix_world)
                            for a, b in zip(ra, rb)),
        "box": world_box(obj),
        "active": bpy.context.active_object.name,
    }


def main() -> None:
    args = arguments()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    install(args.zip)
    source = source_object()
    report = {"blender": list(bpy.app.version), "source": source.name, "source_box": world_box(source)}
    report["result"] = quadrangulate(args, source)
    text = json.dumps(report)
    if args.report:
        with open(args.report, "w") as out:
            out.write(text)
    print("QUADFIELD_CHECK " + text)


if __name__ == "__main__":
    main()
