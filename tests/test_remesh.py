"""core.mesh.remesh: resampling to a face count never breaks a valid mesh."""
from __future__ import annotations

import numpy as np
from meshes import sphere

import core.mesh.remesh as remesh
from core.mesh import validate


def test_is_edge_manifold():
    V, F = sphere(2)
    assert remesh.is_edge_manifold(F)
    assert not remesh.is_edge_manifold(np.vstack([F, F[:1, [0, 2, 1]]]))  # an edge now in three faces
    assert not remesh.is_edge_manifold(np.vstack([F, [[0, 0, 1]]]))


def test_a_decimation_that_breaks_the_mesh_falls_back_to_remeshing_the_input(monkeypatch):
    V, F = sphere(5)  # 20480 faces, more than 3 × the target: decimated first
    real_decimate, broken = remesh.decimate, []

    def folding_decimate(vertices, faces, target_faces, aggressiveness=7):
        v, f = real_decimate(vertices, faces, target_faces, aggressiveness)
        broken.append(True)
        return v, np.vstack([f, f[:1, [0, 2, 1]]])  # as if two thin parts were collapsed onto each other

    monkeypatch.setattr(remesh, "decimate", folding_decimate)
    U, G = remesh.isotropic_remesh(V, F, 2000)
    assert broken and remesh.is_edge_manifold(G)
    mesh = validate(U, G)  # closed, manifold, orientable: a valid mesh
    assert 1200 <= mesh.num_faces <= 3200
