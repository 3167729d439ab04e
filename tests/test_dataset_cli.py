"""``quadfield dataset build|show`` command line."""
from __future__ import annotations

import pytest
from meshes import MAKEHUMAN

from core.cli import main
from training.dataset import make_sample, plan, write_npz
from training.makehuman import load_model

pytestmark = pytest.mark.usefixtures("makehuman_body")


def _run(argv):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    return exc.value.code


@pytest.mark.slow
def test_show_draws_a_sample(tmp_path, capsys):
    spec = plan(1, 0, 0, seed=5)[0]
    path = tmp_path / "s.npz"
    write_npz(path, make_sample(load_model(str(MAKEHUMAN)), spec, 2000))
    out = tmp_path / "preview.png"
    assert _run(["dataset", "show", str(path), "-o", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 20000


def test_show_refuses_what_is_not_a_sample(tmp_path, capsys):
    bad = tmp_path / "x.npz"
    bad.write_bytes(b"not a zip")
    assert _run(["dataset", "show", str(bad), "-o", str(tmp_path / "p.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("quadfield: error:") and "\n" not in err


def test_build_reports_a_missing_makehuman_folder_in_one_line(tmp_path, capsys):
    code = _run(["dataset", "build", "--makehuman", str(tmp_path / "nope"), "--out", str(tmp_path / "o"),
                 "--train", "1", "--val", "0", "--test", "0", "--faces", "2000"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "nope" in err and "\n" not in err


def test_build_rejects_a_tiny_face_count(tmp_path, capsys):
    code = _run(["dataset", "build", "--makehuman", str(MAKEHUMAN), "--out", str(tmp_path / "o"),
                 "--train", "1", "--val", "0", "--test", "0", "--faces", "10"])
    assert code == 2 and "faces" in capsys.readouterr().err


def test_build_refuses_to_mix_datasets(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "manifest.json").write_text('{"faces": 4000, "seed": 0}')
    code = _run(["dataset", "build", "--makehuman", str(MAKEHUMAN), "--out", str(out),
                 "--train", "1", "--val", "0", "--test", "0", "--faces", "2000"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "faces=4000" in err and "\n" not in err
