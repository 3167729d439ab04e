"""Frame-field losses (paper §3.3).

Predictions and targets are (m, 4) tensors (u_x, u_y, v_x, v_y) in each face's
local frame. Per triangle the loss is direction + weight × size, summed over u and
v, minimised over the orderings (u,v)~(û,v̂) and (v,u)~(û,v̂), then averaged.

Direction losses compare unit vectors with π-symmetry (doubled angle):
von Mises 1 − exp(κ(2(y·ŷ)² − 2)) = 1 − exp(κ(cos 2θ − 1)), and complex cosine
1 − Re(y² · conj(ŷ²)) = 1 − cos 2θ. Size losses: |‖u‖ − ‖û‖| (absolute) or
|‖u‖ − ‖û‖| / ‖û‖ (relative).
"""
from __future__ import annotations

from dataclasses import dataclass

import torch

from training.loss_names import LOSS_NAMES

EPS = 1e-12


def _unit(a: torch.Tensor) -> torch.Tensor:
    return a / a.norm(dim=-1, keepdim=True).clamp_min(EPS)


def von_mises(y: torch.Tensor, y_hat: torch.Tensor, kappa: float = 1.0) -> torch.Tensor:
    """Per-row von Mises loss with doubled frequency: 0 for parallel or antiparallel, max at 90°."""
    c = (_unit(y) * _unit(y_hat)).sum(-1)
    return 1.0 - torch.exp(kappa * (2.0 * c * c - 2.0))


def complex_cosine(y: torch.Tensor, y_hat: torch.Tensor) -> torch.Tensor:
    """Per-row 1 − Re(y² · conj(ŷ²)) of unit vectors read as complex numbers: 1 − cos 2θ."""
    a, b = _unit(y), _unit(y_hat)
    a2 = torch.stack([a[..., 0] ** 2 - a[..., 1] ** 2, 2 * a[..., 0] * a[..., 1]], -1)
    b2 = torch.stack([b[..., 0] ** 2 - b[..., 1] ** 2, 2 * b[..., 0] * b[..., 1]], -1)
    return 1.0 - (a2 * b2).sum(-1)


def absolute_size(y: torch.Tensor, y_hat: torch.Tensor) -> torch.Tensor:
    return (y.norm(dim=-1) - y_hat.norm(dim=-1)).abs()


def relative_size(y: torch.Tensor, y_hat: torch.Tensor) -> torch.Tensor:
    target = y_hat.norm(dim=-1)
    return (y.norm(dim=-1) - target).abs() / target.clamp_min(EPS)


@dataclass(frozen=True)
class FrameLoss:
    """A named combination: direction ('vm' or 'cc') + size ('rel' or 'abs')."""

    direction: str = "vm"
    size: str = "rel"
    kappa: float = 1.0
    size_weight: float = 1.0

    @classmethod
    def named(cls, name: str, kappa: float = 1.0, size_weight: float = 1.0) -> FrameLoss:
        if name not in LOSS_NAMES:
            raise ValueError(f"unknown loss '{name}'; choose one of {', '.join(LOSS_NAMES)}")
        d, s = name.split("-")
        return cls(d, s, kappa, size_weight)

    def pair(self, y: torch.Tensor, y_hat: torch.Tensor) -> torch.Tensor:
        """Per-row loss of one vector against one target vector."""
        dir_loss = von_mises(y, y_hat, self.kappa) if self.direction == "vm" else complex_cosine(y, y_hat)
        size_loss = relative_size(y, y_hat) if self.size == "rel" else absolute_size(y, y_hat)
        return dir_loss + self.size_weight * size_loss

    def per_face(self, pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """(m,) loss, minimised over the two orderings of the frame's vectors."""
        u, v = pred[:, :2], pred[:, 2:]
        gu, gv = target[:, :2], target[:, 2:]
        same = self.pair(u, gu) + self.pair(v, gv)
        swap = self.pair(v, gu) + self.pair(u, gv)
        return torch.minimum(same, swap)

    def __call__(self, pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """Batch mean of :meth:`per_face`."""
        return self.per_face(pred, target).mean()
