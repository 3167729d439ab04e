"""Registration of the add-on's Blender classes and the scene's settings."""
from __future__ import annotations

import bpy

from . import operators, panel, properties

CLASSES = (properties.QuadfieldPreferences, properties.QuadfieldSettings, operators.QUADFIELD_OT_quadrangulate,
           operators.QUADFIELD_OT_cancel, panel.QUADFIELD_PT_panel)


def register() -> None:
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.quadfield = bpy.props.PointerProperty(type=properties.QuadfieldSettings)


def unregister() -> None:
    operators.cancel_running()
    del bpy.types.Scene.quadfield
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
