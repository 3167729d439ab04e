"""Mirror symmetry bench: the detected plane, the mirrored quad mesh and its layout, per body and setting.

    OMP_NUM_THREADS=1 .venv/bin/python bench/symmetry.py [--split val] [--subjects 4] \\
        [--rows runs/symmetry/rows.jsonl] [--makehuman ../shared/makehuman]
    .venv/bin/python bench/symmetry.py --rows runs/symmetry/rows.jsonl --table-only

Bodies (MakeHuman, training/makehuman.py), for the first ``--subjects`` subjects of the split as the
dataset plans them (:func:`training.dataset.plan`, :func:`training.dataset.sample_shape`, the seed of
data/mh8k-<split>/manifest.json):

- **rest-sym**: the subject's shape with every left/right detail modifier (keys "l-..." / "r-...")
  removed, rest pose. MakeHuman's base mesh is mirror-symmetric about x = 0 (x left/right, y up, z
  forward; checked and printed below), and so is this body up to the targets' rounding.
- **rest-own**: the subject's own shape (its l-/r- details make it slightly asymmetric), rest pose.
- **units**, **bvh**: the first pose-unit blend and the first BVH frame among the subjects' poses, as
  the split draws them (:func:`training.dataset.sample_pose`); they should get "no symmetry".

Each body: Q = the body quads after one Catmull–Clark step (the expert quad mesh of a sample) and the
input T40 = :func:`bench.layout_table.t40_mesh` (Q after one more step, isotropically remeshed to
40000 triangles), cached under data/symmetry/<split>/ (rebuilt when the shape or pose changes).
The body's asymmetry is the largest distance between a vertex of the body's control mesh and the
mirror image of its mirror partner (partners from the exactly symmetric base mesh), relative to
the bounding-box diagonal.

Per body, ``core.pipeline.run`` with the learned field (y up, z forward) at the field's own sizes,
once with ``symmetry="none"`` and once with ``symmetry="auto"``: the report's plane (angle of its
normal to the x axis, offset), residual and enforcement, the quality report's mirrored-vertex and
matching-valence fractions and topology, the layout score against Q
(:func:`core.quality.layout_score.layout_score`) and wall seconds. For posed bodies, whether auto's
quad mesh is identical to none's. Field accuracy against the §3.1 field of Q on T40
(:func:`core.fields.gt.gt_field`), per face by :func:`core.fields.frame_field.matched_errors` (the
metric of ``quadfield evaluate``): the raw learned field (none's), ``mirror_averaged`` of it with the
plane :func:`core.mesh.mirror_plane.find_mirror_plane` detects, and auto's own field.

Rows go to ``--rows`` (JSON lines, rewritten by each run, one row per body and setting), then the
markdown tables are printed.
"""
from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import time
from pathlib import Path

import numpy as np

SETTINGS = ("none", "auto")
KINDS = ("rest-sym", "rest-own", "units", "bvh")
KIND_LABELS = {"rest-sym": "rest, symmetric shape", "rest-own": "rest, own shape", "units": "pose-unit blend", "bvh": "BVH frame"}
REST_KINDS = ("rest-sym", "rest-own")
MIRROR = np.array([-1.0, 1.0, 1.0])  # x -> -x: MakeHuman's sagittal mirror
MARK_DEG = 4.35  # the paper's first angle mark (core.fields.frame_field.PAPER_MARKS_DEG[0])
BUILD_VERSION = 1


# --- bodies --------------------------------------------------------------------------------

def split_seed(split: str) -> int:
    """The seed the split's dataset was built with (its manifest), else 0 (the default build's)."""
    path = Path(f"data/mh8k-{split}/manifest.json")
    return int(json.loads(path.read_text()).get("seed", 0)) if path.is_file() else 0


def _manifest_shapes(split: str) -> dict:
    path = Path(f"data/mh8k-{split}/manifest.json")
    return {k: v["shape"] for k, v in json.loads(path.read_text()).get("subjects", {}).items()} if path.is_file() else {}


def without_sided_details(shape: dict) -> dict:
    """``shape`` with its left/right-specific detail modifiers ("l-...", "r-...") removed."""
    return dict(shape, details={k: v for k, v in shape.get("details", {}).items() if not k.startswith(("l-", "r-"))})


def body_specs(model, split: str, subjects: int, seed: int) -> list[dict]:
    """The bench's bodies: per subject rest-sym and rest-own, then the first units and bvh poses."""
    from training.dataset import POSES_PER_SUBJECT, plan, sample_pose, sample_shape

    per = POSES_PER_SUBJECT[split]
    n = {"train": 0, "val": 0, "test": 0, split: subjects * per}
    specs = [s for s in plan(n["train"], n["val"], n["test"], seed) if s.split == split]
    known = _manifest_shapes(split)
    bodies, posed = [], {}
    for spec in specs:
        shape = sample_shape(model, spec)
        if spec.subject in known and known[spec.subject] != shape:
            raise SystemExit(f"{spec.subject}: the planned shape differs from data/mh8k-{split}/manifest.json (seed {seed})")
        if spec.pose_index == 0:
            sided = sorted(k for k in shape["details"] if k.startswith(("l-", "r-")))
            bodies.append({"name": f"{spec.subject}-rest-sym", "kind": "rest-sym", "subject": spec.subject,
                           "shape": without_sided_details(shape), "pose_source": "rest", "pose": {"source": "rest"},
                           "removed_details": sided})
            bodies.append({"name": f"{spec.subject}-rest-own", "kind": "rest-own", "subject": spec.subject,
                           "shape": shape, "pose_source": "rest", "pose": {"source": "rest"}})
        label, pose = sample_pose(model, spec)
        kind = "bvh" if pose["source"] == "bvh" else "units"
        if kind not in posed:
            posed[kind] = {"name": f"{spec.subject}-p{spec.pose_index:02d}", "kind": kind, "subject": spec.subject,
                           "shape": shape, "pose_source": label, "pose": pose}
    return bodies + [posed[k] for k in ("units", "bvh") if k in posed]


def mirror_partners(model) -> tuple[np.ndarray, float]:
    """Each body vertex's mirror partner in the base mesh, and the base mesh's largest mirror distance."""
    from scipy.spatial import cKDTree

    B = model.base_vertices[model.body_index]
    dist, partner = cKDTree(B).query(B * MIRROR)
    return partner, float(dist.max())


def asymmetry(V: np.ndarray, partner: np.ndarray) -> dict:
    """|mirror(V[i]) - V[partner[i]]| over the body's control vertices: max and mean, absolute and / diagonal."""
    d = np.linalg.norm(V * MIRROR - V[partner], axis=1)
    diag = float(np.linalg.norm(V.max(0) - V.min(0)))
    return {"max": float(d.max()), "mean": float(d.mean()), "max_rel": float(d.max()) / diag, "mean_rel": float(d.mean()) / diag, "diag": diag}


def _cache_key(body: dict) -> str:
    return json.dumps({"v": BUILD_VERSION, "shape": body["shape"], "pose": body["pose"]}, sort_keys=True)


def load_or_build(model, body: dict, cache: Path, partner: np.ndarray) -> tuple[dict, bool]:
    """The body's arrays (Q, T40, control mesh), from the cache when its shape and pose match."""
    from bench.layout_table import t40_mesh
    from core.mesh.subdivide import catmull_clark
    from training.dataset import write_npz

    path = cache / f"{body['name']}.npz"
    key = _cache_key(body)
    if path.is_file():
        with np.load(path, allow_pickle=False) as z:
            if str(z["key"]) == key:
                return {k: z[k] for k in z.files}, True
    t0 = time.perf_counter()
    V, BQ, _ = model.posed_body(body["shape"], body["pose"])
    QV, QF = catmull_clark(V, BQ, 1)
    t40 = t40_mesh((QV, QF))
    arrays = {
        "key": np.array(key), "name": np.array(body["name"]), "kind": np.array(body["kind"]),
        "pose_source": np.array(body["pose_source"]),
        "body_vertices": V, "body_quads": BQ.astype(np.int32),
        "quad_vertices": QV, "quad_faces": QF.astype(np.int32),
        "tri_vertices": t40.vertices, "tri_faces": t40.faces.astype(np.int32),
        "asymmetry": np.array(json.dumps(asymmetry(V, partner))),
        "build_seconds": np.array(time.perf_counter() - t0),
    }
    write_npz(path, arrays)
    return arrays, False


def input_asymmetry(TV: np.ndarray, TF: np.ndarray) -> dict:
    """Distance of the mirrored input vertices to the input surface (x -> -x), / diagonal."""
    import igl

    d2, _, _ = igl.point_mesh_squared_distance(np.ascontiguousarray(TV * MIRROR), np.ascontiguousarray(TV), np.ascontiguousarray(TF, np.int64))
    d = np.sqrt(np.asarray(d2))
    diag = float(np.linalg.norm(TV.max(0) - TV.min(0)))
    return {"max_rel": float(d.max()) / diag, "mean_rel": float(d.mean()) / diag}


# --- measuring -----------------------------------------------------------------------------

def plane_json(plane) -> dict | None:
    """A plane as {"normal", "offset"} from a MirrorPlane object or the report's dict."""
    if plane is None:
        return None
    if isinstance(plane, dict):
        return {"normal": [float(x) for x in plane["normal"]], "offset": float(plane["offset"])}
    return {"normal": [float(x) for x in np.asarray(plane.normal, float)], "offset": float(plane.offset)}


def angle_to_x_deg(plane: dict | None) -> float | None:
    """Angle (degrees) between the plane's normal line and the x axis; the true sagittal plane has 0."""
    if plane is None:
        return None
    n = np.asarray(plane["normal"], float)
    return float(np.degrees(np.arccos(np.clip(abs(n[0]) / max(np.linalg.norm(n), 1e-300), 0.0, 1.0))))


def field_errors(ff, gu: np.ndarray, gv: np.ndarray) -> dict:
    from core.fields.frame_field import matched_errors

    ang = matched_errors(ff.u, ff.v, gu, gv)["angle_deg"]
    return {"mean_deg": float(ang.mean()), "median_deg": float(np.median(ang)), "share_below_4_35": float((ang < MARK_DEG).mean())}


def _run(mesh, setting: str, expert) -> tuple[dict, object]:
    from core.mesh import MeshError
    from core.pipeline import FieldRequest, QuadRequest, run
    from core.quality.layout_score import layout_score

    t = time.perf_counter()
    try:
        out = run(mesh, FieldRequest(method="learned", up=[0.0, 1.0, 0.0], forward=[0.0, 0.0, 1.0]), QuadRequest(symmetry=setting))
    except MeshError as exc:
        return {"error": f"[{exc.code}] {exc.detail}", "seconds": time.perf_counter() - t}, None
    seconds = time.perf_counter() - t
    sym = dict(out.report.get("symmetry") or {})
    sym["plane"] = plane_json(sym.get("plane"))
    qsym = dict((out.quality or {}).get("symmetry") or {})
    if "plane" in qsym:
        qsym["plane"] = plane_json(qsym["plane"])
    topo = (out.quality or {}).get("topology", {})
    res = {"seconds": seconds, "report_symmetry": sym, "quality_symmetry": qsym, "topology": topo,
           "quads": int(len(out.quads)), "vertices": int(len(out.vertices)), "timings": out.timings,
           "layout": layout_score(out.vertices, out.quads, *expert).to_json()}
    return res, out


def measure_body(arrays: dict, body: dict) -> list[dict]:
    """Both settings' rows of one body (the field errors on the none row and the auto row)."""
    from core.fields.gt import gt_field
    from core.fields.mirror import mirror_averaged
    from core.mesh import TriMesh
    from core.mesh.mirror_plane import find_mirror_plane

    mesh = TriMesh(np.asarray(arrays["tri_vertices"], np.float64), np.asarray(arrays["tri_faces"], np.int64))
    expert = np.asarray(arrays["quad_vertices"], np.float64), np.asarray(arrays["quad_faces"], np.int64)
    base = {"body": body["name"], "kind": body["kind"], "subject": body["subject"], "pose_source": body["pose_source"],
            "tri_faces": mesh.num_faces, "expert_quads": int(len(expert[1])),
            "asymmetry": json.loads(str(arrays["asymmetry"])), "input_asymmetry": input_asymmetry(mesh.vertices, mesh.faces)}
    if "removed_details" in body:
        base["removed_details"] = body["removed_details"]
    gt = gt_field(mesh.vertices, mesh.faces, *expert)
    rows, outs = [], {}
    for setting in SETTINGS:
        res, out = _run(mesh, setting, expert)
        outs[setting] = out
        rows.append(dict(base, symmetry=setting, **res))
    none, auto = outs["none"], outs["auto"]
    t = time.perf_counter()
    fit = find_mirror_plane(mesh, axis="auto")
    detect_seconds = time.perf_counter() - t
    fields: dict = {"detected": {"plane": plane_json(fit.plane), "residual": float(fit.residual), "seconds": detect_seconds}}
    if none is not None:
        fields["raw"] = field_errors(none.field, gt.u, gt.v)
        if fit.plane is not None:
            t = time.perf_counter()
            avg = mirror_averaged(mesh, none.field, fit.plane)
            fields["mirror_averaged"] = dict(field_errors(avg, gt.u, gt.v), seconds=time.perf_counter() - t)
    if auto is not None:
        fields["auto_field"] = field_errors(auto.field, gt.u, gt.v)
    if none is not None and auto is not None:
        same = len(none.vertices) == len(auto.vertices) and len(none.quads) == len(auto.quads)
        rows[1]["equals_none"] = bool(same and np.array_equal(none.vertices, auto.vertices) and np.array_equal(none.quads, auto.quads))
    for r in rows:
        r["fields"] = fields
    return rows


# --- table ---------------------------------------------------------------------------------

def _f(x, nd: int) -> str:
    return "–" if x is None or not np.isfinite(x) else f"{x:.{nd}f}"


def _g(x) -> str:
    return "–" if x is None or not np.isfinite(x) else f"{x:.3g}"


def _mean(vals: list) -> float | None:
    vals = [v for v in vals if v is not None and np.isfinite(v)]
    return float(np.mean(vals)) if vals else None


def _count(vals: list[bool]) -> str:
    return f"{sum(bool(v) for v in vals)}/{len(vals)}"


def _cols(r: dict) -> dict:
    sym, qsym, lay = r.get("report_symmetry", {}), r.get("quality_symmetry", {}), r.get("layout", {})
    sing = lay.get("singularities") or [{}]
    topo = r.get("topology", {})
    plane = sym.get("plane")
    sign = 1.0 if plane is None or plane["normal"][0] >= 0 else -1.0  # the offset along +x
    return {
        "angle": angle_to_x_deg(plane), "offset": None if plane is None else sign * plane["offset"],
        "residual": sym.get("residual"), "enforced": bool(sym.get("enforced")),
        "mirrored": qsym.get("mirrored_vertex_fraction"), "valence": qsym.get("matching_valence_fraction"),
        "quads": r.get("quads"), "closed": bool(topo.get("closed") and topo.get("manifold_edges")),
        "flow_mean": lay.get("edge_flow", {}).get("mean_deg"), "flow_median": lay.get("edge_flow", {}).get("median_deg"),
        "recall": sing[0].get("recall"), "precision": sing[0].get("precision"), "seconds": r.get("seconds"),
    }


HEADER = ("| plane ∠x (°) | offset (dm) | residual | enforced | mirrored vertices | matching valence | quads "
          "| closed manifold | edge flow mean / median (°) | recall / precision ≤ 2 edges | s |")
SEP = "|---|---|---|---|---|---|---|---|---|---|---|"


def _cells(c: dict, enforced: str, closed: str) -> str:
    return (f"{_f(c['angle'], 2)} | {_f(c['offset'], 4)} | {_g(c['residual'])} | {enforced} | {_f(c['mirrored'], 4)} | "
            f"{_f(c['valence'], 4)} | {_f(c['quads'], 0)} | {closed} | {_f(c['flow_mean'], 2)} / {_f(c['flow_median'], 2)} | "
            f"{_f(c['recall'], 3)} / {_f(c['precision'], 3)} | {_f(c['seconds'], 0)} |")


def markdown(rows: list[dict]) -> str:
    ok = [r for r in rows if "error" not in r]
    groups = [("rest, all", REST_KINDS), *((KIND_LABELS[k], (k,)) for k in REST_KINDS)]
    lines = ["Means over the rest bodies (failed runs left out):", "",
             "| bodies | symmetry | n " + HEADER, "|---|---|---" + SEP]
    for gname, kinds in groups:
        for setting in SETTINGS:
            sel = [_cols(r) for r in ok if r["kind"] in kinds and r["symmetry"] == setting]
            if not sel:
                continue
            mean = {k: _mean([c[k] for c in sel]) for k in sel[0] if k not in ("enforced", "closed")}
            cells = _cells(mean, _count([c["enforced"] for c in sel]), _count([c["closed"] for c in sel]))
            lines.append(f"| {gname} | {setting} | {len(sel)} | {cells}")
    lines += ["", "Per body (asymmetry: largest mirror-partner distance of the body's control mesh / bounding-box diagonal; "
              "= none: auto's quad mesh identical to none's):", "",
              "| body | kind | asymmetry | symmetry " + HEADER + " = none |", "|---|---|---|---" + SEP + "---|"]
    for r in rows:
        head = f"| {r['body']} | {KIND_LABELS[r['kind']]} | {r['asymmetry']['max_rel']:.1e} | {r['symmetry']} | "
        if "error" in r:
            lines.append(head + f"failed: {r['error']} |" + " |" * 11)
            continue
        c = _cols(r)
        eq = {True: "yes", False: "no"}.get(r.get("equals_none"), "") if r["symmetry"] == "auto" else ""
        lines.append(head + _cells(c, "yes" if c["enforced"] else "no", "yes" if c["closed"] else "no") + f" {eq} |")
    lines += ["", f"Field accuracy on T40 against the gt field (per-face angle error, core.fields.frame_field.matched_errors): "
              f"mean (°) / share under {MARK_DEG}°; mirror-averaged = core.fields.mirror.mirror_averaged(raw, detected plane):", "",
              "| body | kind | detected plane ∠x (°) | residual | raw learned | mirror-averaged | auto's field |", "|---|---|---|---|---|---|---|"]
    seen = set()
    fcols: dict[str, list] = {k: [] for k in REST_KINDS}
    for r in rows:
        if r["body"] in seen:
            continue
        seen.add(r["body"])
        f = r["fields"]
        cell = lambda e: "–" if e is None else f"{e['mean_deg']:.2f} / {e['share_below_4_35']:.3f}"
        lines.append(f"| {r['body']} | {KIND_LABELS[r['kind']]} | {_f(angle_to_x_deg(f['detected']['plane']), 2)} | {_g(f['detected']['residual'])} | "
                     f"{cell(f.get('raw'))} | {cell(f.get('mirror_averaged'))} | {cell(f.get('auto_field'))} |")
        if r["kind"] in fcols:
            fcols[r["kind"]].append(f)
    for kinds, label in ((REST_KINDS, "mean, rest, all"), *(((k,), f"mean, {KIND_LABELS[k]}") for k in REST_KINDS)):
        fs = [f for k in kinds for f in fcols[k]]
        if not fs:
            continue
        cells = []
        for key in ("raw", "mirror_averaged", "auto_field"):
            es = [f[key] for f in fs if key in f]
            cells.append("–" if not es else f"{np.mean([e['mean_deg'] for e in es]):.2f} / {np.mean([e['share_below_4_35'] for e in es]):.3f}")
        angle = _mean([angle_to_x_deg(f["detected"]["plane"]) for f in fs])
        residual = _mean([f["detected"]["residual"] for f in fs])
        lines.append(f"| {label} | n = {len(fs)} | {_f(angle, 2)} | {_g(residual)} | {' | '.join(cells)} |")
    return "\n".join(lines + ["", "Checks (rest bodies: auto enforced, plane within 1° of x, fractions ≥ 0.99; posed bodies: "
                              "auto not enforced and identical to none):", "", *checks(rows)])


def checks(rows: list[dict]) -> list[str]:
    """One line per expectation that a row misses, or one line saying that all hold."""
    out = []
    for r in rows:
        if r["symmetry"] != "auto":
            continue
        if "error" in r:
            out.append(f"- {r['body']}: auto failed: {r['error']}")
            continue
        c = _cols(r)
        if r["kind"] in REST_KINDS:
            if not c["enforced"]:  # expected of the symmetric shape; the own shape's l-/r- details may exceed the tolerance
                what = "did not enforce" if r["kind"] == "rest-sym" else "(note: own shape, l-/r- details) did not enforce"
                out.append(f"- {r['body']}: auto {what} symmetry (reason: {r['report_symmetry'].get('reason')})")
            else:
                if c["angle"] is None or c["angle"] > 1.0:
                    out.append(f"- {r['body']}: plane at {_f(c['angle'], 2)}° from x")
                for key in ("mirrored", "valence"):
                    if c[key] is None or c[key] < 0.99:
                        out.append(f"- {r['body']}: {key} fraction {_f(c[key], 4)}")
        else:
            if c["enforced"]:
                out.append(f"- {r['body']}: symmetry enforced on a posed body (plane ∠x {_f(c['angle'], 2)}°, residual {_g(c['residual'])})")
            if not r.get("equals_none"):
                out.append(f"- {r['body']}: auto's quad mesh differs from none's")
        if not c["closed"]:
            out.append(f"- {r['body']}: auto's quad mesh is not closed and manifold")
    return out or ["- all hold"]


def main(argv: list[str] | None = None) -> int:
    from training.expert_body import MAKEHUMAN

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--split", default="val", choices=("val", "test"))
    ap.add_argument("--subjects", type=int, default=4, help="the split's first N subjects")
    ap.add_argument("--rows", default="runs/symmetry/rows.jsonl", help="JSON lines, rewritten by each run")
    ap.add_argument("--makehuman", default=str(MAKEHUMAN), help="MakeHuman data folder (default ../shared/makehuman)")
    ap.add_argument("--cache", default=None, help="body cache folder (default data/symmetry/<split>)")
    ap.add_argument("--build-only", action="store_true", help="only build (or load) and check the bodies")
    ap.add_argument("--table-only", action="store_true", help="only print the tables of the rows file")
    args = ap.parse_args(argv)
    print("command: " + " ".join(shlex.quote(a) for a in [sys.executable.replace(os.getcwd() + "/", ""), *sys.argv]))
    rows_path = Path(args.rows)
    if not args.table_only:
        import torch

        torch.set_num_threads(1)
        from training.makehuman import load_model

        model = load_model(args.makehuman)
        partner, base_dist = mirror_partners(model)
        B = model.base_vertices[model.body_index]
        print(f"MakeHuman base mesh: {len(B)} body vertices, mirrored x -> -x each lands on a vertex "
              f"(largest distance {base_dist:.3g} dm, x from {B[:, 0].min():.4f} to {B[:, 0].max():.4f} dm, "
              f"{int((partner == np.arange(len(B))).sum())} on the plane x = 0)")
        seed = split_seed(args.split)
        bodies = body_specs(model, args.split, args.subjects, seed)
        cache = Path(args.cache or f"data/symmetry/{args.split}")
        print(f"{len(bodies)} bodies of the {args.split} split (seed {seed}), cached in {cache}", flush=True)
        built = []
        for body in bodies:
            arrays, cached = load_or_build(model, body, cache, partner)
            a = json.loads(str(arrays["asymmetry"]))
            how = "cached" if cached else f"built in {float(arrays['build_seconds']):.0f} s"
            ia = input_asymmetry(np.asarray(arrays["tri_vertices"], float), np.asarray(arrays["tri_faces"], np.int64))
            print(f"  {body['name']} ({body['kind']}, {body['pose_source']}): Q {len(arrays['quad_faces'])} quads, "
                  f"T40 {len(arrays['tri_faces'])} triangles, asymmetry max {a['max']:.3g} dm ({a['max_rel']:.1e} of the diagonal), "
                  f"mean {a['mean']:.3g} dm; mirrored T40 to its surface max {ia['max_rel']:.1e}, mean {ia['mean_rel']:.1e} "
                  f"({how})", flush=True)
            built.append((body, arrays))
        if args.build_only:
            return 0
        rows_path.parent.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        with rows_path.open("w") as fh:
            for k, (body, arrays) in enumerate(built, 1):
                rows = measure_body(arrays, body)
                for r in rows:
                    fh.write(json.dumps(r) + "\n")
                fh.flush()
                secs = " ".join(f"{r['symmetry']} {r['seconds']:.0f}s" for r in rows)
                print(f"[{k}/{len(built)}] {body['name']} {secs} (elapsed {time.perf_counter() - t0:.0f}s)", flush=True)
    from bench.layout_table import read_rows

    rows = read_rows(rows_path)
    print(f"\n{len({r['body'] for r in rows})} bodies in {rows_path}\n")
    print(markdown(rows))
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    raise SystemExit(main())
