"""SQLite job store: one row per job (status, stage, timings, quality, error), results as files.

The API process owns the store; workers report through it (embedded pool) or
through Celery (scale-out), and the API writes what they report. Finished jobs
expire after the configured time and are removed with their files.
"""
from __future__ import annotations

import json
import shutil
import sqlite3
import threading
import time
from pathlib import Path

JSON_COLUMNS = ("params", "timings", "quality", "report", "worker")
COLUMNS = (
    "id", "status", "stage", "progress", "params", "created", "started", "finished", "expires",
    "timings", "quality", "report", "error_code", "error_detail", "worker", "backend", "owner",
)
UNFINISHED = ("queued", "running")

SCHEMA = """
CREATE TABLE IF NOT EXISTS jobs (
    id TEXT PRIMARY KEY,
    status TEXT NOT NULL,
    stage TEXT,
    progress REAL NOT NULL DEFAULT 0,
    params TEXT,
    created REAL NOT NULL,
    started REAL,
    finished REAL,
    expires REAL,
    timings TEXT,
    quality TEXT,
    report TEXT,
    error_code TEXT,
    error_detail TEXT,
    worker TEXT,
    backend TEXT,
    owner TEXT
);
CREATE INDEX IF NOT EXISTS jobs_status ON jobs(status);
CREATE INDEX IF NOT EXISTS jobs_expires ON jobs(expires);
"""


class JobStore:
    """Thread-safe access to the jobs table plus each job's result directory."""

    def __init__(self, db_path: Path, results_dir: Path):
        self.results_dir = results_dir
        results_dir.mkdir(parents=True, exist_ok=True)
        db_path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._db = sqlite3.connect(str(db_path), check_same_thread=False, isolation_level=None, timeout=30)
        self._db.row_factory = sqlite3.Row
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.executescript(SCHEMA)
        if "owner" not in {r[1] for r in self._db.execute("PRAGMA table_info(jobs)")}:  # a store made before keys existed
            self._db.execute("ALTER TABLE jobs ADD COLUMN owner TEXT")

    def job_dir(self, job_id: str) -> Path:
        return self.results_dir / job_id

    def create(self, job_id: str, params: dict, backend: str, owner: str | None = None) -> None:
        with self._lock:
            self._db.execute(
                "INSERT INTO jobs (id, status, stage, progress, params, created, backend, owner) "
                "VALUES (?, 'queued', 'queued', 0, ?, ?, ?, ?)",
                (job_id, json.dumps(params), time.time(), backend, owner),
            )

    def update(self, job_id: str, **fields) -> None:
        if not fields:
            return
        unknown = set(fields) - set(COLUMNS)
        if unknown:
            raise KeyError(f"unknown job columns {sorted(unknown)}")
        values = [json.dumps(v) if k in JSON_COLUMNS and v is not None else v for k, v in fields.items()]
        assignments = ", ".join(f"{k} = ?" for k in fields)
        with self._lock:
            self._db.execute(f"UPDATE jobs SET {assignments} WHERE id = ?", (*values, job_id))

    def get(self, job_id: str, owner: str | None = None) -> dict | None:
        """The job as a dict; with ``owner`` only if that owner made it (another key's job does not exist for it)."""
        with self._lock:
            row = self._db.execute("SELECT * FROM jobs WHERE id = ?", (job_id,)).fetchone()
        if row is None or (owner is not None and row["owner"] != owner):
            return None
        job = dict(row)
        for k in JSON_COLUMNS:
            if job.get(k) is not None:
                job[k] = json.loads(job[k])
        return job

    def count(self, status: str) -> int:
        with self._lock:
            return int(self._db.execute("SELECT COUNT(*) FROM jobs WHERE status = ?", (status,)).fetchone()[0])

    def ids_with_status(self, statuses: tuple[str, ...], backend: str | None = None) -> list[str]:
        marks = ", ".join("?" for _ in statuses)
        sql, args = f"SELECT id FROM jobs WHERE status IN ({marks})", list(statuses)
        if backend is not None:
            sql, args = sql + " AND backend = ?", args + [backend]
        with self._lock:
            return [r[0] for r in self._db.execute(sql + " ORDER BY created", args).fetchall()]

    def delete(self, job_id: str) -> bool:
        with self._lock:
            deleted = self._db.execute("DELETE FROM jobs WHERE id = ?", (job_id,)).rowcount > 0
        shutil.rmtree(self.job_dir(job_id), ignore_errors=True)
        return deleted

    def remove_expired(self, now: float | None = None) -> int:
        """Delete finished jobs whose keep-time is over, with their files; returns how many."""
        now = time.time() if now is None else now
        with self._lock:
            ids = [r[0] for r in self._db.execute("SELECT id FROM jobs WHERE expires IS NOT NULL AND expires <= ?", (now,))]
        for job_id in ids:
            self.delete(job_id)
        return len(ids)

    def close(self) -> None:
        with self._lock:
            self._db.close()
