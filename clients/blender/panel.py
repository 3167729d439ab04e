"""The sidebar panel (N panel, tab "Quadfield") of the 3D view."""
from __future__ import annotations

import bpy

from .operators import running
from .properties import preferences


class QUADFIELD_PT_panel(bpy.types.Panel):
    bl_label = "Quadfield"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Quadfield"

    def draw(self, context):
        layout = self.layout
        settings, prefs = context.scene.quadfield, preferences(context)
        server = layout.column(align=True)
        server.prop(prefs, "server_url", text="Server")
        server.prop(prefs, "api_key", text="Key")
        layout.prop(settings, "method")
        layout.prop(settings, "target_quads")
        layout.prop(settings, "symmetry")
        axes = layout.row(align=True)
        axes.prop(settings, "up")
        axes.prop(settings, "forward")
        layout.prop(settings, "frame_field")
        job = running()
        if job is None:
            layout.operator("object.quadfield_quadrangulate", icon="MOD_REMESH")
            return
        state = job.state()
        if hasattr(layout, "progress"):  # Blender 4.0 and later
            layout.progress(factor=state.progress, text=state.text)
        else:
            layout.label(text=state.text)
        layout.operator("object.quadfield_cancel", icon="CANCEL")
