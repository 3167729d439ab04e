"""The command line's own cost: `quadfield quad IN --field F.json` end to end against the same work in process.

    .venv/bin/python bench/cli.py [--faces 40000] [--repeats 5]

Writes the MakeHuman body T (a remesh of about --faces triangles) and its expert field F, then
times --repeats pairs, each run back to back: in this process load() + load_json() + quadrangulate()
(after one warm-up run), the same work through the library in a fresh process (``python -c``: interpreter
start, the library's imports and first compiled calls, load, quadrangulate, write), and the CLI as a fresh
process (the same, through the command's parser and report). Prints the medians and the medians of the
ratios within each triple; the goal for CLI / in process is at most 1.2. CLI / fresh library process is the
command's own cost; the rest of the gap is the library's start-up, which every fresh process pays.
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from timing import seconds

from core.fields.frame_field import load_json, save_json
from core.fields.gt import gt_field
from core.mesh import load
from core.mesh.quadmesh import write_obj
from core.quadrangulate import quadrangulate
from training.expert_body import body_q, body_triangles

QUADFIELD = str(Path(sys.executable).with_name("quadfield"))
#: the CLI's work done through the library, for a fresh process: argv = mesh, field, output
LIBRARY_SCRIPT = """
import sys
from core.fields.frame_field import load_json
from core.mesh import load
from core.mesh.quadmesh import write_obj
from core.quadrangulate import quadrangulate
mesh = load(sys.argv[1])
out = quadrangulate(mesh, load_json(sys.argv[2], mesh.frames))
write_obj(sys.argv[3], out.vertices, out.quads)
"""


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


def fresh_library(mesh_path: Path, field_path: Path, out: Path) -> None:
    subprocess.run([sys.executable, "-c", LIBRARY_SCRIPT, str(mesh_path), str(field_path), str(out)], check=True,
                   capture_output=True)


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
        quads = in_process(mesh_path, field_path)  # warm-up: compiled kernels are cached for all three paths
        out = Path(tmp) / "q.obj"
        triples = [(seconds(lambda: in_process(mesh_path, field_path)), seconds(lambda: fresh_library(mesh_path, field_path, out)),
                    seconds(lambda: cli(mesh_path, field_path, out))) for _ in range(args.repeats)]
    inside, library, outside = (statistics.median(t[k] for t in triples) for k in range(3))
    print(f"body of {args.faces} triangles, {quads} quads, median of {args.repeats} triples")
    print(f"in process (load + load_json + quadrangulate): {inside:.2f} s")
    print(f"the library in a fresh process (python -c):     {library:.2f} s")
    print(f"quadfield quad --field (fresh process):         {outside:.2f} s")
    print(f"ratio CLI / in process (median of the triples): {statistics.median(c / a for a, _, c in triples):.2f} (goal <= 1.2)")
    print(f"ratio CLI / the library in a fresh process:     {statistics.median(c / b for _, b, c in triples):.2f}")


if __name__ == "__main__":
    main()
