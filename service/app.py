"""FastAPI application factory: wires settings, store, workers, metrics, routes and error handlers."""
from __future__ import annotations

import threading
import time
from contextlib import asynccontextmanager

from fastapi import FastAPI, Request

from service import errors, routes_jobs, routes_meta, routes_sync, routes_viewer
from service.context import ServiceContext
from service.jobs import JobService
from service.metrics import Metrics
from service.model import ModelState
from service.pool import ProcessPool
from service.settings import Settings, get_settings
from service.store import JobStore

DESCRIPTION = """Upload a triangle mesh, get a quad mesh (OBJ with quads, or GLB) and its frame field (JSON).

Small meshes: `POST /v1/quadmesh`, `POST /v1/fields`. Everything else: the job API under `/v1/jobs`.
Every error is JSON `{"error": CODE, "detail": SENTENCE}`."""


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        ctx = _build_context(settings)
        app.state.ctx = ctx
        ctx.jobs.start()
        threading.Thread(target=ctx.sync_pool.warm_up, name="forkserver-warm-up", daemon=True).start()
        try:
            yield
        finally:
            ctx.jobs.stop()
            ctx.store.close()

    app = FastAPI(title="quadfield", version="0.1.0", description=DESCRIPTION, lifespan=lifespan)
    errors.install(app)
    _install_middleware(app, settings)
    app.include_router(routes_meta.router)
    app.include_router(routes_sync.router)
    app.include_router(routes_jobs.router)
    app.include_router(routes_viewer.router)
    return app


def _build_context(settings: Settings) -> ServiceContext:
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    store = JobStore(settings.db_path, settings.results_dir)
    metrics = Metrics()
    return ServiceContext(
        settings=settings,
        store=store,
        metrics=metrics,
        model=ModelState.load(settings.checkpoint),
        jobs=JobService(settings, store, metrics),
        sync_pool=ProcessPool(settings.workers, settings.threads_per_job),
    )


def _install_middleware(app: FastAPI, settings: Settings) -> None:
    # a request body may carry a mesh and a field, each up to max_upload_bytes, plus multipart framing
    body_limit = 2 * settings.max_upload_bytes + 1024 * 1024

    @app.middleware("http")
    async def limits_and_metrics(request: Request, call_next):
        started = time.perf_counter()
        length = request.headers.get("content-length")
        if length is not None and length.isdigit() and int(length) > body_limit:
            response = errors.error_response(
                413, "upload_too_large", f"The request body is larger than the limit of {body_limit} bytes."
            )
        else:
            response = await call_next(request)
        route = request.scope.get("route")
        template = getattr(route, "path", None) or "unmatched"
        ctx = getattr(request.app.state, "ctx", None)
        if ctx is not None:
            ctx.metrics.requests.labels(request.method, template, str(response.status_code)).inc()
            ctx.metrics.request_seconds.labels(request.method, template).observe(time.perf_counter() - started)
        return response
