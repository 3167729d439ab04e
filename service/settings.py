"""Service settings, read from the environment (prefix ``QUADFIELD_``) by pydantic-settings."""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

REPO_ROOT = Path(__file__).resolve().parents[1]


class Settings(BaseSettings):
    """Every limit and location of the service; e.g. ``QUADFIELD_MAX_FACES=500000``."""

    model_config = SettingsConfigDict(env_prefix="QUADFIELD_", extra="ignore")

    host: str = "127.0.0.1"
    port: int = 8000
    workers: int = Field(2, ge=1, description="worker processes of the embedded pool (parallel jobs)")
    data_dir: Path = Field(REPO_ROOT / "data" / "service", description="SQLite job store and job results")
    checkpoint: Path = Field(REPO_ROOT / "models" / "default.pt", description="network checkpoint for method=learned")
    default_method: str = Field("auto", pattern="^(auto|learned|curvature)$", description="the field method of a request "
                                "that names none; auto: learned, or curvature for a mesh that does not look like a body")

    max_upload_bytes: int = Field(64 * 1024 * 1024, ge=1, description="largest request body (mesh plus optional field), "
                                  "enforced while it streams in, with or without Content-Length")
    max_faces: int = Field(1_000_000, ge=1, description="largest mesh (triangles) the job API accepts")
    sync_max_faces: int = Field(100_000, ge=1, description="largest mesh the synchronous endpoints accept")
    max_target_faces: int = Field(1_000_000, ge=1, description="largest target_faces a request may ask for")
    job_time_limit_s: float = Field(600.0, gt=0, description="per-job wall-clock limit; past it the job fails")
    sync_time_limit_s: float = Field(60.0, gt=0, description="limit of a synchronous request; past it 504")
    result_ttl_s: float = Field(3600.0, gt=0, description="how long finished jobs and their results are kept")
    cleanup_interval_s: float = Field(60.0, gt=0, description="how often expired jobs are removed")
    device: str = Field("auto", pattern="^(auto|cpu|cuda)$", description="where the network runs: auto (a CUDA GPU when "
                        "torch sees one, else the CPU), cpu or cuda (method=learned is unavailable when there is no GPU)")
    threads_per_job: int = Field(1, ge=1, description="BLAS/torch/numba threads inside one worker process")
    sync_queue: int = Field(4, ge=0, description="synchronous requests that may wait for a worker beyond those running; "
                            "past that they get 503 with Retry-After at once")
    max_queued_jobs: int = Field(100, ge=1, description="jobs that may wait for a worker; past that POST /v1/jobs gets 503")
    shutdown_grace_s: float = Field(30.0, ge=0, description="on SIGTERM, how long running jobs may finish before they "
                                    "are stopped and marked interrupted")

    api_keys: str = Field("", description="comma-separated API keys; when set, every route but /healthz needs one "
                          "(Authorization: Bearer KEY or X-API-Key: KEY), and jobs belong to the key that made them")
    cors_origins: str = Field("", description="comma-separated origins allowed to call the API from a browser (none by default)")
    expose_worker: bool = Field(False, description="show the worker's host and PID in job documents (for operators)")

    redis_url: str | None = Field(None, description="when set, jobs go to Celery workers over this Redis")
    celery_poll_s: float = Field(0.25, gt=0, description="how often the API polls Celery for job state")

    @property
    def api_key_list(self) -> list[str]:
        return _split(self.api_keys)

    @property
    def cors_origin_list(self) -> list[str]:
        return _split(self.cors_origins)

    @property
    def db_path(self) -> Path:
        return self.data_dir / "jobs.sqlite3"

    @property
    def results_dir(self) -> Path:
        return self.data_dir / "jobs"


def _split(text: str) -> list[str]:
    return [part.strip() for part in text.split(",") if part.strip()]


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    return Settings()
