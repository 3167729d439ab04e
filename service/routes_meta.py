"""Health, readiness, model metadata and Prometheus metrics."""
from __future__ import annotations

from fastapi import APIRouter, Depends
from fastapi.responses import JSONResponse, Response
from prometheus_client import CONTENT_TYPE_LATEST

from service.context import ServiceContext, get_ctx
from service.schemas import Health, ModelInfo, Readiness

router = APIRouter(tags=["service"])


# The probes are coroutines: they answer on the event loop, never waiting for a thread that uploads can fill.
@router.get("/healthz", response_model=Health, summary="The process is up")
async def healthz() -> Health:
    return Health()


@router.get("/readyz", response_model=Readiness, summary="Whether the checkpoint is loaded",
            responses={503: {"model": Readiness, "description": "not ready for method=learned"}})
async def readyz(ctx: ServiceContext = Depends(get_ctx)):
    methods = ["curvature"] + (["auto", "learned"] if ctx.model.ready else [])
    body = Readiness(ready=ctx.model.ready, checkpoint_loaded=ctx.model.ready, methods=methods,
                     backend=ctx.jobs.backend, detail=ctx.model.reason)
    return JSONResponse(body.model_dump(), status_code=200 if ctx.model.ready else 503)


@router.get("/v1/model", response_model=ModelInfo, summary="Checkpoint metadata and metrics")
def model_info(ctx: ServiceContext = Depends(get_ctx)) -> ModelInfo:
    return ModelInfo(loaded=ctx.model.ready, path=ctx.model.path.name, detail=ctx.model.reason, metadata=ctx.model.metadata)


@router.get("/metrics", summary="Prometheus metrics", response_class=Response,
            responses={200: {"content": {"text/plain": {}}}})
def metrics(ctx: ServiceContext = Depends(get_ctx)) -> Response:
    return Response(ctx.metrics.render(), media_type=CONTENT_TYPE_LATEST)
