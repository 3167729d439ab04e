"""Registration of the add-on's Blender classes and the scene's settings."""
from __future__ import annotations

import bpy

from . import operators, panel, properties

CLASSES = (properties.QuadfieldPreferences, properties.QuadfieldSettings, operators.QUADFIELD_OT_quadrangulate,
           operators.QUADFIELD_OT_cancel, panel.QUADFIELD_PT_panel)


@bpy.app.handlers.persistent
def _forget_running(*_args) -> None:
    """Loading a file ends modal operators; stop their job too, or the panel would wait for it forever."""
    operators.cancel_running()
    operators.RUNNING.clear()


def register() -> None:
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.quadfield = bpy.props.PointerProperty(type=properties.QuadfieldSettings)
    bpy.app.handlers.load_pre.append(_forget_running)


def unregister() -> None:
    if _forget_running in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.remove(_forget_running)
    operators.cancel_running()
    del bpy.types.Scene.quadfield
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
