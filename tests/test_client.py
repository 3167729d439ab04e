"""clients/quadfield_client.py: the standard-library client, against a real `quadfield serve` on loopback."""
from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest
from service_helpers import assert_quad_obj
from service_inputs import small_torus
from service_server import live_server

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "clients"))

from quadfield_client import Client, QuadfieldError  # noqa: E402

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    with live_server(tmp_path_factory.mktemp("client"), QUADFIELD_API_KEYS="k1") as (url, _):
        yield url


def test_the_client_needs_nothing_beyond_the_standard_library():
    tree = ast.parse((REPO / "clients" / "quadfield_client.py").read_text())
    modules = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    modules |= {n.module.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    assert modules - {"__future__"} <= set(sys.stdlib_module_names)


def test_submit_wait_and_fetch(server, tmp_path):
    mesh = tmp_path / "torus.obj"
    mesh.write_bytes(small_torus())
    client = Client(server, api_key="k1")
    seen = []
    job = client.wait(client.submit(mesh, method="curvature", target_faces=100), progress=seen.append, poll_s=0.05)
    assert job["status"] == "succeeded" and seen[-1]["status"] == "succeeded"
    quads = assert_quad_obj(client.quadmesh(job, "obj").decode())
    assert quads == job["quality"]["faces"]
    assert client.quadmesh(job, "glb")[:4] == b"glTF"
    assert client.field(job)["num_faces"] == 256
    assert client.input_mesh(job).decode().count("\nf ") == 256
    client.delete(job)
    with pytest.raises(QuadfieldError) as err:
        client.job(job)
    assert err.value.code == "job_not_found" and err.value.status == 404


def test_refusals_and_failures_carry_the_services_code_and_sentence(server):
    client = Client(server, api_key="k1")
    with pytest.raises(QuadfieldError) as err:
        client.submit(small_torus(), filename="t.obj", method="curvature", targt_faces=10)
    assert (err.value.code, err.value.status) == ("invalid_parameter", 422) and "targt_faces" in err.value.detail
    broken = client.submit(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", filename="broken.obj", method="curvature")
    with pytest.raises(QuadfieldError) as err:
        client.wait(broken, poll_s=0.05)
    assert err.value.code == "bad_index" and "vertices that do not exist" in err.value.detail
    with pytest.raises(QuadfieldError) as err:
        Client(server).job(broken)  # no key
    assert (err.value.code, err.value.status) == ("unauthorized", 401)
    with pytest.raises(QuadfieldError) as err:
        Client("http://127.0.0.1:9").job("x")
    assert err.value.code == "unreachable"
