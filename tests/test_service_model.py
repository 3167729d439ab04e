"""The checkpoint at start-up: /readyz, /v1/model, method=learned."""
from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from service.app import create_app
from service.settings import REPO_ROOT
from service_helpers import make_settings, wait_for_job
from service_inputs import small_torus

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


@pytest.mark.skipif(not SHIPPED.is_file(), reason="models/default.pt has not been trained and committed yet")
def test_shipped_checkpoint_serves_learned_fields(tmp_path):
    with TestClient(create_app(make_settings(tmp_path, checkpoint=SHIPPED))) as c:
        ready = c.get("/readyz")
        assert ready.status_code == 200 and ready.json()["methods"] == ["curvature", "learned"]
        model = c.get("/v1/model").json()
        assert model["loaded"] and len(model["metadata"]["sha256"]) == 64
        r = c.post("/v1/fields?method=learned", files={"file": ("m.obj", small_torus())})
        assert r.status_code == 200 and r.json()["num_faces"] == 256
        job = c.post("/v1/jobs", files={"file": ("m.obj", small_torus())}).json()  # default method: learned
        done = wait_for_job(c.get, job["id"])
        assert done["status"] == "succeeded", done["error"]
        assert done["params"]["method"] == "learned"
