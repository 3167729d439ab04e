"""The frame-field network (paper §3.2): PointNet global + SpiralNet local + MLP.

* Global G: PointNet without alignment nets — shared fully connected layers with
  ReLU on every vertex's (position, normal), max-pooled; run once per mesh.
* Local L: three vertex spiral layers and one triangle spiral layer (a spiral layer
  is one fully connected layer over the k gathered features of a spiral). The input
  positions are centred on the spiral's centre (the barycenter for triangle
  spirals); normals are used as they are.
* P: MLP on [L(f), G, p_f, x_f, y_f, n_f] -> (u_f, v_f) in the face's local frame.

Meshes enter through :func:`prepare`, which centres them and scales them to unit
surface area, so the network sees the same sizes whatever the input's units; the
predicted vectors are scaled back by the same factor.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from core.learned.config import DEFAULT_LENGTH, NetworkConfig
from core.learned.spirals import spirals
from core.mesh import face_frames


@dataclass
class MeshInput:
    """Everything the network reads from one mesh, normalised to unit area, as tensors."""

    positions: torch.Tensor  # (n,3)
    normals: torch.Tensor  # (n,3)
    vertex_spirals: torch.Tensor  # (n,k) long
    triangle_spirals: torch.Tensor  # (m,k) long
    p: torch.Tensor  # (m,3) barycenters
    x: torch.Tensor
    y: torch.Tensor
    n: torch.Tensor
    scale: float = 1.0  # mesh units per normalised unit
    center: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def num_faces(self) -> int:
        return int(self.p.shape[0])

    def to(self, device) -> MeshInput:
        move = lambda t: t.to(device)
        return MeshInput(move(self.positions), move(self.normals), move(self.vertex_spirals), move(self.triangle_spirals),
                         move(self.p), move(self.x), move(self.y), move(self.n), self.scale, self.center)

    def rotated(self, R: torch.Tensor) -> MeshInput:
        """The same mesh rotated by R (3×3): spirals and local coordinates are unchanged."""
        R = R.to(self.positions)
        rot = lambda t: t @ R.T
        return MeshInput(rot(self.positions), rot(self.normals), self.vertex_spirals, self.triangle_spirals,
                         rot(self.p), rot(self.x), rot(self.y), rot(self.n), self.scale, self.center)


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (unit; zero only for isolated vertices)."""
    cross = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    acc = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(acc, faces[:, k], cross)
    return acc / np.maximum(np.linalg.norm(acc, axis=1, keepdims=True), 1e-300)


def normalisation(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, float]:
    """(area-weighted centroid, sqrt of surface area): the mesh maps to unit area around 0."""
    fr = face_frames(vertices, faces)
    total = float(fr.area.sum())
    if not total > 0:
        raise ValueError("mesh has zero surface area")
    return (fr.p * fr.area[:, None]).sum(0) / total, float(np.sqrt(total))


def prepare(vertices: np.ndarray, faces: np.ndarray, spiral_length: int = DEFAULT_LENGTH, spiral_reference=None) -> MeshInput:
    """Normalise a mesh and compute its spirals, normals and frames for the network."""
    vertices = np.asarray(vertices, np.float64)
    faces = np.asarray(faces, np.int64)
    center, scale = normalisation(vertices, faces)
    V = (vertices - center) / scale
    vs, ts = spirals(faces, len(V), spiral_length, V, spiral_reference)
    fr = face_frames(V, faces)
    t = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32)
    return MeshInput(t(V), t(vertex_normals(V, faces)), torch.as_tensor(vs), torch.as_tensor(ts),
                     t(fr.p), t(fr.x), t(fr.y), t(fr.n), scale, center)


class SpiralLayer(nn.Module):
    """One fully connected layer over the k features gathered along each spiral."""

    def __init__(self, in_features: int, out_features: int, k: int, activate: bool = True):
        super().__init__()
        self.linear = nn.Linear(in_features * k, out_features)
        self.activate = activate

    def forward(self, gathered: torch.Tensor) -> torch.Tensor:  # (s, k, c)
        out = self.linear(gathered.reshape(gathered.shape[0], -1))
        return torch.relu(out) if self.activate else out


def _mlp(widths: list[int], last_relu: bool) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(widths) - 1):
        layers.append(nn.Linear(widths[i], widths[i + 1]))
        if i < len(widths) - 2 or last_relu:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class FrameFieldNet(nn.Module):
    """Per-triangle (u, v) in local coordinates from a :class:`MeshInput`."""

    def __init__(self, config: NetworkConfig):
        super().__init__()
        self.config = config
        k = config.spiral_length
        head_in = 12  # p, x, y, n
        if config.use_global:
            self.global_net = _mlp([6, *config.global_widths], last_relu=True)
            head_in += config.global_widths[-1]
        if config.use_local:
            w = config.vertex_widths
            self.vertex_layers = nn.ModuleList(
                [SpiralLayer(6, w[0], k), SpiralLayer(w[0], w[1], k), SpiralLayer(w[1], w[2], k)]
            )
            self.triangle_layer = SpiralLayer(w[2] + (9 if config.local_frame else 3), config.triangle_width, k)
            head_in += config.triangle_width
        outputs = (6 if config.predict_world else 4) + (4 if config.local_frame and config.predict_world else 0)
        self.head = _mlp([head_in, *config.head_widths, outputs], last_relu=False)

    def forward(self, mesh: MeshInput, face_ids: torch.Tensor | None = None) -> torch.Tensor:
        """(m', 4) = (u_x, u_y, v_x, v_y) in normalised units for ``face_ids`` (default all faces)."""
        return self.frames_from(self.head(self.head_input(mesh, face_ids)), mesh, face_ids)

    def with_features(self, mesh: MeshInput) -> tuple[torch.Tensor, torch.Tensor]:
        """(m, 4) frames as :meth:`forward` gives them, and (m, c) per-face features: the head's input and
        its last hidden layer, which the cone head (core.learned.cone_head) reads."""
        head_in = self.head_input(mesh)
        hidden = self.head[:-1](head_in)
        return self.frames_from(self.head[-1](hidden), mesh), torch.cat([head_in, hidden], 1)

    def head_input(self, mesh: MeshInput, face_ids: torch.Tensor | None = None) -> torch.Tensor:
        """[L(f), G, p_f, x_f, y_f, n_f] per face of ``face_ids`` (default all faces)."""
        sel = (lambda t: t) if face_ids is None else (lambda t: t[face_ids])
        p = sel(mesh.p)
        parts = []
        x, y, n = sel(mesh.x), sel(mesh.y), sel(mesh.n)
        if self.config.use_local:
            parts.append(self.local_features(mesh, sel(mesh.triangle_spirals), p, (x, y, n)))
        if self.config.use_global:
            g = self.global_net(torch.cat([mesh.positions, mesh.normals], 1)).max(0).values
            parts.append(g.expand(p.shape[0], -1))
        parts += [p, x, y, n]
        return torch.cat(parts, 1)

    def frames_from(self, head_out: torch.Tensor, mesh: MeshInput, face_ids: torch.Tensor | None = None) -> torch.Tensor:
        """The head's raw outputs -> (m', 4) local (u, v) in normalised units."""
        out = head_out * self.config.size_unit
        if not self.config.predict_world:
            return out
        sel = (lambda t: t) if face_ids is None else (lambda t: t[face_ids])
        x, y = sel(mesh.x), sel(mesh.y)
        u, v = out[:, :3], out[:, 3:6]
        local = torch.stack([(u * x).sum(1), (u * y).sum(1), (v * x).sum(1), (v * y).sum(1)], 1)
        return local + out[:, 6:] if self.config.local_frame else local

    def local_features(self, mesh: MeshInput, tri_spirals: torch.Tensor, barycenters: torch.Tensor, frames=None) -> torch.Tensor:
        vs = mesh.vertex_spirals
        pos, nrm = mesh.positions, mesh.normals
        c = self.config.local_position_scale
        h = torch.cat([(pos[vs] - pos[:, None, :]) * c, nrm[vs]], 2)
        h = self.vertex_layers[0](h)
        for layer in self.vertex_layers[1:]:
            h = layer(h[vs])
        offsets = (pos[tri_spirals] - barycenters[:, None, :]) * c
        parts = [h[tri_spirals], offsets]
        if self.config.local_frame:
            # the same offsets and the neighbours' normals in each face's (x, y, n) frame
            axes = torch.stack(frames, 1)  # (m', 3 axes, 3)
            parts += [offsets @ axes.transpose(1, 2), nrm[tri_spirals] @ axes.transpose(1, 2)]
        return self.triangle_layer(torch.cat(parts, 2))


def num_parameters(model: nn.Module) -> int:
    return int(sum(p.numel() for p in model.parameters()))
