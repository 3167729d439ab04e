"""`quadfield train` and `quadfield evaluate` (registered through the quadfield.commands entry points)."""
from __future__ import annotations

import argparse
import json

from training.loss_names import LOSS_NAMES


def register(sub: argparse._SubParsersAction) -> None:
    from core.learned.config import CONFIGS

    p = sub.add_parser("train", help="train the frame-field network on a dataset built by `quadfield dataset`")
    p.add_argument("--data", required=True, help="dataset directory with manifest.json")
    p.add_argument("--val-data", default=None, help="take the val split from this dataset directory instead")
    p.add_argument("--extra-data", nargs="+", default=[], metavar="DIR", help="add the train splits of these datasets")
    p.add_argument("--config", choices=sorted(CONFIGS), default="small")
    p.add_argument("--epochs", type=int, default=20)
    p.add_argument("--loss", choices=LOSS_NAMES, default="vm-rel")
    p.add_argument("--out", default="runs/default", help="run folder (checkpoints best.pt/last.pt, logs)")
    p.add_argument("--lr", type=float, default=6.25e-5, help="Adam learning rate (paper: 6.25e-5; 1e-3 converges at CPU budgets)")
    p.add_argument("--lr-decay", type=float, default=0.95, help="learning-rate factor per epoch")
    p.add_argument("--kappa", type=float, default=1.0, help="von Mises concentration")
    p.add_argument("--size-weight", type=float, default=1.0, help="weight of the size term")
    p.add_argument("--faces-per-step", type=int, default=3000, help="random triangles per mesh and step")
    p.add_argument("--rotate", type=float, default=0.0, help="augmentation: random rotation up to this many degrees")
    p.add_argument("--no-global", action="store_true", help="ablation: drop the PointNet branch")
    p.add_argument("--no-local", action="store_true", help="ablation: drop the SpiralNet branch")
    p.add_argument("--spiral-reference", type=float, nargs=3, default=None, metavar=("X", "Y", "Z"),
                   help="start vertex spirals at the neighbour most along this direction (default: the config's)")
    p.add_argument("--local-frame", action="store_true", help="triangle spirals also in the face frame + direct local output")
    p.add_argument("--init", default=None, help="start from this checkpoint's weights")
    p.add_argument("--head-widths", type=int, nargs="+", default=None, metavar="W",
                   help="hidden widths of the MLP head; wider than --init's head grows it (same output at the start)")
    p.add_argument("--max-train", type=int, default=None, help="use at most this many training meshes")
    p.add_argument("--max-steps", type=int, default=None, help="stop after this many steps")
    p.add_argument("--epoch-steps", type=int, default=None, help="steps per epoch (default: one pass over the training meshes)")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads (more than 1 is much slower on a busy machine)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-progress", action="store_true", help="no tqdm bar")
    p.set_defaults(func=_cmd_train)

    p = sub.add_parser("evaluate", help="Table-1 metrics of a checkpoint and the curvature baseline on a split")
    p.add_argument("--checkpoint", default=None, help="checkpoint (default models/default.pt)")
    p.add_argument("--data", required=True, help="dataset directory with manifest.json")
    p.add_argument("--split", choices=["train", "val", "test"], default="test")
    p.add_argument("--out", required=True, help="output folder for metrics.json, metrics.md, angle_cdf.png")
    p.add_argument("--limit", type=int, default=None, help="evaluate at most this many samples")
    p.add_argument("--no-baseline", action="store_true", help="skip the curvature baseline")
    p.add_argument("--raw-network", action="store_true", help="score the network's per-face predictions without the learned field's smoothing")
    p.add_argument("--threads", type=int, default=2, help="torch CPU threads")
    p.add_argument("--tilt", type=float, default=0.0, metavar="DEG",
                   help="turn every mesh this far from upright first (about a random horizontal axis): robustness to tilt")
    p.add_argument("--yaw", type=float, default=0.0, metavar="DEG",
                   help="turn every mesh this far about y first (its heading, away from facing +z)")
    p.add_argument("--random-rotation", type=int, default=0, metavar="N",
                   help="turn every mesh by N uniformly random rotations and leave its axes undeclared (the orientation estimator finds them)")
    p.add_argument("--no-cones", action="store_true", help="the learned field with the network's own cones (no cone head)")
    p.add_argument("--no-mirror", action="store_true", help="the network's pass over each mesh alone, not averaged with its mirror image's")
    p.add_argument("--estimate-axes", action="store_true",
                   help="leave the upright meshes' axes undeclared too (the estimator finds them), layout scores included")
    p.set_defaults(func=_cmd_evaluate)

    p = sub.add_parser("train-orientation", help="train the orientation estimator (up and facing directions, body likeness)")
    p.add_argument("--makehuman", default="../shared/makehuman", help="MakeHuman assets folder")
    p.add_argument("--out", default="models/orientation.pt", help="checkpoint to write")
    p.add_argument("--cache", default="data/orientation", help="folder for the bodies' surface samples (built once)")
    p.add_argument("--bodies", type=int, default=1200, help="training bodies in standard poses")
    p.add_argument("--wide-bodies", type=int, default=1200, help="training bodies in the wider --wide-poses blends")
    p.add_argument("--random-pose-bodies", type=int, default=2400, help="training bodies in random limb and spine poses")
    p.add_argument("--val-bodies", type=int, default=160, help="validation bodies (metrics and the likeness reference)")
    p.add_argument("--coarse-steps", type=int, default=3000)
    p.add_argument("--fine-steps", type=int, default=2000)
    p.add_argument("--locator-steps", type=int, default=2000)
    p.add_argument("--pelvis-steps", type=int, default=3000)
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    p.add_argument("--processes", type=int, default=2, help="processes that build the bodies")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--networks-from", default=None, metavar="CKPT",
                   help="keep the networks this orientation checkpoint has, train the others, rebuild the likeness bank and its calibration")
    p.add_argument("--retrain", nargs="+", default=(), metavar="NETWORK",
                   help="with --networks-from: train these (coarse, fine, locator, pelvis) anew all the same")
    p.set_defaults(func=_cmd_train_orientation)

    p = sub.add_parser("train-cones", help="train the cone head (where the expert's irregular vertices are) on the frozen frame network")
    p.add_argument("--data", nargs="+", required=True, help="training sample folders (e.g. data/mh8k/train)")
    p.add_argument("--val-data", required=True, help="validation sample folder (chooses the detection setting)")
    p.add_argument("--out", default="models/cones.pt", help="checkpoint to write")
    p.add_argument("--checkpoint", default=None, help="frame network whose features the head reads (default models/default.pt)")
    p.add_argument("--steps", type=int, default=6000)
    p.add_argument("--width", type=int, default=256, help="the head's hidden width")
    p.add_argument("--rows-cache", default=None, help=".npz of the training rows: read when it holds the same samples, else written")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=_cmd_train_cones)


def _cmd_train(args) -> int:
    from training.train import TrainOptions, train

    options = TrainOptions(
        data=args.data, val_data=args.val_data, extra_data=tuple(args.extra_data), out=args.out, config=args.config, epochs=args.epochs,
        loss=args.loss, kappa=args.kappa,
        size_weight=args.size_weight, lr=args.lr, lr_decay=args.lr_decay, faces_per_step=args.faces_per_step,
        rotate_degrees=args.rotate, no_global=args.no_global, no_local=args.no_local, spiral_reference=args.spiral_reference,
        local_frame=args.local_frame, init=args.init, head_widths=args.head_widths,
        max_train=args.max_train, max_steps=args.max_steps, epoch_steps=args.epoch_steps, threads=args.threads, seed=args.seed,
        progress=not args.no_progress,
    )
    best = train(options)
    print(json.dumps({"best": best}))
    return 0


def _cmd_train_orientation(args) -> int:
    from training.orientation import OrientationTrainOptions, train_orientation

    train_orientation(OrientationTrainOptions(
        makehuman=args.makehuman, out=args.out, cache=args.cache, bodies=args.bodies, wide_bodies=args.wide_bodies,
        random_pose_bodies=args.random_pose_bodies, val_bodies=args.val_bodies, coarse_steps=args.coarse_steps, fine_steps=args.fine_steps,
        locator_steps=args.locator_steps, pelvis_steps=args.pelvis_steps, threads=args.threads,
        processes=args.processes, seed=args.seed, networks_from=args.networks_from, retrain=tuple(args.retrain)))
    return 0


def _cmd_train_cones(args) -> int:
    from training.cone_head import ConeTrainOptions, train_cones

    train_cones(ConeTrainOptions(data=tuple(args.data), val_data=args.val_data, out=args.out, checkpoint=args.checkpoint,
                                 steps=args.steps, width=args.width, rows_cache=args.rows_cache, threads=args.threads,
                                 seed=args.seed))
    return 0


def _cmd_evaluate(args) -> int:
    from training.evaluate import evaluate

    result = evaluate(args.checkpoint, args.data, args.split, args.out, limit=args.limit,
                      baseline=not args.no_baseline, threads=args.threads, tilt_deg=args.tilt, yaw_deg=args.yaw,
                      smoothing=not args.raw_network, random_rotations=args.random_rotation,
                      estimate_axes=args.estimate_axes, cones=not args.no_cones, mirror=not args.no_mirror)
    print(result["markdown"])
    return 0
