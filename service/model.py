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
    def load(cls, path: Path, device: str = "auto") -> ModelState:
        """Try to load the checkpoint and find its device; never raises (a missing model or GPU only disables
        method=learned)."""
        path = Path(path)
        if not path.is_file():
            return cls(path, reason=f"No checkpoint '{path.name}' is installed; method=learned is unavailable, method=curvature works.")
        try:
            from core.learned.device import inference_device
            from core.learned.infer import load_checkpoint

            resolved = str(inference_device(device))

            started = time.perf_counter()
            _, meta = load_checkpoint(str(path))
            load_s = time.perf_counter() - started
        except Exception as exc:  # a broken or incompatible file must not stop the service
            reason = getattr(exc, "detail", None) or f"{type(exc).__name__}: {str(exc)[:300]}"
            return cls(path, reason=f"The checkpoint '{path.name}' could not be loaded: {reason.replace(str(path), path.name)}")
        metadata = {"file": path.name, "bytes": path.stat().st_size, "device": resolved,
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
        out[key] = _without_server_paths(value)
    return out


def _without_server_paths(value):
    """Absolute paths of the machine that trained or serves the model -> their last part."""
    if isinstance(value, dict):
        return {k: _without_server_paths(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_without_server_paths(v) for v in value]
    if isinstance(value, str) and value.startswith("/"):
        return Path(value).name
    return value
