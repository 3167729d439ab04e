"""Where the network runs: ``QUADFIELD_DEVICE`` = auto (a CUDA GPU when torch sees one, else the CPU), cpu or cuda.

The CPU is the default path and the one the tests run; checkpoints are always read onto the CPU, so they
load on a machine without a GPU, and the model is moved to the device when it first predicts there.
"""
from __future__ import annotations

import os
from typing import TYPE_CHECKING

from core.errors import MeshError

if TYPE_CHECKING:
    import torch

DEVICES = ("auto", "cpu", "cuda")
ENVIRONMENT_VARIABLE = "QUADFIELD_DEVICE"


def inference_device(name: str | None = None) -> torch.device:
    """The torch device for ``name`` (default: the environment's QUADFIELD_DEVICE, else auto).

    MeshError('invalid_parameter') for another name; MeshError('device_unavailable') for cuda
    where torch sees no CUDA device.
    """
    import torch

    name = (name if name is not None else os.environ.get(ENVIRONMENT_VARIABLE, "auto")).strip().lower()
    if name not in DEVICES:
        raise MeshError("invalid_parameter", f"{ENVIRONMENT_VARIABLE} must be one of {', '.join(DEVICES)}, not '{name[:40]}'.")
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise MeshError("device_unavailable", f"{ENVIRONMENT_VARIABLE}=cuda, but torch sees no CUDA device here "
                                              f"(torch {torch.__version__}); use auto or cpu.")
    return torch.device(name)
