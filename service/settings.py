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
    default_method: str = Field("learned", pattern="^(learned|curvature)$")

    max_upload_bytes: int = Field(64 * 1024 * 1024, ge=1, description="largest accepted mesh or field upload")
    max_faces: int = Field(1_000_000, ge=1, description="largest mesh (triangles) the job API accepts")
    sync_max_faces: int = Field(100_000, ge=1, description="largest mesh the synchronous endpoints accept")
    max_target_faces: int = Field(1_000_000, ge=1, description="largest target_faces a request may ask for")
    job_time_limit_s: float = Field(600.0, gt=0, description="per-job wall-clock limit; past it the job fails")
    sync_time_limit_s: float = Field(60.0, gt=0, description="limit of a synchronous request; past it 504")
    result_ttl_s: float = Field(3600.0, gt=0, description="how long finished jobs and their results are kept")
    cleanup_interval_s: float = Field(60.0, gt=0, description="how often expired jobs are removed")
    threads_per_job: int = Field(1, ge=1, description="BLAS/torch/numba threads inside one worker process")

    redis_url: str | None = Field(None, description="when set, jobs go to Celery workers over this Redis")
    celery_poll_s: float = Field(0.25, gt=0, description="how often the API polls Celery for job state")

    @property
    def db_path(self) -> Path:
        return self.data_dir / "jobs.sqlite3"

    @property
    def results_dir(self) -> Path:
        return self.data_dir / "jobs"


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    return Settings()
