"""Quadfield for Blender: turn the active mesh object into a quad mesh through a quadfield service's job API.

Only ``register`` imports bpy, so the add-on's Blender-free modules (``meshdata``, ``request``, ``runner``) import
and test outside Blender.
"""

bl_info = {
    "name": "Quadfield",
    "author": "quadfield",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "View3D > Sidebar > Quadfield",
    "description": "Quad mesh of the active object from a quadfield service (learned or curvature frame field)",
    "category": "Mesh",
}


def register() -> None:
    from . import addon

    addon.register()


def unregister() -> None:
    from . import addon

    addon.unregister()
