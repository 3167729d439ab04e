"""The options of the commands that can compute a learned field (`quadfield field`, `quadfield quad`)."""
from __future__ import annotations

import argparse

#: help of ``--method`` for a command whose default is auto
METHOD_HELP = ("auto (default): learned, or curvature for a mesh that does not look like a body or that the "
               "network is unsure of")


def add_axes_and_cones(p: argparse.ArgumentParser) -> None:
    """``--up``, ``--forward`` (the mesh's axes for the network) and ``--no-cones``."""
    p.add_argument("--up", type=float, nargs=3, default=None, metavar=("X", "Y", "Z"),
                   help="the mesh's up direction for the learned field (default: estimated; a z-up scan: 0 0 1)")
    p.add_argument("--forward", type=float, nargs=3, default=None, metavar=("X", "Y", "Z"),
                   help="the direction the body faces, for the learned field (default: estimated)")
    p.add_argument("--no-cones", action="store_true",
                   help="keep the network's own cones (default: move them to the cone head's predictions)")
