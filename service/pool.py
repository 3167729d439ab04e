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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

#: modules the forkserver imports once; service.warmup also runs a tiny job there (compiled kernels are inherited)
PRELOAD = ["service.pipeline", "core.field", "core.quality", "core.curvature", "core.quadrangulate", "core.infer", "igl", "service.warmup"]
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
    """Entry point of a job's child process: run, write the result, report back."""
    from core.mesh import MeshError

    _limit_threads(threads)
    try:
        result = fn(argument, lambda stage, fraction: conn.send(("progress", stage, float(fraction))))
        result.write(Path(out_dir))
        conn.send(("done", result.summary()))
    except MeshError as exc:
        conn.send(("error", exc.code, exc.detail))
    except MemoryError:
        conn.send(("error", "out_of_memory", "The job ran out of memory."))
    except Exception as exc:  # a bug in geometry code: the job fails with the reason, the API goes on
        conn.send(("error", "internal_error", f"{type(exc).__name__}: {str(exc)[:500]}"))
    finally:
        conn.close()


def _limit_threads(threads: int) -> None:
    import sys

    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(threads)
    if "numba" in sys.modules:
        try:
            sys.modules["numba"].set_num_threads(min(threads, sys.modules["numba"].config.NUMBA_NUM_THREADS))
        except (ValueError, AttributeError):
            pass


def describe_exit(exitcode: int | None) -> str:
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        return f"The worker process died from {name} while running the job."
    return f"The worker process exited with status {exitcode} before finishing the job."


class ProcessPool:
    """At most ``size`` concurrent job processes; :meth:`run` blocks its calling thread."""

    def __init__(self, size: int, threads_per_job: int = 1):
        self.size = size
        self.threads = threads_per_job
        self._slots = threading.BoundedSemaphore(size)
        self._ctx = _get_context(threads_per_job)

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
    ) -> Outcome:
        with self._slots:
            return self._run(fn, argument, out_dir, timeout, on_start, on_progress)

    def _run(self, fn, argument, out_dir, timeout, on_start, on_progress) -> Outcome:
        parent, child = self._ctx.Pipe(duplex=False)
        proc = self._ctx.Process(target=_child_main, args=(fn, argument, str(out_dir), child, self.threads), daemon=True)
        proc.start()
        child.close()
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
        return outcome
