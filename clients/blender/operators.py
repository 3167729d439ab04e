"""The Quadrangulate operator: from the panel a modal timer keeps the UI live while a worker thread runs the job;
from a script (``bpy.ops.object.quadfield_quadrangulate()``) or ``blender -b`` it runs to the end before it returns.
"""
from __future__ import annotations

import bpy

from . import scene
from .properties import preferences
from .quadfield_client import Client, QuadfieldError
from .request import job_params
from .runner import JobRunner, QuadResult, State

#: the one running job, which the panel shows and the Cancel button stops
RUNNING: dict[str, JobRunner] = {}

TIMER_S = 0.2


def running() -> JobRunner | None:
    return RUNNING.get("job")


def cancel_running() -> None:
    job = running()
    if job is not None:
        job.cancel()


def error_text(exc: QuadfieldError) -> str:
    return f"Quadfield [{exc.code}]: {exc.detail}"


class QUADFIELD_OT_quadrangulate(bpy.types.Operator):
    """Send the active mesh (modifiers applied, world space) to the quadfield service and add its quad mesh"""

    bl_idname = "object.quadfield_quadrangulate"
    bl_label = "Quadrangulate"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type == "MESH" and running() is None

    def invoke(self, context, event):
        if not self._prepare(context):
            return {"CANCELLED"}
        self._runner.start()
        RUNNING["job"] = self._runner
        wm = context.window_manager
        self._timer = wm.event_timer_add(TIMER_S, window=context.window)
        wm.modal_handler_add(self)
        self._show(context, self._runner.state())
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC" and event.value == "PRESS":
            self._runner.cancel()
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        state = self._runner.state()
        self._show(context, state)
        if not state.done:
            return {"PASS_THROUGH"}
        context.window_manager.event_timer_remove(self._timer)
        RUNNING.pop("job", None)
        self._show(context, None)
        if state.error is not None:
            self.report({"ERROR"}, error_text(state.error))
            return {"CANCELLED"}
        return self._finish(context, state.result)

    def execute(self, context):
        if not self._prepare(context):
            return {"CANCELLED"}
        try:
            result = self._runner.run()
        except QuadfieldError as exc:
            self.report({"ERROR"}, error_text(exc))
            return {"CANCELLED"}
        return self._finish(context, result)

    def _prepare(self, context) -> bool:
        """Read the settings and the evaluated mesh on the main thread; the network work is the runner's."""
        settings, prefs = context.scene.quadfield, preferences(context)
        try:
            params = job_params(settings.method, settings.target_quads, settings.up, settings.forward, settings.symmetry)
        except ValueError as exc:
            self.report({"ERROR"}, f"Quadfield: {exc}")
            return False
        source = context.active_object
        vertices, triangles = scene.world_triangles(context, source)
        if not triangles:
            self.report({"ERROR"}, f"Quadfield: {source.name} has no faces.")
            return False
        self._source_name = source.name
        self._matrix = source.matrix_world.copy()
        self._collections = list(source.users_collection)
        client = Client(prefs.server_url, api_key=prefs.api_key or None)
        self._runner = JobRunner(client, vertices, triangles, params, with_field=settings.frame_field)
        return True

    def _finish(self, context, result: QuadResult) -> set[str]:
        obj = scene.add_quad_object(context, self._source_name + "_quads", self._matrix, result, self._collections)
        for other in context.selected_objects:
            other.select_set(False)
        obj.select_set(True)
        context.view_layer.objects.active = obj
        self.report({"INFO"}, f"Quadfield: {obj.name}: {len(result.faces)} quads, "
                              f"{len(result.irregular)} irregular vertices")
        return {"FINISHED"}

    @staticmethod
    def _show(context, state: State | None) -> None:
        """The job's stage in the status bar (cleared with None) and in the panel."""
        if context.workspace is not None:
            context.workspace.status_text_set(state.text if state is not None else None)
        for area in context.screen.areas if context.screen else ():
            if area.type == "VIEW_3D":
                area.tag_redraw()


class QUADFIELD_OT_cancel(bpy.types.Operator):
    """Stop the running quadrangulation and delete its job on the service"""

    bl_idname = "object.quadfield_cancel"
    bl_label = "Cancel"

    @classmethod
    def poll(cls, context):
        return running() is not None

    def execute(self, context):
        cancel_running()
        return {"FINISHED"}
