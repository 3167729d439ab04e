"""The add-on's settings: the server and key per user (preferences, never saved in a .blend), the rest per scene.

No ``from __future__ import annotations`` here: Blender reads the property annotations as objects.
"""
import bpy

from .request import AXES, DEFAULT_FORWARD, DEFAULT_UP

AXIS_ITEMS = [(name, name, f"The world's {name} axis") for name in AXES]


def preferences(context: bpy.types.Context) -> "QuadfieldPreferences":
    return context.preferences.addons[__package__].preferences


class QuadfieldPreferences(bpy.types.AddonPreferences):
    bl_idname = __package__

    server_url: bpy.props.StringProperty(
        name="Server", default="http://127.0.0.1:8000",
        description="The quadfield service (quadfield serve, make run): its job API is at /v1/jobs")
    api_key: bpy.props.StringProperty(
        name="API key", default="", subtype="PASSWORD",
        description="Sent as a Bearer token when the service has QUADFIELD_API_KEYS set; empty sends none")

    def draw(self, context):
        self.layout.prop(self, "server_url")
        self.layout.prop(self, "api_key")


class QuadfieldSettings(bpy.types.PropertyGroup):
    method: bpy.props.EnumProperty(
        name="Method", default="learned",
        items=[("learned", "Learned", "The network's frame field (trained on human bodies)"),
               ("curvature", "Curvature", "Principal curvature directions: any shape")])
    target_quads: bpy.props.IntProperty(
        name="Target quads", default=0, min=0, soft_max=100000,
        description="About how many quads to make; 0 leaves the size to the method")
    symmetry: bpy.props.EnumProperty(
        name="Symmetry", default="auto",
        items=[("auto", "Auto", "Find the mesh's mirror plane and make the quads mirror-symmetric in it, when there is one"),
               ("x", "X", "Mirror-symmetric in a plane normal to world X (Blender's left/right)"),
               ("y", "Y", "Mirror-symmetric in a plane normal to world Y"),
               ("z", "Z", "Mirror-symmetric in a plane normal to world Z"),
               ("none", "None", "No mirror symmetry")])
    up: bpy.props.EnumProperty(name="Up", items=AXIS_ITEMS, default=DEFAULT_UP,
                               description="The mesh's up direction in world space (Blender: Z)")
    forward: bpy.props.EnumProperty(name="Forward", items=AXIS_ITEMS, default=DEFAULT_FORWARD,
                                    description="The direction a body faces in world space (Blender's front: -Y)")
    frame_field: bpy.props.BoolProperty(
        name="Frame field attribute", default=False,
        description="Also fetch the frame field and store it per quad as face attributes frame_u and frame_v")
