"""The checkpoint at start-up: /readyz, /v1/model, method=learned."""
from __future__ import annotations

import pytest
from fastapi.testclient import TestClient
from service_helpers import make_settings, wait_for_job
from service_inputs import small_torus

from service.app import create_app
from service.settings import REPO_ROOT

SHIPPED = REPO_ROOT / "models" / "default.pt"


def test_broken_checkpoint_is_reported_not_fatal(tmp_path):
    bad = tmp_path / "broken.pt"
    bad.write_bytes(b"this is not a torch checkpoint")
    with TestClient(create_app(make_settings(tmp_path, checkpoint=bad))) as c:
        ready = c.get("/readyz")
        assert ready.status_code == 503 and "could not be loaded" in ready.json()["detail"]
        assert c.get("/v1/model").json()["loaded"] is False
        r = c.post("/v1/fields?method=learned", files={"file": ("m.obj", small_torus())})
        assert r.status_code == 503 and r.json()["error"] == "model_unavailable"
        assert c.post("/v1/fields?method=curvature", files={"file": ("m.obj", small_torus())}).status_code == 200


@pytest.mark.slow
@pytest.mark.skipif(not SHIPPED.is_file(), reason="models/default.pt has not been trained and committed yet")
def test_shipped_checkpoint_serves_learned_fields(tmp_path):
    with TestClient(create_app(make_settings(tmp_path, checkpoint=SHIPPED))) as c:
        ready = c.get("/readyz")
        assert ready.status_code == 200 and ready.json()["methods"] == ["curvature", "auto", "learned"]
        model = c.get("/v1/model").json()
        assert model["loaded"] and len(model["metadata"]["sha256"]) == 64
        r = c.post("/v1/fields?method=learned&up=0,1,0&forward=0,0,1", files={"file": ("m.obj", small_torus())})
        assert r.status_code == 200 and r.json()["num_faces"] == 256
        assert r.json()["provenance"]["axes"]["source"] == "given"
        # a z-up copy facing -y, told so, gets the y-up field turned with it; a bad 'up' is a 422
        import numpy as np
        from meshes import torus
        from service_inputs import obj_bytes

        V, F = torus(16, 8, quads=False)
        z_up = c.post("/v1/fields?method=learned&up=0,0,1&forward=0,-1,0", files={"file": ("m.obj", obj_bytes(V[:, [0, 2, 1]] * [1, -1, 1], F))})
        assert z_up.status_code == 200
        from core.fields.frame_field import matched_errors

        turn = lambda key, body: np.asarray(body[key])[:, [0, 2, 1]] * [1, -1, 1]  # noqa: E731
        ang = matched_errors(np.asarray(z_up.json()["u"]), np.asarray(z_up.json()["v"]), turn("u", r.json()), turn("v", r.json()))["angle_deg"]
        # (the 256 faces are remeshed to the network's 8000, and a turned input remeshes a little differently)
        assert np.median(ang) < 1.0
        bad = c.post("/v1/fields?method=learned&up=0,0", files={"file": ("m.obj", small_torus())})
        assert bad.status_code == 422 and "up must be three numbers" in bad.json()["detail"]
        parallel = c.post("/v1/fields?method=learned&up=0,0,1&forward=0,0,2", files={"file": ("m.obj", small_torus())})
        assert parallel.status_code == 422 and "parallel" in parallel.json()["detail"]
        from meshes import sphere

        ball = obj_bytes(*sphere(2))
        job = c.post("/v1/jobs", files={"file": ("m.obj", ball)}).json()  # default method: auto
        done = wait_for_job(c.get, job["id"])
        assert done["status"] == "succeeded", done["error"]
        assert done["params"]["method"] == "auto"
        field = done["report"]["field"]  # a sphere is far from any body: auto takes the curvature field, and says why
        assert done["report"]["field_source"] == field["method"] == "curvature" and field["requested"] == "auto"
        assert "body likeness" in field["fallback"] and field["axes"]["body_likeness"] < 0.02
        sync = c.post("/v1/quadmesh", files={"file": ("m.obj", ball)})
        assert sync.status_code == 200 and sync.headers["X-Quadfield-Field-Method"] == "curvature"
        assert "body likeness" in sync.headers["X-Quadfield-Fallback"]


@pytest.mark.slow
@pytest.mark.skipif(not SHIPPED.is_file(), reason="models/default.pt has not been trained and committed yet")
def test_auto_reports_the_networks_self_agreement(tmp_path):
    from meshes import body_quads
    from service_inputs import obj_bytes

    from core.learned.self_agreement import MAX_SELF_DISAGREEMENT_DEG
    from core.mesh.quadmesh import triangulate_quads

    V, Q = body_quads()
    limits = {"max_faces": 40_000, "sync_max_faces": 40_000, "max_upload_bytes": 5_000_000}
    with TestClient(create_app(make_settings(tmp_path, checkpoint=SHIPPED, **limits))) as c:
        r = c.post("/v1/fields", files={"file": ("body.obj", obj_bytes(V, triangulate_quads(Q)))})  # default method: auto
        assert r.status_code == 200, r.text
        provenance = r.json()["provenance"]
        assert provenance["method"] == "learned" and provenance["requested"] == "auto"
        assert 0.0 < provenance["self_disagreement_deg"] <= MAX_SELF_DISAGREEMENT_DEG
