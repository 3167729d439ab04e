"""The orientation estimator on the val split's bodies, by pose source, upright poses and with the pelvis tilted.

    .venv/bin/python bench/orientation.py --checkpoint models/orientation.pt [--checkpoint OTHER.pt ...] \\
        [--makehuman ../shared/makehuman] [--bodies 160] [--tilt-deg DEG]

The val split's first ``--bodies`` bodies (training.dataset.plan: val subjects in val poses, benchmark.bvh split
leaps and pose-unit blends with held-out units), each turned by the same three uniformly random rotations as the
checkpoint's own ``val_metrics`` (training.orientation.validation_turns), no axes declared. With ``--tilt-deg``, a second
set: the same bodies with their pelvis bones and everything below them turned against the root by a random turn of
at most that many degrees (as an animation's hips joint turns them: the root, the lowest spine bone and the body's
own axes stay). Prints, per checkpoint and set, the share of up axes within 10° of the body's own, for all bodies
and per pose source, and the median up-axis error.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

#: the bones a rig's hips joint turns together (MakeHuman's game skeleton: its Hips joint, under the root)
PELVIS_BONES = ("pelvis.L", "pelvis.R")


def val_bodies(makehuman: str, count: int, tilt_deg: float) -> tuple[np.ndarray, list[str]]:
    """((count, DATA_POINTS, 6) surface samples in the bodies' own axes, their pose groups), sampled as
    training.orientation.point_sets samples the val split; each body's pelvis subtree turned by up to ``tilt_deg``."""
    from scipy.spatial.transform import Rotation

    from core.mesh.quadmesh import triangulate_quads
    from core.mesh.sampling import normalised_surface_samples
    from training.dataset import plan, sample_pose, sample_shape
    from training.makehuman import load_model
    from training.orientation import DATA_POINTS

    model = load_model(makehuman)
    specs = [s for s in plan(0, count, 0, seed=0) if s.split == "val"]
    rng = np.random.default_rng(20_000)
    samples, groups = [], []
    for k, spec in enumerate(specs):
        source, pose = sample_pose(model, spec)
        V, skel, G = model._posed_skeleton(sample_shape(model, spec), pose)
        axis = rng.normal(size=3)
        tilt = Rotation.from_rotvec(axis / np.linalg.norm(axis) * np.radians(rng.uniform(0.0, tilt_deg))).as_matrix()
        pelvis = [skel.index()[b] for b in PELVIS_BONES]
        below = sorted(set(pelvis).union(*(model._descendants(skel, j) for j in pelvis)))
        G[below] = tilt @ G[below]
        points, _, _ = normalised_surface_samples(model.skin(V, skel, G), triangulate_quads(model.body_quads), DATA_POINTS, seed=k)
        samples.append(points.astype(np.float32))
        groups.append(Path(source.split(":", 1)[1]).name if source.startswith("bvh:") else "pose-unit blends")
    return np.stack(samples), groups


def up_errors_deg(checkpoint: str, samples: np.ndarray) -> np.ndarray:
    """(bodies, 3) up-axis errors of the estimate under the checkpoint's validation turns."""
    from core.learned.orientation import LIKENESS_POINTS, load_orientation_model
    from training.orientation import estimate_errors, validation_turns

    return estimate_errors(load_orientation_model(checkpoint), samples[:, :LIKENESS_POINTS], validation_turns(len(samples)))[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", action="append", required=True)
    parser.add_argument("--makehuman", default="../shared/makehuman")
    parser.add_argument("--bodies", type=int, default=160)
    parser.add_argument("--tilt-deg", type=float, default=None, help="also the bodies with their pelvis tilted up to this")
    args = parser.parse_args()
    sets = {"upright pelvis": val_bodies(args.makehuman, args.bodies, 0.0)}
    if args.tilt_deg:
        sets[f"pelvis tilted <= {args.tilt_deg:g} deg"] = val_bodies(args.makehuman, args.bodies, args.tilt_deg)
    names = sorted(set(sets["upright pelvis"][1]))
    print(f"val split, {args.bodies} bodies x 3 random rotations; share of up axes within 10 deg (median error)")
    print("| checkpoint | val bodies | all | " + " | ".join(names) + " |")
    for checkpoint in args.checkpoint:
        for label, (samples, groups) in sets.items():
            errors = up_errors_deg(checkpoint, samples)
            cells = [errors] + [errors[np.asarray(groups) == name] for name in names]
            print(f"| {checkpoint} | {label} | " + " | ".join(f"{(e <= 10).mean():.1%} ({np.median(e):.1f})" for e in cells) + " |",
                  flush=True)


if __name__ == "__main__":
    main()
