"""Layout table: three fields per test body, scored against the body's expert quad mesh Q.

    OMP_NUM_THREADS=1 .venv/bin/python bench/layout_table.py --data data/mh8k-test --split test \\
        --rows runs/layout-table/rows.jsonl [--every 2 --offset 0] [--workers 2] \\
        [--eval-json runs/eval-v6-test/metrics.json]
    .venv/bin/python bench/layout_table.py --rows runs/layout-table/rows.jsonl --table-only

For every sample of the split (or every ``--every``-th from ``--offset``), at two resolutions:

- **8k**: the sample's own triangle mesh (8000 faces). All three fields are quadrangulated with the
  rule of ``quadfield evaluate`` (:func:`training.evaluate.layout_faces`: the expert's quad count,
  capped at one quad per two triangles, i.e. 4000 quads), so the 8k learned / curvature rows are
  the layout columns of ``quadfield evaluate``; ``--eval-json`` takes them from its metrics.json
  instead of recomputing them (the gt-field row is always computed here).
- **40k**: T40 = one Catmull–Clark step of Q, isotropically remeshed to 40000 triangles (the recipe
  of training/expert_body.py), then ``core.pipeline.run`` with the given field: learned at the
  field's own sizes, curvature asked for the expert's quad count, gt-field (§3.1 field of Q on T40)
  at its own sizes (Q's edge lengths).

Each quad mesh is scored with :func:`core.quality.layout_score.layout_score` against Q. Rows are
appended to ``--rows`` (JSON lines, one per sample; a rerun skips the samples already there), then
the markdown table is printed: mean rows per resolution and method (all bodies, pose-unit blends,
dance1.bvh bodies), then one row per body and method.
"""
from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import time
from multiprocessing import get_context
from pathlib import Path

import numpy as np

RESOLUTIONS = ("8k", "40k")
METHODS = ("learned", "learned-own-cones", "learned-expert-cones", "curvature", "gt-field")
T40_FACES = 40000


def load_sample(path: Path):
    from core.mesh import TriMesh

    with np.load(path, allow_pickle=False) as z:
        mesh = TriMesh(np.asarray(z["tri_vertices"], np.float64), np.asarray(z["tri_faces"], np.int64))
        expert = np.asarray(z["quad_vertices"], np.float64), np.asarray(z["quad_faces"], np.int64)
        pose = str(z["pose_source"]) if "pose_source" in z.files else ""
    return mesh, expert, pose


def t40_mesh(expert: tuple[np.ndarray, np.ndarray], faces: int = T40_FACES):
    """An isotropic remesh (about ``faces`` triangles) of Q after one Catmull–Clark step."""
    from core.mesh import TriMesh
    from core.mesh.quadmesh import triangulate_quads
    from core.mesh.remesh import isotropic_remesh
    from core.mesh.subdivide import catmull_clark

    V2, Q2 = catmull_clark(*expert, steps=1)
    return TriMesh(*isotropic_remesh(V2, triangulate_quads(Q2), faces))


def _field(mesh, method: str, expert):
    from core.fields.gt import gt_field
    from core.pipeline import FieldRequest, compute_field

    if method == "gt-field":
        return gt_field(mesh.vertices, mesh.faces, *expert)
    if method == "learned-expert-cones":
        return _with_expert_cones(mesh, expert)
    own = method == "learned-own-cones"  # the network's field without the cone head's cones
    request = FieldRequest(method="learned" if own else method, up=[0.0, 1.0, 0.0], forward=[0.0, 0.0, 1.0], cones=not own)
    return compute_field(mesh, request)  # upright bodies


def _with_expert_cones(mesh, expert):
    """The learned field with its cones moved to the expert's irregular vertices (each at the nearest mesh
    vertex), as the cone head's are moved: what a perfect cone head would give."""
    from core.learned.cone_head import Cones, load_cone_head
    from core.learned.infer import learned_field, place_cones
    from training.cone_head import expert_cones

    ff = learned_field(mesh, up=[0.0, 1.0, 0.0], forward=[0.0, 0.0, 1.0], cones=False)
    cones = expert_cones(*expert, center=np.zeros(3), scale=1.0)  # in mesh units
    moved, _ = place_cones(mesh, ff, Cones(cones.positions, cones.index4), load_cone_head())
    return moved


def _score(mesh, ff, expert, target_faces: int | None) -> dict:
    """Quadrangulate ``mesh`` along ``ff`` (``core.pipeline.run``) and score it against Q."""
    from core.mesh import MeshError
    from core.pipeline import FieldRequest, QuadRequest, run
    from core.quality.layout_score import layout_score

    t = time.perf_counter()
    try:
        out = run(mesh, FieldRequest(), QuadRequest(target_faces=target_faces, quality=False), given_field=ff)
    except MeshError as exc:
        return {"error": f"[{exc.code}] {exc.detail}", "quad_seconds": time.perf_counter() - t}
    tq = time.perf_counter() - t
    t = time.perf_counter()
    score = layout_score(out.vertices, out.quads, *expert).to_json()
    score.update(target_faces=target_faces, quad_seconds=tq, score_seconds=time.perf_counter() - t)
    return score


def score_sample(job: tuple[str, dict | None, tuple[str, ...], tuple[str, ...]]) -> dict:
    """All rows of one sample: {resolution: {method: layout score JSON}}, plus timings."""
    path, from_eval, methods, resolutions = Path(job[0]), job[1], job[2], job[3]
    import torch

    torch.set_num_threads(1)
    from training.evaluate import layout_faces

    mesh, expert, pose = load_sample(path)
    row = {"sample": path.name, "pose_source": pose, "faces": {"8k": mesh.num_faces}, "seconds": {}}
    t0 = time.perf_counter()
    res: dict = {"8k": {}, "40k": {}}
    for method in methods if "8k" in resolutions else ():
        if from_eval and method in from_eval:
            res["8k"][method] = dict(from_eval[method], source="quadfield evaluate metrics.json")
            continue
        t = time.perf_counter()
        ff = _field(mesh, method, expert)
        res["8k"][method] = dict(_score(mesh, ff, expert, layout_faces(mesh, len(expert[1]))), field_seconds=time.perf_counter() - t)
    row["seconds"]["8k"] = time.perf_counter() - t0
    if "40k" not in resolutions:
        row["layout"] = res
        return row
    t0 = time.perf_counter()
    t40 = t40_mesh(expert)
    row["faces"]["40k"] = t40.num_faces
    row["seconds"]["remesh40k"] = time.perf_counter() - t0
    for method in methods:
        t = time.perf_counter()
        ff = _field(t40, method, expert)
        tf = time.perf_counter() - t
        target = len(expert[1]) if method == "curvature" else None  # learned, gt-field: the field's own sizes
        res["40k"][method] = dict(_score(t40, ff, expert, target), field_seconds=tf)
    row["seconds"]["40k"] = time.perf_counter() - t0
    row["layout"] = res
    return row


# --- table -----------------------------------------------------------------------------------

def _cols(s: dict) -> list[float | None]:
    sing = s["singularities"]
    return [s["edge_flow"]["mean_deg"], s["edge_flow"]["median_deg"], s["edge_flow"]["p90_deg"],
            sing[0]["recall"], sing[0]["precision"], sing[1]["recall"], sing[1]["precision"],
            s["density"]["median_abs_log2"], s["quad_ratio"], s["hausdorff_rel"], float(s["quads"])]


def _f(x: float | None, nd: int) -> str:
    return "–" if x is None or not np.isfinite(x) else f"{x:.{nd}f}"


def _cells(c: list) -> str:
    flow = f"{_f(c[0], 1)} / {_f(c[1], 1)} / {_f(c[2], 1)}"
    return (f"{_f(c[10], 0)} | {flow} | {_f(c[3], 2)} / {_f(c[4], 2)} | {_f(c[5], 2)} / {_f(c[6], 2)} | "
            f"{_f(c[7], 2)} | {_f(c[8], 2)} | {_f(c[9], 4)}")


HEADER = ("| quads | edge flow (°) mean / median / p90 | recall / precision ≤ 2 edges | ≤ 4 edges "
          "| density median | quads / expert's | Hausdorff / diag |")
SEP = "|---|---|---|---|---|---|---|"


def _is_dance(row: dict) -> bool:
    return "dance1" in row["pose_source"]


def _mean(cols: list[list]) -> list:
    out = []
    for k in range(len(cols[0])):
        vals = [c[k] for c in cols if c[k] is not None]
        out.append(float(np.mean(vals)) if vals else None)
    return out


def markdown(rows: list[dict]) -> str:
    groups = [("all", lambda r: True), ("pose-unit blends", lambda r: not _is_dance(r)), ("dance1.bvh", _is_dance)]
    lines = ["Mean rows (unweighted means over the bodies scored; failed quadrangulations left out and counted):", "",
             "| resolution | method | bodies | scored (failed) " + HEADER, "|---|---|---|---" + SEP]
    for res in RESOLUTIONS:
        for gname, keep in groups:
            sel = [r for r in rows if keep(r)]
            if not sel:
                continue
            for m in METHODS:
                scored = [r["layout"][res][m] for r in sel if m in r["layout"].get(res, {})]
                if not scored:
                    continue
                ok = [s for s in scored if "error" not in s]
                failed = len(scored) - len(ok)
                cells = _cells(_mean([_cols(s) for s in ok])) if ok else " | ".join(["–"] * 7)
                lines.append(f"| {res} | {m} | {gname} | {len(ok)} ({failed}) | {cells} |")
    lines += ["", "Per body:", "", "| body | pose | resolution | method " + HEADER, "|---|---|---|---" + SEP]
    for r in rows:
        pose = "dance1.bvh" if _is_dance(r) else r["pose_source"]
        for res in RESOLUTIONS:
            for m in METHODS:
                if m not in r["layout"].get(res, {}):
                    continue
                s = r["layout"][res][m]
                cells = _cells(_cols(s)) if "error" not in s else f"failed: {s['error']} |" + " |" * 6
                lines.append(f"| {r['sample'].removesuffix('.npz')} | {pose} | {res} ({r['faces'][res]} tris) | {m} | {cells} |")
    return "\n".join(lines)


def read_rows(path: Path) -> list[dict]:
    """The JSON-lines rows of a bench run (none when the file is not there)."""
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default="data/mh8k-test")
    ap.add_argument("--split", default="test")
    ap.add_argument("--rows", default="runs/layout-table/rows.jsonl", help="JSON lines, appended to, resumable")
    ap.add_argument("--every", type=int, default=1, help="take every N-th sample of the split")
    ap.add_argument("--offset", type=int, default=0, help="starting at this index")
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--eval-json", default=None, help="metrics.json of quadfield evaluate: its 8k learned/curvature layouts")
    ap.add_argument("--table-only", action="store_true", help="only print the table of the rows file")
    ap.add_argument("--methods", nargs="+", choices=METHODS, default=[m for m in METHODS if m != "learned-expert-cones"])
    ap.add_argument("--resolutions", nargs="+", choices=RESOLUTIONS, default=list(RESOLUTIONS))
    args = ap.parse_args(argv)
    print("command: " + " ".join(shlex.quote(a) for a in [sys.executable.replace(os.getcwd() + "/", ""), *sys.argv]))
    rows_path = Path(args.rows)
    if not args.table_only:
        from training.samples import split_files

        files = split_files(args.data, args.split)[args.offset::args.every][: args.limit]
        from_eval: dict[str, dict] = {}
        if args.eval_json:
            ev = json.loads(Path(args.eval_json).read_text())
            for r in ev["per_sample"]:
                from_eval[r["sample"]] = {m: r[m]["layout"] for m in ("learned", "curvature") if "layout" in r.get(m, {})}
        done = {r["sample"] for r in read_rows(rows_path)}
        todo = [(str(p), from_eval.get(p.name), tuple(args.methods), tuple(args.resolutions)) for p in files if p.name not in done]
        print(f"{len(files)} samples selected, {len(files) - len(todo)} already in {rows_path}, {len(todo)} to score", flush=True)
        rows_path.parent.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        with rows_path.open("a") as fh:
            if args.workers > 1:
                pool = get_context("spawn").Pool(args.workers)
                results = pool.imap_unordered(score_sample, todo)
            else:
                pool, results = None, map(score_sample, todo)
            for k, row in enumerate(results, 1):
                fh.write(json.dumps(row) + "\n")
                fh.flush()
                stages = " ".join(f"{name} {sec:.0f}s" for name, sec in row["seconds"].items())
                print(f"[{k}/{len(todo)}] {row['sample']} {row['pose_source']} {stages} "
                      f"(elapsed {time.perf_counter() - t0:.0f}s)", flush=True)
            if pool is not None:
                pool.close()
                pool.join()
    order = {p.name: i for i, p in enumerate(_all_files(args.data, args.split))}
    rows = sorted(read_rows(rows_path), key=lambda r: order.get(r["sample"], 1 << 30))
    print(f"\n{len(rows)} bodies in {rows_path}: {', '.join(r['sample'].removesuffix('.npz') for r in rows)}\n")
    print(markdown(rows))
    return 0


def _all_files(data: str, split: str) -> list[Path]:
    try:
        from training.samples import split_files

        return split_files(data, split)
    except (FileNotFoundError, ValueError):
        return []


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    raise SystemExit(main())
