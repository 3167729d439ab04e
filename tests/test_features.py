"""Creases: detection (core.mesh.features), the curvature field following them, and quad edges on them."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
from meshes import cube, sphere, torus

from core.fields.curvature import curvature_field
from core.mesh import edge_topology, validate
from core.mesh.features import sharp_edges
from core.mesh.quadmesh import irregular_vertices, quad_edges
from core.quadrangulate import quadrangulate
from core.quality.report import hausdorff


def _subdivided(mesh: trimesh.Trimesh, size: float):
    return trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, size)


def _box():
    return _subdivided(trimesh.creation.box((1.0, 0.6, 0.3)), 0.05)


def _creases(V, F):
    mesh = validate(V, F)
    topo = edge_topology(mesh.faces)
    return mesh, topo, sharp_edges(mesh.vertices, topo, mesh.frames)


def test_cube_edges_are_the_creases():
    mesh, topo, creases = _creases(*cube(8, quads=False))
    e = mesh.vertices[topo.edges[creases]]
    on_cube_edge = lambda p: (np.isclose(np.abs(p), 0.5).sum(axis=-1) >= 2)
    assert len(creases) == 12 * 8
    assert on_cube_edge(e).all()


@pytest.mark.parametrize("build", [lambda: torus(48, 24), lambda: sphere(4)], ids=["torus", "sphere"])
def test_smooth_surfaces_have_no_creases(build):
    assert len(_creases(*build())[2]) == 0


def test_noisy_sharp_edges_are_not_creases():
    """Scattered sharp edges (noise) are not straight chains, so they are not creases."""
    V, F = sphere(4)
    n = V / np.linalg.norm(V, axis=1, keepdims=True)
    h = np.linalg.norm(V[F[:, 0]] - V[F[:, 1]], axis=1).mean()
    V = V + 0.15 * h * np.random.default_rng(0).standard_normal((len(V), 1)) * n
    mesh = validate(V, F)
    topo = edge_topology(mesh.faces)
    fr = mesh.frames
    ef = topo.edge_faces
    sharp = (fr.n[ef[:, 0]] * fr.n[ef[:, 1]]).sum(1) < np.cos(np.radians(50))
    assert sharp.sum() > 0
    assert len(sharp_edges(mesh.vertices, topo, fr)) == 0


def test_curvature_field_follows_creases():
    mesh, topo, creases = _creases(*_box())
    ff = curvature_field(mesh)
    e = topo.edges[creases]
    d = mesh.vertices[e[:, 1]] - mesh.vertices[e[:, 0]]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    for side in (0, 1):
        f = topo.edge_faces[creases, side]
        u = ff.u[f] / np.linalg.norm(ff.u[f], axis=1, keepdims=True)
        v = ff.v[f] / np.linalg.norm(ff.v[f], axis=1, keepdims=True)
        off = np.degrees(np.arccos(np.clip(np.maximum(np.abs((u * d).sum(1)), np.abs((v * d).sum(1))), 0, 1)))
        assert off.max() < 5.0


@pytest.mark.parametrize("build, tolerance, max_hausdorff", [
    (_box, 1e-4, 1e-3),  # flat sides, straight creases: quad edges lie on them
    (lambda: _subdivided(trimesh.creation.cylinder(radius=0.5, height=1.5, sections=32), 0.1), 5e-3, 5e-3),  # chords
], ids=["box", "capped-cylinder"])
def test_quads_keep_the_creases(build, tolerance, max_hausdorff):
    """Quad edges run along every crease (points sampled on the creases lie on quad edges, up to
    the chord of a curved rim), 8 valence-3 vertices are the only irregular ones (a box's corners;
    four per cap of a cylinder) and the quads stay on the surface."""
    mesh, topo, creases = _creases(*build())
    result = quadrangulate(mesh, curvature_field(mesh))
    Q, QV = result.quads, result.vertices
    assert result.report["parametrization"]["aligned_crease_edges"] == len(creases)
    assert result.report["flipped_triangles"] == 0
    irregular = irregular_vertices(Q, len(QV))
    assert set(irregular) == {3} and len(irregular[3]) == 8
    qe = quad_edges(Q)[0]
    a, b = QV[qe[:, 0]], QV[qe[:, 1]]
    e = topo.edges[creases]
    t = np.linspace(0.0, 1.0, 5)[:, None, None]
    pts = (mesh.vertices[e[:, 0]] * (1 - t) + mesh.vertices[e[:, 1]] * t).reshape(-1, 3)
    ab = b - a
    s = np.clip(((pts[:, None] - a[None]) * ab[None]).sum(-1) / (ab * ab).sum(-1)[None], 0, 1)
    dist = np.linalg.norm(pts[:, None] - (a[None] + s[..., None] * ab[None]), axis=-1).min(1)
    assert dist.max() < tolerance * mesh.bbox_diagonal()
    assert hausdorff(mesh.vertices, mesh.faces, QV, Q)["quad_to_input"] < max_hausdorff


def _coarse_box():
    """A box as a CAD exporter writes it: 12 triangles, every crease a single edge from corner to corner."""
    box = trimesh.creation.box((1.0, 0.6, 0.3))
    return np.asarray(box.vertices), np.asarray(box.faces)


def test_the_single_edge_creases_of_a_coarse_box_are_creases():
    mesh, topo, creases = _creases(*_coarse_box())
    assert len(creases) == 12
    e = mesh.vertices[topo.edges[creases]]
    assert (np.isclose(np.abs(e) / np.array([0.5, 0.3, 0.15]), 1.0).sum(axis=-1) >= 2).all()


def test_short_corner_to_corner_chains_between_curved_faces_are_not_creases():
    """The box's faces bent by a few degrees (each split at a raised midpoint): its two-edge chains still run from
    corner to corner, but between curved faces, as a finger's tip has them, so they are not creases."""
    V, F = _coarse_box()
    box = trimesh.Trimesh(V, F, process=False).subdivide()
    V = np.asarray(box.vertices).copy()
    on_face_middle = (np.isclose(np.abs(V) / np.array([0.5, 0.3, 0.15]), 1.0).sum(axis=1) == 1)
    V[on_face_middle] *= 1.03
    mesh, topo, creases = _creases(V, np.asarray(box.faces))
    assert len(creases) == 0


def test_a_coarse_box_keeps_its_shape():
    """Quad edges along the single-edge creases: the quad mesh is the box, not a box with its edges cut off. The
    eight creases of length 1 and 0.6 get iso-lines; the four of 0.3, under two quad edges (1/6), do not need one."""
    mesh, topo, creases = _creases(*_coarse_box())
    result = quadrangulate(mesh, curvature_field(mesh))
    assert result.report["parametrization"]["aligned_crease_edges"] == 8
    assert result.report["flipped_triangles"] == 0
    assert hausdorff(mesh.vertices, mesh.faces, result.vertices, result.quads)["two_sided"] < 1e-3  # of the diagonal


def test_a_strip_between_two_creases_narrower_than_the_quads_gets_one_row_across():
    """A disc 0.02 thick with quads of about 0.13: the rim between its two creases must be one quad row of its own
    width, or both creases' iso-lines round onto one and the rim folds (85 of 256 triangles did)."""
    from core.fields.curvature import thin_strips

    disc = trimesh.creation.cylinder(radius=1.0, height=0.02, sections=64)
    mesh, topo, creases = _creases(np.asarray(disc.vertices), np.asarray(disc.faces))
    faces, widths, _ = thin_strips(mesh, mesh.frames, topo)
    assert len(faces) == 128 and np.allclose(widths, 0.02)  # the rim's triangles, each against one of its creases
    field = curvature_field(mesh)
    across = np.minimum(np.linalg.norm(field.u[faces], axis=1), np.linalg.norm(field.v[faces], axis=1))
    assert np.allclose(across, 0.02)
    result = quadrangulate(mesh, field)
    assert result.report["flipped_triangles"] == 0
    assert hausdorff(mesh.vertices, mesh.faces, result.vertices, result.quads)["two_sided"] < 0.03
