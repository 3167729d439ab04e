"""A field's singular vertices (core.fields.singularities) and their place in the field JSON."""
from __future__ import annotations

import json

from meshes import sphere, torus

from core.fields.curvature import curvature_field
from core.fields.frame_field import FrameField
from core.fields.singularities import field_singularities
from core.mesh import validate
from core.pipeline import FieldRequest, compute_field
from core.quadrangulate import quadrangulate


def test_torus_field_has_no_singularities():
    mesh = validate(*torus(48, 24))
    assert field_singularities(mesh, curvature_field(mesh)) == []


def test_sphere_singularities_sum_to_euler_characteristic_and_match_the_quadrangulator():
    mesh = validate(*sphere(4))
    ff = curvature_field(mesh)
    sing = field_singularities(mesh, ff)
    assert sum(s["index"] for s in sing) == 2.0
    assert all(s["valence"] == 4 - round(4 * s["index"]) for s in sing)
    quad = quadrangulate(mesh, ff).report["singularities"]
    assert sorted((s["vertex"], s["index"]) for s in sing) == sorted((s["vertex"], s["index"]) for s in quad)


def test_computed_fields_carry_their_singularities_into_json():
    mesh = validate(*sphere(3))
    ff = compute_field(mesh, FieldRequest("curvature"))
    obj = json.loads(json.dumps(ff.to_json()))
    assert obj["singularities"] == ff.singularities and len(obj["singularities"]) >= 8
    again = FrameField.from_json(obj, mesh.frames)
    assert again.singularities == ff.singularities
