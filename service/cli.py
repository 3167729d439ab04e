"""``quadfield serve`` (the API with its embedded worker pool) and ``quadfield worker`` (Celery)."""
from __future__ import annotations

import argparse
import os


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("serve", help="run the HTTP API (OpenAPI docs at /docs)")
    p.add_argument("--host", default=None, help="bind address (default QUADFIELD_HOST or 127.0.0.1)")
    p.add_argument("--port", type=int, default=None, help="port (default QUADFIELD_PORT or 8000)")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes of the embedded job pool (default QUADFIELD_WORKERS or 2)")
    p.set_defaults(func=_cmd_serve)

    p = sub.add_parser("worker", help="run a Celery worker for the scale-out (needs QUADFIELD_REDIS_URL)")
    p.add_argument("--concurrency", type=int, default=None, help="parallel jobs (default QUADFIELD_WORKERS or 2)")
    p.add_argument("--loglevel", default="INFO")
    p.set_defaults(func=_cmd_worker)


def _cmd_serve(args) -> int:
    import uvicorn

    from service.app import create_app
    from service.settings import Settings

    overrides = {k: v for k, v in (("host", args.host), ("port", args.port), ("workers", args.workers)) if v is not None}
    settings = Settings(**overrides)
    # on SIGTERM uvicorn stops accepting, lets requests in flight finish for the grace period, then the
    # app's shutdown lets running jobs finish for the same period and marks the rest interrupted
    uvicorn.run(create_app(settings), host=settings.host, port=settings.port, log_level=os.environ.get("QUADFIELD_LOG_LEVEL", "info"),
                timeout_graceful_shutdown=settings.shutdown_grace_s)
    return 0


def _cmd_worker(args) -> int:
    from core.errors import CliError
    from service.celery_app import worker_main
    from service.settings import get_settings

    settings = get_settings()
    if not settings.redis_url:
        raise CliError("set QUADFIELD_REDIS_URL (e.g. redis://localhost:6379/0) to run a Celery worker")
    worker_main(args.concurrency or settings.workers, args.loglevel)
    return 0
