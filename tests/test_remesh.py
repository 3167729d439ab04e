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


def test_a_needle_is_refused_before_its_split_takes_minutes_and_gigabytes(monkeypatch):
    import pytest

    from core.mesh import MeshError

    V, F = sphere(2)
    needle = V * [1e4, 1.0, 1.0]  # its longest edges are hundreds of target edge lengths
    h = remesh.edge_length_for_faces(needle, F, 8000)
    assert remesh.split_face_count(needle, F, 2.0 * h) > remesh.MAX_SPLIT_FACES
    monkeypatch.setattr("trimesh.remesh.subdivide_to_size", lambda *a, **k: pytest.fail("split a mesh it should refuse"))
    with pytest.raises(MeshError, match="needle") as err:
        remesh.isotropic_remesh(needle, F, 8000)
    assert err.value.code == "resample_failed"
    monkeypatch.undo()
    # a stretch the split can afford is still remeshed
    V2, F2 = remesh.isotropic_remesh(V * [30.0, 1.0, 1.0], F, 2000)
    assert 1000 < len(F2) < 4000 and remesh.is_edge_manifold(F2)


def test_split_face_count_is_four_per_halving():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    F = np.array([[0, 1, 2]])
    assert remesh.split_face_count(V, F, 2.0) == 1  # short enough already
    assert remesh.split_face_count(V, F, 0.5) == 16  # the √2 edge needs two halvings
