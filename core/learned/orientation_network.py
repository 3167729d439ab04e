"""The orientation estimator's network: a PointNet that regresses a rotation.

Input: a body's surface samples, centred and scaled (:func:`core.learned.orientation.point_set`),
as (B, P, 6) points with their normals. Output: (B, 3, 3) rotations R whose rows are the body's
right, up and forward directions in the input's coordinates, so that ``R @ p`` takes a point to
the frame-field network's axes (y-up, facing +z).

    h_i = MLP(x_i, n_i)  (shared over points),   g = max_i h_i,   (a, b) = MLP(g),
    up = a / |a|,   forward = (b - (b·up) up) / |...|,   right = up × forward

(the continuous six-number rotation representation of Zhou et al. 2019: two vectors and
Gram–Schmidt, so that every output is a proper rotation and the map has no jumps).

:class:`PelvisLocator` is the same PointNet with a head of three numbers: where the body's pelvis
(the midpoint of its hip joints) lies, in the input's coordinates.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn


@dataclass(frozen=True)
class OrientationConfig:
    """Widths of the per-point MLP and of the head, and the number of surface samples per body."""

    point_widths: tuple[int, ...] = (64, 128, 256)
    head_widths: tuple[int, ...] = (256, 128)
    points: int = 512

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict) -> OrientationConfig:
        return cls(tuple(d["point_widths"]), tuple(d["head_widths"]), int(d["points"]))


def rotation_from_vectors(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(B, 3) up and forward guesses -> (B, 3, 3) rotations with rows (right, up, forward)."""
    up = nn.functional.normalize(a, dim=-1)
    forward = nn.functional.normalize(b - (b * up).sum(-1, keepdim=True) * up, dim=-1)
    right = torch.cross(up, forward, dim=-1)
    return torch.stack([right, up, forward], dim=-2)


def _mlp(widths: list[int], last_activation: bool) -> nn.Sequential:
    layers: list[nn.Module] = []
    for k, (w_in, w_out) in enumerate(zip(widths[:-1], widths[1:])):
        layers.append(nn.Linear(w_in, w_out))
        if last_activation or k < len(widths) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class PointNet(nn.Module):
    """(B, P, 6) centred, scaled points with normals -> (B, outputs): a per-point MLP, max-pooled, then an MLP."""

    def __init__(self, config: OrientationConfig, outputs: int):
        super().__init__()
        self.config = config
        self.points = _mlp([6, *config.point_widths], last_activation=True)
        self.head = _mlp([config.point_widths[-1], *config.head_widths, outputs], last_activation=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.points(x).amax(dim=1))


class OrientationNet(PointNet):
    """(B, P, 6) centred, scaled points with normals -> (B, 3, 3) rotations to the network's axes."""

    def __init__(self, config: OrientationConfig = OrientationConfig()):
        super().__init__(config, 6)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = super().forward(x)
        return rotation_from_vectors(out[:, :3], out[:, 3:])


class PelvisLocator(PointNet):
    """(B, P, 6) centred, scaled points with normals -> (B, 3) the pelvis's position among them."""

    def __init__(self, config: OrientationConfig = OrientationConfig()):
        super().__init__(config, 3)
