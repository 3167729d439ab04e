"""Where method=auto falls back to the curvature field, and what the layout gains by it.

    OMP_NUM_THREADS=1 .venv/bin/python bench/auto_fallback.py --data data/mh8k-val --split val \\
        [--pose benchmark.bvh] [--workers 2]

For every body of the split (or only those whose pose source contains ``--pose``), at the 40k remesh
of its expert mesh Q (bench/layout_table.py's T40), three quad meshes scored against Q
(core.quality.layout_score): the learned field with the body's own axes declared, the learned field
with its axes estimated (no axes given, as a user's request), and the curvature field asked for the
expert's quad count. Each body also gets the decision of method=auto on T40 (core.pipeline.compute_field):
its vote agreement, body likeness and (where those keep the network) the network's self-disagreement
(core.learned.self_agreement), and which field it picks; the "auto" row takes the estimated
learned row where auto keeps the network and the curvature row where it falls back. Prints the means
(edge flow mean / p90, singularity recall / precision within 2 expert edges, quads over the expert's)
and one line per body.
"""
from __future__ import annotations

import argparse
import shlex
import sys
from multiprocessing import get_context
from pathlib import Path

import numpy as np

ROWS = ("learned, axes declared", "learned, axes estimated", "curvature", "auto")


def _summary(score: dict) -> list[float]:
    sing = score["singularities"][0]
    return [score["edge_flow"]["mean_deg"], score["edge_flow"]["p90_deg"], sing["recall"], sing["precision"],
            score["quad_ratio"]]


def score_body(path: str) -> dict:
    """The three scored fields of one body at 40k and method=auto's decision on it."""
    import torch

    torch.set_num_threads(1)
    import layout_table

    from core.pipeline import FieldRequest, compute_field

    mesh, expert, pose = layout_table.load_sample(Path(path))
    t40 = layout_table.t40_mesh(expert)
    declared = layout_table._field(t40, "learned", expert)
    auto = compute_field(t40, FieldRequest(method="auto"))
    # auto's field is one of the other two: the learned field with estimated axes, or the curvature field
    picked_curvature = auto.provenance["method"] == "curvature"
    estimated = compute_field(t40, FieldRequest(method="learned")) if picked_curvature else auto
    curvature = auto if picked_curvature else layout_table._field(t40, "curvature", expert)
    row = {"sample": Path(path).stem, "pose": pose, "agreement": auto.provenance["axes"]["agreement"],
           "likeness": auto.provenance["axes"]["body_likeness"], "picked": auto.provenance["method"],
           "disagreement": auto.provenance.get("self_disagreement_deg")}
    for name, ff, target in ((ROWS[0], declared, None), (ROWS[1], estimated, None), (ROWS[2], curvature, len(expert[1]))):
        score = layout_table._score(t40, ff, expert, target)
        row[name] = None if "error" in score else _summary(score)
    row[ROWS[3]] = row[ROWS[2] if picked_curvature else ROWS[1]]
    return row


def _cells(values: list[float] | None) -> str:
    if values is None:
        return "failed | | "
    flow, p90, rec, prec, quads = values
    return f"{flow:.1f} / {p90:.1f} | {rec:.2f} / {prec:.2f} | {quads:.2f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/mh8k-val")
    parser.add_argument("--split", default="val")
    parser.add_argument("--pose", default=None, help="only the bodies whose pose source contains this")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    from training.samples import split_files

    paths = []
    for path in split_files(args.data, args.split):
        with np.load(path) as z:
            if args.pose is None or args.pose in str(z["pose_source"]):
                paths.append(str(path))
    with get_context("spawn").Pool(args.workers) as pool:
        rows = pool.map(score_body, paths, chunksize=1)
    print(f"Command: `OMP_NUM_THREADS=1 .venv/bin/python {' '.join(shlex.quote(a) for a in sys.argv)}`")
    print()
    print(f"{len(rows)} bodies at 40k; auto falls back to curvature on {sum(r['picked'] == 'curvature' for r in rows)}")
    print()
    print("| field | bodies | edge flow mean / p90 (°) | recall / precision ≤ 2 edges | quads / expert's |")
    print("|---|---|---|---|---|")
    for name in ROWS:
        ok = [r[name] for r in rows if r[name] is not None]
        mean = np.mean(ok, axis=0).tolist() if ok else None
        print(f"| {name} | {len(ok)} | {_cells(mean)} |")
    print()
    print("| body | pose | agreement | likeness | self-disagreement (°) | auto picks | "
          + " | ".join(f"{n}: flow / p90" for n in ROWS[:3]) + " |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        flows = " | ".join("failed" if r[n] is None else f"{r[n][0]:.1f} / {r[n][1]:.1f}" for n in ROWS[:3])
        disagreement = "–" if r["disagreement"] is None else f"{r['disagreement']:.2f}"
        print(f"| {r['sample']} | {r['pose']} | {r['agreement']:.2f} | {r['likeness']:.3f} | {disagreement} | {r['picked']} | {flows} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
