"""The command line's own cost: `quadfield quad IN --field F.json` end to end against the same work in process.

    .venv/bin/python bench/cli.py [--faces 40000] [--repeats 5]

Writes the MakeHuman body T (a remesh of about --faces triangles) and its expert field F, then
times --repeats pairs, each run back to back: in this process load() + load_json() + quadrangulate()
(after one warm-up run), and the CLI as a fresh process (interpreter start, imports, load,
quadrangulate, write). Prints the medians and the median of the pairs' ratios; the goal is at most 1.2.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

from timing import paired_seconds

from core.fields.frame_field import load_json, save_json
from core.fields.gt import gt_field
from core.mesh import load
from core.mesh.quadmesh import write_obj
from core.quadrangulate import quadrangulate
from training.expert_body import body_q, body_triangles

QUADFIELD = str(Path(sys.executable).with_name("quadfield"))


def write_case(folder: Path, faces: int) -> tuple[Path, Path]:
    """The body T as OBJ and its expert field as JSON, in ``folder``."""
    V, F = body_triangles(faces)
    mesh_path, field_path = folder / "body_T.obj", folder / "body_F.json"
    write_obj(mesh_path, V, F)
    mesh = load(mesh_path)
    save_json(gt_field(mesh.vertices, mesh.faces, *body_q()), field_path)
    return mesh_path, field_path


def in_process(mesh_path: Path, field_path: Path) -> int:
    mesh = load(mesh_path)
    return len(quadrangulate(mesh, load_json(field_path, mesh.frames)).quads)


def cli(mesh_path: Path, field_path: Path, out: Path) -> None:
    subprocess.run([QUADFIELD, "quad", str(mesh_path), "--field", str(field_path), "-o", str(out), "--symmetry", "none"],
                   check=True, capture_output=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--faces", type=int, default=40000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        mesh_path, field_path = write_case(Path(tmp), args.faces)
        quads = in_process(mesh_path, field_path)  # warm-up: compiled kernels are cached for both paths
        inside, outside, ratio = paired_seconds(lambda: in_process(mesh_path, field_path),
                                                lambda: cli(mesh_path, field_path, Path(tmp) / "q.obj"), args.repeats)
    print(f"body of {args.faces} triangles, {quads} quads, median of {args.repeats} pairs")
    print(f"in process (load + load_json + quadrangulate): {inside:.2f} s")
    print(f"quadfield quad --field (fresh process):         {outside:.2f} s")
    print(f"ratio CLI / in process (median of the pairs): {ratio:.2f} (goal <= 1.2)")


if __name__ == "__main__":
    main()
