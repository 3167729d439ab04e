"""Training samples from MakeHuman bodies: remeshed triangle meshes with ground-truth frame fields.

One sample (paper §4): a shaped and posed body, Q = one Catmull–Clark step of it, Q' = two
steps; Q' is triangulated, decimated (pyfqmr quadrics) to a few times F, isotropically remeshed
(gpytoolbox Botsch–Kobbelt) and decimated to exactly F faces -> T''. Remeshing moves every
vertex, so no edge of Q or Q' survives (checked per sample). The GT field of T'' comes from Q
(core.fields.gt). Units stay MakeHuman's decimetres.

Splits are by subject (one set of shape sliders): val and test subjects come from held-out
age × weight rectangles no training subject touches, and val/test poses come from sources
training never uses (other BVH files, pose-unit blends that include held-out units).
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from core.fields.gt import gt_field
from core.mesh import MeshError, edge_topology
from core.mesh.quadmesh import quad_edges, triangulate_quads
from core.mesh.remesh import decimate, edge_length_for_faces
from core.mesh.subdivide import catmull_clark
from training.makehuman import ETHNICS, MakeHuman, load_model
from training.random_pose import random_limb_pose

VERSION = 2  # 2: a BVH frame is used at most once per subject
SPLITS = ("train", "val", "test")
POSES_PER_SUBJECT = {"train": 6, "val": 4, "test": 4}
AGE_RANGE = (0.25, 1.0)  # child (0.1875) to old (1.0); babies left out
HELD_OUT = {  # split -> {slider: (lo, hi)}: the subject's sliders all lie inside
    "val": {"age": (0.30, 0.42), "weight": (0.0, 0.35)},
    "test": {"age": (0.62, 0.80), "weight": (0.65, 1.0)},
}
BVH_SOURCES = {  # split -> [(probability, BVH file)]; the rest of the samples are pose-unit blends
    "train": [(0.25, "animations/walks/walk1.bvh"), (0.05, "poses/tpose.bvh")],
    "val": [(0.3, "poses/benchmark.bvh")],
    "test": [(0.3, "animations/walks/dance1.bvh")],
}
BODY_UNITS_PER_BLEND = (2, 4)  # units that move arms, legs, spine or head ...
OTHER_UNITS_PER_BLEND = 2  # ... plus up to this many hand, foot or face units
UNIT_AMPLITUDE = (0.3, 0.8)  # each unit's rotation is scaled by a weight in this range ...
MAX_UNIT_ANGLE_DEG = 45.0  # ... and further so that no bone of the unit turns by more than this
#: ``--wide-poses``: body units may also run backwards (negative weight) and turn bones up to this
WIDE_MAX_UNIT_ANGLE_DEG = 90.0
#: a dataset's pose range: the standard blends and BVH frames, the wider blends, or random limb
#: poses (``--random-poses``, :func:`training.random_pose.random_limb_pose`) for every sample
POSE_KINDS = ("standard", "wide", "random")
#: ... for these units only (shoulders, hips, spine, neck): reversed elbows or knees would hyperextend
REVERSIBLE_UNITS = ("UpperArm", "UpperLeg", "Torso", "Head")
DETAILS_PER_SUBJECT = 6
DETAIL_AMPLITUDE = 0.5
DECORRELATION_TOL = 1e-6
MANIFEST_EVERY = 20  # samples between manifest updates during a build

SPLIT_RULE = (
    "Splits are by subject (one set of shape sliders), never by sample. Val subjects have "
    f"age in {HELD_OUT['val']['age']} and weight in {HELD_OUT['val']['weight']}, test subjects age in "
    f"{HELD_OUT['test']['age']} and weight in {HELD_OUT['test']['weight']}; training subjects are drawn "
    "(by rejection) outside both rectangles. Poses: training uses walk1.bvh frames, tpose.bvh and "
    "blends of the training pose units; val uses benchmark.bvh and blends that include at least "
    "one held-out pose unit (every third unit in file order); test uses dance1.bvh and such blends."
)


# ---------------------------------------------------------------- planning

@dataclass(frozen=True)
class SampleSpec:
    split: str
    subject: str
    pose_index: int
    seed: int
    poses: str = "standard"  # one of POSE_KINDS

    @property
    def relpath(self) -> str:
        return f"{self.split}/{self.subject}-p{self.pose_index:02d}.npz"

    def rng(self, *salt: int) -> np.random.Generator:
        return np.random.default_rng([self.seed, SPLITS.index(self.split), int(self.subject.rsplit("s", 1)[1]), *salt])


def plan(n_train: int, n_val: int, n_test: int, seed: int, poses: str = "standard") -> list[SampleSpec]:
    """Every sample of the dataset, in a fixed order: subjects get POSES_PER_SUBJECT poses."""
    specs = []
    for split, n in zip(SPLITS, (n_train, n_val, n_test)):
        per = POSES_PER_SUBJECT[split]
        for k in range(n):
            specs.append(SampleSpec(split, f"{split}-s{k // per:04d}", k % per, seed, poses))
    return specs


def in_region(shape: dict, region: dict) -> bool:
    return all(lo <= shape[k] <= hi for k, (lo, hi) in region.items())


def sample_shape(model: MakeHuman, spec: SampleSpec) -> dict:
    """The subject's shape sliders (the same for every pose of the subject)."""
    rng = spec.rng(0)
    while True:
        shape = {
            "gender": float(rng.uniform()),
            "age": float(rng.uniform(*AGE_RANGE)),
            "muscle": float(rng.uniform()),
            "weight": float(rng.uniform()),
            "height": float(rng.uniform()),
            "proportions": float(rng.uniform()),
            "breast_size": float(rng.uniform()),
            "breast_firmness": float(rng.uniform()),
        }
        if spec.split in HELD_OUT:
            for k, (lo, hi) in HELD_OUT[spec.split].items():
                shape[k] = float(rng.uniform(lo, hi))
            break
        if not any(in_region(shape, r) for r in HELD_OUT.values()):
            break
    shape["ethnic"] = dict(zip(ETHNICS, (float(x) for x in rng.dirichlet(np.ones(len(ETHNICS))))))
    picks = rng.choice(len(model.details), size=DETAILS_PER_SUBJECT, replace=False)
    shape["details"] = {}
    for i in sorted(picks):
        d = model.details[i]
        lo = -DETAIL_AMPLITUDE if d.low is not None else 0.0
        shape["details"][d.name] = float(rng.uniform(lo, DETAIL_AMPLITUDE))
    return shape


def held_out_units(model: MakeHuman) -> list[str]:
    return [u for i, u in enumerate(model.pose_units) if i % 3 == 2]


def _bvh_draw(model: MakeHuman, spec: SampleSpec, rng: np.random.Generator) -> tuple[str, int] | None:
    """The (BVH file, frame) this sample's random draw picks, or None for a pose-unit blend."""
    r = rng.uniform()
    for p, rel in BVH_SOURCES[spec.split]:
        if r < p:
            return rel, int(rng.integers(len(model.bvh(rel).rotations)))
        r -= p
    return None


def _earlier_bvh_frames(model: MakeHuman, spec: SampleSpec) -> set[tuple[str, int]]:
    """The BVH frames that the subject's earlier poses already use."""
    used: set[tuple[str, int]] = set()
    for k in range(spec.pose_index):
        earlier = SampleSpec(spec.split, spec.subject, k, spec.seed, spec.poses)
        draw = _bvh_draw(model, earlier, earlier.rng(k, 1))
        if draw is not None:
            used.add(draw)
    return used


def sample_pose(model: MakeHuman, spec: SampleSpec) -> tuple[str, dict]:
    """(pose source label, pose parameters) for one sample.

    A BVH frame is used at most once per subject: a draw that repeats an earlier pose's
    frame (single-frame files like dance1.bvh, or a walk frame drawn twice) becomes a
    pose-unit blend, so no two samples of a subject are identical. A ``random`` dataset gives
    every sample a random limb pose instead.
    """
    rng = spec.rng(spec.pose_index, 1)
    if spec.poses == "random":
        return "bones:random", random_limb_pose(rng)
    draw = _bvh_draw(model, spec, rng)
    if draw is not None and draw not in _earlier_bvh_frames(model, spec):
        rel, frame = draw
        return f"bvh:{rel}", {"source": "bvh", "file": rel, "frame": frame}
    held = held_out_units(model)
    pool = [u for u in model.pose_units if u not in held] if spec.split == "train" else list(model.pose_units)
    body = [u for u in pool if model.unit_moves_body(u)]
    others = [u for u in pool if not model.unit_moves_body(u)]
    n_body = int(rng.integers(BODY_UNITS_PER_BLEND[0], BODY_UNITS_PER_BLEND[1] + 1))
    n_other = int(rng.integers(0, OTHER_UNITS_PER_BLEND + 1))
    units = list(rng.choice(body, size=n_body, replace=False)) + list(rng.choice(others, size=n_other, replace=False))
    if spec.split == "train":
        label = "units:train"
    else:
        units[int(rng.integers(len(units)))] = str(rng.choice(held))
        label = "units:heldout"
    blend = {}
    wide = spec.poses == "wide"
    max_angle = WIDE_MAX_UNIT_ANGLE_DEG if wide else MAX_UNIT_ANGLE_DEG
    for u in units:
        key = str(u) + ("@mirror" if rng.uniform() < 0.5 else "")
        cap = max_angle / max(model.unit_max_angle_deg(str(u)), 1e-9)
        weight = float(rng.uniform(*UNIT_AMPLITUDE)) * min(1.0, cap)
        if wide and str(u).startswith(REVERSIBLE_UNITS) and rng.uniform() < 0.5:
            weight = -weight  # the unit's motion reversed: arms up instead of down, and so on
        blend[key] = blend.get(key, 0.0) + weight
    return label, {"source": "units", "blend": blend}


# ---------------------------------------------------------------- geometry

def is_closed_manifold(faces: np.ndarray) -> bool:
    topo = edge_topology(faces)
    return len(topo.edges) * 2 == 3 * len(faces) and not (topo.edge_faces < 0).any()


def decimate_manifold(vertices: np.ndarray, faces: np.ndarray, target_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Quadric decimation (pyfqmr) to ``target_faces``, keeping the mesh a closed manifold.

    pyfqmr's aggressive schedule occasionally pinches thin parts (fingers) into non-manifold
    edges; gentler schedules are tried before giving up.
    """
    for aggressiveness in (5, 3, 7):
        v, f = decimate(vertices, faces, target_faces, aggressiveness)
        if is_closed_manifold(f):
            used, inv = np.unique(f, return_inverse=True)
            return v[used], inv.reshape(-1, 3)
    raise MeshError("bad_sample", f"Decimation to {target_faces} faces did not keep the mesh manifold.")


def remesh_to_faces(vertices: np.ndarray, faces: np.ndarray, target_faces: int, iterations: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Decimate to ~2F, isotropic remesh at the edge length of ~1.15F, decimate to F faces.

    Decimating first is what makes this fast (remeshing 428k triangles straight down takes
    about a minute); the remesh moves every vertex off the input's edges, the last decimation
    sets F exactly.
    """
    import gpytoolbox

    v, f = decimate_manifold(vertices, faces, 2 * target_faces)
    h = edge_length_for_faces(v, f, int(1.15 * target_faces))
    u, g = gpytoolbox.remesh_botsch(v, f.astype(np.int32), iterations, h, True)
    return decimate_manifold(np.asarray(u, np.float64), np.asarray(g, np.int64), target_faces)


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip(((p - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def surviving_edges(tri_V: np.ndarray, tri_F: np.ndarray, ref_V: np.ndarray, ref_quads: np.ndarray,
                    tol: float = DECORRELATION_TOL) -> int:
    """Number of edges of (tri_V, tri_F) whose two endpoints lie within ``tol`` of one edge of
    the quad mesh (ref_V, ref_quads) or of its triangulation diagonals."""
    import igl
    from scipy.spatial import cKDTree

    ref_tris = triangulate_quads(ref_quads)
    d2, _, _ = igl.point_mesh_squared_distance(tri_V, ref_V, ref_tris)
    near = np.sqrt(np.asarray(d2)) <= tol
    edges = edge_topology(tri_F).edges
    cand = edges[near[edges[:, 0]] & near[edges[:, 1]]]
    if len(cand) == 0:
        return 0
    ref_edges = np.unique(np.sort(np.concatenate([quad_edges(ref_quads)[0], ref_tris[:, [0, 2]]]), axis=1), axis=0)
    a, b = ref_V[ref_edges[:, 0]], ref_V[ref_edges[:, 1]]
    tree = cKDTree(0.5 * (a + b))
    reach = 0.5 * float(np.linalg.norm(a - b, axis=1).max()) + tol
    count = 0
    for i, j in cand:
        ids = np.asarray(tree.query_ball_point(tri_V[i], reach), dtype=np.int64)
        if len(ids) and np.any((_segment_distance(tri_V[i], a[ids], b[ids]) <= tol) & (_segment_distance(tri_V[j], a[ids], b[ids]) <= tol)):
            count += 1
    return count


def distance_to(points: np.ndarray, quad_V: np.ndarray, quads: np.ndarray) -> np.ndarray:
    import igl

    d2, _, _ = igl.point_mesh_squared_distance(np.ascontiguousarray(points, float), quad_V, triangulate_quads(quads))
    return np.sqrt(np.asarray(d2))


def make_sample(model: MakeHuman, spec: SampleSpec, faces: int, verify_decorrelation: bool = False) -> dict:
    """All arrays of one sample (the .npz keys).

    Face count and closed manifoldness are always checked; ``verify_decorrelation`` also checks
    that no edge of Q or Q' survives (about 2 s a sample, so tests do it, builds need not).
    """
    shape = sample_shape(model, spec)
    pose_source, pose = sample_pose(model, spec)
    body_V, body_Q, _ = model.posed_body(shape, pose)
    QV, QF = catmull_clark(body_V, body_Q, 1)
    Q2V, Q2F = catmull_clark(QV, QF, 1)
    TV, TF = remesh_to_faces(Q2V, triangulate_quads(Q2F), faces)
    check_sample(TV, TF, faces)
    if verify_decorrelation:
        check_decorrelated(TV, TF, QV, QF, Q2V, Q2F)
    field = gt_field(TV, TF, QV, QF)
    return {
        "tri_vertices": TV.astype(np.float32),
        "tri_faces": TF.astype(np.int32),
        "gt_local_u": field.local_u.astype(np.float32),
        "gt_local_v": field.local_v.astype(np.float32),
        "gt_u": field.u.astype(np.float32),
        "gt_v": field.v.astype(np.float32),
        "quad_vertices": QV.astype(np.float32),
        "quad_faces": QF.astype(np.int32),
        "subject": np.array(spec.subject),
        "shape_params": np.array(json.dumps(shape, sort_keys=True)),
        "pose_source": np.array(pose_source),
        "pose_params": np.array(json.dumps(pose, sort_keys=True)),
        "units": np.array("decimetre"),
    }


def check_sample(TV: np.ndarray, TF: np.ndarray, faces: int) -> None:
    """Refuse a sample whose T'' misses the face count or is not a closed manifold."""
    if abs(len(TF) - faces) > 0.02 * faces:
        raise MeshError("bad_sample", f"T'' has {len(TF)} faces, asked for {faces}.")
    if not is_closed_manifold(TF):
        raise MeshError("bad_sample", "T'' is not a closed manifold.")


def check_decorrelated(TV, TF, QV, QF, Q2V, Q2F) -> None:
    """Refuse a T'' that still has an edge of Q or Q' (both endpoints on one of their edges)."""
    for name, (V, Q) in (("Q", (QV, QF)), ("Q'", (Q2V, Q2F))):
        n = surviving_edges(TV, TF, V, Q)
        if n:
            raise MeshError("bad_sample", f"{n} edges of {name} survive in T''.")


# ---------------------------------------------------------------- building

def write_npz(path: Path, arrays: dict) -> None:
    """Atomic write: a crash never leaves a half-written sample that a rerun would skip."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + f".tmp{os.getpid()}.npz")
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, path)


def _build_one(args: tuple[str, str, SampleSpec, int]) -> tuple[str, float, str | None]:
    makehuman, out, spec, faces = args
    t0 = time.perf_counter()
    try:
        arrays = make_sample(load_model(makehuman), spec, faces)
        write_npz(Path(out) / spec.relpath, arrays)
        return spec.relpath, time.perf_counter() - t0, None
    except Exception as exc:  # one bad sample must not stop a long build; it is reported and retried on rerun
        return spec.relpath, time.perf_counter() - t0, f"{type(exc).__name__}: {exc}"


def manifest(specs: list[SampleSpec], faces: int, seed: int, done: set[str], model: MakeHuman) -> dict:
    subjects: dict[str, dict] = {}
    splits: dict[str, list[str]] = {s: [] for s in SPLITS}
    for spec in specs:
        if spec.relpath not in done:
            continue
        splits[spec.split].append(spec.relpath)
        if spec.subject not in subjects:
            subjects[spec.subject] = {"split": spec.split, "shape": sample_shape(model, spec)}
    return {
        "version": VERSION,
        "faces": faces,
        "seed": seed,
        "poses": specs[0].poses if specs else "standard",
        "units": "decimetre",
        "split_rule": SPLIT_RULE,
        "splits": splits,
        "subjects": subjects,
        "counts": {s: len(v) for s, v in splits.items()},
    }


def stale_samples(model: MakeHuman, out: Path, specs: list[SampleSpec]) -> set[str]:
    """Existing samples whose stored pose is not the one the plan draws now (a plan change,
    e.g. version 1's repeated BVH frames): the build replaces them."""
    stale = set()
    for spec in specs:
        path = out / spec.relpath
        if not path.is_file():
            continue
        try:
            with np.load(path, allow_pickle=False) as z:
                stored = str(z["pose_source"]), json.loads(str(z["pose_params"]))
        except (OSError, KeyError, ValueError):
            stale.add(spec.relpath)
            continue
        if stored != sample_pose(model, spec):
            stale.add(spec.relpath)
    return stale


def build_dataset(makehuman: str | Path, out: str | Path, n_train: int, n_val: int, n_test: int, faces: int,
                  workers: int = 1, seed: int = 0, progress: bool = True, poses: str = "standard") -> dict:
    """Build (or finish) a dataset; returns {"built", "skipped", "failed": [...], "seconds", "manifest"}."""
    makehuman, out = str(Path(makehuman).resolve()), Path(out)
    model = load_model(makehuman)
    out.mkdir(parents=True, exist_ok=True)
    mpath = out / "manifest.json"
    if mpath.is_file():
        old = json.loads(mpath.read_text())
        if old.get("faces") != faces or old.get("seed") != seed or old.get("poses", "standard") != poses:
            raise MeshError("dataset_mismatch", f"{out} holds a dataset with faces={old.get('faces')}, seed={old.get('seed')}, "
                            f"poses={old.get('poses', 'standard')}; use another --out or the same --faces/--seed/poses.")
    if poses not in POSE_KINDS:
        raise MeshError("invalid_parameter", f"Unknown pose range {poses!r}; use one of {', '.join(POSE_KINDS)}.")
    specs = plan(n_train, n_val, n_test, seed, poses)
    position: dict[str, float] = {}  # how far into its split a sample is, 0..1
    for split in SPLITS:
        same = [s for s in specs if s.split == split]
        position.update({s.relpath: i / len(same) for i, s in enumerate(same)})
    # interleave the splits so that a partial build already has train, val and test samples
    stale = stale_samples(model, out, specs)
    todo = sorted((s for s in specs if not (out / s.relpath).is_file() or s.relpath in stale),
                  key=lambda s: (position[s.relpath], SPLITS.index(s.split)))
    failed: list[str] = []
    t0 = time.perf_counter()

    def write_manifest() -> None:
        done = {s.relpath for s in specs if (out / s.relpath).is_file()}
        text = json.dumps(manifest(specs, faces, seed, done, model), indent=1, sort_keys=True)
        if not mpath.is_file() or mpath.read_text() != text:
            tmp = mpath.with_name("manifest.json.tmp")
            tmp.write_text(text)
            os.replace(tmp, mpath)

    jobs = [(makehuman, str(out), s, faces) for s in todo]
    if todo:
        from tqdm import tqdm

        bar = tqdm(total=len(specs), initial=len(specs) - len(todo), unit="sample", disable=not progress)

        def consume(results) -> None:
            for k, (rel, _, err) in enumerate(results, 1):
                if err:
                    failed.append(f"{rel}: {err}")
                    bar.write(f"failed {rel}: {err}")
                bar.update(1)
                if k % MANIFEST_EVERY == 0:
                    write_manifest()  # a build still running is already usable

        if workers > 1:
            with get_context("spawn").Pool(workers) as pool:
                consume(pool.imap_unordered(_build_one, jobs))
        else:
            consume(map(_build_one, jobs))
        bar.close()
    write_manifest()
    return {"built": len(todo) - len(failed), "skipped": len(specs) - len(todo), "rebuilt_stale": len(stale), "failed": failed,
            "seconds": time.perf_counter() - t0, "manifest": str(mpath)}
