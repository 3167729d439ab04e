"""Random limb poses: every limb bone, the head and the spine turned about random axes.

Used by the orientation estimator's training bodies and by ``quadfield dataset build
--random-poses``, so that the networks see bodies in poses no animation or pose unit reaches.
"""
from __future__ import annotations

import hashlib
import json

import numpy as np
from scipy.spatial.transform import Rotation

#: bone -> largest turn (degrees) of a random limb pose, about a uniformly random axis: the arms
#: anywhere up to overhead, the legs up to a split, elbows and knees nearly fully bent
LIMB_TURNS_DEG = {
    **{f"{bone}.{side}": limit for bone, limit in (("upperarm01", 180.0), ("lowerarm01", 150.0), ("upperleg01", 120.0),
                                                    ("lowerleg01", 150.0)) for side in "LR"},
    "neck01": 30.0, "head": 30.0,
}
#: the spine bones a random limb pose bends together, about one shared random axis (the torso leans
#: against the pelvis, whose axes are the body's), by up to SPINE_BEND_DEG in all
SPINE_CHAIN = ("spine04", "spine03", "spine02", "spine01")
SPINE_BEND_DEG = 70.0
#: each spine bone's own turn on top of the shared bend, about its own random axis
SPINE_OWN_DEG = 10.0
#: a share of the random poses spread the legs in a split (a leap, a dancer's or a gymnast's split), which
#: independent random turns of the two legs seldom reach: both upper legs turned in opposite senses about one axis
#: of the body (sideways about the facing axis z, or one forward and one back about x) by the same angle, up to
#: SPLIT_DEG, each with its own turn of up to SPLIT_OWN_DEG on top
SPLIT_SHARE = 1 / 3
SPLIT_DEG = 100.0
SPLIT_OWN_DEG = 20.0


def _turn(rng: np.random.Generator, limit_deg: float) -> np.ndarray:
    axis = rng.normal(size=3)
    return axis / np.linalg.norm(axis) * np.radians(rng.uniform(0.0, limit_deg))


def random_limb_pose(rng: np.random.Generator) -> dict:
    """A ``bones`` pose (training.makehuman.MakeHuman.posed_body): every bone of
    :data:`LIMB_TURNS_DEG` turned about a uniformly random axis by a uniform angle up to its limit,
    and the spine bent along :data:`SPINE_CHAIN` (a shared bend plus each bone's own turn); in a share
    :data:`SPLIT_SHARE` of them the upper legs in a split instead (drawn last, so the other turns of a seed do
    not depend on it)."""
    turns = {bone: _turn(rng, limit).tolist() for bone, limit in LIMB_TURNS_DEG.items()}
    bend = _turn(rng, SPINE_BEND_DEG) / len(SPINE_CHAIN)
    for bone in SPINE_CHAIN:
        turns[bone] = (Rotation.from_rotvec(bend) * Rotation.from_rotvec(_turn(rng, SPINE_OWN_DEG))).as_rotvec().tolist()
    if rng.uniform() < SPLIT_SHARE:
        axis = np.array([0.0, 0.0, 1.0]) if rng.uniform() < 0.5 else np.array([1.0, 0.0, 0.0])
        angle = np.radians(rng.uniform(0.0, SPLIT_DEG)) * rng.choice([-1.0, 1.0])
        for bone, sense in (("upperleg01.L", 1.0), ("upperleg01.R", -1.0)):
            split = Rotation.from_rotvec(sense * angle * axis) * Rotation.from_rotvec(_turn(rng, SPLIT_OWN_DEG))
            turns[bone] = split.as_rotvec().tolist()
    return {"source": "bones", "turns": turns}


def random_pose_digest() -> str:
    """Short hash of the random limb pose's limits, so a cache built with other limits is not reused."""
    text = json.dumps([LIMB_TURNS_DEG, SPINE_CHAIN, SPINE_BEND_DEG, SPINE_OWN_DEG, SPLIT_SHARE, SPLIT_DEG, SPLIT_OWN_DEG],
                      sort_keys=True)
    return hashlib.sha1(text.encode()).hexdigest()[:8]
