"""Start a network with a wider MLP head from a trained checkpoint, computing the same function.

The old weights fill the leading block of each wider head layer. New hidden units get their
fresh random input weights, but every weight *out of* a new unit starts at zero, so old units
and the output ignore them until training moves those weights: the grown network's output
equals the checkpoint's, and training continues from where it stopped with more capacity.
Only the head may change shape; the spiral and PointNet layers feed it through
concatenations whose layout a different width would shift.
"""
from __future__ import annotations

import torch
from torch import nn


def load_grown(model: nn.Module, state_dict: dict[str, torch.Tensor]) -> None:
    """Load ``state_dict`` into ``model``, whose head layers may be wider than the checkpoint's."""
    own = model.state_dict()
    if set(own) != set(state_dict):
        missing, extra = sorted(set(own) - set(state_dict)), sorted(set(state_dict) - set(own))
        raise ValueError(f"the checkpoint does not match the network: missing {missing[:4]}, unexpected {extra[:4]}")
    grown = {}
    for name, new in own.items():
        old = state_dict[name]
        if old.shape == new.shape:
            grown[name] = old
            continue
        if not name.startswith("head.") or old.dim() != new.dim() or any(o > n for o, n in zip(old.shape, new.shape)):
            raise ValueError(f"'{name}' has shape {tuple(old.shape)} in the checkpoint and {tuple(new.shape)} here; only the head may grow")
        value = new.clone()
        if value.dim() == 2:
            value[:, old.shape[1]:] = 0.0  # nothing reads a new unit yet
        value[tuple(slice(0, s) for s in old.shape)] = old
        grown[name] = value
    model.load_state_dict(grown)
