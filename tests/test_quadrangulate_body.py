"""The MakeHuman body "GTF" rebuild: quadrangulate T with Q's GT field, compare with Q."""
import pytest
from meshes import MAKEHUMAN, body_q, body_triangles

from core.fields.gt import gt_field
from core.mesh import validate
from core.quadrangulate import quadrangulate
from core.quality.edge_flow import structure_report
from core.quality.report import hausdorff

pytestmark = [pytest.mark.slow, pytest.mark.skipif(not MAKEHUMAN.exists(), reason="MakeHuman assets not available")]


@pytest.fixture(scope="module")
def rebuild():
    Qv, Qf = body_q()
    mesh = validate(*body_triangles(40000))
    field = gt_field(mesh.vertices, mesh.faces, Qv, Qf)
    result = quadrangulate(mesh, field)
    return mesh, result, structure_report(result.vertices, result.quads, Qv, Qf)


def test_body_rebuild_is_a_valid_closed_quad_mesh(rebuild):
    mesh, result, _ = rebuild
    checks = result.report["checks"]
    assert checks["manifold_edges"] and checks["consistently_oriented"] and checks["closed"]
    assert checks["euler_characteristic"] == 2
    assert hausdorff(mesh.vertices, mesh.faces, result.vertices, result.quads)["quad_to_input"] <= 0.01
    # the field's own sizes: about as many quads as Q (53512)
    assert 0.85 * 53512 <= len(result.quads) <= 1.15 * 53512


def test_body_rebuild_matches_the_expert_structure(rebuild):
    _, result, rep = rebuild
    print(rep)
    assert rep["reference_irregular_vertices"] == 320
    assert abs(rep["irregular_vertices"] - 320) <= 0.25 * 320
    assert rep["edge_angle_mean_deg"] <= 4.0
