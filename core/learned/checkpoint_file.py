"""Where a checkpoint file is, and the key its cached load is kept under."""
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
