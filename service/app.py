"""FastAPI application factory: wires settings, store, workers, metrics, routes and error handlers."""
from __future__ import annotations

import gc
import threading
from contextlib import asynccontextmanager

from fastapi import Depends, FastAPI
from fastapi.middleware.cors import CORSMiddleware

from service import errors, routes_docs, routes_jobs, routes_meta, routes_sync, routes_viewer
from service.context import ServiceContext
from service.inputs import known_query
from service.jobs import JobService
from service.metrics import Metrics
from service.middleware import ApiKeys, BodyLimit, RequestMetrics, SyncAdmission
from service.model import ModelState
from service.pool import ProcessPool
from service.settings import Settings, get_settings
from service.store import JobStore

DESCRIPTION = """Upload a triangle mesh, get a quad mesh (OBJ with quads, or GLB) and its frame field (JSON).

Small meshes: `POST /v1/quadmesh`, `POST /v1/fields`. Everything else: the job API under `/v1/jobs`.
Every error is JSON `{"error": CODE, "detail": SENTENCE}`."""

#: room for the multipart boundaries and part headers around the uploaded files
MULTIPART_FRAMING_BYTES = 64 * 1024
#: what a 503 for a full synchronous queue asks the client to wait, in seconds
RETRY_AFTER_S = 5


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or get_settings()
    metrics = Metrics()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        ctx = _build_context(settings, metrics)
        app.state.ctx = ctx
        ctx.jobs.start()
        # what start-up made (modules, the model's metadata) lives as long as the process: the collector need
        # not walk it again, so a full collection under load takes milliseconds instead of a tenth of a second
        gc.collect()
        gc.freeze()
        threading.Thread(target=ctx.pool.warm_up, name="forkserver-warm-up", daemon=True).start()
        try:
            yield
        finally:
            ctx.jobs.stop(settings.shutdown_grace_s)
            ctx.store.close()

    app = FastAPI(title="quadfield", version="0.1.0", description=DESCRIPTION, lifespan=lifespan,
                  docs_url=None, dependencies=[Depends(known_query)])
    errors.install(app)
    _install_middleware(app, settings, metrics)
    app.include_router(routes_meta.router)
    app.include_router(routes_sync.router)
    app.include_router(routes_jobs.router)
    app.include_router(routes_docs.router)
    routes_docs.mount_assets(app)
    app.include_router(routes_viewer.router)
    return app


def _build_context(settings: Settings, metrics: Metrics) -> ServiceContext:
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    store = JobStore(settings.db_path, settings.results_dir)
    pool = ProcessPool(settings.workers, settings.threads_per_job)
    return ServiceContext(
        settings=settings,
        store=store,
        metrics=metrics,
        model=ModelState.load(settings.checkpoint, settings.device),
        jobs=JobService(settings, store, metrics, pool),
        pool=pool,
    )


def _install_middleware(app: FastAPI, settings: Settings, metrics: Metrics) -> None:
    """Outermost first: metrics, CORS, keys, synchronous admission, body limit (add_middleware wraps, so reversed)."""
    # the body limit allows the multipart framing around an upload of max_upload_bytes
    app.add_middleware(BodyLimit, limit=settings.max_upload_bytes + MULTIPART_FRAMING_BYTES)
    app.add_middleware(SyncAdmission, capacity=settings.workers + settings.sync_queue, retry_after_s=RETRY_AFTER_S)
    app.add_middleware(ApiKeys, keys=settings.api_key_list)
    if settings.cors_origin_list:
        app.add_middleware(CORSMiddleware, allow_origins=settings.cors_origin_list, allow_methods=["GET", "POST", "DELETE"],
                           allow_headers=["Authorization", "X-API-Key", "Content-Type"])
    app.add_middleware(RequestMetrics, metrics=metrics)
