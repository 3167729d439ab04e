"""The embedded worker pool: one fresh child process per job, a bounded number at a time.

Children are forked from a forkserver that has the geometry modules preloaded, so
a job starts in milliseconds, yet a segfault, an abort or a runaway loop in one job
kills only its own child: the parent sees the exit status or its own deadline and
reports the job as crashed or timed out. Results travel as files in ``out_dir``;
only progress and a small summary go over the pipe.
"""
from __future__ import annotations

import multiprocessing as mp
import os
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: modules the forkserver imports once; service.warmup also runs a tiny job there (compiled kernels are inherited)
PRELOAD = ["service.pipeline", "core.pipeline", "core.fields.curvature", "core.quadrangulate", "core.quality.report", "core.learned.infer",
           "igl", "service.warmup"]
#: job processes run at a lower priority than the API, so health checks and uploads stay quick when they fill the cores
WORKER_NICENESS = 10
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")

#: a job function: fn(argument, progress(stage, fraction)) -> object with .write(dir) and .summary()
JobFunction = Callable[[Any, Callable[[str, float], None]], Any]


@dataclass
class Outcome:
    """How a job run ended: ``ok`` (with summary), ``error`` (a MeshError), ``crashed`` or ``timeout``."""

    status: str
    summary: dict = field(default_factory=dict)
    code: str = ""
    detail: str = ""

    @property
    def ok(self) -> bool:
        return self.status == "ok"


_context_lock = threading.Lock()
_context = None


def _get_context(threads: int):
    """The shared forkserver context (started once per process, after thread limits are set)."""
    global _context
    with _context_lock:
        if _context is None:
            for var in THREAD_VARS:
                os.environ.setdefault(var, str(threads))
            ctx = mp.get_context("forkserver")
            ctx.set_forkserver_preload(PRELOAD)
            _context = ctx
        return _context


def _child_main(fn: JobFunction, argument: Any, out_dir: str, conn, threads: int) -> None:
    """Entry point of a job's child process: run, write the result, report back.

    When the parent has gone (it was stopped), the pipe is broken: the child ends quietly.
    """
    from core.mesh import MeshError

    def send(message: tuple) -> None:
        try:
            conn.send(message)
        except (BrokenPipeError, ConnectionResetError, EOFError):
            os._exit(0)

    _limit_threads(threads)
    os.nice(WORKER_NICENESS)
    try:
        result = fn(argument, lambda stage, fraction: send(("progress", stage, float(fraction))))
        result.write(Path(out_dir))
        send(("done", result.summary()))
    except MeshError as exc:
        send(("error", exc.code, exc.detail))
    except MemoryError:
        send(("error", "out_of_memory", "The job ran out of memory."))
    except Exception as exc:  # a bug in geometry code: the job fails with the reason, the API goes on
        send(("error", "internal_error", f"{type(exc).__name__}: {str(exc)[:500]}"))
    finally:
        conn.close()


def _limit_threads(threads: int) -> None:
    """Torch's and numba's threads in this job process (BLAS keeps the forkserver's count, see :func:`job_threads`)."""
    import sys

    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(threads)
    if "numba" in sys.modules:
        try:
            sys.modules["numba"].set_num_threads(min(threads, sys.modules["numba"].config.NUMBA_NUM_THREADS))
        except (ValueError, AttributeError):
            pass


def job_threads(base: int, running: int, cores: int, load: float) -> int:
    """Threads for a job that starts while ``running`` jobs (itself included) hold slots.

    A job alone on an otherwise idle machine (1-minute load average below ``cores - 0.5``) gets
    every core for torch, whose network gives the same frames with one thread or more
    (tests/test_infer.py checks it); otherwise ``base``. BLAS and numba stay at ``base``: the
    quadrangulator's dense products round differently with more BLAS threads, and OpenBLAS
    threads that wait for a busy core make a job several times slower.
    """
    if running == 1 and load < cores - 0.5:
        return max(base, cores)
    return base


def describe_exit(exitcode: int | None) -> str:
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        return f"The worker process died from {name} while running the job."
    return f"The worker process exited with status {exitcode} before finishing the job."


class Slots:
    """``size`` slots; waiters of a higher priority go first, and a waiter can give up at a deadline."""

    def __init__(self, size: int):
        self.size = size
        self._free = size
        self._waiting: dict[int, int] = {}
        self._cond = threading.Condition()

    def acquire(self, priority: int, deadline: float | None) -> bool:
        with self._cond:
            self._waiting[priority] = self._waiting.get(priority, 0) + 1
            try:
                while not (self._free > 0 and not any(n for p, n in self._waiting.items() if p > priority)):
                    remaining = None if deadline is None else deadline - time.monotonic()
                    if remaining is not None and remaining <= 0:
                        return False
                    self._cond.wait(remaining)
                self._free -= 1
                return True
            finally:
                self._waiting[priority] -= 1
                self._cond.notify_all()

    def release(self) -> None:
        with self._cond:
            self._free += 1
            self._cond.notify_all()

    @property
    def busy(self) -> int:
        with self._cond:
            return self.size - self._free


#: priorities of :meth:`ProcessPool.run`: a synchronous request's client is waiting, a job's is polling
SYNC_PRIORITY, JOB_PRIORITY = 1, 0


class ProcessPool:
    """At most ``size`` concurrent job processes; :meth:`run` blocks its calling thread.

    Synchronous requests and jobs share the slots; a waiting synchronous request is served first.
    """

    def __init__(self, size: int, threads_per_job: int = 1, adaptive_threads: bool = True):
        self.size = size
        self.threads = threads_per_job
        #: a job alone on an idle machine gets every core for torch (:func:`job_threads`)
        self.adaptive_threads = adaptive_threads
        self.slots = Slots(size)
        self._ctx = _get_context(threads_per_job)
        self._children: dict[int, Any] = {}
        self._children_lock = threading.Lock()

    def warm_up(self) -> None:
        """Start the forkserver now (preloading takes seconds) rather than on the first job."""
        from multiprocessing import forkserver

        forkserver.ensure_running()

    def run(
        self,
        fn: JobFunction,
        argument: Any,
        out_dir: Path,
        timeout: float,
        on_start: Callable[[int], None] = lambda pid: None,
        on_progress: Callable[[str, float], None] = lambda stage, fraction: None,
        priority: int = JOB_PRIORITY,
        deadline: float | None = None,
        wanted: Callable[[], bool] = lambda: True,
    ) -> Outcome:
        """Run ``fn(argument)`` in a fresh child once a slot is free.

        ``timeout`` bounds the child's run; ``deadline`` (time.monotonic()) bounds the wait for a
        slot plus the run, so a request's limit counts from its arrival. ``wanted`` is asked once a
        slot is free: a job cancelled or interrupted while it waited does not start.
        """
        if not self.slots.acquire(priority, deadline):
            return Outcome("timeout", code="timeout", detail="No worker became free within the time limit.")
        try:
            if not wanted():
                return Outcome("error", code="interrupted", detail="The job was stopped before it started.")
            if deadline is not None:
                timeout = min(timeout, deadline - time.monotonic())
            return self._run(fn, argument, out_dir, timeout, on_start, on_progress)
        finally:
            self.slots.release()

    def kill_all(self) -> int:
        """Kill every running child (shutdown past its grace period); returns how many."""
        with self._children_lock:
            procs = list(self._children.values())
        for proc in procs:
            if proc.is_alive():
                proc.kill()
        return len(procs)

    def _threads_now(self) -> int:
        if not self.adaptive_threads:
            return self.threads
        return job_threads(self.threads, self.slots.busy, os.cpu_count() or 1, os.getloadavg()[0])

    def _run(self, fn, argument, out_dir, timeout, on_start, on_progress) -> Outcome:
        parent, child = self._ctx.Pipe(duplex=False)
        proc = self._ctx.Process(target=_child_main, args=(fn, argument, str(out_dir), child, self._threads_now()), daemon=True)
        proc.start()
        child.close()
        with self._children_lock:
            self._children[proc.pid] = proc
        on_start(proc.pid)
        deadline = time.monotonic() + timeout
        outcome: Outcome | None = None
        try:
            while outcome is None:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    outcome = Outcome("timeout", code="timeout", detail=f"The job exceeded its time limit of {timeout:g} s.")
                    break
                if not parent.poll(min(remaining, 0.5)):
                    if not proc.is_alive() and not parent.poll(0):
                        proc.join()
                        outcome = Outcome("crashed", code="worker_crashed", detail=describe_exit(proc.exitcode))
                    continue
                try:
                    msg = parent.recv()
                except (EOFError, OSError):
                    proc.join(5)
                    outcome = Outcome("crashed", code="worker_crashed", detail=describe_exit(proc.exitcode))
                    break
                if msg[0] == "progress":
                    on_progress(msg[1], msg[2])
                elif msg[0] == "done":
                    outcome = Outcome("ok", summary=msg[1])
                else:
                    outcome = Outcome("error", code=msg[1], detail=msg[2])
        finally:
            parent.close()
            if proc.is_alive():
                proc.join(2 if outcome is not None and outcome.status in ("ok", "error") else 0)
            if proc.is_alive():
                proc.kill()
                proc.join()
            with self._children_lock:
                self._children.pop(proc.pid, None)
        return outcome
