"""Job lifecycle: submit, run on an executor, record what happens, expire.

Two executors share one interface: :class:`LocalExecutor` (the embedded process
pool, the default) and :class:`CeleryExecutor` (Celery workers over Redis, when
``QUADFIELD_REDIS_URL`` is set). Both report to :class:`JobService`, which owns
the job store and the metrics.
"""
from __future__ import annotations

import logging
import os
import socket
import threading
import time
import uuid
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace

from service import pipeline
from service.errors import ApiError
from service.metrics import Metrics
from service.pool import Outcome, ProcessPool
from service.settings import Settings
from service.store import UNFINISHED, JobStore

log = logging.getLogger("quadfield.service")

#: what a full job queue's 503 asks the client to wait, in seconds
QUEUE_FULL_RETRY_AFTER_S = 30
SHUTDOWN_REASON = "The service shut down before the job finished."


class JobService:
    """The API's view of jobs; executors call :meth:`started`, :meth:`progress`, :meth:`finished`."""

    def __init__(self, settings: Settings, store: JobStore, metrics: Metrics, pool: ProcessPool):
        self.settings = settings
        self.store = store
        self.metrics = metrics
        self.executor = CeleryExecutor(self) if settings.redis_url else LocalExecutor(self, pool)
        self._stop = threading.Event()
        self.stopping = False
        self._cleaner = threading.Thread(target=self._clean_loop, name="job-cleanup", daemon=True)
        metrics.track_queue(lambda: store.count("queued"), lambda: store.count("running"))

    @property
    def backend(self) -> str:
        return self.executor.name

    def start(self) -> None:
        self.executor.resume(self.store.ids_with_status(UNFINISHED, backend=self.backend))
        self._cleaner.start()

    def stop(self, grace_s: float = 0.0) -> None:
        """Take no new work, let running jobs finish for up to ``grace_s``, then fail the rest as interrupted."""
        self.stopping = True
        self.executor.drain(grace_s)
        self._stop.set()
        self.executor.stop()

    def submit(self, inp: pipeline.JobInput, params: dict, owner: str | None) -> str:
        """Queue a job (503 ``busy`` when the queue is full, ``shutting_down`` while stopping); returns its id."""
        if self.stopping:
            raise ApiError(503, "shutting_down", "The service is shutting down and takes no new jobs; retry later.")
        if self.store.count("queued") >= self.settings.max_queued_jobs:
            raise ApiError(503, "busy", f"The job queue is full ({self.settings.max_queued_jobs} jobs wait); retry later.",
                           {"Retry-After": str(QUEUE_FULL_RETRY_AFTER_S)})
        job_id = uuid.uuid4().hex
        self.store.create(job_id, params, self.backend, owner)
        self.executor.submit(job_id, inp)
        return job_id

    def delete(self, job_id: str, owner: str | None) -> bool:
        job = self.store.get(job_id, owner)
        if job is None:
            return False
        if job["status"] in UNFINISHED:
            self.executor.cancel(job_id)
        return self.store.delete(job_id)

    # ------------------------------------------------------------------ executor callbacks
    # After stop() the store is closing: a job still running then is not written to any more; it
    # stays unfinished in the store, and the next start fails it as "interrupted" with the reason.
    def started(self, job_id: str, worker: dict) -> None:
        if not self._stop.is_set():
            self.store.update(job_id, status="running", started=time.time(), worker=worker)

    def interrupt_unfinished(self, reason: str) -> None:
        """Fail every queued or running job of this backend as ``interrupted``, saying why."""
        for job_id in self.store.ids_with_status(UNFINISHED, backend=self.backend):
            self.finished(job_id, Outcome("error", code="interrupted", detail=reason))

    def progress(self, job_id: str, stage: str, fraction: float) -> None:
        if not self._stop.is_set():
            self.store.update(job_id, status="running", stage=stage, progress=round(float(fraction), 4))

    def finished(self, job_id: str, outcome) -> None:
        """Record an :class:`service.pool.Outcome` (files of a success are already in the job dir)."""
        if self._stop.is_set():
            return
        now = time.time()
        job = self.store.get(job_id)
        if job is None:  # deleted while running
            self.store.delete(job_id)
            return
        expires = now + self.settings.result_ttl_s
        if outcome.ok:
            summary = outcome.summary
            self.metrics.observe_timings(summary.get("timings"))
            self.store.update(
                job_id, status="succeeded", stage="done", progress=1.0, finished=now, expires=expires,
                timings=summary.get("timings"), quality=summary.get("quality"), report=summary.get("report"),
            )
        else:
            self.store.update(
                job_id, status="failed", finished=now, expires=expires, error_code=outcome.code, error_detail=outcome.detail
            )
        label = "succeeded" if outcome.ok else outcome.code
        self.metrics.jobs.labels(outcome=label).inc()
        if job.get("started"):
            self.metrics.job_seconds.labels(outcome="succeeded" if outcome.ok else "failed").observe(now - job["started"])

    def _clean_loop(self) -> None:
        while not self._stop.wait(self.settings.cleanup_interval_s):
            self.store.remove_expired()


class LocalExecutor:
    """Jobs wait in a FIFO queue for one of ``settings.workers`` process slots."""

    name = "local"

    def __init__(self, service: JobService, pool: ProcessPool):
        self.service = service
        self.pool = pool
        self._threads = ThreadPoolExecutor(max_workers=service.settings.workers, thread_name_prefix="job")
        self._pids: dict[str, int] = {}
        self._lock = threading.Lock()
        self._draining = False

    def resume(self, job_ids: list[str]) -> None:
        """Jobs left unfinished by a previous process cannot be resumed: fail them with the reason."""
        if job_ids:
            self.service.interrupt_unfinished("The service restarted while the job was pending.")

    def submit(self, job_id: str, inp: pipeline.JobInput) -> None:
        job_dir = self.service.store.job_dir(job_id)
        moved = replace(inp.moved_to(job_dir / f"upload.{inp.format}"), input_path=str(job_dir / pipeline.INPUT_FILE))
        self._threads.submit(self._run, job_id, moved)

    def _run(self, job_id: str, inp: pipeline.JobInput) -> None:
        store = self.service.store
        if store.get(job_id) is None:  # deleted while queued
            return

        def on_start(pid: int) -> None:
            with self._lock:
                self._pids[job_id] = pid
            self.service.started(job_id, {"host": socket.gethostname(), "pid": pid, "backend": self.name})

        try:
            outcome = self.pool.run(
                pipeline.run, inp, store.job_dir(job_id), self.service.settings.job_time_limit_s,
                on_start=on_start, on_progress=lambda stage, fraction: self.service.progress(job_id, stage, fraction),
                wanted=lambda: not self._draining and (store.get(job_id) or {}).get("status") == "queued",
            )
        except Exception as exc:  # the pool itself failed (e.g. no process could be started): the job must not hang
            log.exception("could not run job %s", job_id)
            outcome = Outcome("crashed", code="worker_crashed", detail=f"No worker process could run the job: {exc}")
        finally:
            with self._lock:
                self._pids.pop(job_id, None)
                draining = self._draining
        if draining and not outcome.ok:  # its child was stopped by the shutdown, not by the job
            outcome = Outcome("error", code="interrupted", detail=SHUTDOWN_REASON)
        self.service.finished(job_id, outcome)

    def cancel(self, job_id: str) -> None:
        with self._lock:
            pid = self._pids.get(job_id)
        if pid is not None:
            try:
                os.kill(pid, 9)
            except ProcessLookupError:
                pass

    def drain(self, grace_s: float) -> None:
        """Queued jobs are interrupted now; running ones get ``grace_s`` to finish, then their children are killed."""
        self._threads.shutdown(wait=False, cancel_futures=True)
        for job_id in self.service.store.ids_with_status(("queued",), backend=self.name):
            self.service.finished(job_id, Outcome("error", code="interrupted", detail=SHUTDOWN_REASON))
        deadline = time.monotonic() + grace_s
        while self._running() and time.monotonic() < deadline:
            time.sleep(0.05)
        with self._lock:
            self._draining = True
        self.pool.kill_all()
        self.service.interrupt_unfinished(SHUTDOWN_REASON + f" It was still running after the {grace_s:g} s grace period.")

    def _running(self) -> bool:
        with self._lock:
            return bool(self._pids)

    def stop(self) -> None:
        self._threads.shutdown(wait=False, cancel_futures=True)


class CeleryExecutor:
    """Jobs go to Celery workers through Redis; a poller thread copies their state into the store."""

    name = "celery"

    def __init__(self, service: JobService):
        from service.celery_app import make_celery

        self.service = service
        self.app = make_celery(service.settings)
        self._pending: set[str] = set()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._poller = threading.Thread(target=self._poll_loop, name="celery-poll", daemon=True)

    def resume(self, job_ids: list[str]) -> None:
        with self._lock:
            self._pending.update(job_ids)
        self._poller.start()

    def submit(self, job_id: str, inp: pipeline.JobInput) -> None:
        from service.celery_app import TASK_NAME

        self.app.send_task(TASK_NAME, args=[inp.to_payload()], task_id=job_id)
        with self._lock:
            self._pending.add(job_id)

    def cancel(self, job_id: str) -> None:
        self.app.control.revoke(job_id, terminate=True, signal="SIGKILL")
        with self._lock:
            self._pending.discard(job_id)
        self.app.AsyncResult(job_id).forget()

    def drain(self, grace_s: float) -> None:
        """Celery workers run on their own: their jobs go on, and a restarted API polls them again."""

    def stop(self) -> None:
        self._stop.set()

    def _poll_loop(self) -> None:
        while not self._stop.wait(self.service.settings.celery_poll_s):
            with self._lock:
                pending = sorted(self._pending)
            for job_id in pending:
                try:
                    self._poll(job_id)
                except Exception:  # Redis hiccup: try again on the next round
                    log.warning("polling Celery for job %s failed", job_id, exc_info=True)

    def _poll(self, job_id: str) -> None:
        from celery import states

        result = self.app.AsyncResult(job_id)
        state, info = result.state, result.info
        if state in ("STARTED", "PROGRESS"):
            info = info if isinstance(info, dict) else {}
            # STARTED carries Celery's {"pid", "hostname"}; PROGRESS our own {"worker": ...}
            worker = info.get("worker") or {"host": info.get("hostname"), "pid": info.get("pid"), "backend": self.name}
            job = self.service.store.get(job_id)
            if job is not None and job["status"] == "queued":
                self.service.started(job_id, worker)
            elif job is not None and job.get("worker") != worker:
                self.service.store.update(job_id, worker=worker)
            if info.get("stage"):
                self.service.progress(job_id, info["stage"], info.get("progress", 0.0))
            return
        if state not in states.READY_STATES:
            return
        if state == states.SUCCESS and isinstance(info, dict) and info.get("ok"):
            payload = info["result"]
            pipeline.PipelineResult.from_payload(payload).write(self.service.store.job_dir(job_id))
            job = self.service.store.get(job_id)
            if job is not None and not job.get("started"):
                self.service.started(job_id, info.get("worker") or {"backend": self.name})
            outcome = Outcome("ok", summary={k: payload.get(k) for k in ("quality", "report", "timings")})
        elif state == states.SUCCESS and isinstance(info, dict):
            outcome = Outcome("error", code=info.get("code", "internal_error"), detail=info.get("detail", ""))
        else:
            outcome = _celery_failure(state, info, self.service.settings.job_time_limit_s)
        self.service.finished(job_id, outcome)
        with self._lock:
            self._pending.discard(job_id)
        result.forget()


def _celery_failure(state: str, info, time_limit: float):
    name = type(info).__name__
    if name in ("TimeLimitExceeded", "SoftTimeLimitExceeded"):
        return Outcome("timeout", code="timeout", detail=f"The job exceeded its time limit of {time_limit:g} s.")
    if name == "WorkerLostError":
        return Outcome("crashed", code="worker_crashed", detail=f"The Celery worker process died while running the job ({info}).")
    if state == "REVOKED":
        return Outcome("error", code="cancelled", detail="The job was cancelled.")
    return Outcome("error", code="internal_error", detail=f"{name}: {str(info)[:500]}")
