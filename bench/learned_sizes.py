"""Where the learned field's quad count leaves the expert's: its expected quad count over the expert field's, stage by stage.

    OMP_NUM_THREADS=1 .venv/bin/python bench/learned_sizes.py [--data data/mh8k-val] [--split val] [--every 4] [--workers 2]

For each sample of the split (every ``--every``-th), on the 40k remesh T40 of its expert mesh Q
(bench/layout_table.py's recipe), the learned field is followed through core.learned.infer's steps:
the network on the 8k resample (raw, then smoothed), the transfer to T40 (core.learned.transfer) and the smoothing there
(the field the pipeline uses). At each step the field's expected quad count, sum over faces of
area / |det A| (core.quadrangulate.jacobian.expected_quads), is divided by that of the expert's own
field (§3.1, core.fields.gt) on the same mesh, so 1.0 means the expert's density. The sample's own
8k mesh (the network's training distribution, no resample or transfer) is the first column; the last
is the quad count the quadrangulator makes at the field's own sizes over Q's. The axes are declared
(the bodies are upright), as in the layout table. The column "expert transferred" sends the expert's own
field on the 8k resample through the same transfer to T40: what the transfer alone does to a field whose
sizes are right on the coarse mesh.
"""
from __future__ import annotations

import argparse
import sys
from multiprocessing import get_context
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # core/ of this checkout

from layout_table import load_sample, t40_mesh  # noqa: E402

COLUMNS = ("own 8k", "resample raw", "resample smoothed", "T40 transferred", "T40 smoothed", "quads / Q's", "expert transferred")
UP, FORWARD = [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]


def _expected(mesh, u: np.ndarray, v: np.ndarray) -> float:
    from core.fields.frame_field import FrameField
    from core.fields.frame_matrices import frame_matrices
    from core.quadrangulate.jacobian import expected_quads

    ff = FrameField.from_world(mesh.frames, u, v)
    return expected_quads(frame_matrices(ff.local_u, ff.local_v)[0], mesh.frames.area)


def sample_row(path: str) -> tuple[str, list[float]]:
    """(the sample's name, the COLUMNS' ratios) of one sample."""
    from core.fields.gt import gt_field
    from core.fields.smoothing import smooth_frames
    from core.learned import infer
    from core.learned.orientation import resolve_axes
    from core.learned.transfer import transfer
    from core.mesh import TriMesh
    from core.pipeline import FieldRequest, QuadRequest, compute_field, run

    mesh, expert, _ = load_sample(Path(path))
    model, _ = infer.load_checkpoint(None)
    experts: dict[int, tuple[object, float]] = {}  # the expert field and its expected quads, once per mesh

    def smooth(m, u, v):
        return smooth_frames(m.vertices, m.faces, u, v, infer.SMOOTHING_PASSES, infer.SMOOTHING_WEIGHT)

    def expert_on(m):
        if id(m) not in experts:
            gt = gt_field(m.vertices, m.faces, *expert)
            experts[id(m)] = gt, _expected(m, gt.u, gt.v)
        return experts[id(m)]

    def ratio(m, u, v) -> float:
        return _expected(m, u, v) / expert_on(m)[1]

    own = ratio(mesh, *smooth(mesh, *infer.predict(model, mesh.vertices, mesh.faces)))
    T40 = t40_mesh(expert)
    R = resolve_axes(T40, UP, FORWARD).rotation
    V, F = infer.resample_for_network(T40, model.config.target_faces)
    u, v = infer.predict(model, V @ R.T, F)
    u, v = u @ R, v @ R
    resample = TriMesh(V, F)
    raw = ratio(resample, u, v)
    u, v = smooth(resample, u, v)
    smoothed = ratio(resample, u, v)
    moved = transfer(V, F, u, v, T40)
    transferred = ratio(T40, moved.u, moved.v)
    field = compute_field(T40, FieldRequest("learned", up=UP, forward=FORWARD))
    shipped = ratio(T40, field.u, field.v)
    quads = run(T40, FieldRequest(), QuadRequest(quality=False), given_field=field).quads
    coarse_expert, _ = expert_on(resample)
    expert_moved = transfer(V, F, coarse_expert.u, coarse_expert.v, T40)
    return Path(path).stem, [own, raw, smoothed, transferred, shipped, len(quads) / len(expert[1]),
                             ratio(T40, expert_moved.u, expert_moved.v)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/mh8k-val")
    parser.add_argument("--split", default="val")
    parser.add_argument("--every", type=int, default=4)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    files = sorted((Path(args.data) / args.split).glob("*.npz"))[:: args.every]
    with get_context("spawn").Pool(args.workers) as pool:
        rows = pool.map(sample_row, [str(f) for f in files])
    print(f"Command: `{' '.join(['.venv/bin/python', *sys.argv])}`\n")
    print("| sample | " + " | ".join(COLUMNS) + " |")
    print("|---|" + "---:|" * len(COLUMNS))
    for name, values in rows:
        print(f"| {name} | " + " | ".join(f"{x:.3f}" for x in values) + " |")
    mean = np.mean([values for _, values in rows], axis=0)
    print("| mean | " + " | ".join(f"{x:.3f}" for x in mean) + " |")


if __name__ == "__main__":
    main()
