"""Prometheus metrics of one app instance: requests, job stage durations, queue depth."""
from __future__ import annotations

from collections.abc import Callable

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram, generate_latest

STAGE_BUCKETS = (0.01, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30, 60, 120, 300, 600, 1800)


class Metrics:
    """A private registry per app, so several apps (tests) do not collide."""

    def __init__(self):
        self.registry = CollectorRegistry()
        self.requests = Counter(
            "quadfield_http_requests", "HTTP requests by route and status", ["method", "route", "status"], registry=self.registry
        )
        self.request_seconds = Histogram(
            "quadfield_http_request_seconds", "HTTP request latency", ["method", "route"], registry=self.registry
        )
        self.stage_seconds = Histogram(
            "quadfield_job_stage_seconds", "Duration of each pipeline stage", ["stage"], buckets=STAGE_BUCKETS, registry=self.registry
        )
        self.job_seconds = Histogram(
            "quadfield_job_seconds", "Wall time of finished jobs, queueing excluded", ["outcome"], buckets=STAGE_BUCKETS, registry=self.registry
        )
        self.jobs = Counter("quadfield_jobs", "Finished jobs by outcome", ["outcome"], registry=self.registry)
        self.queue_depth = Gauge("quadfield_queue_depth", "Jobs waiting for a worker", registry=self.registry)
        self.running = Gauge("quadfield_jobs_running", "Jobs being computed", registry=self.registry)

    def track_queue(self, queued: Callable[[], int], running: Callable[[], int]) -> None:
        self.queue_depth.set_function(queued)
        self.running.set_function(running)

    def observe_timings(self, timings: dict) -> None:
        for stage, seconds in (timings or {}).items():
            if isinstance(seconds, (int, float)):
                self.stage_seconds.labels(stage=stage).observe(float(seconds))

    def render(self) -> bytes:
        return generate_latest(self.registry)
