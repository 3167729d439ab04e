"""Blender data in and out: the evaluated object's world-space triangles, and the quad mesh as a new object."""
from __future__ import annotations

import bpy
from mathutils import Matrix, Vector

from .runner import QuadResult

IRREGULAR_GROUP = "irregular"


def world_triangles(context: bpy.types.Context, obj: bpy.types.Object) -> tuple[list, list]:
    """Vertices (world space) and triangles of the object as evaluated: modifiers applied, n-gons triangulated."""
    evaluated = obj.evaluated_get(context.evaluated_depsgraph_get())
    mesh = evaluated.to_mesh()
    try:
        mesh.calc_loop_triangles()
        matrix = evaluated.matrix_world
        vertices = [tuple(matrix @ v.co) for v in mesh.vertices]
        triangles = [tuple(t.vertices) for t in mesh.loop_triangles]
    finally:
        evaluated.to_mesh_clear()
    return vertices, triangles


def add_quad_object(context: bpy.types.Context, name: str, matrix_world: Matrix, result: QuadResult,
                    collections: list[bpy.types.Collection]) -> bpy.types.Object:
    """A new object ``name`` with the quads, placed by ``matrix_world`` (the source's) over the same world points.

    The service's vertices are world space; they are stored in the object's local space so that the new object
    shares the source's origin, rotation and scale. Irregular vertices go in the vertex group "irregular"; the
    frames, when fetched, in the face attributes frame_u and frame_v (local space, lengths the target edge
    lengths). The custom property quadfield_job names the job that made it.
    """
    inverse = matrix_world.inverted_safe()
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([tuple(inverse @ Vector(v)) for v in result.vertices], [], result.faces)
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    obj.matrix_world = matrix_world
    obj["quadfield_job"] = result.job["id"]
    for collection in collections or [context.scene.collection]:
        collection.objects.link(obj)
    group = obj.vertex_groups.new(name=IRREGULAR_GROUP)
    if result.irregular:
        group.add(result.irregular, 1.0, "REPLACE")
    if result.frame_u is not None and result.frame_v is not None:
        linear = inverse.to_3x3()
        for attribute, vectors in (("frame_u", result.frame_u), ("frame_v", result.frame_v)):
            data = mesh.attributes.new(attribute, "FLOAT_VECTOR", "FACE").data
            data.foreach_set("vector", [c for w in vectors for c in linear @ Vector(w)])
    return obj
