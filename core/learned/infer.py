"""Checkpoint loading and mesh -> learned frame field.

Any input resolution: the mesh is resampled (isotropic remesh) to the network's
training resolution unless it is already close to it, the network predicts a
frame per resampled face (on the mesh and on its mirror image, averaged: core.learned.passes),
the frames are lightly smoothed (core.fields.smoothing: the
network predicts each face on its own), and each input face takes the direction of the
resampled face closest to its barycenter (one facing the same way), turned into its own
tangent plane, with the size interpolated there (core.learned.transfer); on an input finer
than the network's mesh the same smoothing then evens out the patches that one frame covers.
Last, on an input finer than the network's mesh and where a cone head is shipped (models/cones.pt,
core.learned.cone_head), the field's cones are moved to the vertices nearest the cones it
predicts (core.fields.cones).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from core.fields.cones import relocate_cones
from core.fields.frame_field import FrameField
from core.fields.smoothing import smooth_frames
from core.learned.checkpoint_file import checkpoint_key, read_checkpoint
from core.learned.cone_head import DEFAULT_CONE_HEAD, ConeModel, Cones, backbone_fingerprint, detect_cones, load_cone_head
from core.learned.config import NetworkConfig
from core.learned.device import inference_device
from core.learned.network import FrameFieldNet
from core.learned.orientation import Axes, largest_piece_mask, resolve_axes
from core.learned.passes import combined_frames, network_passes
from core.learned.self_agreement import self_disagreement
from core.learned.transfer import transfer
from core.mesh import MeshError, TriMesh

DEFAULT_CHECKPOINT = Path(__file__).resolve().parents[2] / "models" / "default.pt"
CHECKPOINT_FORMAT = "quadfield.checkpoint/1"
#: inputs within this factor of the network's face count are used as they are
RESOLUTION_TOLERANCE = 1.35
#: passes of neighbour averaging of the predicted frames, and how far each pass pulls a frame, picked on the
#: validation split (the sweep's table is in docs/network.md; matching-weighted neighbours, see core.fields.smoothing)
SMOOTHING_PASSES = 3
SMOOTHING_WEIGHT = 0.5


def load_checkpoint(path: str | Path | None = None) -> tuple[FrameFieldNet, dict]:
    """(model in eval mode, metadata: config, metrics, manifest hash, training options, path)."""
    return _load(*checkpoint_key(path, DEFAULT_CHECKPOINT, "Network"))


@lru_cache(maxsize=4)
def _load(path: str, _mtime: int, _size: int) -> tuple[FrameFieldNet, dict]:
    ckpt = read_checkpoint(path, CHECKPOINT_FORMAT)
    try:
        config = NetworkConfig.from_dict(ckpt["config"])
        model = FrameFieldNet(config)
        model.load_state_dict(ckpt["state_dict"])
    except (KeyError, ValueError, RuntimeError, TypeError) as exc:
        raise MeshError("invalid_checkpoint", f"'{path}' does not match the network: {str(exc).splitlines()[0][:200]}") from None
    model.eval()
    meta = {k: v for k, v in ckpt.items() if k != "state_dict"}
    meta["path"] = path
    meta["parameters"] = int(sum(p.numel() for p in model.parameters()))
    return model, meta


def resample_for_network(mesh: TriMesh, target_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """The mesh itself when near the network's resolution, else an isotropic remesh to it."""
    n = mesh.num_faces
    if target_faces / RESOLUTION_TOLERANCE <= n <= target_faces * RESOLUTION_TOLERANCE:
        return mesh.vertices, mesh.faces
    from core.mesh.remesh import isotropic_remesh

    try:
        V, F = isotropic_remesh(mesh.vertices, mesh.faces, target_faces)
    except MeshError:  # a mesh the remesher is not run on, with its reason
        raise
    except Exception:  # the remesher's failures are C++ errors of many kinds, named by its internals
        raise MeshError("resample_failed", f"Could not resample the mesh to the network's {target_faces} faces; "
                        "use method=curvature for this mesh.") from None
    if len(F) == 0:
        raise MeshError("resample_failed", f"Resampling the mesh to {target_faces} faces produced no faces.")
    return V, F


def predict(model: FrameFieldNet, vertices: np.ndarray, faces: np.ndarray, device: str | None = None,
            mirror: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """World-space (u, v) per face of a mesh at the network's resolution (in the network's axes), in mesh units,
    computed on :func:`core.learned.device.inference_device` of ``device`` (None: QUADFIELD_DEVICE, else auto);
    with ``mirror``, averaged with the pass over the mesh's mirror image (:mod:`core.learned.passes`)."""
    passes = network_passes(model, None, vertices, faces, inference_device(device), mirror)
    return combined_frames(vertices, faces, passes)


@dataclass(frozen=True)
class RawPrediction:
    """The network's frames on the mesh it saw (the input, or its resample at the network's resolution),
    before smoothing, transfer and cone placement: what :func:`finish_field` turns into the field."""

    #: (n, 3), (m, 3): the mesh the network saw, in the input mesh's own axes
    vertices: np.ndarray
    faces: np.ndarray
    #: (m, 3) each: the predicted frames, in mesh units and the mesh's own axes
    u: np.ndarray
    v: np.ndarray
    axes: Axes
    #: the cone head used (None: none) and its predicted cones in the mesh's own axes, or why no cones are placed
    cone_model: ConeModel | None
    cones: Cones | None
    cone_note: dict
    #: :func:`core.learned.self_agreement.self_disagreement` of the prediction, None when not checked
    self_disagreement_deg: float | None


def learned_field(
    mesh: TriMesh, checkpoint: str | Path | None = None, up=None, forward=None, smoothing_passes: int = SMOOTHING_PASSES,
    axes: Axes | None = None, device: str | None = None, cones: bool = True, cone_checkpoint: str | Path | None = None,
    self_check: bool = False, mirror: bool = True,
) -> FrameField:
    """The network's frame field on every face of ``mesh`` (default checkpoint models/default.pt):
    :func:`raw_prediction`, then :func:`finish_field`.

    The network was trained on y-up bodies facing +z. ``up`` and ``forward`` name the mesh's own
    directions (a z-up scan: ``up=(0, 0, 1)``; a body facing +x: ``forward=(1, 0, 0)``); what is
    not given is estimated (:func:`core.learned.orientation.resolve_axes`), unless ``axes`` are
    passed already resolved. The mesh is turned to the network's axes for inference and the field
    turned back; its ``provenance`` records the axes. ``smoothing_passes=0`` gives the network's
    raw per-face predictions.

    ``cones``: move the field's cones to the cone head's (``cone_checkpoint``, default models/cones.pt,
    used when that file exists and was trained on this frame network) on a mesh finer than the
    network's resolution (a coarser one's vertices lie too far apart to hold a cone where it is
    predicted); ``provenance["cones"]`` says what was done.

    ``self_check``: also run the network on the mesh turned a little
    (:func:`core.learned.self_agreement.self_disagreement`, two more passes) and record how far its
    frames moved as ``provenance["self_disagreement_deg"]``.

    ``mirror``: average the network's prediction with its prediction on the mesh's mirror image
    (:mod:`core.learned.passes`; one more pass of the networks).
    """
    raw = raw_prediction(mesh, checkpoint, up, forward, axes, device, cones, cone_checkpoint, self_check, mirror)
    return finish_field(mesh, raw, smoothing_passes)


def raw_prediction(
    mesh: TriMesh, checkpoint: str | Path | None = None, up=None, forward=None, axes: Axes | None = None,
    device: str | None = None, cones: bool = True, cone_checkpoint: str | Path | None = None, self_check: bool = False,
    mirror: bool = True,
) -> RawPrediction:
    """The network's frames (and the cone head's cones) on ``mesh`` resampled to the network's resolution,
    with the self-disagreement when ``self_check``; the arguments are :func:`learned_field`'s. A caller that
    may not keep the prediction (method=auto) decides on it here, before the smoothing, transfer and cone
    placement of :func:`finish_field`."""
    model, _ = load_checkpoint(checkpoint)
    axes = axes if axes is not None else resolve_axes(mesh, up, forward)
    cone_model, note = _cone_model(model, mesh, cones, cone_checkpoint)
    R = axes.rotation
    V, F = resample_for_network(mesh, model.config.target_faces)
    turned = V @ R.T  # in the network's axes
    on = inference_device(device)
    passes = network_passes(model, None if cone_model is None else cone_model.head, turned, F, on, mirror)
    u, v = combined_frames(turned, F, passes)
    found = None
    if cone_model is not None:
        found = detect_cones([one.head for one in passes], cone_model.detection)
        found.positions = found.positions @ R
    disagreement = None
    if self_check:  # single passes, turned and not: the disagreement of the network itself
        body = largest_piece_mask(mesh if F is mesh.faces else TriMesh(V, F))  # the mesh's cached areas where it is not resampled
        own = passes[0]
        disagreement = self_disagreement(lambda W: predict(model, W, F, device, mirror=False), turned, own.u, own.v, body)
    return RawPrediction(V, F, u @ R, v @ R, axes, cone_model, found, note, disagreement)


def finish_field(mesh: TriMesh, raw: RawPrediction, smoothing_passes: int = SMOOTHING_PASSES) -> FrameField:
    """The field on ``mesh``'s faces from :func:`raw_prediction`: the frames smoothed, carried to the input's
    faces where the network saw a resample (and smoothed again on a finer input), and the cones placed."""
    V, F = raw.vertices, raw.faces
    u, v = smooth_frames(V, F, raw.u, raw.v, smoothing_passes, SMOOTHING_WEIGHT)
    if V is mesh.vertices and F is mesh.faces:
        field = FrameField.from_world(mesh.frames, u, v)
    else:
        field = transfer(V, F, u, v, mesh)
        if mesh.num_faces > len(F):
            # a finer input holds each resampled face's frame on a patch of its faces: even the patches out
            u, v = smooth_frames(mesh.vertices, mesh.faces, field.u, field.v, smoothing_passes, SMOOTHING_WEIGHT)
            field = FrameField.from_world(field.frames, u, v)
    placed = raw.cone_note
    if raw.cone_model is not None:
        field, placed = place_cones(mesh, field, raw.cones, raw.cone_model)
    field.provenance = {"method": "learned", "axes": raw.axes.to_json(), "cones": placed}
    if raw.self_disagreement_deg is not None:
        field.provenance["self_disagreement_deg"] = raw.self_disagreement_deg
    return field


def _cone_model(model: FrameFieldNet, mesh: TriMesh, cones: bool, path: str | Path | None) -> tuple[ConeModel | None, dict]:
    """The cone head to use (None: none), and the provenance note of why not."""
    if not cones:
        return None, {"placed": False, "reason": "not asked for"}
    if mesh.num_faces <= model.config.target_faces * RESOLUTION_TOLERANCE:
        return None, {"placed": False, "reason": f"the mesh is not finer than the network's {model.config.target_faces} faces, "
                      "too coarse to hold the cones where they are predicted"}
    if path is None and not DEFAULT_CONE_HEAD.is_file():
        return None, {"placed": False, "reason": "no cone head is installed"}
    cone_model = load_cone_head(path)
    if cone_model.backbone != _fingerprint(model):
        if path is not None:
            raise MeshError("invalid_checkpoint", f"The cone head '{path}' was trained on another frame network.")
        return None, {"placed": False, "reason": "the cone head was trained on another frame network"}
    return cone_model, {}


@lru_cache(maxsize=4)
def _fingerprint(model: FrameFieldNet) -> str:
    return backbone_fingerprint(model)


def place_cones(mesh: TriMesh, field: FrameField, cones: Cones, cone_model: ConeModel) -> tuple[FrameField, dict]:
    """``field`` with its cones moved to the mesh vertices nearest the predicted ``cones``, and the
    provenance record of what moved."""
    from scipy.spatial import cKDTree

    if len(cones) == 0:
        return field, {"placed": True, "predicted": 0, "moved": 0, "left": 0}
    targets = np.asarray(cKDTree(mesh.vertices).query(cones.positions)[1], np.int64)
    reach = cone_model.reach * float(np.sqrt(mesh.frames.area.sum()))
    moved, move = relocate_cones(mesh, field, targets, cones.index4, reach, cone_model.hold)
    return moved, {"placed": True, "predicted": len(cones), "moved": move.moved, "left": move.left}
