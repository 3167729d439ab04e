"""What the routes share: settings, job store and service, metrics, model state, the worker pool; the caller."""
from __future__ import annotations

from dataclasses import dataclass

from fastapi import Request

from service.jobs import JobService
from service.metrics import Metrics
from service.model import ModelState
from service.pool import ProcessPool
from service.settings import Settings
from service.store import JobStore


@dataclass
class ServiceContext:
    settings: Settings
    store: JobStore
    metrics: Metrics
    model: ModelState
    jobs: JobService
    #: the one worker pool: synchronous requests and jobs share its ``settings.workers`` slots
    pool: ProcessPool


def get_ctx(request: Request) -> ServiceContext:
    return request.app.state.ctx


def get_owner(request: Request) -> str | None:
    """The caller's owner id when API keys are on (service.middleware.ApiKeys), else None."""
    return getattr(request.state, "owner", None)
