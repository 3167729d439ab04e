"""Celery scale-out: with ``QUADFIELD_REDIS_URL`` set, jobs run on ``quadfield worker`` processes.

The API sends each job's input (mesh bytes base64-encoded, JSON only, no pickle)
to Redis; a worker runs :func:`service.pipeline.run` in a prefork child (so a
segfault costs the job, reported as WorkerLostError) under a hard time limit, and
returns the result through the Redis result backend, from which the API copies it
into its own job store.
"""
from __future__ import annotations

import os
import socket

from celery import Celery

from service.settings import Settings, get_settings

TASK_NAME = "quadfield.run_job"


def make_celery(settings: Settings) -> Celery:
    if not settings.redis_url:
        raise RuntimeError("QUADFIELD_REDIS_URL is not set; the Celery scale-out needs a Redis URL.")
    app = Celery("quadfield", broker=settings.redis_url, backend=settings.redis_url)
    app.conf.update(
        task_serializer="json",
        result_serializer="json",
        accept_content=["json"],
        task_track_started=True,
        worker_prefetch_multiplier=1,
        task_soft_time_limit=settings.job_time_limit_s,
        task_time_limit=settings.job_time_limit_s + 10,
        result_expires=int(settings.result_ttl_s),
        broker_connection_retry_on_startup=True,
        worker_hijack_root_logger=False,
    )

    @app.task(name=TASK_NAME, bind=True)
    def run_job(self, payload: dict) -> dict:
        from core.mesh import MeshError
        from service import pipeline

        worker = {"host": socket.gethostname(), "pid": os.getpid(), "backend": "celery"}
        inp = pipeline.JobInput.from_payload(payload)
        inp.checkpoint = str(settings.checkpoint)  # the worker's own copy of the model
        self.update_state(state="PROGRESS", meta={"stage": "load", "progress": 0.0, "worker": worker})

        def progress(stage: str, fraction: float) -> None:
            self.update_state(state="PROGRESS", meta={"stage": stage, "progress": fraction, "worker": worker})

        try:
            result = pipeline.run(inp, progress)
        except MeshError as exc:
            return {"ok": False, "code": exc.code, "detail": exc.detail, "worker": worker}
        return {"ok": True, "result": result.to_payload(), "worker": worker}

    return app


def worker_main(concurrency: int, loglevel: str = "INFO") -> None:
    """Run a Celery worker for this service's queue (blocks)."""
    settings = get_settings()
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ.setdefault(var, str(settings.threads_per_job))
    import service.warmup  # noqa: F401  (prefork children inherit the loaded modules and compiled kernels)

    app = make_celery(settings)
    app.worker_main(["worker", f"--concurrency={concurrency}", f"--loglevel={loglevel}", "--pool=prefork", "-n", "quadfield@%h"])
