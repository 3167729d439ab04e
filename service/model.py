"""The shipped checkpoint: loaded once at start-up to answer /readyz and /v1/model."""
from __future__ import annotations

import hashlib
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
            checkpoint = load_checkpoint(str(path))
            load_s = time.perf_counter() - started
        except Exception as exc:  # a broken or incompatible file must not stop the service
            return cls(path, reason=f"The checkpoint at {path} could not be loaded: {type(exc).__name__}: {str(exc)[:300]}")
        meta = {
            "path": str(path),
            "bytes": path.stat().st_size,
            "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
            "load_seconds": round(load_s, 3),
        }
        meta.update(_checkpoint_metadata(checkpoint))
        card = path.with_suffix(".json")
        if card.is_file():
            import json

            try:
                meta["card"] = json.loads(card.read_text())
            except ValueError:
                pass
        return cls(path, ready=True, metadata=meta)


def _checkpoint_metadata(checkpoint) -> dict:
    """Whatever JSON-friendly description the loaded checkpoint carries (config, metrics, ...)."""
    import json

    source = checkpoint if isinstance(checkpoint, dict) else vars(checkpoint) if hasattr(checkpoint, "__dict__") else {}
    out = {}
    for key, value in source.items():
        if key in ("state_dict", "model", "model_state", "optimizer", "network", "net"):
            continue
        try:
            json.dumps(value)
        except (TypeError, ValueError):
            continue
        out[key] = value
    return out
