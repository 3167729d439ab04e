"""How far the network's frames move when its input is turned a little: a per-mesh check of whether
the network knows the mesh.

The network was trained on bodies turned by up to 10°, so on a body like its training bodies a
turn of that size changes its frames little. On a pose or shape outside what it learned (a split
leap, arms raised overhead and spread, a mesh that is not a body) the frames move more, and they
move more the larger the network's error is: over the val split, the mean disagreement and the
per-face error against the expert's field have a correlation of 0.97 (docs/network.md#self-agreement).
``method=auto`` uses the curvature field where the disagreement over the mesh's largest piece (the
body, not the plinth it stands on) exceeds :data:`MAX_SELF_DISAGREEMENT_DEG`.
"""
from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from core.fields.frame_field import matched_errors

#: each check turns the mesh by this many degrees about one horizontal axis of the network's axes ...
TURN_DEG = 10.0
#: ... namely these: across the body (pitch) and front to back (roll)
TURN_AXES = ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0))
#: ``method=auto`` uses the curvature field above this disagreement (degrees), picked on the val split
#: between its pose-unit blends (at most 2.70°, upright or turned by random rotations) and its split leaps (at least 3.00°)
MAX_SELF_DISAGREEMENT_DEG = 2.85


def self_disagreement(predict: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]], vertices: np.ndarray,
                      u: np.ndarray, v: np.ndarray, faces: np.ndarray | None = None) -> float:
    """Mean angle (degrees) between the frames ``(u, v)`` predicted on ``vertices`` and those predicted
    on the mesh turned by :data:`TURN_DEG` about each of :data:`TURN_AXES`, turned back; frames are
    matched under their symmetries (:func:`core.fields.frame_field.matched_errors`).

    Inputs: ``predict`` maps vertices (n,3) in the network's axes to world (u, v), each (f,3), on the
    same faces; ``vertices`` (n,3) in the network's axes; ``u``, ``v`` (f,3) ``predict(vertices)``;
    ``faces`` (f,) bool, the faces to average over (None: all; the pipeline passes the mesh's largest
    piece, the body of a body on a plinth, as the orientation estimate uses it).
    Output: the mean over the turns of the mean over those faces.
    """
    keep = np.ones(len(u), bool) if faces is None else np.asarray(faces, bool)
    angles = []
    for axis in TURN_AXES:
        R = Rotation.from_rotvec(np.asarray(axis) * np.radians(TURN_DEG)).as_matrix()
        tu, tv = predict(vertices @ R.T)
        angles.append(float(matched_errors(u[keep], v[keep], (tu @ R)[keep], (tv @ R)[keep])["angle_deg"].mean()))
    return float(np.mean(angles))
