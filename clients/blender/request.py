"""The job API's query parameters from the panel's settings, with no bpy."""
from __future__ import annotations

METHODS = ("learned", "curvature")
#: the service's symmetry modes: find the mirror plane, a world axis as the plane's normal, or none
SYMMETRIES = ("auto", "x", "y", "z", "none")

#: Blender's axis names as the service's directions (x, y, z)
AXES: dict[str, tuple[int, int, int]] = {
    "X": (1, 0, 0), "-X": (-1, 0, 0),
    "Y": (0, 1, 0), "-Y": (0, -1, 0),
    "Z": (0, 0, 1), "-Z": (0, 0, -1),
}

#: Blender's own axes: Z up, the front view looks along +Y, so a body faces -Y
DEFAULT_UP, DEFAULT_FORWARD = "Z", "-Y"


def job_params(method: str, target_quads: int = 0, up: str = DEFAULT_UP, forward: str = DEFAULT_FORWARD,
               symmetry: str = "auto") -> dict:
    """Query parameters of ``POST /v1/jobs``: method, target_faces (none for 0: the method's own size), up, forward,
    symmetry.

    Raises ValueError with a sentence for the user when a setting cannot make a request.
    """
    if method not in METHODS:
        raise ValueError(f"Method must be one of {', '.join(METHODS)}, not {method!r}.")
    if target_quads < 0:
        raise ValueError(f"Target quads must be 0 (the method's own size) or more, not {target_quads}.")
    if up not in AXES or forward not in AXES:
        raise ValueError(f"Up and forward must be axes among {', '.join(AXES)}, not {up!r} and {forward!r}.")
    if up.lstrip("-") == forward.lstrip("-"):
        raise ValueError(f"Up ({up}) and forward ({forward}) must be different axes.")
    if symmetry not in SYMMETRIES:
        raise ValueError(f"Symmetry must be one of {', '.join(SYMMETRIES)}, not {symmetry!r}.")
    return {"method": method, "target_faces": target_quads or None, "up": AXES[up], "forward": AXES[forward], "symmetry": symmetry}
