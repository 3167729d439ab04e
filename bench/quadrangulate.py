"""Benchmark: our quadrangulate() against Instant Meshes (pynanoinstantmeshes) in the same run.

    .venv/bin/python bench/quadrangulate.py [--sizes 10000 20000 40000 80000 160000] [--memory-faces 200000]

1. The MakeHuman body "GTF" rebuild: T = body_triangles(40000), its GT field from Q = body_q(),
   quadrangulate(T, field) with the field's own sizes; Instant Meshes asked for as many vertices.
   Prints time, ratio, and the structure numbers (irregular vertices vs Q's, edge-flow angles).
   Instant Meshes subdivides its quad-dominant output once into pure quads, so it is asked for a
   quarter of the face count to end at a similar number of quads (both counts are printed).
2. Scaling: body remeshes with 10k … 160k triangles, both asked for about n/2 quads. Besides
   the totals it prints the singularities, the integer unknowns, the seconds of the sparse
   factorisation and of the rounding's Schur complement, and the cost without those two.
3. Peak memory (VmHWM of a fresh subprocess that only loads the mesh + field and quadrangulates;
   ru_maxrss is not used because Linux carries it over from the parent across exec).

Both tools are timed warm: each first runs once on a small body, untimed, so the numba kernels'
one-time load from their cache (~0.2 s, paid once per process, e.g. when the service starts) is
not charged to the first timed input.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from core.fields.gt import gt_field
from core.mesh import validate
from core.quadrangulate import quadrangulate
from core.quality.edge_flow import structure_report
from training.expert_body import body_q, body_triangles


class Timer:
    """Wall-clock and CPU seconds (all threads of this process) of a block."""

    def __enter__(self):
        self.wall, self.cpu = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc):
        self.wall, self.cpu = time.perf_counter() - self.wall, time.process_time() - self.cpu


@contextlib.contextmanager
def native_stdout_silenced():
    """Silence what a C++ extension prints to file descriptor 1 (Instant Meshes logs every step)."""
    sys.stdout.flush()
    saved = os.dup(1)
    with open(os.devnull, "w") as devnull:
        os.dup2(devnull.fileno(), 1)
        try:
            yield
        finally:
            os.dup2(saved, 1)
            os.close(saved)


def instant_meshes(V: np.ndarray, F: np.ndarray, quads: int) -> tuple[Timer, int]:
    """Instant Meshes for about ``quads`` pure quads (it subdivides its quad-dominant result once, ×4)."""
    import pynanoinstantmeshes as im

    V32, F32 = V.astype(np.float32), F.astype(np.uint32)
    with native_stdout_silenced(), Timer() as t:
        _, faces = im.remesh(V32, F32, -1, face_count=max(quads // 4, 1), deterministic=True)
    return t, int(len(faces))


def ours(mesh, ff, **kw):
    with Timer() as t:
        result = quadrangulate(mesh, ff, **kw)
    return t, result


def body_case(n: int):
    Qv, Qf = body_q()
    mesh = validate(*body_triangles(n))
    return mesh, gt_field(mesh.vertices, mesh.faces, Qv, Qf)


MEMORY_CHILD = """
import numpy as np
def hwm_kb():
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1])
from core.mesh import validate
from core.fields.frame_field import FrameField
from core.quadrangulate import quadrangulate
d = np.load({path!r})
mesh = validate(d["V"], d["F"])
ff = FrameField.from_world(mesh.frames, d["u"], d["v"])
base = hwm_kb()
r = quadrangulate(mesh, ff, target_faces=int(d["target"]))
print(base, hwm_kb(), len(r.quads))
"""


def peak_memory(n: int) -> dict:
    mesh, ff = body_case(n)
    with tempfile.TemporaryDirectory() as tmp:
        path = str(Path(tmp) / "case.npz")
        np.savez(path, V=mesh.vertices, F=mesh.faces, u=ff.u, v=ff.v, target=len(mesh.faces) // 2)
        out = subprocess.run([sys.executable, "-c", MEMORY_CHILD.format(path=path)], capture_output=True, text=True, check=True)
    base_kb, peak_kb, quads = map(int, out.stdout.split()[-3:])
    return {"faces": len(mesh.faces), "quads": quads, "peak_mb": peak_kb / 1024, "after_loading_mb": base_kb / 1024}


def render_wireframe(vertices: np.ndarray, quads: np.ndarray, path: str) -> None:
    """Headless PNG of the quads facing the viewer, front (−z) and side (+x) orthographic views."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    q = vertices[quads]
    normal = np.cross(q[:, 2] - q[:, 0], q[:, 3] - q[:, 1])
    fig, axes = plt.subplots(1, 2, figsize=(12, 12), dpi=150)
    for ax, (view, right) in zip(axes, [(2, 0), (0, 2)]):
        front = q[normal[:, view] > 0]
        sign = 1.0 if view == 2 else -1.0
        segments = np.stack([front, np.roll(front, -1, axis=1)], axis=2).reshape(-1, 2, 3)[..., [right, 1]]
        segments[..., 0] *= sign
        ax.add_collection(LineCollection(segments, colors="k", linewidths=0.15))
        ax.autoscale()
        ax.set_aspect("equal")
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def warm_up() -> None:
    """One untimed run of each tool on a small body (numba loads its compiled kernels on first use)."""
    mesh, ff = body_case(5000)
    quadrangulate(mesh, ff, target_faces=2500)
    instant_meshes(mesh.vertices, mesh.faces, 2500)


def gtf_rebuild(png: str | None = None) -> None:
    print("== GTF rebuild: MakeHuman body, 40k triangles, GT field from Q, no scale override")
    mesh, ff = body_case(40000)
    t_ours, result = ours(mesh, ff)
    t_im, im_faces = instant_meshes(mesh.vertices, mesh.faces, len(result.quads))
    rep = structure_report(result.vertices, result.quads, *body_q())
    checks = result.report["checks"]
    print(
        f"triangles {len(mesh.faces)}  ours {t_ours.wall:.2f} s wall / {t_ours.cpu:.2f} s CPU ({len(result.quads)} quads)  "
        f"Instant Meshes {t_im.wall:.2f} s wall / {t_im.cpu:.2f} s CPU ({im_faces} faces)  "
        f"ratio {t_ours.wall / t_im.wall:.2f}x wall, {t_ours.cpu / t_im.cpu:.2f}x CPU"
    )
    print(f"irregular vertices {rep['irregular_vertices']} (Q: {rep['reference_irregular_vertices']})  by valence {rep['irregular_by_valence']}")
    print(f"edge-flow angle to GT frame: mean {rep['edge_angle_mean_deg']:.2f} deg, median {rep['edge_angle_median_deg']:.2f}, "
          f"p90 {rep['edge_angle_p90_deg']:.2f}")
    print(f"singularities {len(result.report['singularities'])}  flipped triangles {result.report['flipped_triangles']}  "
          f"closed {checks['closed']}  manifold {checks['manifold_edges']}  boundary edges {checks['boundary_edges']}")
    print("stage timings (s):", json.dumps(result.report["timings"]))
    if png:
        render_wireframe(result.vertices, result.quads, png)
        print("wireframe:", png)


def scaling(sizes: list[int]) -> None:
    print("\n== scaling (body remeshes, both asked for about n/2 quads)")
    print(
        f"{'triangles':>10} {'ours s':>8} {'ours CPU':>9} {'quads':>7} {'IM s':>8} {'IM CPU':>8} {'IM faces':>8} {'ratio':>6} {'CPU ratio':>9} "
        f"{'ours CPU us/(n ln n)':>21} {'sings':>6} {'integer':>8} {'factor s':>9} {'Schur s':>8} {'rest us/(n ln n)':>17}"
    )
    per_nlogn, rest_per_nlogn = [], []
    for n in sizes:
        mesh, ff = body_case(n)
        target = len(mesh.faces) // 2
        t_ours, result = ours(mesh, ff, target_faces=target)
        t_im, im_faces = instant_meshes(mesh.vertices, mesh.faces, target)
        nlogn = len(mesh.faces) * np.log(len(mesh.faces))
        param = result.report["parametrization"]
        factor_s, schur_s = param["factor_seconds"], param.get("schur_seconds", 0.0)
        per_nlogn.append(1e6 * t_ours.cpu / nlogn)
        rest_per_nlogn.append(1e6 * (t_ours.cpu - factor_s - schur_s) / nlogn)
        print(
            f"{len(mesh.faces):>10} {t_ours.wall:>8.2f} {t_ours.cpu:>9.2f} {len(result.quads):>7} {t_im.wall:>8.2f} {t_im.cpu:>8.2f} {im_faces:>8} "
            f"{t_ours.wall / t_im.wall:>6.2f} {t_ours.cpu / t_im.cpu:>9.2f} {per_nlogn[-1]:>21.3f} {len(result.report['singularities']):>6} "
            f"{param['integer_unknowns']:>8} {factor_s:>9.2f} {schur_s:>8.2f} {rest_per_nlogn[-1]:>17.3f}"
        )
    print(
        f"growth of CPU/(n ln n), {sizes[0]} -> {sizes[-1]}: {per_nlogn[-1] / per_nlogn[0]:.2f}x in all, "
        f"{rest_per_nlogn[-1] / rest_per_nlogn[0]:.2f}x without the factorisation and the Schur complement "
        "(the Schur complement has a column per integer unknown, two per singularity)"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="*", default=[10000, 20000, 40000, 80000, 160000])
    ap.add_argument("--memory-faces", type=int, default=200000)
    ap.add_argument("--parts", nargs="*", default=["gtf", "scaling", "memory"], choices=["gtf", "scaling", "memory"])
    ap.add_argument("--png", default=None, help="also render the rebuilt body's quad wireframe to this PNG")
    args = ap.parse_args()
    if "gtf" in args.parts or "scaling" in args.parts:
        warm_up()
    if "gtf" in args.parts:
        gtf_rebuild(args.png)
    if "scaling" in args.parts:
        scaling(args.sizes)
    if "memory" in args.parts:
        mem = peak_memory(args.memory_faces)
        print(f"\n== peak memory: {mem['faces']} triangles -> {mem['quads']} quads: {mem['peak_mb']:.0f} MB peak RSS "
              f"({mem['after_loading_mb']:.0f} MB after loading mesh and field)")


if __name__ == "__main__":
    main()
