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
            load_checkpoint(str(path))  # proves the network can be built from it
            load_s = time.perf_counter() - started
        except Exception as exc:  # a broken or incompatible file must not stop the service
            return cls(path, reason=f"The checkpoint at {path} could not be loaded: {type(exc).__name__}: {str(exc)[:300]}")
        meta = {
            "path": str(path),
            "bytes": path.stat().st_size,
            "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
            "load_seconds": round(load_s, 3),
        }
        meta.update(_checkpoint_metadata(path))
        card = path.with_suffix(".json")
        if card.is_file():
            import json

            try:
                meta["card"] = json.loads(card.read_text())
            except ValueError:
                pass
        return cls(path, ready=True, metadata=meta)


def _checkpoint_metadata(path: Path) -> dict:
    """The checkpoint's own description (format, config, metrics, data hash, epoch): everything but the weights."""
    import json

    import torch

    try:
        raw = torch.load(str(path), map_location="cpu", weights_only=True)
    except Exception:  # loadable by core.infer but not a plain dict: no extra description
        return {}
    if not isinstance(raw, dict):
        return {}
    out = {}
    for key, value in raw.items():
        if key in ("state_dict", "optimizer"):
            continue
        try:
            json.dumps(value)
        except (TypeError, ValueError):
            continue
        out[key] = value
    return out
