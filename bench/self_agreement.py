"""Does the frame network's self-disagreement flag the bodies it gets wrong? Upright bodies of a split.

    OMP_NUM_THREADS=1 .venv/bin/python bench/self_agreement.py --data data/mh8k-val --split val

For every body of the split, in its own axes (declared, as built), the learned field as method=auto
computes it (core.learned.infer.learned_field with self_check, no smoothing, no cones): the network's
per-face angle error against the GT field (core.fields.frame_field.matched_errors) and its
self-disagreement (core.learned.self_agreement: the mean angle its frames move by when the mesh is
turned by 10° about each of two horizontal axes). Prints, per pose source, min / median / max of both,
their correlation over all bodies, and which bodies method=auto's threshold would send to curvature.
"""
from __future__ import annotations

import argparse
import shlex
import sys

import numpy as np


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/mh8k-val")
    parser.add_argument("--split", default="val")
    args = parser.parse_args()
    import torch
    from body_likeness import pose_group

    from core.fields.frame_field import matched_errors
    from core.learned.infer import learned_field
    from core.learned.self_agreement import MAX_SELF_DISAGREEMENT_DEG
    from core.mesh import TriMesh
    from training.samples import split_files

    torch.set_num_threads(1)
    print(f"Command: `OMP_NUM_THREADS=1 .venv/bin/python {' '.join(shlex.quote(a) for a in sys.argv)}`")
    groups: dict[str, list[tuple[float, float]]] = {}
    for path in split_files(args.data, args.split):
        with np.load(path) as z:
            V, F = np.asarray(z["tri_vertices"], np.float64), np.asarray(z["tri_faces"], np.int64)
            gu, gv, source = np.asarray(z["gt_u"], np.float64), np.asarray(z["gt_v"], np.float64), str(z["pose_source"])
        raw = learned_field(TriMesh(V, F), up=[0.0, 1.0, 0.0], forward=[0.0, 0.0, 1.0], smoothing_passes=0, cones=False,
                            self_check=True)
        error = float(matched_errors(raw.u, raw.v, gu, gv)["angle_deg"].mean())
        groups.setdefault(pose_group(source), []).append((error, raw.provenance["self_disagreement_deg"]))
    print()
    print("| bodies | n | network's mean angle min / median / max (°) | self-disagreement min / median / max (°) "
          f"| above {MAX_SELF_DISAGREEMENT_DEG:g}° (auto: curvature) |")
    print("|---|---:|---|---|---:|")
    for pose, rows in sorted(groups.items()):
        e, d = np.asarray(rows).T
        print(f"| {args.split} split, {pose} | {len(e)} | {e.min():.2f} / {np.median(e):.2f} / {e.max():.2f} "
              f"| {d.min():.2f} / {np.median(d):.2f} / {d.max():.2f} | {int((d > MAX_SELF_DISAGREEMENT_DEG).sum())} |")
    e, d = np.asarray([r for rows in groups.values() for r in rows]).T
    print()
    print(f"correlation of the error and the self-disagreement over the {len(e)} bodies: {np.corrcoef(e, d)[0, 1]:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
