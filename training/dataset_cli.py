"""``quadfield dataset build|show``: build the MakeHuman training set, look at one sample."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("dataset", help="training data from MakeHuman bodies (build, show)")
    dsub = p.add_subparsers(dest="dataset_command", required=True, metavar="SUBCOMMAND")

    b = dsub.add_parser("build", help="build (or finish) a dataset of remeshed bodies with GT frame fields")
    b.add_argument("--makehuman", required=True, help="MakeHuman data folder (with 3dobjs/, targets/, rigs/, ...)")
    b.add_argument("--out", required=True, help="output folder (samples + manifest.json)")
    b.add_argument("--train", type=_count, required=True, help="number of training samples")
    b.add_argument("--val", type=_count, required=True, help="number of validation samples")
    b.add_argument("--test", type=_count, required=True, help="number of test samples")
    b.add_argument("--faces", type=_faces, required=True, help="faces of each triangle mesh T''")
    b.add_argument("--workers", type=_positive, default=1, help="worker processes (default 1)")
    b.add_argument("--seed", type=int, default=0, help="dataset seed (default 0)")
    poses = b.add_mutually_exclusive_group()
    poses.add_argument("--wide-poses", action="store_const", const="wide", dest="poses", default="standard",
                       help="pose-unit blends may also run body units backwards (arms raised) and turn bones up to 90°")
    poses.add_argument("--random-poses", action="store_const", const="random", dest="poses",
                       help="every sample in a random limb pose: arms, legs, head and a bent spine turned about random axes")
    b.set_defaults(func=_cmd_build)

    s = dsub.add_parser("show", help="picture of one sample: T'' with its GT field as cross glyphs")
    s.add_argument("sample", help="a sample .npz")
    s.add_argument("-o", "--output", required=True, help="output image (PNG)")
    s.add_argument("--glyphs", type=_positive, default=2500, help="at most this many cross glyphs (default 2500)")
    s.set_defaults(func=_cmd_show)


def _count(text: str) -> int:
    n = int(text)
    if n < 0:
        raise argparse.ArgumentTypeError("must be >= 0")
    return n


def _positive(text: str) -> int:
    n = int(text)
    if n < 1:
        raise argparse.ArgumentTypeError("must be >= 1")
    return n


def _faces(text: str) -> int:
    n = int(text)
    if n < 500:
        raise argparse.ArgumentTypeError("must be >= 500 (a body needs at least that many triangles)")
    return n


def _cmd_build(args) -> int:
    from core.errors import CliError
    from training.dataset import build_dataset

    if not Path(args.makehuman).is_dir():
        raise CliError(f"--makehuman {args.makehuman}: no such folder")
    summary = build_dataset(args.makehuman, args.out, args.train, args.val, args.test, args.faces,
                            workers=args.workers, seed=args.seed, poses=args.poses)
    minutes = summary["seconds"] / 60
    rate = summary["built"] / minutes if minutes > 0 and summary["built"] else 0.0
    print(json.dumps({**summary, "samples_per_minute": round(rate, 2)}, indent=2))
    return 1 if summary["failed"] else 0


def _cmd_show(args) -> int:
    from core.errors import CliError

    path = Path(args.sample)
    if not path.is_file():
        raise CliError(f"{path}: no such file")
    try:
        data = np.load(path)
        V, F, U, W = (data[k] for k in ("tri_vertices", "tri_faces", "gt_u", "gt_v"))
        title = f"{path.name}: {len(F)} faces, {data['pose_source']}, {data['subject']}"
    except (KeyError, ValueError, OSError) as exc:
        raise CliError(f"{path}: not a dataset sample ({exc})") from None
    render_sample(V.astype(float), F.astype(np.int64), U.astype(float), W.astype(float), args.output, title, args.glyphs)
    print(args.output)
    return 0


def render_sample(V, F, U, W, output: str, title: str, max_glyphs: int = 2500) -> None:
    """Front and side views (orthographic, y up): shaded triangles drawn back to front and, on
    faces that look at the viewer, the two field directions as a cross on the barycentre."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection, PolyCollection

    from core.mesh import face_frames

    frames = face_frames(V, F)
    edge = np.linalg.norm(V[F[:, 0]] - V[F[:, 1]], axis=1)
    size = np.median(np.concatenate([np.linalg.norm(U, axis=1), np.linalg.norm(W, axis=1)]))
    scale = 0.4 * float(np.median(edge)) / max(float(size), 1e-12)  # half-arm of a glyph
    # (screen right, screen up, towards the viewer)
    views = {"front": np.eye(3), "left side": np.array([[0, 0, -1.0], [0, 1.0, 0], [1.0, 0, 0]])}
    fig, axes = plt.subplots(1, 2, figsize=(11, 9))
    rng = np.random.default_rng(0)
    for ax, (name, basis) in zip(axes, views.items()):
        P = V @ basis.T
        facing = frames.n @ basis[2]
        order = np.argsort(frames.p @ basis[2])
        shade = 0.35 + 0.6 * np.clip(facing[order], 0, 1)
        ax.add_collection(PolyCollection(P[F[order]][:, :, :2], facecolors=np.stack([shade] * 3, 1), edgecolors="none"))
        visible = np.nonzero(facing > 0.3)[0]
        if len(visible) > max_glyphs:
            visible = rng.choice(visible, max_glyphs, replace=False)
        centre = (frames.p[visible] @ basis.T)[:, :2]
        for vec, color in ((U, "tab:red"), (W, "tab:blue")):
            half = scale * (vec[visible] @ basis.T)[:, :2]
            ax.add_collection(LineCollection(np.stack([centre - half, centre + half], axis=1), colors=color, linewidths=0.6))
        lo, hi = P[:, :2].min(0) - 0.5, P[:, :2].max(0) + 0.5
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_title(name)
        ax.axis("off")
    fig.suptitle(title + f"\nGT field: u red, v blue, drawn at {2 * scale:.2g}x their length (median GT length {size:.3g} dm)", fontsize=9)
    fig.tight_layout()
    fig.savefig(output, dpi=150)
    plt.close(fig)
