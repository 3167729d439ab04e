"""The networks' passes over a mesh: its own and its mirror image's, mapped back onto the same faces.

A body's mirror image (left and right swapped in the network's axes, x -> -x) is a body too, and the
network predicts it with errors of its own. Mirrored back, its frames are a second estimate of every
face's frame and its cone votes a second set of votes: :func:`combined_frames` averages each face's two
frames, and :func:`core.learned.cone_head.detect_cones` pools the votes of both passes. It costs one more pass of the
networks (docs/network.md#mirror-pass has what it buys on the val split).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from core.learned.cone_head import ConeHead, HeadOutputs
from core.learned.network import FrameFieldNet, prepare
from core.mesh import face_frames

#: the mirror in the network's axes: the body's left and right swapped
MIRROR = np.diag([-1.0, 1.0, 1.0])


@dataclass
class NetworkPass:
    """One pass's prediction on the faces of the mesh asked about: world (u, v) (m, 3 each) in mesh units, and the
    cone head's outputs (None without a head)."""

    u: np.ndarray
    v: np.ndarray
    head: HeadOutputs | None


def mirrored(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The mesh's mirror image by :data:`MIRROR`, its faces turned so that their normals still point outwards."""
    return np.asarray(vertices, np.float64) @ MIRROR, np.asarray(faces, np.int64)[:, [0, 2, 1]]


@torch.no_grad()
def network_pass(model: FrameFieldNet, head: ConeHead | None, vertices: np.ndarray, faces: np.ndarray,
                 device: torch.device | str) -> NetworkPass:
    """The frame network (and the cone head, when given) on a mesh in the network's axes, on ``device``."""
    faces = np.asarray(faces, np.int64)
    mi = prepare(vertices, faces, model.config.spiral_length, model.config.spiral_reference)
    net, on_device = model.to(device), mi.to(device)
    outputs = None
    if head is None:
        frames_out = net(on_device)
    else:
        frames_out, features = net.with_features(on_device)
        as_np = lambda t: t.cpu().numpy().astype(np.float64)
        p, x, y = as_np(mi.p), as_np(mi.x), as_np(mi.y)
        head = head.to(device)
        inputs = head.inputs(features.cpu().numpy(), p, x, y, faces)
        out = head(torch.from_numpy(inputs).to(device)).double().cpu().numpy()
        outputs = HeadOutputs(out, p * mi.scale + mi.center, x, y, float(mi.scale))
    local = frames_out.double().cpu().numpy() * mi.scale
    fr = face_frames(np.asarray(vertices, np.float64), faces)
    return NetworkPass(fr.to_world(local[:, :2]), fr.to_world(local[:, 2:]), outputs)


def network_passes(model: FrameFieldNet, head: ConeHead | None, vertices: np.ndarray, faces: np.ndarray,
                   device: torch.device | str, mirror: bool = True) -> list[NetworkPass]:
    """:func:`network_pass` on the mesh, and with ``mirror`` on its mirror image, mapped back onto the mesh's faces."""
    passes = [network_pass(model, head, vertices, faces, device)]
    if mirror:
        other = network_pass(model, head, *mirrored(vertices, faces), device)
        passes.append(NetworkPass(other.u @ MIRROR, other.v @ MIRROR,
                                  None if other.head is None else other.head.transformed(MIRROR)))
    return passes


def combined_frames(vertices: np.ndarray, faces: np.ndarray, passes: list[NetworkPass]) -> tuple[np.ndarray, np.ndarray]:
    """World (u, v) (m, 3 each): the passes' frames averaged face by face.

    With u, v as complex numbers in the face's local frame, a frame's four directions ±u, ±v are the roots
    of z⁴ − (u² + v²) z² + u²v² (its PolyVector, Diamanti et al. 2014), the same polynomial for all eight
    signed orderings of the frame, so the frames of the passes need no matching: the coefficients are
    averaged, and the roots of the mean are the combined frame: labelled nearest the first pass's (u, v), u
    signed nearest its u, v signed for its handedness. The roots change continuously with the predictions, where an
    average of matched vectors jumps at faces whose two estimates are 45° apart.
    """
    own = passes[0]
    if len(passes) == 1:
        return own.u, own.v
    fr = face_frames(np.asarray(vertices, np.float64), np.asarray(faces, np.int64))
    def complex_of(w: np.ndarray) -> np.ndarray:
        local = fr.to_local(w)
        return local[:, 0] + 1j * local[:, 1]

    zu, zv = complex_of(own.u), complex_of(own.v)
    c2 = np.zeros(len(zu), complex)
    c0 = np.zeros(len(zu), complex)
    for one in passes:
        u2, v2 = complex_of(one.u) ** 2, complex_of(one.v) ** 2
        c2 += (u2 + v2) / len(passes)
        c0 += u2 * v2 / len(passes)
    root = np.sqrt(c2 * c2 - 4.0 * c0)
    a, b = np.sqrt(0.5 * (c2 + root)), np.sqrt(0.5 * (c2 - root))
    unit = lambda z: z / np.maximum(np.abs(z), 1e-300)
    along = lambda z, w: np.abs((unit(z) * np.conj(unit(w))).real)  # |cos| of the angle between z and w
    swap = along(a, zu) + along(b, zv) < along(b, zu) + along(a, zv)
    a, b = np.where(swap, b, a), np.where(swap, a, b)
    a = np.where((a * np.conj(zu)).real < 0, -a, a)
    hand = lambda z, w: np.sign((np.conj(z) * w).imag)
    b = np.where(hand(a, b) != hand(zu, zv), -b, b)  # b's sign, given a, is the handedness
    world = lambda z: fr.to_world(np.stack([z.real, z.imag], axis=1))
    return world(a), world(b)
