"""Body likeness, vote agreement and self-disagreement of a split's bodies against meshes that are not bodies.

    .venv/bin/python bench/body_likeness.py --data data/mh8k-test --split test [--rotations 3] \\
        [--extra out/nonbody/spot.obj ...]

Every mesh is turned by ``--rotations`` uniformly random rotations (training.evaluate.random_turn)
and its axes estimated, none declared (core.learned.orientation.resolve_axes).
The non-bodies are those of training.nonbodies (torus, cube, sphere, chair of boxes, quadruped of
ellipsoids, a genus-2 figure) plus any ``--extra`` mesh files. The split's bodies are grouped by pose
source (pose-unit blends, each BVH file). Prints, per group, the body distance, the likeness and the
orientation networks' vote agreement, the frame network's self-disagreement in the estimated axes
(core.learned.self_agreement; min / median / max) and how many estimates method=auto sends to the
curvature field (likeness below core.learned.orientation.LIKENESS_THRESHOLD, agreement below
MIN_AGREEMENT or self-disagreement above MAX_SELF_DISAGREEMENT_DEG); then whether the distances of
bodies and non-bodies overlap.
"""
from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

import numpy as np


def pose_group(source: str) -> str:
    """A sample's pose source as a table group: the BVH file's name, or "pose-unit blends"."""
    return Path(source.split(":", 1)[1]).name if source.startswith("bvh:") else "pose-unit blends"


def likenesses(mesh, rotations: int, index: int) -> list[tuple[float, float, float, float]]:
    """(body distance, body likeness, vote agreement, self-disagreement) of ``mesh`` under each random rotation."""
    from core.learned.infer import learned_field
    from core.learned.orientation import resolve_axes
    from core.mesh import TriMesh
    from training.evaluate import random_turn

    out = []
    for draw in range(rotations):
        R = random_turn(index, draw)
        turned = TriMesh(mesh.vertices @ R.T, mesh.faces)
        est = resolve_axes(turned)
        disagreement = learned_field(turned, axes=est, cones=False, self_check=True).provenance["self_disagreement_deg"]
        out.append((est.body_distance, est.body_likeness, est.agreement, disagreement))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/mh8k-test")
    parser.add_argument("--split", default="test")
    parser.add_argument("--rotations", type=int, default=3)
    parser.add_argument("--extra", nargs="*", default=[], help="more non-body mesh files (OBJ, PLY, STL, OFF, GLB)")
    args = parser.parse_args()
    import torch

    from core.learned.orientation import LIKENESS_THRESHOLD, MIN_AGREEMENT
    from core.learned.self_agreement import MAX_SELF_DISAGREEMENT_DEG
    from core.mesh import TriMesh, load, validate
    from training.nonbodies import NON_BODIES
    from training.samples import split_files

    torch.set_num_threads(1)
    print(f"Command: `.venv/bin/python {' '.join(shlex.quote(a) for a in sys.argv)}`")
    groups: dict[str, list] = {}
    for k, path in enumerate(split_files(args.data, args.split)):
        with np.load(path) as z:
            mesh = TriMesh(np.asarray(z["tri_vertices"], np.float64), np.asarray(z["tri_faces"], np.int64))
            source = str(z["pose_source"])
        groups.setdefault(f"{args.split} split bodies, {pose_group(source)}", []).extend(likenesses(mesh, args.rotations, k))
    bodies = [v for values in groups.values() for v in values]
    others: dict[str, list[float]] = {}
    for k, (name, make) in enumerate(sorted(NON_BODIES.items())):
        others[name] = likenesses(validate(*make()), args.rotations, 1000 + k)
    for k, path in enumerate(args.extra):
        fmt = Path(path).suffix.lstrip(".").lower()
        others[Path(path).stem] = likenesses(load(Path(path).read_bytes(), fmt), args.rotations, 2000 + k)
    print()
    print("| meshes | estimates | body distance min | median | max | likeness min | median | max "
          "| agreement min | median | max | self-disagreement min | median | max | auto uses curvature |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name, values in {**groups, **others}.items():
        d, like, agree, dis = np.asarray(values).T
        fallback = int(((like < LIKENESS_THRESHOLD) | (agree < MIN_AGREEMENT) | (dis > MAX_SELF_DISAGREEMENT_DEG)).sum())
        print(f"| {name} | {len(d)} | {d.min():.3f} | {np.median(d):.3f} | {d.max():.3f} | "
              f"{like.min():.3f} | {np.median(like):.3f} | {like.max():.3f} | "
              f"{agree.min():.2f} | {np.median(agree):.2f} | {agree.max():.2f} | "
              f"{dis.min():.2f} | {np.median(dis):.2f} | {dis.max():.2f} | {fallback} of {len(d)} |")
    body_d = np.asarray(bodies)[:, 0]
    other_d = np.concatenate([np.asarray(v)[:, 0] for v in others.values()])
    like_b = np.asarray(bodies)[:, 1]
    like_o = np.concatenate([np.asarray(v)[:, 1] for v in others.values()])
    print()
    print(f"farthest body {body_d.max():.3f}, nearest non-body {other_d.min():.3f}: "
          f"{'apart, no overlap' if body_d.max() < other_d.min() else 'OVERLAP'}; below the threshold "
          f"{LIKENESS_THRESHOLD} of method=auto: {int((like_b < LIKENESS_THRESHOLD).sum())} of {len(like_b)} body estimates, "
          f"{int((like_o < LIKENESS_THRESHOLD).sum())} of {len(like_o)} non-body estimates")
    dis_b = np.asarray(bodies)[:, 3]
    dis_o = np.concatenate([np.asarray(v)[:, 3] for v in others.values()])
    print(f"largest body self-disagreement {dis_b.max():.2f}°, smallest non-body {dis_o.min():.2f}°: "
          f"{'apart, no overlap' if dis_b.max() < dis_o.min() else 'OVERLAP'}; above the threshold "
          f"{MAX_SELF_DISAGREEMENT_DEG:g}° of method=auto: {int((dis_b > MAX_SELF_DISAGREEMENT_DEG).sum())} of {len(dis_b)} body "
          f"estimates, {int((dis_o > MAX_SELF_DISAGREEMENT_DEG).sum())} of {len(dis_o)} non-body estimates")
    return 0


if __name__ == "__main__":
    sys.exit(main())
