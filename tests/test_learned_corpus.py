"""The learned method on meshes a user brings: each row gives a valid quad mesh of about the expected size,
with as many pieces as the input, closed iff the input is.

The rows are made in code from the MakeHuman body and simple shapes: upright and turned bodies, a body with
separate spheres (eyeballs), a body standing on a box, a body with a hole, a coarse 1k-face body, a 1M-face body, a body with
duplicated vertices, a torus (genus 1, not a body), a genus-2 figure and a 20-triangle CAD part. With no method named (auto), a z-up
body and a body on a box get the learned field in their own axes, a cube and a sphere (far from any body)
the curvature field, and so does the genus-2 figure, which lies as near the training bodies as the farthest
test bodies but for which no two of the orientation networks' four votes agree.
"""
from __future__ import annotations

import numpy as np
import pytest
from meshes import cube, l_prism, sphere, torus

from core.learned.self_agreement import MAX_SELF_DISAGREEMENT_DEG
from core.mesh import validate
from core.mesh.quadmesh import face_components
from core.mesh.remesh import isotropic_remesh
from core.mesh.rotation import axis_rotation
from core.pipeline import FieldRequest, QuadRequest, run
from training.expert_body import body_triangles
from training.nonbodies import double_torus

pytestmark = [pytest.mark.slow, pytest.mark.usefixtures("makehuman_body")]

#: the quad count may move within these factors of the expected one
BOUNDS = (0.8, 1.25)


def _body():
    return body_triangles(20000)


def _turned():
    V, F = _body()
    return V @ axis_rotation(np.array([0.6, 0.0, 0.8]), 1.2).T, F


def _with_spheres():
    V, F = _body()
    s, t = sphere(3)
    s = 0.4 * s
    return np.vstack([V, s + [1.0, 7.5, 1.5], s + [-1.0, 7.5, 1.5]]), np.vstack([F, t + len(V), t + len(V) + len(s)])


def _on_a_box():
    V, F = _body()
    c, t = cube(8, quads=False)
    return np.vstack([V, c * [6.0, 0.5, 3.0] + [0.0, -8.7, 0.0]]), np.vstack([F, t + len(V)])


def _with_a_hole():
    V, F = _body()
    top = np.argsort(V[F].mean(axis=1)[:, 1])[-40:]  # the crown of the head
    return V, np.delete(F, top, axis=0)


def _coarse():
    return isotropic_remesh(*_body(), 1000)


def _duplicated_vertices():
    V, F = _body()
    F = F.copy()
    F[:50] = np.where(F[:50] < 100, F[:50] + len(V), F[:50])  # the first faces use copies of their vertices
    return np.vstack([V, V[:100]]), F


def _torus():
    return torus(64, 32)


def _million():
    import trimesh

    V, F = trimesh.remesh.subdivide(*body_triangles(62500))  # each split into four: 989k faces
    return trimesh.remesh.subdivide(V, F)


def _z_up():
    V, F = _body()
    return V @ np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]).T, F  # Blender's axes: y -> z, z -> -y


#: name -> (mesh, expected quads); counts measured at the current code with OMP_NUM_THREADS=1
CASES = {
    "body20k": (_body, 48159),
    "turned-body": (_turned, 48093),
    "body+2-spheres": (_with_spheres, 73646),
    "body-on-a-box": (_on_a_box, 62944),
    "body-with-a-hole": (_with_a_hole, 49519),
    "coarse-body-1k": (_coarse, 33115),  # the field keeps the expert's sizes: far more quads than triangles
    "duplicated-vertices": (_duplicated_vertices, 48159),
    "torus": (_torus, 19046),
    "genus-2": (double_torus, 21414),
    # each of its 20 triangles gets one frame, which the map cannot follow around the corners (holes it cannot
    # close): made again on the mesh split 4-to-1 (report["refined"])
    "L-prism-20-triangles": (l_prism, 28653),
    "body-1M-faces": (_million, 54150),  # about 2.5 minutes and 4 GB: the input's resolution barely moves the size
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_learned_method_gives_the_expected_outcome(name):
    build, expected = CASES[name]
    mesh = validate(*build())
    out = run(mesh, FieldRequest("learned"), QuadRequest())
    pieces, _ = face_components(mesh.faces, len(mesh.vertices))
    topology, hausdorff = out.quality["topology"], out.quality["hausdorff"]
    assert topology["manifold_edges"] and topology["consistently_oriented"]
    assert topology["components"] == pieces
    assert topology["closed"] == (not len(mesh.topology.boundary_edges))
    assert hausdorff["quad_to_input"] <= 0.01
    assert BOUNDS[0] * expected <= len(out.quads) <= BOUNDS[1] * expected, len(out.quads)


#: name -> (mesh, the method auto uses, the up direction it finds for a body)
AUTO_CASES = {
    "z-up-body": (_z_up, "learned", (0.0, 0.0, 1.0)),
    "body-on-a-box": (_on_a_box, "learned", (0.0, 1.0, 0.0)),  # the pieces are sampled together
    "cube": (lambda: cube(16, quads=False), "curvature", None),
    "sphere": (lambda: sphere(4), "curvature", None),
    "genus-2": (double_torus, "curvature", None),
}


@pytest.mark.parametrize("name", sorted(AUTO_CASES))
def test_auto_picks_the_method_by_body_likeness_vote_agreement_and_self_agreement(name):
    build, method, up = AUTO_CASES[name]
    mesh = validate(*build())
    out = run(mesh, FieldRequest("auto"), QuadRequest(quality=False))
    provenance = out.field.provenance
    assert provenance["method"] == method and provenance["requested"] == "auto"
    assert ("fallback" in provenance) == (method == "curvature")
    if method == "learned":  # the box under a body's feet is not counted: the check reads the largest piece
        assert provenance["self_disagreement_deg"] <= MAX_SELF_DISAGREEMENT_DEG
    if up is not None:
        assert np.degrees(np.arccos(np.dot(provenance["axes"]["up"], up))) < 10.0
    assert len(out.quads) > 1000 and out.report["checks"]["manifold_edges"]
