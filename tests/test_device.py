"""QUADFIELD_DEVICE: where the network runs (the CPU here; a clear refusal of a GPU that is not there)."""
from __future__ import annotations

import pytest
import torch

from core.errors import MeshError
from core.learned.device import inference_device


def test_auto_and_cpu_run_on_the_cpu_without_a_gpu(monkeypatch):
    monkeypatch.delenv("QUADFIELD_DEVICE", raising=False)
    expected = "cuda" if torch.cuda.is_available() else "cpu"
    assert inference_device().type == expected
    assert inference_device("auto").type == expected
    assert inference_device("cpu").type == "cpu"
    monkeypatch.setenv("QUADFIELD_DEVICE", "CPU")
    assert inference_device().type == "cpu"


@pytest.mark.skipif(torch.cuda.is_available(), reason="a CUDA device is present")
def test_cuda_without_a_gpu_and_unknown_names_are_refused_with_a_sentence():
    with pytest.raises(MeshError) as err:
        inference_device("cuda")
    assert err.value.code == "device_unavailable" and "no CUDA device" in err.value.detail
    with pytest.raises(MeshError) as err:
        inference_device("tpu")
    assert err.value.code == "invalid_parameter"


@pytest.mark.skipif(torch.cuda.is_available(), reason="a CUDA device is present")
def test_the_service_with_device_cuda_and_no_gpu_serves_curvature_and_says_why_learned_is_not(tmp_path):
    from pathlib import Path

    from fastapi.testclient import TestClient
    from service_helpers import make_settings
    from service_inputs import small_torus

    from service.app import create_app

    checkpoint = Path(__file__).resolve().parents[1] / "models" / "default.pt"
    settings = make_settings(tmp_path, checkpoint=checkpoint, device="cuda")
    with TestClient(create_app(settings)) as client:
        ready = client.get("/readyz")
        assert ready.status_code == 503 and "no CUDA device" in ready.text
        r = client.post("/v1/quadmesh?method=learned", files={"file": ("t.obj", small_torus())})
        assert r.status_code == 503 and r.json()["error"] == "model_unavailable" and "CUDA" in r.json()["detail"]
        r = client.post("/v1/quadmesh?method=curvature", files={"file": ("t.obj", small_torus())})
        assert r.status_code == 200
