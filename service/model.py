"""The shipped checkpoint: loaded once at start-up to answer /readyz and /v1/model."""
from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class ModelState:
    path: Path
    ready: bool = False
    reason: str = ""
    metadata: dict = field(default_factory=dict)

    @classmethod
    def load(cls, path: Path) -> "ModelState":
        """Try to load the checkpoint; never raises (a missing model only disables method=learned)."""
        path = Path(path)
        if not path.is_file():
            return cls(path, reason=f"No checkpoint at {path}; method=learned is unavailable, method=curvature works.")
        try:
            from core.infer import load_checkpoint

            started = time.perf_counter()
            _, meta = load_checkpoint(str(path))
            load_s = time.perf_counter() - started
        except Exception as exc:  # a broken or incompatible file must not stop the service
            reason = getattr(exc, "detail", None) or f"{type(exc).__name__}: {str(exc)[:300]}"
            return cls(path, reason=f"The checkpoint at {path} could not be loaded: {reason}")
        metadata = {"path": str(path), "bytes": path.stat().st_size,
                    "sha256": hashlib.sha256(path.read_bytes()).hexdigest(), "load_seconds": round(load_s, 3)}
        metadata.update(_jsonable_items(meta, skip={"path"}))
        card = path.with_suffix(".json")
        if card.is_file():
            try:
                metadata["card"] = json.loads(card.read_text())
            except ValueError:
                pass
        return cls(path, ready=True, metadata=metadata)


def _jsonable_items(meta: dict, skip: set[str]) -> dict:
    """The checkpoint's description (format, config, metrics, data hash, epoch) minus anything not JSON."""
    out = {}
    for key, value in (meta or {}).items():
        if key in skip:
            continue
        try:
            json.dumps(value)
        except (TypeError, ValueError):
            continue
        out[key] = value
    return out
