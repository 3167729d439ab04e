"""Layout score of a quad mesh against the expert's: properties it must have, and `quadfield score`."""
import json
import subprocess
import sys

import numpy as np
import pytest
from meshes import MAKEHUMAN, body_q, cube, grid, torus

from core.mesh.quadmesh import write_obj
from core.mesh.subdivide import catmull_clark
from core.quality.layout_score import layout_score, median_edge_length


def _rotated_in_plane(V: np.ndarray, degrees: float) -> np.ndarray:
    """Vertices turned about the z axis through their centre (in the z = 0 plane)."""
    a = np.radians(degrees)
    R = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    c = V.mean(0)
    return (V - c) @ R.T + c


def _recalls(score) -> list[tuple[float, float | None, float | None]]:
    return [(m.radius_edges, m.recall, m.precision) for m in score.singularities]


def test_a_mesh_against_itself_is_perfect():
    V, Q = cube(6)
    s = layout_score(V, Q, V, Q)
    assert _recalls(s) == [(2.0, 1.0, 1.0), (4.0, 1.0, 1.0)]
    assert s.edge_flow.p90_deg < 1e-6 and s.edge_flow.mean_deg < 1e-6
    assert s.density.median_abs_log2 == 0.0 and s.density.p90_abs_log2 == 0.0
    assert s.quad_ratio == 1.0 and s.quads == s.expert_quads == len(Q)
    assert s.hausdorff_rel < 1e-12
    assert s.irregular_by_valence == s.expert_irregular_by_valence == {3: 8}


def test_no_expert_singularities_leaves_recall_undefined():
    V, Q = grid(6, 5)
    s = layout_score(V, Q, V, Q)
    assert _recalls(s) == [(2.0, None, None), (4.0, None, None)]
    assert s.irregular_by_valence == {}


def test_a_grid_turned_45_degrees_in_its_plane_flows_at_45():
    V, Q = grid(12, 12)
    turned = _rotated_in_plane(V, 45.0)
    s = layout_score(turned, Q, V, Q)
    assert abs(s.edge_flow.mean_deg - 45.0) < 1e-6 and abs(s.edge_flow.p90_deg - 45.0) < 1e-6
    assert s.density.p90_abs_log2 < 1e-9  # same sizes, only turned
    small = layout_score(_rotated_in_plane(V, 10.0), Q, V, Q)
    assert abs(small.edge_flow.median_deg - 10.0) < 1e-6


def test_a_far_singularity_drops_recall_and_precision():
    V, Q = cube(6)
    h = median_edge_length(V, Q)
    corner = int(np.argmax(V.sum(1)))  # (+½, +½, +½), valence 3
    outward = V[corner] / np.linalg.norm(V[corner])
    near = V.copy()
    near[corner] += 3.0 * h * outward  # beyond 2 median edge lengths, within 4
    far = V.copy()
    far[corner] += 50.0 * h * outward
    assert _recalls(layout_score(near, Q, V, Q)) == [(2.0, 7 / 8, 7 / 8), (4.0, 1.0, 1.0)]
    s = layout_score(far, Q, V, Q)
    assert _recalls(s) == [(2.0, 7 / 8, 7 / 8), (4.0, 7 / 8, 7 / 8)]
    assert s.hausdorff_rel > 10 * h / np.sqrt(3)


def test_density_fidelity_ignores_global_scale_but_not_grading():
    G, GQ = grid(16, 16)
    H, HQ = grid(32, 32)
    finer = layout_score(0.5 * H, HQ, G, GQ)  # the same square with edges half as long
    assert finer.quad_ratio == 4.0
    assert finer.density.p90_abs_log2 < 1e-9
    graded = G.copy()
    graded[:, 0] = 16.0 * (G[:, 0] / 16.0) ** 2  # edges from 1/16 to 31/16 along x
    s = layout_score(graded, GQ, G, GQ)
    assert s.density.p90_abs_log2 > 0.5 and s.density.median_abs_log2 > 0.25
    assert s.edge_flow.p90_deg < 1e-6  # grading keeps the directions


@pytest.mark.slow
@pytest.mark.skipif(not MAKEHUMAN.exists(), reason="MakeHuman assets not available")
def test_makehuman_expert_against_its_catmull_clark_step():
    QV, QF = body_q()
    s = layout_score(*catmull_clark(QV, QF), QV, QF)
    assert s.quad_ratio == 4.0
    assert s.irregular_by_valence == s.expert_irregular_by_valence == {3: 164, 5: 156}
    assert _recalls(s) == [(2.0, 1.0, 1.0), (4.0, 1.0, 1.0)]
    assert s.edge_flow.median_deg < 2.0 and s.edge_flow.p90_deg < 5.0
    assert s.density.median_abs_log2 < 0.05 and s.density.p90_abs_log2 < 0.2
    assert s.hausdorff_rel < 1e-3


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "core.cli", "score", *args], capture_output=True, text=True, timeout=120)


def test_cli_prints_the_score_as_json(tmp_path):
    V, Q = cube(4)
    write_obj(tmp_path / "expert.obj", V, Q)
    write_obj(tmp_path / "ours.obj", *catmull_clark(V, Q))
    proc = _cli(str(tmp_path / "ours.obj"), "--expert", str(tmp_path / "expert.obj"))
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert set(out) == {"quads", "expert_quads", "quad_ratio", "edge_flow", "irregular_by_valence",
                        "expert_irregular_by_valence", "singularities", "density", "hausdorff_rel"}
    assert set(out["edge_flow"]) == {"mean_deg", "median_deg", "p90_deg"}
    assert set(out["density"]) == {"median_abs_log2", "p90_abs_log2"}
    assert out["quad_ratio"] == 4.0 and out["irregular_by_valence"] == {"3": 8}
    assert [m["radius_edges"] for m in out["singularities"]] == [2.0, 4.0]


def test_cli_missing_file_is_one_line_and_exit_2(tmp_path):
    V, Q = cube(2)
    write_obj(tmp_path / "expert.obj", V, Q)
    proc = _cli(str(tmp_path / "missing.obj"), "--expert", str(tmp_path / "expert.obj"))
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and "missing.obj" in proc.stderr
    assert proc.stdout == ""


def _torus_sample_with_q(path, n_major: int, n_minor: int) -> None:
    """A triangulated torus with its GT from, and its expert Q = a coarser quad torus."""
    from core.fields.gt import gt_field

    qv, qf = torus(16, 8, quads=True)
    tv, tf = torus(n_major, n_minor)
    ff = gt_field(tv, tf, qv, qf)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, tri_vertices=tv.astype(np.float32), tri_faces=tf.astype(np.int32),
             gt_u=ff.u.astype(np.float32), gt_v=ff.v.astype(np.float32),
             quad_vertices=qv.astype(np.float32), quad_faces=qf.astype(np.int32), subject="test-s0000")


@pytest.mark.slow
def test_evaluate_scores_the_layout_of_each_method_where_samples_store_q(tmp_path):
    from training.evaluate import evaluate

    _torus_sample_with_q(tmp_path / "ds" / "test" / "a.npz", 40, 20)
    (tmp_path / "ds" / "manifest.json").write_text(json.dumps({"splits": {"test": ["test/a.npz"]}}))
    upright = evaluate(None, tmp_path / "ds", "test", tmp_path / "a", threads=1)
    for method in ("learned", "curvature"):
        lay = upright["summary"][method]["layout"]
        assert lay["samples"] == 1 and lay["failed"] == 0
        assert set(lay["mean"]) == set(upright["per_sample"][0][method]["layout"])
    curv = upright["summary"]["curvature"]["layout"]["mean"]
    # the torus's expert grid follows its principal directions, as the curvature field does
    assert curv["edge_flow"]["median_deg"] < 5.0 and 0.5 < curv["quad_ratio"] < 2.0
    assert curv["singularities"][0]["recall"] is None  # the expert torus has no irregular vertex
    assert curv["hausdorff_rel"] < 0.05
    assert "Layout against the expert's quad mesh" in upright["markdown"]
    # turned samples turn their Q too: the geometric baseline's layout scores stay
    turned = evaluate(None, tmp_path / "ds", "test", tmp_path / "b", threads=1, tilt_deg=30.0, yaw_deg=90.0)
    t = turned["summary"]["curvature"]["layout"]["mean"]
    assert t["edge_flow"]["median_deg"] == pytest.approx(curv["edge_flow"]["median_deg"], abs=1.0)
    assert t["hausdorff_rel"] == pytest.approx(curv["hausdorff_rel"], abs=0.01)
    plain = evaluate(None, tmp_path / "ds", "test", tmp_path / "c", threads=1, layout=False)
    assert "layout" not in plain["summary"]["curvature"]
