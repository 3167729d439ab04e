"""MakeHuman body model: shape morphs, skeleton, linear blend skinning and poses.

Reads a MakeHuman data folder (see ../shared/makehuman/README.md) in place:

- shape: the hm08 base mesh plus targets blended as MakeHuman does (macro sliders gender,
  age, muscle, weight with ethnic mix, height and proportions; bounded local detail morphs);
- skeleton: rigs/default.mhskel, bone heads/tails = means of their joint vertex groups on the
  *shaped* mesh, bone rest frames from the rotation planes (MakeHuman's convention: local y
  along the bone, z = normal × y);
- posing: per-bone rotations composed down the hierarchy, then linear blend skinning with
  rigs/default_weights.mhw. Pose sources are BVH frames (retargeted by joint name and rest
  direction) and random blends of poseunits/body-poseunits.json with bounded amplitude.

Targets and weights index the full base.obj vertex list; only group ``body`` is returned,
after everything has been applied.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.sparse import csr_matrix

from core.mesh import MeshError, read_obj_polygons

# ---------------------------------------------------------------- sliders

AGE_KNOTS = (("baby", 0.0), ("child", 0.1875), ("young", 0.5), ("old", 1.0))
MUSCLE_KNOTS = (("minmuscle", 0.0), ("averagemuscle", 0.5), ("maxmuscle", 1.0))
WEIGHT_KNOTS = (("minweight", 0.0), ("averageweight", 0.5), ("maxweight", 1.0))
CUP_KNOTS = (("mincup", 0.0), ("averagecup", 0.5), ("maxcup", 1.0))
FIRMNESS_KNOTS = (("minfirmness", 0.0), ("averagefirmness", 0.5), ("maxfirmness", 1.0))
ETHNICS = ("african", "asian", "caucasian")
DETAIL_GROUPS = ("armslegs", "torso", "hip", "stomach", "buttocks", "pelvis", "neck", "head", "breast")


def knot_weights(value: float, knots) -> dict[str, float]:
    """Piecewise-linear weights of the two categories around ``value`` (MakeHuman macro rule)."""
    value = float(np.clip(value, knots[0][1], knots[-1][1]))
    for (name_a, a), (name_b, b) in zip(knots[:-1], knots[1:]):
        if value <= b:
            t = (value - a) / (b - a)
            return {k: w for k, w in ((name_a, 1.0 - t), (name_b, t)) if w > 0}
    return {knots[-1][0]: 1.0}


def signed_pair(value: float, low: str, high: str) -> dict[str, float]:
    """A slider in [0, 1] with neutral 0.5: ``low`` below, ``high`` above, weight 0..1."""
    s = 2.0 * float(value) - 1.0
    return {high: s} if s > 0 else ({low: -s} if s < 0 else {})


@dataclass(frozen=True)
class DetailModifier:
    """A local morph: two-sided (decr/incr, slider in [-1, 1]) or one-sided (slider in [0, 1])."""

    name: str
    low: str | None  # target path relative to targets/, applied with weight -s
    high: str  # applied with weight s


# ---------------------------------------------------------------- rotations

def quat_to_matrix(q) -> np.ndarray:
    """(w, x, y, z) unit quaternion -> 3x3 rotation."""
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def axis_angle_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = np.asarray(axis, float)
    n = np.linalg.norm(axis)
    if n < 1e-12 or abs(angle) < 1e-12:
        return np.eye(3)
    k = axis / n
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * (K @ K)


def rotation_power(R: np.ndarray, t: float) -> np.ndarray:
    """R^t: the same axis, ``t`` times the angle (t in [0, 1] blends from identity)."""
    angle = np.arccos(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0))
    if angle < 1e-9:
        return np.eye(3)
    axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if np.linalg.norm(axis) < 1e-9:  # angle ~ pi: axis from the symmetric part
        w, vecs = np.linalg.eigh((R + R.T) / 2)
        axis = vecs[:, np.argmax(w)]
    return axis_angle_matrix(axis, t * angle)


def align_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotation taking direction a to direction b."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    axis = np.cross(a, b)
    return axis_angle_matrix(axis, float(np.arctan2(np.linalg.norm(axis), np.dot(a, b))))


def euler_matrix(channels: list[str], degrees: np.ndarray) -> np.ndarray:
    """BVH rotation: channels in file order, R = R_c1 R_c2 R_c3."""
    R = np.eye(3)
    axes = {"X": (1, 0, 0), "Y": (0, 1, 0), "Z": (0, 0, 1)}
    for ch, d in zip(channels, degrees):
        R = R @ axis_angle_matrix(np.array(axes[ch[0]]), np.radians(d))
    return R


MIRROR_X = np.diag([-1.0, 1.0, 1.0])
# BVH files here are z-up (x right, y back, z up); the mesh is y-up with z forward.
BVH_TO_MESH = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])


# ---------------------------------------------------------------- BVH

@dataclass
class BvhMotion:
    """Parsed BVH: joints in file order (parents first), rest offsets, per-frame local rotations."""

    joints: list[str]
    parent: dict[str, str | None]
    offsets: dict[str, np.ndarray]  # joint (and end site) offsets, BVH axes
    children: dict[str, list[str]]
    rotations: list[dict[str, np.ndarray]]  # per frame: joint -> local 3x3 (BVH axes)

    def global_rotations(self, frame: int) -> dict[str, np.ndarray]:
        """Joint rotations in BVH world axes, relative to the root (the root's own turn removed)."""
        local = self.rotations[frame]
        out: dict[str, np.ndarray] = {}
        for j in self.joints:
            p = self.parent[j]
            out[j] = np.eye(3) if p is None else out[p] @ local[j]
        return out


def read_bvh(path: str | Path) -> BvhMotion:
    tokens = Path(path).read_text().split()
    i, stack, joints = 0, [], []
    parent: dict[str, str | None] = {}
    offsets: dict[str, np.ndarray] = {}
    channels: dict[str, list[str]] = {}
    children: dict[str, list[str]] = {}
    name = None
    while tokens[i] != "MOTION":
        t = tokens[i]
        if t in ("ROOT", "JOINT", "End"):
            name = tokens[i + 1] if t != "End" else f"{stack[-1]}__end"
            parent[name] = stack[-1] if stack else None
            if stack:
                children.setdefault(stack[-1], []).append(name)
            if t != "End":
                joints.append(name)
            i += 2
        elif t == "{":
            stack.append(name)
            i += 1
        elif t == "}":
            stack.pop()
            i += 1
        elif t == "OFFSET":
            offsets[name] = np.array([float(x) for x in tokens[i + 1:i + 4]])
            i += 4
        elif t == "CHANNELS":
            n = int(tokens[i + 1])
            channels[name] = tokens[i + 2:i + 2 + n]
            i += 2 + n
        else:
            i += 1
    n_frames = int(tokens[i + 2])
    values = np.asarray(tokens[i + 6:], dtype=float)
    per_frame = sum(len(channels[j]) for j in joints)
    values = values[: n_frames * per_frame].reshape(n_frames, per_frame)
    rotations = []
    for row in values:
        k, frame = 0, {}
        for j in joints:
            ch = channels[j]
            rot = [(c, row[k + m]) for m, c in enumerate(ch) if c.endswith("rotation")]
            frame[j] = euler_matrix([c for c, _ in rot], np.array([d for _, d in rot]))
            k += len(ch)
        rotations.append(frame)
    return BvhMotion(joints, parent, offsets, children, rotations)


# joint-name map for BVH files on MakeHuman's "game" skeleton (walk1, dance1); files on the
# default skeleton's own names need none. One BVH joint may drive several bones.
GAME_SKELETON_MAP = {
    "Spine1": ["spine04"], "Spine2": ["spine03"], "Spine3": ["spine02"], "Neck": ["neck01"], "Head": ["head"],
    "Hips": ["pelvis.L", "pelvis.R"],
    **{f"{a}_{s}": [f"{b}.{s}"] for s in "LR" for a, b in (
        ("Clavicle", "clavicle"), ("UpArm", "upperarm01"), ("LoArm", "lowerarm01"), ("Hand", "wrist"),
        ("UpLeg", "upperleg01"), ("LoLeg", "lowerleg01"), ("Foot", "foot"))},
}

BODY_BONE_STEMS = {"clavicle", "shoulder", "upperarm", "lowerarm", "spine", "neck", "head", "pelvis", "upperleg", "lowerleg"}
LIMB_BONES = {"clavicle", "upperarm01", "lowerarm01", "upperleg01", "lowerleg01", "foot"}

# pose-unit bone names from an older MakeHuman rig -> default-skeleton bones (unambiguous ones);
# units' other helper/muscle bones (collision*, platysma*, scapula, metatarsal*, heel) have no counterpart.
POSEUNIT_ALIASES = {"shoulder.L": "shoulder01.L", "upperleg.L": "upperleg01.L", "neck": "neck01",
                    "spine1": "spine04", "spine2": "spine03", "spine3": "spine02", "spine4": "spine01"}


# ---------------------------------------------------------------- skeleton

@dataclass
class Skeleton:
    """Bones in parent-first order with rest heads/tails and rest frames (world)."""

    names: list[str]
    parent: list[int]  # -1 for the root
    heads: np.ndarray  # (B,3)
    tails: np.ndarray  # (B,3)
    frames: np.ndarray  # (B,3,3) columns x, y (along the bone), z

    def index(self) -> dict[str, int]:
        return {n: i for i, n in enumerate(self.names)}

    def global_rotations(self, local_world: dict[int, np.ndarray]) -> np.ndarray:
        """G_j = G_parent · W_j, W_j given as world-axis rotations at each bone (missing = identity)."""
        G = np.empty((len(self.names), 3, 3))
        for j, p in enumerate(self.parent):
            W = local_world.get(j, np.eye(3))
            G[j] = W if p < 0 else G[p] @ W
        return G

    def posed_heads(self, G: np.ndarray) -> np.ndarray:
        """Forward kinematics of the heads: h'_j = h'_p + G_p (h_j - h_p); the root stays."""
        H = self.heads.copy()
        for j, p in enumerate(self.parent):
            if p >= 0:
                H[j] = H[p] + G[p] @ (self.heads[j] - self.heads[p])
        return H


def _bone_frame(head: np.ndarray, tail: np.ndarray, normal: np.ndarray) -> np.ndarray:
    y = tail - head
    y = y / max(np.linalg.norm(y), 1e-12)
    z = np.cross(normal, y)
    if np.linalg.norm(z) < 1e-9:
        z = np.cross(np.array([0.0, 0.0, 1.0]) if abs(y[2]) < 0.9 else np.array([1.0, 0.0, 0.0]), y)
    z = z / np.linalg.norm(z)
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=1)


# ---------------------------------------------------------------- the model

def _read_target(path: Path) -> tuple[np.ndarray, np.ndarray]:
    lines = [ln for ln in path.read_text().splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    data = np.array(" ".join(lines).split(), dtype=np.float64).reshape(-1, 4)
    return data[:, 0].astype(np.int64), data[:, 1:]


class MakeHuman:
    """The body model of one MakeHuman data folder (read-only, cached per process)."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        base = self.root / "3dobjs" / "base.obj"
        if not base.is_file():
            raise MeshError("makehuman_missing", f"No MakeHuman data at {self.root} (expected 3dobjs/base.obj).")
        V, polys, groups = read_obj_polygons(base)
        self.base_vertices = V
        body = [p for p, g in zip(polys, groups) if g == "body"]
        if not body:
            raise MeshError("makehuman_missing", "base.obj has no 'body' group.")
        self.body_quads_full = np.asarray(body, dtype=np.int64)  # indices into the full vertex list
        self.body_index, inv = np.unique(self.body_quads_full, return_inverse=True)
        self.body_quads = inv.reshape(-1, 4)  # indices into the compact body vertex list
        self._targets: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._load_skeleton()
        self._load_weights()
        self.details = self._detail_modifiers()
        self.pose_units = self._load_pose_units()
        self._bvh: dict[str, BvhMotion] = {}

    # -- shape ----------------------------------------------------------
    def target(self, rel: str) -> tuple[np.ndarray, np.ndarray]:
        if rel not in self._targets:
            path = self.root / "targets" / rel
            if not path.is_file():
                raise MeshError("makehuman_missing", f"Missing target {path}.")
            self._targets[rel] = _read_target(path)
        return self._targets[rel]

    def target_weights(self, shape: dict) -> dict[str, float]:
        """Target file (relative to targets/) -> weight, for a shape parameter dict."""
        g = {"female": 1.0 - shape["gender"], "male": shape["gender"]}
        a = knot_weights(shape["age"], AGE_KNOTS)
        m = knot_weights(shape["muscle"], MUSCLE_KNOTS)
        w = knot_weights(shape["weight"], WEIGHT_KNOTS)
        out: dict[str, float] = {}

        def add(rel: str, weight: float) -> None:
            if weight > 1e-6:
                out[rel] = out.get(rel, 0.0) + weight

        for gn, gw in g.items():
            for an, aw in a.items():
                for eth in ETHNICS:
                    add(f"macrodetails/{eth}-{gn}-{an}.target", shape["ethnic"][eth] * gw * aw)
                for mn, mw in m.items():
                    for wn, ww in w.items():
                        base_w = gw * aw * mw * ww
                        key = f"{gn}-{an}-{mn}-{wn}"
                        add(f"macrodetails/universal-{key}.target", base_w)
                        for hn, hw in signed_pair(shape["height"], "minheight", "maxheight").items():
                            add(f"macrodetails/height/{key}-{hn}.target", base_w * hw)
                        if an == "baby":  # MakeHuman has no proportion or breast targets for babies
                            continue
                        for pn, pw in signed_pair(shape["proportions"], "uncommonproportions", "idealproportions").items():
                            add(f"macrodetails/proportions/{key}-{pn}.target", base_w * pw)
                        if gn == "female":
                            for cn, cw in knot_weights(shape.get("breast_size", 0.5), CUP_KNOTS).items():
                                for fn, fw in knot_weights(shape.get("breast_firmness", 0.5), FIRMNESS_KNOTS).items():
                                    if (cn, fn) != ("averagecup", "averagefirmness"):  # the neutral breast has no target
                                        add(f"breast/{key}-{cn}-{fn}.target", base_w * cw * fw)
        by_name = {d.name: d for d in self.details}
        for name, s in shape.get("details", {}).items():
            d = by_name[name]
            if s >= 0:
                add(d.high, s)
            elif d.low is not None:
                add(d.low, -s)
        return out

    def shaped_vertices(self, shape: dict) -> np.ndarray:
        """The full base vertex list with all targets of ``shape`` applied."""
        V = self.base_vertices.copy()
        for rel, weight in self.target_weights(shape).items():
            idx, delta = self.target(rel)
            np.add.at(V, idx, weight * delta)
        return V

    def _detail_modifiers(self) -> list[DetailModifier]:
        spec = json.loads((self.root / "modifiers" / "modeling_modifiers.json").read_text())
        out = []
        for group in spec:
            if group["group"] not in DETAIL_GROUPS:
                continue
            for mod in group["modifiers"]:
                if "target" not in mod:
                    continue
                t, folder = mod["target"], self.root / "targets" / group["group"]
                if "min" in mod:
                    low, high = f"{group['group']}/{t}-{mod['min']}.target", f"{group['group']}/{t}-{mod['max']}.target"
                    if (self.root / "targets" / low).is_file() and (self.root / "targets" / high).is_file():
                        out.append(DetailModifier(f"{t}-{mod['min']}|{mod['max']}", low, high))
                elif (folder / f"{t}.target").is_file():
                    out.append(DetailModifier(t, None, f"{group['group']}/{t}.target"))
        return out

    # -- skeleton -------------------------------------------------------
    def _load_skeleton(self) -> None:
        spec = json.loads((self.root / "rigs" / "default.mhskel").read_text())
        bones = spec["bones"]
        order: list[str] = []
        placed: set[str] = set()
        while len(order) < len(bones):
            before = len(order)
            for name, b in bones.items():
                if name not in placed and (b["parent"] is None or b["parent"] in placed):
                    order.append(name)
                    placed.add(name)
            if len(order) == before:
                raise MeshError("makehuman_invalid", "default.mhskel has bones with missing parents.")
        self.bone_names = order
        index = {n: i for i, n in enumerate(order)}
        self.bone_parent = [index[bones[n]["parent"]] if bones[n]["parent"] else -1 for n in order]
        self._bone_spec = bones
        self._joints = {k: np.asarray(v, dtype=np.int64) for k, v in spec["joints"].items()}
        self._planes = spec["planes"]

    def skeleton(self, shaped_full: np.ndarray) -> Skeleton:
        """Rest skeleton of a shaped body: joints = means of their vertex groups."""
        J = {k: shaped_full[v].mean(axis=0) for k, v in self._joints.items()}
        heads = np.array([J[self._bone_spec[n]["head"]] for n in self.bone_names])
        tails = np.array([J[self._bone_spec[n]["tail"]] for n in self.bone_names])
        frames = np.empty((len(heads), 3, 3))
        for i, n in enumerate(self.bone_names):
            plane = self._planes.get(self._bone_spec[n].get("rotation_plane") or "")
            if plane:
                p1, p2, p3 = (J[k] for k in plane[:3])
                a, b = p2 - p1, p3 - p2
                normal = np.cross(b / max(np.linalg.norm(b), 1e-12), a / max(np.linalg.norm(a), 1e-12))
                normal = normal / max(np.linalg.norm(normal), 1e-12)
            else:
                normal = np.array([0.0, 0.0, 1.0])
            frames[i] = _bone_frame(heads[i], tails[i], normal)
        return Skeleton(list(self.bone_names), list(self.bone_parent), heads, tails, frames)

    def _load_weights(self) -> None:
        spec = json.loads((self.root / "rigs" / "default_weights.mhw").read_text())["weights"]
        index = {n: i for i, n in enumerate(self.bone_names)}
        rows, cols, vals = [], [], []
        for bone, pairs in spec.items():
            if bone not in index or not pairs:
                continue
            arr = np.asarray(pairs, dtype=np.float64)
            rows.append(arr[:, 0].astype(np.int64))
            cols.append(np.full(len(arr), index[bone]))
            vals.append(arr[:, 1])
        n = len(self.base_vertices)
        W = csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, len(index)))
        W = W[self.body_index].toarray()
        total = W.sum(axis=1)
        W[total <= 0, index["root"]] = 1.0  # unweighted skin follows the root
        self.body_weights = W / W.sum(axis=1, keepdims=True)  # (n_body, B)

    # -- posing ---------------------------------------------------------
    def skin(self, shaped_full: np.ndarray, skel: Skeleton, G: np.ndarray) -> np.ndarray:
        """Linear blend skinning of the body vertices with global bone rotations G (B,3,3)."""
        H = skel.posed_heads(G)
        X = shaped_full[self.body_index]
        # per bone: x -> G_j (x - h_j) + h'_j  ==  G_j x + t_j
        t = H - np.einsum("bij,bj->bi", G, skel.heads)
        A = np.einsum("nb,bij->nij", self.body_weights, G)
        return np.einsum("nij,nj->ni", A, X) + self.body_weights @ t

    def _load_pose_units(self) -> dict[str, dict[str, np.ndarray]]:
        """Pose units as bone -> local rotation, on default-skeleton bones only (after aliases)."""
        spec = json.loads((self.root / "poseunits" / "body-poseunits.json").read_text())["poses"]
        known = set(self.bone_names)
        out = {}
        for unit, bones in spec.items():
            rots = {}
            for bone, q in bones.items():
                bone = POSEUNIT_ALIASES.get(bone, bone)
                if bone in known:
                    rots[bone] = quat_to_matrix(q)
            if rots:
                out[unit] = rots
        return out

    def unit_moves_body(self, unit: str) -> bool:
        """Whether a pose unit turns an arm, leg, spine, neck or head bone (not only hands, feet, face)."""
        return any(b.split(".")[0].rstrip("0123456789") in BODY_BONE_STEMS for b in self.pose_units[unit])

    def unit_max_angle_deg(self, unit: str) -> float:
        """Largest bone rotation of a pose unit at full weight, in degrees."""
        return max(float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1)))) for R in self.pose_units[unit].values())

    def units_local_world(self, skel: Skeleton, blend: dict[str, float]) -> dict[int, np.ndarray]:
        """World-axis local rotations W_j of a pose-unit blend.

        ``blend`` maps "Unit" (as defined, left side) or "Unit@mirror" (applied to the mirrored
        bones, mirrored across x = 0) to a weight in [-1, 1]; each unit's rotation is scaled by its
        weight (same axis, weight × angle; a negative weight runs the unit backwards), applied in the
        bone's rest frame.
        """
        idx = skel.index()
        W: dict[int, np.ndarray] = {}
        for key, weight in blend.items():
            unit, _, side = key.partition("@")
            for bone, R in self.pose_units[unit].items():
                Rw = skel.frames[idx[bone]] @ rotation_power(R, weight) @ skel.frames[idx[bone]].T
                if side == "mirror":
                    bone = _mirror_name(bone)
                    if bone not in idx:
                        continue
                    Rw = MIRROR_X @ Rw @ MIRROR_X
                j = idx[bone]
                W[j] = W.get(j, np.eye(3)) @ Rw
        return W

    def bvh(self, rel: str) -> BvhMotion:
        if rel not in self._bvh:
            path = self.root / rel
            if not path.is_file():
                raise MeshError("makehuman_missing", f"Missing BVH file {path}.")
            self._bvh[rel] = read_bvh(path)
        return self._bvh[rel]

    def bvh_global_rotations(self, skel: Skeleton, rel: str, frame: int) -> np.ndarray:
        """Global bone rotations for one BVH frame, retargeted onto this skeleton.

        Each bone j driven by BVH joint J gets G_j = R_J · A_j, where R_J is J's rotation (mesh
        axes, root turn removed). For limb segments A_j turns the bone's rest direction onto the
        BVH rest direction of the same segment (J towards its only child), so files recorded on a
        differently posed rest skeleton (T-pose arms) still give the intended pose; other bones
        inherit their parent's A (the spine, hands and feet keep our rest relation). Undriven
        bones and the face (everything under ``head``) follow their parent.
        """
        motion = self.bvh(rel)
        R_bvh = motion.global_rotations(frame)
        idx = skel.index()
        face = self._descendants(skel, idx["head"])
        drive: dict[int, str] = {}
        for jname in motion.joints:
            for bone in GAME_SKELETON_MAP.get(jname, [jname] if jname in idx else []):
                if bone in idx and idx[bone] != 0 and idx[bone] not in face:
                    drive[idx[bone]] = jname
        G = np.empty((len(skel.names), 3, 3))
        A = np.broadcast_to(np.eye(3), G.shape).copy()
        for j, p in enumerate(skel.parent):
            if p >= 0:
                A[j] = A[p]
            if j not in drive:
                G[j] = np.eye(3) if p < 0 else G[p]
                continue
            J = drive[j]
            if skel.names[j].split(".")[0] in LIMB_BONES:
                kids = [BVH_TO_MESH @ motion.offsets[c] for c in motion.children.get(J, [])]
                kids = [k for k in kids if np.linalg.norm(k) > 1e-6]
                d_bone = skel.tails[j] - skel.heads[j]
                if len(kids) == 1 and np.dot(kids[0], d_bone) > 0.5 * np.linalg.norm(kids[0]) * np.linalg.norm(d_bone):
                    A[j] = align_rotation(d_bone, kids[0])
            G[j] = BVH_TO_MESH @ R_bvh[J] @ BVH_TO_MESH.T @ A[j]
        return G

    @staticmethod
    def _descendants(skel: Skeleton, root: int) -> set[int]:
        out: set[int] = set()
        for j, p in enumerate(skel.parent):  # parents come first
            if p == root or p in out:
                out.add(j)
        return out

    # -- everything -----------------------------------------------------
    def posed_body(self, shape: dict, pose: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(posed body vertices, body quads, rest body vertices) for shape and pose dicts.

        ``pose`` is {"source": "bvh", "file": rel path, "frame": k} or
        {"source": "units", "blend": {unit: weight}} or {"source": "bones", "turns": {bone: rotation
        vector (3,), world axes, radians}} or {"source": "rest"}.
        """
        V, skel, G = self._posed_skeleton(shape, pose)
        return self.skin(V, skel, G), self.body_quads, V[self.body_index]

    def posed_body_and_pelvis(self, shape: dict, pose: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(posed body vertices, body quads, the pelvis (3,): the midpoint of the posed hip joints)."""
        V, skel, G = self._posed_skeleton(shape, pose)
        idx = skel.index()
        heads = skel.posed_heads(G)
        pelvis = 0.5 * (heads[idx["upperleg01.L"]] + heads[idx["upperleg01.R"]])
        return self.skin(V, skel, G), self.body_quads, pelvis

    def _posed_skeleton(self, shape: dict, pose: dict) -> tuple[np.ndarray, Skeleton, np.ndarray]:
        """(shaped vertices, their skeleton, the pose's global bone rotations G (B, 3, 3))."""
        V = self.shaped_vertices(shape)
        skel = self.skeleton(V)
        if pose["source"] == "bvh":
            G = self.bvh_global_rotations(skel, pose["file"], int(pose["frame"]))
        elif pose["source"] == "units":
            G = skel.global_rotations(self.units_local_world(skel, pose["blend"]))
        elif pose["source"] == "bones":
            idx = skel.index()
            G = skel.global_rotations({idx[b]: axis_angle_matrix(np.asarray(r, float), float(np.linalg.norm(r)))
                                       for b, r in pose["turns"].items() if np.linalg.norm(r) > 0})
        elif pose["source"] == "rest":
            G = np.broadcast_to(np.eye(3), (len(skel.names), 3, 3)).copy()
        else:
            raise ValueError(f"unknown pose source {pose['source']!r}")
        return V, skel, G


def _mirror_name(bone: str) -> str:
    if bone.endswith(".L"):
        return bone[:-2] + ".R"
    if bone.endswith(".R"):
        return bone[:-2] + ".L"
    return bone


@lru_cache(maxsize=4)
def load_model(root: str) -> MakeHuman:
    """One model per process and folder (workers reuse it across samples)."""
    return MakeHuman(root)
