"""service.pool: one child per job; crashes, time-outs and errors fail that job only."""
import ctypes
import os
import time
from pathlib import Path

import pytest

from core.mesh import MeshError
from service.pool import ProcessPool, job_threads


class Written:
    def __init__(self, value):
        self.value = value

    def write(self, directory: Path):
        directory.mkdir(parents=True, exist_ok=True)
        (directory / "value.txt").write_text(str(self.value))

    def summary(self):
        return {"value": self.value, "pid": os.getpid()}


def square(x, progress):
    progress("compute", 0.5)
    return Written(x * x)


def segfault(x, progress):
    progress("compute", 0.1)
    ctypes.string_at(0)  # reads address 0: SIGSEGV


def hang(x, progress):
    time.sleep(60)


def bad_mesh(x, progress):
    raise MeshError("non_manifold", "The mesh has 1 non-manifold edge(s) shared by more than two faces.")


def bug(x, progress):
    raise ZeroDivisionError("division by zero")


@pytest.fixture(scope="module")
def pool():
    p = ProcessPool(2)
    p.warm_up()
    return p


def test_result_progress_and_files(pool, tmp_path):
    seen, pids = [], []
    out = pool.run(square, 7, tmp_path / "a", 30, on_start=pids.append, on_progress=lambda s, f: seen.append((s, f)))
    assert out.ok and out.summary["value"] == 49
    assert (tmp_path / "a" / "value.txt").read_text() == "49"
    assert seen == [("compute", 0.5)]
    assert pids == [out.summary["pid"]] and pids[0] != os.getpid()


def test_segfault_fails_only_that_job(pool, tmp_path):
    out = pool.run(segfault, 0, tmp_path / "b", 30)
    assert out.status == "crashed" and out.code == "worker_crashed"
    assert "SIGSEGV" in out.detail
    assert pool.run(square, 3, tmp_path / "c", 30).summary["value"] == 9


@pytest.mark.timeout(60)  # the 1 s limit must end the run; without it the child hangs forever
def test_time_limit_kills_the_child(pool, tmp_path):
    pids = []
    out = pool.run(hang, 0, tmp_path / "d", 1.0, on_start=pids.append)
    assert out.status == "timeout" and "1 s" in out.detail
    with pytest.raises(ProcessLookupError):
        os.kill(pids[0], 0)


def test_errors_keep_their_code(pool, tmp_path):
    out = pool.run(bad_mesh, 0, tmp_path / "e", 30)
    assert (out.status, out.code) == ("error", "non_manifold")
    out = pool.run(bug, 0, tmp_path / "f", 30)
    assert (out.status, out.code) == ("error", "internal_error") and "ZeroDivisionError" in out.detail


def test_bounded_concurrency(tmp_path):
    from concurrent.futures import ThreadPoolExecutor

    small = ProcessPool(1)
    with ThreadPoolExecutor(3) as ex:
        results = list(ex.map(lambda i: small.run(square, i, tmp_path / str(i), 30), range(3)))
    assert [r.summary["value"] for r in results] == [0, 1, 4]


@pytest.mark.parametrize("running, load, threads", [
    (1, 0.3, 2),   # alone on an idle machine: both cores
    (1, 1.2, 2),   # its own previous job still in the load average
    (1, 1.6, 1),   # something else keeps a core busy
    (2, 0.3, 1),   # another job holds the other slot
])
def test_job_threads_use_both_cores_only_when_alone_and_idle(running, load, threads):
    assert job_threads(1, running, 2, load) == threads
