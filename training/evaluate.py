"""`quadfield evaluate`: Table-1 metrics of the learned field and the curvature baseline.

Both fields are computed on the same faces of every sample of a split (the learned
one through :func:`core.learned.infer.learned_field`, the path users take) and compared to
the sample's ground truth with :func:`core.fields.frame_field.matched_errors`; errors are pooled
over all faces. Where the samples store the expert's quad mesh Q, each field is also
quadrangulated and the quad mesh scored against Q (:mod:`core.quality.layout_score`),
since the layout is what users see. Writes metrics.json, metrics.md and angle_cdf.png
(paper Fig. 10).
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from numbers import Real
from pathlib import Path

import numpy as np
import torch

from core.fields.frame_field import FrameField, matched_errors, summarize_errors
from core.learned.infer import DEFAULT_CHECKPOINT, SMOOTHING_PASSES, learned_field, load_checkpoint
from core.mesh import MeshError, TriMesh
from core.mesh.rotation import axis_rotation
from training.samples import manifest_hash, split_files

#: paper Table 1 (Dielen et al. 2021, DFAUST test set), for reference beside ours
PAPER_ROWS = {
    "paper: learned (vM + rel)": {"mean_angle_deg": 5.73, "pct_below_4_35": 50.0, "pct_below_10_97": 90.0},
    "paper: curvature baseline": {"pct_below_4_35": 17.0},
}
METHODS = ("learned", "curvature")


def _load(path: Path) -> tuple[TriMesh, np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray] | None]:
    """The sample's mesh, GT (u, v) and, where it stores it, the expert's quad mesh Q."""
    with np.load(path, allow_pickle=False) as z:
        mesh = TriMesh(np.asarray(z["tri_vertices"], np.float64), np.asarray(z["tri_faces"], np.int64))
        expert = None
        if "quad_vertices" in z.files and "quad_faces" in z.files:
            expert = np.asarray(z["quad_vertices"], np.float64), np.asarray(z["quad_faces"], np.int64)
        return mesh, np.asarray(z["gt_u"], np.float64), np.asarray(z["gt_v"], np.float64), expert


def tilt_rotation(degrees: float, seed: int, yaw: float = 0.0) -> np.ndarray:
    """(3,3): ``yaw`` degrees about y (the heading), then ``degrees`` away from y-up about a
    random horizontal axis drawn from ``seed``."""
    phi = np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi)
    return axis_rotation(np.array([np.cos(phi), 0.0, np.sin(phi)]), np.radians(degrees)) @ axis_rotation(np.array([0.0, 1.0, 0.0]), np.radians(yaw))


def tilted(mesh: TriMesh, gu: np.ndarray, gv: np.ndarray, degrees: float, seed: int,
           yaw: float = 0.0) -> tuple[TriMesh, np.ndarray, np.ndarray]:
    """The sample turned by :func:`tilt_rotation`; the GT turns with it."""
    R = tilt_rotation(degrees, seed, yaw)
    return TriMesh(mesh.vertices @ R.T, mesh.faces), gu @ R.T, gv @ R.T


def layout_faces(mesh: TriMesh, expert_quads: int) -> int:
    """Quads asked of the quadrangulator when scoring a layout: the expert's count, but at most
    one quad per two triangles (finer than that the triangle mesh cannot carry the layout)."""
    return min(expert_quads, mesh.num_faces // 2)


def score_layout(mesh: TriMesh, ff: FrameField, expert: tuple[np.ndarray, np.ndarray]) -> dict:
    """Layout score (JSON) of the quad mesh of ``mesh`` along ``ff`` against the expert's quads;
    ``{"error": ...}`` where the quadrangulation fails, so a split is scored to its end."""
    from core.quadrangulate import quadrangulate
    from core.quality.layout_score import layout_score

    try:
        result = quadrangulate(mesh, ff, target_faces=layout_faces(mesh, len(expert[1])))
    except MeshError as exc:
        return {"error": f"[{exc.code}] {exc.detail}"}
    return layout_score(result.vertices, result.quads, *expert).to_json()


def mean_json(rows: list) -> dict | list | float | None:
    """Leaf-wise mean of same-shaped JSON values (dicts by key, a missing key counting 0; lists by
    position; None left out, all None gives None)."""
    first = rows[0]
    if isinstance(first, dict):
        keys = dict.fromkeys(k for r in rows for k in r)
        return {k: mean_json([r.get(k, 0) for r in rows]) for k in keys}
    if isinstance(first, list):
        return [mean_json(list(col)) for col in zip(*rows)]
    values = [float(r) for r in rows if isinstance(r, Real)]
    return float(np.mean(values)) if values else None


def random_turn(sample: int, draw: int) -> np.ndarray:
    """(3,3): a uniformly random rotation, fixed by the sample's index and the draw."""
    from scipy.spatial.transform import Rotation

    return Rotation.random(random_state=np.random.default_rng([sample, draw])).as_matrix()


def _variants(path: Path, k: int, tilt_deg: float, yaw_deg: float, random_rotations: int, estimate_axes: bool):
    """The sample ``k`` as it is evaluated: (mesh, GT u, GT v, expert quads or None, the axes to
    declare, the random rotation or None), once, or once per random rotation."""
    mesh, gu, gv, expert = _load(path)
    if random_rotations:
        for draw in range(random_rotations):
            R = random_turn(k, draw)
            yield TriMesh(mesh.vertices @ R.T, mesh.faces), gu @ R.T, gv @ R.T, None, {}, R
        return
    if tilt_deg or yaw_deg:
        mesh, gu, gv = tilted(mesh, gu, gv, tilt_deg, seed=k, yaw=yaw_deg)
        if expert is not None:
            expert = expert[0] @ tilt_rotation(tilt_deg, seed=k, yaw=yaw_deg).T, expert[1]
    yield mesh, gu, gv, expert, {} if estimate_axes else {"up": (0.0, 1.0, 0.0), "forward": (0.0, 0.0, 1.0)}, None


@dataclass
class _Tally:
    """What :func:`evaluate` gathers per method over the split's meshes."""

    methods: tuple[str, ...]
    pooled: dict[str, dict[str, list]] = field(init=False)
    layouts: dict[str, list[dict]] = field(init=False)
    seconds: dict[str, float] = field(init=False)
    per_sample: list[dict] = field(default_factory=list)
    #: the estimated up axis's angle to the true one, per randomly turned mesh
    up_errors: list[float] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.pooled = {m: {"angle_deg": [], "rel_size": [], "abs_size": []} for m in self.methods}
        self.layouts = {m: [] for m in self.methods}
        self.seconds = {m: 0.0 for m in self.methods}

    def summary(self) -> dict:
        """Per method: the pooled errors' metrics, the field's seconds per mesh and the layout scores' means."""
        summary = {m: summarize_errors({k: np.concatenate(v) for k, v in self.pooled[m].items()}) for m in self.methods}
        for m in self.methods:
            summary[m]["seconds_per_mesh"] = self.seconds[m] / len(self.per_sample)
            scored = [s for s in self.layouts[m] if "error" not in s]
            if self.layouts[m]:
                summary[m]["layout"] = {"samples": len(scored), "failed": len(self.layouts[m]) - len(scored),
                                        "mean": mean_json(scored) if scored else None}
        return summary

    def orientation(self) -> dict | None:
        """The up-axis errors' statistics, None without random rotations."""
        if not self.up_errors:
            return None
        errs = np.asarray(self.up_errors)
        return {"estimates": len(errs), "up_mean_deg": float(errs.mean()), "up_median_deg": float(np.median(errs)),
                "up_p98_deg": float(np.percentile(errs, 98)), "up_max_deg": float(errs.max()),
                "up_within_10_deg": float((errs <= 10.0).mean())}


def evaluate(checkpoint: str | Path | None, data: str | Path, split: str, out: str | Path,
             limit: int | None = None, baseline: bool = True, threads: int = 2, tilt_deg: float = 0.0,
             yaw_deg: float = 0.0, smoothing: bool = True, layout: bool = True, random_rotations: int = 0,
             estimate_axes: bool = False, cones: bool = True, mirror: bool = True) -> dict:
    """Table-1 metrics of the learned field in the bodies' declared axes (y-up, facing +z).

    With ``tilt_deg`` / ``yaw_deg`` every mesh is first turned that far from upright / from facing
    +z and the axes are still declared y-up, +z (the network's robustness to wrong axes). With
    ``random_rotations`` = n, every mesh is instead turned by n uniformly random rotations and its
    axes are not declared, so the orientation estimator finds them; the up-axis errors are
    reported beside the field's. ``estimate_axes`` leaves the axes of the unturned meshes
    undeclared too (what a user who names no axes gets), layout scores included. ``smoothing=False`` scores the network's raw per-face predictions
    (the learned field without its smoothing passes), ``cones=False`` without the cone head's cones, ``mirror=False``
    from the network's pass over the mesh alone (no mirror pass, :mod:`core.learned.passes`). With ``layout``, samples that store Q also
    get layout scores per method (per sample, and their means); not with random rotations."""
    torch.set_num_threads(max(1, threads))
    checkpoint = Path(checkpoint) if checkpoint else DEFAULT_CHECKPOINT
    _, meta = load_checkpoint(checkpoint)
    files = split_files(data, split)[:limit] if limit else split_files(data, split)
    if not files:
        raise FileNotFoundError(f"the '{split}' split of {data} has no samples")
    tally = _Tally(METHODS if baseline else METHODS[:1])
    field_of = {"learned": lambda mesh, axes: learned_field(mesh, checkpoint, smoothing_passes=SMOOTHING_PASSES if smoothing else 0,
                                                            cones=cones, mirror=mirror, **axes)}
    if baseline:
        from core.fields.curvature import curvature_field

        field_of["curvature"] = lambda mesh, axes: curvature_field(mesh)
    for k, path in enumerate(files):
        for mesh, gu, gv, expert, axes, R in _variants(path, k, tilt_deg, yaw_deg, random_rotations, estimate_axes):
            tally.per_sample.append(_scored_sample(tally, field_of, path, mesh, gu, gv, expert if layout else None, axes, R))
    summary = tally.summary()
    result = {
        "checkpoint": str(checkpoint),
        "checkpoint_manifest_sha256": meta.get("manifest_sha256"),
        "data": str(data),
        "data_manifest_sha256": manifest_hash(data),
        "split": split,
        "tilt_deg": tilt_deg,
        "yaw_deg": yaw_deg,
        "random_rotations": random_rotations,
        "estimate_axes": estimate_axes,
        "smoothing": smoothing,
        "samples": len(files),
        "faces": int(sum(r["faces"] for r in tally.per_sample)),
        "subjects": sorted({_subject(p) for p in files}),
        "summary": summary,
        "per_sample": tally.per_sample,
    }
    if tally.up_errors:
        result["orientation"] = tally.orientation()
    if baseline:
        result["share_below_4_35_vs_baseline"] = summary["learned"]["pct_below_4_35"] / max(summary["curvature"]["pct_below_4_35"], 1e-9)
    result["markdown"] = markdown_table(summary, len(tally.per_sample), result["faces"], split, result.get("orientation"))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(result, indent=2))
    (out / "metrics.md").write_text(result["markdown"] + "\n")
    plot_cdf({m: np.concatenate(tally.pooled[m]["angle_deg"]) for m in tally.methods}, out / "angle_cdf.png")
    return result


def _scored_sample(tally: _Tally, field_of: dict, path: Path, mesh: TriMesh, gu: np.ndarray, gv: np.ndarray,
                   expert: tuple[np.ndarray, np.ndarray] | None, axes: dict, R: np.ndarray | None) -> dict:
    """One evaluated mesh's row: each method's field, its errors against the GT (also pooled in ``tally``), its
    layout score where ``expert`` is given, and for a randomly turned mesh the estimated up axis's error."""
    row = {"sample": path.name, "faces": mesh.num_faces}
    for method in tally.methods:
        t = time.perf_counter()
        ff = field_of[method](mesh, axes)
        tally.seconds[method] += time.perf_counter() - t
        if method == "learned" and R is not None:
            up = np.asarray(ff.provenance["axes"]["up"])
            tally.up_errors.append(float(np.degrees(np.arccos(np.clip(up @ R[:, 1] / np.linalg.norm(up), -1.0, 1.0)))))
            row["rotation"], row["up_error_deg"] = np.round(R, 6).tolist(), tally.up_errors[-1]
        err = matched_errors(ff.u, ff.v, gu, gv)
        for name in tally.pooled[method]:
            tally.pooled[method][name].append(err[name])
        row[method] = summarize_errors(err)
        if expert is not None:
            row[method]["layout"] = score_layout(mesh, ff, expert)
            tally.layouts[method].append(row[method]["layout"])
    return row


def _subject(path: Path) -> str:
    with np.load(path, allow_pickle=False) as z:
        return str(z["subject"]) if "subject" in z.files else ""


def markdown_table(summary: dict, samples: int, faces: int, split: str, orientation: dict | None = None) -> str:
    lines = [
        f"Split `{split}`: {samples} meshes, {faces} faces (errors pooled over faces).",
        "",
        "| method | angle error (°) mean ± std | median (°) | < 4.35° | < 10.97° | rel. size error | abs. size error | s / mesh |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for m, s in summary.items():
        lines.append(
            f"| {m} | {s['mean_angle_deg']:.2f} ± {s['std_angle_deg']:.2f} | {s['median_angle_deg']:.2f} | "
            f"{s['pct_below_4_35']:.1f}% | {s['pct_below_10_97']:.1f}% | {s['mean_rel_size']:.3f} | {s['mean_abs_size']:.4f} | "
            f"{s['seconds_per_mesh']:.2f} |"
        )
    scored = {m: s["layout"] for m, s in summary.items() if s.get("layout", {}).get("mean")}
    if scored:
        lines += [
            "",
            "Layout against the expert's quad mesh (means over the samples scored):",
            "",
            "| method | samples (failed) | edge flow (°) mean / median / p90 | recall / precision ≤ 2 edges | ≤ 4 edges "
            "| density median / p90 | quads / expert's | Hausdorff / diagonal |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for m, lay in scored.items():
            a = lay["mean"]
            flow, dens = a["edge_flow"], a["density"]
            rp = [f"{_fmt(x['recall'])} / {_fmt(x['precision'])}" for x in a["singularities"]]
            lines.append(
                f"| {m} | {lay['samples']} ({lay['failed']}) | {flow['mean_deg']:.1f} / {flow['median_deg']:.1f} / {flow['p90_deg']:.1f} | "
                f"{' | '.join(rp)} | {dens['median_abs_log2']:.2f} / {dens['p90_abs_log2']:.2f} | {a['quad_ratio']:.2f} | "
                f"{a['hausdorff_rel']:.4f} |"
            )
    if orientation:
        lines += [
            "",
            f"Axes not declared: each mesh turned by uniformly random rotations, {orientation['estimates']} estimates of its up axis:",
            "",
            "| up-axis error mean | median | p98 | max | within 10° |",
            "|---|---|---|---|---|",
            f"| {orientation['up_mean_deg']:.2f}° | {orientation['up_median_deg']:.2f}° | {orientation['up_p98_deg']:.2f}° | "
            f"{orientation['up_max_deg']:.2f}° | {100 * orientation['up_within_10_deg']:.1f} % |",
        ]
    return "\n".join(lines)


def _fmt(share: float | None) -> str:
    return "–" if share is None else f"{share:.2f}"


def plot_cdf(angles: dict[str, np.ndarray], path: Path) -> None:
    """Cumulative share of faces below each angle error, one curve per method (paper Fig. 10)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    grid = np.linspace(0, 45, 451)
    for name, a in angles.items():
        ax.plot(grid, 100.0 * np.searchsorted(np.sort(a), grid, side="right") / len(a), label=name)
    for mark in (4.35, 10.97):
        ax.axvline(mark, color="grey", lw=0.8, ls="--")
    ax.set_xlabel("angle error (degrees)")
    ax.set_ylabel("faces below (%)")
    ax.set_xlim(0, 45)
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
