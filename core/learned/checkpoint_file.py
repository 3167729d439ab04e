"""Where a checkpoint file is, the key its cached load is kept under, and its contents read and checked."""
from __future__ import annotations

from pathlib import Path

from core.errors import MeshError


def checkpoint_key(path: str | Path | None, default: Path, what: str) -> tuple[str, int, int]:
    """(resolved path, modification time in ns, size) of ``path`` (``default`` when None), so that
    a cached load is redone when the file changes; ``checkpoint_not_found`` naming ``what`` when it is missing."""
    path = Path(path) if path else default
    if not path.is_file():
        raise MeshError("checkpoint_not_found", f"{what} checkpoint '{path}' does not exist.")
    stat = path.stat()
    return str(path.resolve()), stat.st_mtime_ns, stat.st_size


def read_checkpoint(path: str, checkpoint_format: str) -> dict:
    """The dict a checkpoint file holds; ``invalid_checkpoint`` when it cannot be loaded or is not of
    ``checkpoint_format``."""
    import torch

    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # pickle/zip errors of a corrupt or foreign file
        raise MeshError("invalid_checkpoint", f"'{path}' is not a loadable checkpoint: {str(exc).splitlines()[0][:200]}") from None
    if not isinstance(ckpt, dict) or ckpt.get("format") != checkpoint_format:
        raise MeshError("invalid_checkpoint", f"'{path}' is not a {checkpoint_format} checkpoint.")
    return ckpt
