"""The quadfield CLI: core commands end to end, and one-line errors."""
import json
import subprocess
import sys

import numpy as np
import pytest
from meshes import torus

from core.mesh.quadmesh import triangulate_quads, write_obj
from core.mesh.remesh import isotropic_remesh
from core.mesh.subdivide import catmull_clark


def run(*args, check=True):
    proc = subprocess.run([sys.executable, "-m", "core.cli", *args], capture_output=True, text=True, timeout=120)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


@pytest.fixture(scope="module")
def torus_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    Vq, Qq = catmull_clark(*torus(24, 12, quads=True))
    V2, Q2 = catmull_clark(Vq, Qq)
    Vt, Ft = isotropic_remesh(V2, triangulate_quads(Q2), 6000)
    write_obj(d / "Q.obj", Vq, Qq)
    write_obj(d / "T.obj", Vt, Ft)
    return d


@pytest.mark.slow
def test_gt_field_curvature_field_and_compare(torus_files):
    d = torus_files
    run("gt-field", "--quad", str(d / "Q.obj"), "--tri", str(d / "T.obj"), "-o", str(d / "gt.json"))
    run("field", str(d / "T.obj"), "-o", str(d / "curv.json"), "--method", "curvature")
    gt = json.loads((d / "gt.json").read_text())
    assert gt["schema"] == "quadfield.frame_field/1" and gt["num_faces"] == len(gt["u"]) > 5000
    out = json.loads(run("compare-fields", str(d / "curv.json"), str(d / "gt.json")).stdout)
    assert set(out) == {"mean_angle_deg", "std_angle_deg", "median_angle_deg", "pct_below_4_35",
                        "pct_below_10_97", "mean_rel_size", "mean_abs_size"}
    # on a torus the expert grid follows the principal directions, and so does the baseline
    assert out["mean_angle_deg"] < 5.0
    # a learned field of the torus turned z-up, told so with --up/--forward, is the upright torus's turned field
    V, F = isotropic_remesh(*torus(24, 12), 8000)
    write_obj(d / "Y.obj", V, F)
    write_obj(d / "Z.obj", V[:, [0, 2, 1]] * [1, -1, 1], F)  # y -> z, z -> -y: a quarter turn about x
    run("field", str(d / "Y.obj"), "-o", str(d / "y.json"), "--method", "learned", "--up", "0", "1", "0", "--forward", "0", "0", "1")
    run("field", str(d / "Z.obj"), "-o", str(d / "z.json"), "--method", "learned", "--up", "0", "0", "1", "--forward", "0", "-1", "0")
    y_u, z_u = (np.asarray(json.loads((d / n).read_text())["u"]) for n in ("y.json", "z.json"))
    assert np.allclose(z_u, y_u[:, [0, 2, 1]] * [1, -1, 1], atol=1e-4)
    same = json.loads(run("compare-fields", str(d / "gt.json"), str(d / "gt.json")).stdout)
    assert same["mean_angle_deg"] < 1e-4 and same["pct_below_4_35"] == 100.0


@pytest.mark.slow
def test_errors_are_one_line_and_non_zero(torus_files, tmp_path):
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    huge = tmp_path / "huge.obj"
    huge.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999999\n")
    T = str(torus_files / "T.obj")
    for args, code in [
        (("field", str(tmp_path / "missing.obj"), "-o", "x.json", "--method", "curvature"), "not_found"),
        (("field", str(bad), "-o", "x.json", "--method", "curvature"), "bad_index"),
        (("quad", str(huge), "-o", str(tmp_path / "q.obj"), "--method", "curvature"), "bad_index"),
        (("compare-fields", str(tmp_path / "nope.json"), str(tmp_path / "nope.json")), "not_found"),
        (("field", T, "-o", str(tmp_path / "x.json"), "--method", "learned", "--up", "0", "0", "0"), "invalid_parameter"),
        (("field", T, "-o", str(tmp_path / "no" / "x.json"), "--method", "curvature"), "invalid_parameter"),
        (("quad", T, "-o", str(tmp_path / "q.obj"), "--report", str(tmp_path / "no" / "r.json")), "invalid_parameter"),
        (("quad", T, "-o", str(tmp_path / "q.obj"), "--field", str(tmp_path)), "not_found"),
        (("quad", T, "-o", str(tmp_path / "q.obj"), "--method", "curvature", "--target-faces", "0"), "invalid_parameter"),
        (("quad", T, "-o", str(tmp_path / "q.obj"), "--method", "curvature", "--time-limit", "nan"), "invalid_parameter"),
    ]:
        proc = run(*args, check=False)
        assert proc.returncode == 2, (args, proc.stderr)
        assert len(proc.stderr.strip().splitlines()) == 1 and f"error: [{code}]" in proc.stderr, (args, proc.stderr)
        assert "Traceback" not in proc.stderr


def test_every_command_has_help():
    for cmd in ["gt-field", "field", "compare-fields"]:
        assert "usage" in run(cmd, "--help").stdout


def test_quad_symmetry_auto_reports_the_plane_and_none_does_not(tmp_path):
    from meshes import mirror_blob

    write_obj(tmp_path / "blob.obj", *mirror_blob(subdivisions=3, remesh_faces=1500))
    out = run("quad", str(tmp_path / "blob.obj"), "-o", str(tmp_path / "sym.obj"), "--method", "curvature",
              "--target-faces", "600", "--report", str(tmp_path / "r.json"))
    assert "mirror-symmetric in the plane" in out.stdout
    assert json.loads((tmp_path / "r.json").read_text())["symmetry"]["enforced"] is True
    out = run("quad", str(tmp_path / "blob.obj"), "-o", str(tmp_path / "none.obj"), "--method", "curvature",
              "--target-faces", "600", "--symmetry", "none")
    assert "mirror" not in out.stdout
    bad = run("quad", str(tmp_path / "blob.obj"), "-o", str(tmp_path / "x.obj"), "--symmetry", "w", check=False)
    assert bad.returncode == 2 and "--symmetry" in bad.stderr


def test_a_core_command_is_parsed_without_reading_the_entry_points():
    from core.cli import build_parser

    def commands(parser):
        return set(next(a for a in parser._actions if a.dest == "command").choices)

    core = commands(build_parser(["quad", "in.obj", "-o", "out.obj"]))
    assert {"quad", "score", "field", "gt-field", "compare-fields"} == core
    everything = commands(build_parser(None))
    assert core < everything and {"train", "serve", "dataset"} <= everything
    assert commands(build_parser(["train", "--data", "d"])) == everything


def test_quad_says_when_the_mesh_was_split_before_its_quads_were_made(tmp_path):
    """A cone of two 128-triangle fans: the map fails on the input and succeeds on the mesh split once; the command
    prints so (and the report has it), where a mesh quadrangulated as it is prints no such line."""
    import trimesh

    cone = trimesh.creation.cone(radius=0.5, height=1.5, sections=128)
    write_obj(tmp_path / "cone.obj", np.asarray(cone.vertices), np.asarray(cone.faces))
    out = run("quad", str(tmp_path / "cone.obj"), "-o", str(tmp_path / "q.obj"), "--report", str(tmp_path / "r.json"))
    assert "made on the mesh split 4-to-1 1 time(s), 1024 triangles: " in out.stdout
    assert json.loads((tmp_path / "r.json").read_text())["refined"]["levels"] == 1
    box = trimesh.creation.box((1.0, 1.0, 1.0))
    write_obj(tmp_path / "box.obj", np.asarray(box.vertices), np.asarray(box.faces))
    assert "split 4-to-1" not in run("quad", str(tmp_path / "box.obj"), "-o", str(tmp_path / "b.obj")).stdout
