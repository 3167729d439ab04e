"""A real screenshot of the add-on at work in Blender: the Quadfield panel, a body and the quad mesh it got.

Runs in Blender WITH a window (a UI screenshot needs one), e.g. under Xvfb (``make blender-screenshot`` starts a
service, builds the zip and runs this)::

    xvfb-run -a -s "-screen 0 1400x900x24" blender --factory-startup --enable-event-simulate \\
        --python clients/blender_screenshot.py -- --server http://127.0.0.1:8000 --out docs/blender_addon.png

(Blender's window takes the whole X screen, so the screen's size is the picture's; ``--width`` scales it down.)

What it does, as a user would: installs dist/quadfield_blender.zip (``preferences.addon_install`` +
``addon_enable``), removes the default cube, adds the MakeHuman base mesh's body (group ``body`` of
../shared/makehuman/3dobjs/base.obj, read in place; Z up, facing -Y, metres), opens the 3D view's sidebar on the
Quadfield tab, presses Quadrangulate (the operator's ``invoke``: a worker thread runs the job and the add-on's
modal timer brings the quads in), moves the new object beside the body, frames both with the quads' edges drawn,
takes ``screen.screenshot`` and quits. Everything after the start runs in ``bpy.app.timers`` callbacks with a
context override, because the window only exists once Blender's event loop runs.

Blender 3.4 has no Python access to a sidebar's active tab (``Region.active_panel_category`` came later), so the
tab is chosen with simulated mouse-wheel events over the sidebar's tab strip, and the sidebar is dragged wider
(so the panel's labels are not cut) with a simulated press, moves and release on its edge; both need
``--enable-event-simulate`` (Blender then ignores real input; without the flag the script says so and fails).

Any failure prints ``QUADFIELD_SCREENSHOT ERROR`` and exits non-zero; a watchdog ends Blender with exit status 1
if it is not done within ``--timeout`` seconds. Set BLENDER_USER_SCRIPTS / BLENDER_USER_CONFIG (and TMPDIR, where
Blender's quit writes quit.blend) to keep the install out of $HOME (the make target does).
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import threading
import time
import traceback
from pathlib import Path

import bpy
from bpy_extras import view3d_utils
from mathutils import Euler, Vector

REPO = Path(__file__).resolve().parents[1]
DEFAULT_ZIP = REPO / "dist" / "quadfield_blender.zip"
DEFAULT_BODY = REPO.parent / "shared" / "makehuman" / "3dobjs" / "base.obj"
MODULE = "quadfield_blender"
PANEL = "QUADFIELD_PT_panel"
TAG = "QUADFIELD_SCREENSHOT"


def arguments() -> argparse.Namespace:
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    parser = argparse.ArgumentParser(prog="blender_screenshot.py", description=__doc__.splitlines()[0])
    parser.add_argument("--server", required=True, help="the quadfield service's base URL")
    parser.add_argument("--out", required=True, type=Path, help="the PNG to write")
    parser.add_argument("--zip", type=Path, default=DEFAULT_ZIP, help="the add-on zip (make blender-addon)")
    parser.add_argument("--body", type=Path, default=DEFAULT_BODY, help="MakeHuman base.obj (its group 'body')")
    parser.add_argument("--key", default="", help="API key, when the service has QUADFIELD_API_KEYS")
    parser.add_argument("--method", default="curvature", choices=("learned", "curvature"))
    parser.add_argument("--target", type=int, default=3000, help="target quads")
    parser.add_argument("--symmetry", default="auto", choices=("auto", "x", "y", "z", "none"))
    parser.add_argument("--sidebar-width", type=int, default=440, help="drag the sidebar to this width (pixels)")
    parser.add_argument("--width", type=int, default=0, help="scale the PNG down to this width (0: as captured)")
    parser.add_argument("--timeout", type=float, default=600.0, help="seconds until the watchdog gives up")
    return parser.parse_args(argv)


# --- failing loudly -------------------------------------------------------------------------------------------


def fail(message: str) -> None:
    """Blender keeps running after an exception in a timer callback; end it with a non-zero status instead."""
    print(f"{TAG} ERROR: {message}", file=sys.stderr, flush=True)
    sys.stdout.flush()
    os._exit(1)


def guarded(step):
    """The step as a timer callback whose exception ends Blender with exit status 1."""
    def callback():
        try:
            return step()
        except Exception:
            fail(f"{step.__name__}: {traceback.format_exc()}")
    callback.__name__ = step.__name__
    return callback


def watchdog(seconds: float) -> None:
    timer = threading.Timer(seconds, fail, args=(f"not done within {seconds:.0f} s",))
    timer.daemon = True
    timer.start()


# --- the scene --------------------------------------------------------------------------------------------------


def install(zip_path: Path) -> None:
    if not zip_path.is_file():
        raise FileNotFoundError(f"No add-on zip at {zip_path} (make blender-addon builds it).")
    bpy.ops.preferences.addon_install(filepath=str(zip_path), overwrite=True)
    bpy.ops.preferences.addon_enable(module=MODULE)
    if MODULE not in bpy.context.preferences.addons:
        raise RuntimeError(f"The add-on {MODULE} did not enable.")


def read_body(path: Path) -> tuple[list, list]:
    """The polygons of group ``body`` and the vertices they use, MakeHuman's Y-up decimetres -> Z-up metres."""
    if not path.is_file():
        raise FileNotFoundError(f"No MakeHuman base mesh at {path}.")
    vertices, faces, group = [], [], None
    with open(path) as lines:
        for line in lines:
            parts = line.split()
            if not parts:
                continue
            if parts[0] == "v":
                vertices.append((float(parts[1]), float(parts[2]), float(parts[3])))
            elif parts[0] in ("g", "o"):
                group = parts[1] if len(parts) > 1 else None
            elif parts[0] == "f" and group == "body":
                faces.append([int(p.split("/")[0]) - 1 for p in parts[1:]])
    used = sorted({i for face in faces for i in face})
    if not faces:
        raise ValueError(f"{path} has no group 'body'.")
    index = {old: new for new, old in enumerate(used)}
    # MakeHuman: y up, the body faces +z; Blender: z up, a body facing the front view looks along -y
    points = [(0.1 * vertices[i][0], -0.1 * vertices[i][2], 0.1 * vertices[i][1]) for i in used]
    floor = min(p[2] for p in points)
    return [(x, y, z - floor) for x, y, z in points], [[index[i] for i in face] for face in faces]


def add_body(path: Path) -> bpy.types.Object:
    vertices, faces = read_body(path)
    mesh = bpy.data.meshes.new("Body")
    mesh.from_pydata(vertices, [], faces)
    mesh.polygons.foreach_set("use_smooth", [True] * len(mesh.polygons))
    mesh.update()
    obj = bpy.data.objects.new("Body", mesh)
    bpy.context.collection.objects.link(obj)  # the active collection, as an import does
    return obj


def prepare_scene(args: argparse.Namespace) -> bpy.types.Object:
    for obj in list(bpy.data.objects):
        if obj.type == "MESH":  # the default cube
            bpy.data.objects.remove(obj, do_unlink=True)
    body = add_body(args.body)
    body.location.x = -0.55
    bpy.context.view_layer.update()
    for obj in bpy.context.scene.objects:
        obj.select_set(obj == body)
    bpy.context.view_layer.objects.active = body
    prefs = bpy.context.preferences.addons[MODULE].preferences
    prefs.server_url, prefs.api_key = args.server, args.key
    settings = bpy.context.scene.quadfield
    settings.method, settings.target_quads, settings.symmetry = args.method, args.target, args.symmetry
    settings.up, settings.forward, settings.frame_field = "Z", "-Y", False
    bpy.context.preferences.view.smooth_view = 0  # view changes at once, not animated
    return body


# --- the window -------------------------------------------------------------------------------------------------


def view3d():
    """(window, area, the area's main region, its sidebar region) of the 3D view."""
    for window in bpy.context.window_manager.windows:
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                regions = {r.type: r for r in area.regions}
                return window, area, regions["WINDOW"], regions["UI"]
    raise RuntimeError("No 3D view (is there a window? run with a display, not -b).")


def override():
    """The context of the 3D view's main region, for operators called from a timer (which has no window)."""
    window, area, main, _ = view3d()
    return bpy.context.temp_override(window=window, screen=window.screen, area=area, region=main)


def simulate(window, kind: str, value: str, x: int, y: int) -> None:
    """One input event in the window, as a user's mouse would make it (needs --enable-event-simulate)."""
    try:
        window.event_simulate(kind, value, x=x, y=y)
    except Exception as exc:
        fail(f"Blender {bpy.app.version_string} did not take a simulated {kind} event: start it with "
             f"--enable-event-simulate ({exc})")


class Shot:
    """The steps, each a timer callback that schedules the next."""

    def __init__(self, args: argparse.Namespace, body: bpy.types.Object):
        self.args, self.body = args, body
        self.panel_drawn = 0.0  # time of the Quadfield panel's last draw
        self.wheel_steps = 0
        self.drags = 0
        self.drag_phase = 0
        self.grip = (0, 0)
        self.drag_to = 0
        self.runner = None
        self.shown: tuple = ()
        self.fits = 0
        self.started = 0.0

    # 1. the sidebar, on the Quadfield tab
    def open_sidebar(self):
        _, area, _, _ = view3d()
        area.spaces.active.show_region_ui = True
        getattr(bpy.types, PANEL).append(self._mark_drawn)  # tells when the panel is on screen
        area.tag_redraw()
        bpy.app.timers.register(guarded(self.choose_tab), first_interval=0.5)

    def _mark_drawn(self, _panel, _context):
        self.panel_drawn = time.monotonic()

    def choose_tab(self):
        if time.monotonic() - self.panel_drawn < 0.5:
            bpy.app.timers.register(guarded(self.widen_sidebar), first_interval=0.3)
            return None
        window, area, _, sidebar = view3d()
        if hasattr(sidebar, "active_panel_category"):  # Blender 4.2 and later
            sidebar.active_panel_category = "Quadfield"
        else:
            if self.wheel_steps >= 24:
                fail("the sidebar never showed the Quadfield tab")
            # the tab strip is the sidebar's right edge; down the tabs for 12 steps, then up (the wheel stops at the ends)
            kind = "WHEELDOWNMOUSE" if self.wheel_steps < 12 else "WHEELUPMOUSE"
            x, y = sidebar.x + sidebar.width - 6, sidebar.y + sidebar.height // 2
            simulate(window, "MOUSEMOVE", "NOTHING", x, y)
            simulate(window, kind, "PRESS", x, y)
            self.wheel_steps += 1
        area.tag_redraw()
        return 0.4

    def widen_sidebar(self):
        """Drag the sidebar's left edge, as a user would, so that the panel's labels and the URL are not cut.

        Press, move and release go in separate timer ticks: the press starts Blender's action-zone operator, which
        queues the region-scale event that must come before the moves. The edge's grip lies 0.4 widget units in
        from the region's border when regions overlap the view, and only beside the panels' content (near the top).
        """
        window, area, _, sidebar = view3d()
        if self.drag_phase == 0:
            if sidebar.width >= self.args.sidebar_width - 4:  # the drag lands within a pixel or two
                bpy.app.timers.register(guarded(self.press_quadrangulate), first_interval=0.3)
                return None
            if self.drags >= 3:
                fail(f"the sidebar stays {sidebar.width} px wide, not {self.args.sidebar_width}")
            prefs = bpy.context.preferences
            pad = round(0.4 * 20 * prefs.view.ui_scale) if prefs.system.use_region_overlap else 0
            self.grip = (sidebar.x + pad, sidebar.y + sidebar.height - 40)
            self.drag_to = self.grip[0] - (self.args.sidebar_width - sidebar.width)
            simulate(window, "MOUSEMOVE", "NOTHING", *self.grip)
        elif self.drag_phase == 1:
            simulate(window, "LEFTMOUSE", "PRESS", *self.grip)
        elif self.drag_phase == 2:
            for step in range(1, 9):
                x = self.grip[0] + (self.drag_to - self.grip[0]) * step // 8
                simulate(window, "MOUSEMOVE", "NOTHING", x, self.grip[1])
        elif self.drag_phase == 3:
            simulate(window, "LEFTMOUSE", "RELEASE", self.drag_to, self.grip[1])
        else:
            # off the panel, so that no tooltip or highlight shows in the picture
            simulate(window, "MOUSEMOVE", "NOTHING", area.x + area.width // 3, area.y + area.height // 2)
            self.drags += 1
            self.drag_phase = -1
        self.drag_phase += 1
        area.tag_redraw()
        return 0.3

    # 2. the button: invoke, as a click does, so the add-on's modal timer brings the result in
    def press_quadrangulate(self):
        operators = sys.modules[f"{MODULE}.operators"]
        with override():
            result = bpy.ops.object.quadfield_quadrangulate("INVOKE_DEFAULT")
        if result != {"RUNNING_MODAL"}:
            fail(f"Quadrangulate returned {result}, not RUNNING_MODAL")
        self.runner, self.started = operators.running(), time.monotonic()
        print(f"{TAG}: job submitted ({self.args.method}, target {self.args.target})", flush=True)
        bpy.app.timers.register(guarded(self.wait_for_quads), first_interval=1.0)

    def wait_for_quads(self):
        operators = sys.modules[f"{MODULE}.operators"]
        state = self.runner.state()
        if operators.running() is not None or not state.done:
            return 0.5
        if state.error is not None:
            fail(f"the job failed: [{state.error.code}] {state.error.detail}")
        name = self.body.name + "_quads"
        quads = bpy.data.objects.get(name)
        if quads is None:
            return 0.2  # the modal timer adds it on its next tick
        sizes = {len(p.vertices) for p in quads.data.polygons}
        if sizes != {4}:
            fail(f"{name} has polygons of {sorted(sizes)} sides")
        timings = {k: round(v, 1) for k, v in (state.result.job.get("timings") or {}).items() if isinstance(v, (int, float))}
        print(f"{TAG}: {name}: {len(quads.data.polygons)} quads after {time.monotonic() - self.started:.1f} s "
              f"(the service's stages, s: {timings})", flush=True)
        self.frame(quads)
        bpy.app.timers.register(guarded(self.fit), first_interval=0.5)
        return None

    # 3. the view: both objects, the quads' edges drawn, the panel in the sidebar
    def frame(self, quads: bpy.types.Object) -> None:
        quads.location.x = self.body.location.x + 1.1  # the add-on put it over the source; beside is clearer
        quads.show_wire = True
        quads.show_all_edges = True
        _, area, _, _ = view3d()
        space = area.spaces.active
        space.shading.type = "SOLID"
        space.shading.light = "STUDIO"
        space.shading.color_type = "MATERIAL"
        space.overlay.wireframe_opacity = 1.0
        space.overlay.show_cursor = False
        space.overlay.show_object_origins = False
        space.region_3d.view_perspective = "PERSP"
        space.region_3d.view_rotation = Euler((math.radians(82), 0.0, math.radians(12))).to_quaternion()
        bpy.context.view_layer.update()
        for obj in bpy.context.scene.objects:
            obj.select_set(obj in (self.body, quads))
        with override():
            bpy.ops.view3d.view_selected()
        for obj in bpy.context.scene.objects:
            obj.select_set(False)
        bpy.context.view_layer.objects.active = quads
        self.shown, self.fits = (self.body, quads), 0
        space.show_gizmo_navigate = False  # its buttons would sit on the objects, left of the sidebar
        area.tag_redraw()

    def fit(self):
        """Move and zoom the view until both objects fill the part of the view the toolbar and sidebar leave free.

        One correction per redraw: the projection Blender reports is the one it last drew with.
        """
        _, area, main, sidebar = view3d()
        r3d = area.spaces.active.region_3d
        tools = next(r for r in area.regions if r.type == "TOOLS")
        margin = 30
        left, right = tools.width + margin, sidebar.x - main.x - margin
        bottom, top = margin, main.height - 70  # the view's name and the object's, top left
        points = [view3d_utils.location_3d_to_region_2d(main, r3d, obj.matrix_world @ Vector(corner))
                  for obj in self.shown for corner in obj.bound_box]
        if any(p is None for p in points):
            fail("the objects are behind the view")
        xs, ys = [p.x for p in points], [p.y for p in points]
        scale = max((max(xs) - min(xs)) / (right - left), (max(ys) - min(ys)) / (top - bottom))
        here = Vector(((min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2))
        there = Vector(((left + right) / 2, (bottom + top) / 2))
        if abs(scale - 1) < 0.02 and (here - there).length < 4:
            bpy.app.timers.register(guarded(self.screenshot), first_interval=1.0)
            return None
        self.fits += 1
        if self.fits > 20:
            fail(f"the view does not settle (scale {scale:.3f}, off by {(here - there).length:.0f} px)")
        depth = r3d.view_location
        shift = (view3d_utils.region_2d_to_location_3d(main, r3d, here, depth)
                 - view3d_utils.region_2d_to_location_3d(main, r3d, there, depth))
        r3d.view_location = r3d.view_location + shift
        r3d.view_distance *= scale
        area.tag_redraw()
        return 0.3

    # 4. the picture, then quit
    def screenshot(self):
        out = self.args.out.resolve()
        out.parent.mkdir(parents=True, exist_ok=True)
        if out.exists():
            out.unlink()
        with override():
            bpy.ops.screen.screenshot(filepath=str(out), check_existing=False)
        if not out.is_file():
            fail(f"screen.screenshot wrote no {out}")
        image = bpy.data.images.load(str(out))
        width, height = image.size
        if self.args.width and width > self.args.width:
            image.scale(self.args.width, round(height * self.args.width / width))
            image.filepath_raw, image.file_format = str(out), "PNG"
            image.save()
            width, height = image.size
        bpy.data.images.remove(image)
        print(f"{TAG}: wrote {out} ({width}x{height}, {out.stat().st_size} bytes)", flush=True)
        with override():
            bpy.ops.wm.quit_blender()  # exit status 0; a script's quit asks nothing


def main() -> None:
    args = arguments()
    watchdog(args.timeout)
    if bpy.app.background:
        fail("a UI screenshot needs a window: run under xvfb-run without -b")
    bpy.context.preferences.view.show_splash = False  # read before the window opens; the splash would cover the view
    install(args.zip)
    body = prepare_scene(args)
    shot = Shot(args, body)
    bpy.app.timers.register(guarded(shot.open_sidebar), first_interval=1.0)


if __name__ == "__main__":
    try:
        main()
    except Exception:
        fail(traceback.format_exc())
