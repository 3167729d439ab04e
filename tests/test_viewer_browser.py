"""End to end: the viewer in headless Chromium against a real ``quadfield serve`` on 127.0.0.1.

Uploads a MakeHuman body (about 4000 triangles), waits for the job, and checks what a person
sees: the quad wireframe is drawn, the report shows the API's face count, the field toggle
changes the picture, a broken file shows the API's error sentence, and the page logs no errors.

Needs Debian's ``chromium`` (``/usr/bin/chromium``), the ``playwright`` Python package (its own
browser download is never used) and a built viewer (``make viewer``); ``.ci/run`` provides all
three. Outside CI the test is skipped when one is missing; in CI (``CI=true``) it fails instead.
"""
from __future__ import annotations

import io
import os
import shutil
import tempfile
from pathlib import Path

import httpx
import numpy as np
import pytest
from meshes import body_triangles
from service_helpers import wait_for_job
from service_server import live_server

from core.mesh.quadmesh import write_obj
from service import routes_viewer

pytestmark = pytest.mark.slow

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    # WebGL without a GPU: the SwiftShader software renderer
    "--use-angle=swiftshader", "--use-gl=angle", "--enable-unsafe-swiftshader",
]
# the view's colours (viewer/src/view.js COLORS)
WIRE = (0x1F, 0x4F, 0xD1)
FIELD = (0x0F, 0x9D, 0x58)
VALENCE3 = (0xE8, 0x26, 0x2C)
# large enough that the job runs through several 0.4 s progress polls even on a fast, idle machine
BODY_FACES = 12000
TARGET_QUADS = 3000
JOB_TIMEOUT_MS = 400_000


def _missing() -> str | None:
    if not Path(CHROMIUM).is_file():
        return f"{CHROMIUM} is missing (apt-get install chromium chromium-driver)"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "the playwright package is missing (pip install playwright)"
    if not (routes_viewer.STATIC_DIR / "index.html").is_file():
        return "the viewer is not built (make viewer)"
    return None


def _require_environment() -> None:
    reason = _missing()
    if reason is None:
        return
    if os.environ.get("CI"):
        pytest.fail(reason)
    pytest.skip(reason)


def pixels(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


def count_color(img: np.ndarray, rgb: tuple[int, int, int], tol: int = 10) -> int:
    return int((np.abs(img - np.asarray(rgb, np.int16)).max(axis=-1) <= tol).sum())


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    _require_environment()
    with live_server(tmp_path_factory.mktemp("viewer-e2e"), QUADFIELD_JOB_TIME_LIMIT_S="400") as (url, _proc):
        yield url


@pytest.fixture(scope="module")
def browser_page(server):
    from playwright.sync_api import sync_playwright

    profile = tempfile.mkdtemp(prefix="quadfield-chromium-")
    with sync_playwright() as p:
        context = p.chromium.launch_persistent_context(
            profile, executable_path=CHROMIUM, args=CHROMIUM_FLAGS, headless=True,
            viewport={"width": 1200, "height": 800},
        )
        page = context.new_page()
        errors: list[str] = []
        page.on("console", lambda m: errors.append(f"{m.text} @ {m.location.get('url', '')}") if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(f"uncaught: {e}"))
        page.goto(server + "/")
        try:
            yield page, errors
        finally:
            context.close()
            shutil.rmtree(profile, ignore_errors=True)


@pytest.fixture(scope="module")
def body_file(tmp_path_factory, makehuman_body) -> Path:
    path = tmp_path_factory.mktemp("body") / "body.obj"
    write_obj(path, *body_triangles(BODY_FACES))
    return path


@pytest.fixture(scope="module")
def finished(browser_page, body_file, server):
    """Upload the body through the page and wait until the page shows the result."""
    page, errors = browser_page
    page.wait_for_function("document.body.dataset.state === 'idle'")
    assert page.is_visible("#placeholder")
    # record every text the progress line shows while the job runs
    page.evaluate("""() => {
        window.progressSeen = [];
        new MutationObserver(() => window.progressSeen.push(document.getElementById('progress-text').textContent))
            .observe(document.getElementById('progress-text'), {childList: true, characterData: true, subtree: true});
    }""")
    page.set_input_files("#file-input", str(body_file))
    page.select_option("#method", "curvature")
    page.fill("#target-faces", str(TARGET_QUADS))
    page.click("#submit")
    page.wait_for_function("['done', 'error'].includes(document.body.dataset.state)", timeout=JOB_TIMEOUT_MS)
    assert page.evaluate("document.body.dataset.state") == "done", page.inner_text("#error")
    job_id = page.evaluate("location.hash").removeprefix("#job=")
    job = httpx.get(f"{server}/v1/jobs/{job_id}", timeout=30).json()
    return page, errors, job


def test_progress_follows_the_job_stages(finished):
    page, _, _ = finished
    seen = page.evaluate("window.progressSeen")
    assert any("Uploading" in t for t in seen), seen
    assert any(stage in t for t in seen for stage in ("Computing the frame field", "Quadrangulating", "Measuring quality")), seen
    assert page.is_hidden("#placeholder") and page.is_hidden("#progress")


def test_wireframe_and_singularities_are_drawn(finished):
    page, errors, job = finished
    img = pixels(page.locator("#canvas").screenshot())
    assert count_color(img, WIRE) > 2000, "too few pixels of the quad-edge colour"
    if job["quality"]["irregular_vertices"]["by_valence"].get("3"):
        assert count_color(img, VALENCE3) > 20, "valence-3 vertices exist but none is marked"
    page.uncheck("#show-wireframe")
    page.wait_for_function("document.body.dataset.state === 'done'")
    assert count_color(pixels(page.locator("#canvas").screenshot()), WIRE) < 0.05 * count_color(img, WIRE)
    page.check("#show-wireframe")
    page.wait_for_function("document.body.dataset.state === 'done'")
    assert not errors, errors


def test_report_shows_the_api_face_count(finished):
    page, _, job = finished
    faces = job["quality"]["faces"]
    assert faces > 0
    assert page.inner_text("#report-faces").replace(",", "") == str(faces)
    assert page.inner_text("#report-vertices").replace(",", "") == str(job["quality"]["vertices"])
    irregular = job["quality"]["irregular_vertices"]["total"]
    assert page.inner_text("#report-irregular").replace(",", "").startswith(str(irregular))
    assert job["params"].get("target_faces") == TARGET_QUADS, job["params"]
    assert f"{job['timings']['quadrangulate']:.2f} s" in page.inner_text("#report-timings")
    hausdorff = job["quality"]["hausdorff"]["two_sided"]
    assert page.inner_text("#report-hausdorff") == f"{100 * hausdorff:.3f} %"
    # the markers drawn (counted by the page from the OBJ) agree with the API's irregular vertices
    by_valence = {int(k): n for k, n in job["quality"]["irregular_vertices"]["by_valence"].items()}
    assert int(page.inner_text("#count-v3")) == by_valence.get(3, 0)
    assert int(page.inner_text("#count-v5")) == by_valence.get(5, 0)
    assert int(page.inner_text("#count-vother")) == sum(n for k, n in by_valence.items() if k not in (3, 5))
    for name in ("download-obj", "download-glb", "download-field"):
        assert page.get_attribute(f"#{name}", "href").startswith(f"/v1/jobs/{job['id']}/")


def test_field_toggle_changes_the_picture(finished):
    page, errors, _ = finished
    before = pixels(page.locator("#canvas").screenshot())
    page.check("#show-field")
    page.wait_for_function("document.body.dataset.state === 'done' && document.body.dataset.field === 'shown'", timeout=60_000)
    after = pixels(page.locator("#canvas").screenshot())
    changed = float((np.abs(after - before).max(axis=-1) > 30).mean())
    assert changed > 0.01, f"only {changed:.2%} of the pixels changed"
    assert count_color(after, FIELD) > 1000 and count_color(before, FIELD) < 50
    page.check("#show-input")  # the input mesh beside the quads, with the crosses on it
    page.wait_for_function("document.body.dataset.state === 'done'")
    beside = pixels(page.locator("#canvas").screenshot())
    assert float((np.abs(beside - after).max(axis=-1) > 30).mean()) > 0.01
    page.uncheck("#show-input")
    page.uncheck("#show-field")
    page.wait_for_function("document.body.dataset.state === 'done'")
    assert not errors, errors


def test_invalid_file_shows_the_api_detail(finished, tmp_path, server):
    page, errors, _ = finished
    broken = tmp_path / "broken.obj"
    broken.write_bytes(b"v 0 0 0\nv 1 0 0\nf 1 2 7\n")
    # the API accepts the job (only a worker parses the mesh) and the job fails with the reason
    created = httpx.post(f"{server}/v1/jobs?method=curvature", files={"file": ("broken.obj", broken.read_bytes())}, timeout=30)
    assert created.status_code == 202, created.text
    failed = wait_for_job(lambda path: httpx.get(f"{server}{path}", timeout=30), created.json()["id"])
    assert failed["status"] == "failed" and failed["error"]["code"] == "bad_index"
    detail = "The job failed: " + failed["error"]["detail"]
    seen = len(errors)
    # dropped onto the drop zone, as a person would
    page.evaluate("""(text) => {
        const data = new DataTransfer();
        data.items.add(new File([text], 'broken.obj', {type: 'text/plain'}));
        document.getElementById('drop-zone').dispatchEvent(new DragEvent('drop', {dataTransfer: data, bubbles: true, cancelable: true}));
    }""", broken.read_text())
    assert "broken.obj" in page.inner_text("#drop-zone")
    page.click("#submit")
    page.wait_for_function("document.body.dataset.state === 'error'", timeout=30_000)
    assert page.inner_text("#error").strip() == detail
    assert errors[seen:] == []  # the job failed; no request of the page did
