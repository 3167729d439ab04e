"""Property-based requests generated from /openapi.json never get a 5xx (bounded, fast)."""
from __future__ import annotations

from pathlib import Path

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from service_helpers import make_settings
from service_server import live_server

from service.app import create_app

pytestmark = pytest.mark.slow

# the document does not depend on settings; building the app starts nothing
schema = schemathesis.openapi.from_dict(create_app(make_settings(Path("/nonexistent"))).openapi())


@pytest.fixture(scope="module")
def base_url(tmp_path_factory):
    with live_server(tmp_path_factory.mktemp("fuzz"), QUADFIELD_MAX_UPLOAD_BYTES="200000") as (url, _):
        yield url


@schema.parametrize()
@settings(max_examples=10, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
def test_no_server_errors(case, base_url):
    response = case.call(base_url=base_url, timeout=60)
    context = (case.method, case.path, response.status_code, response.text[:300])
    if case.path == "/readyz" and case.method == "GET":  # 503 is its documented "not ready" answer (this server has no checkpoint)
        assert response.status_code in (200, 503), context
        return
    body = response.json() if response.status_code >= 400 else None
    # the one 5xx allowed: method=learned asked of a server without a checkpoint, which is 503 by design
    assert response.status_code < 500 or body.get("error") == "model_unavailable", context
    if body is not None:
        assert set(body) == {"error", "detail"} and body["detail"], context
