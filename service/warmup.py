"""Imported by the worker pool's forkserver (see service.pool.PRELOAD): runs tiny jobs there.

Every job process is forked from the forkserver, so it inherits what this warm-up loaded:
imported modules, numba kernels, libigl's lazily initialised parts, the checkpoint and the
learned method's own imports (the remesher alone imports for about a second). Without it
each job pays that start-up before doing any work. A failure here only costs that time
back; it never stops the pool.
"""
from __future__ import annotations


def _tiny_torus_obj(n_major: int = 12, n_minor: int = 6) -> bytes:
    import numpy as np

    from core.mesh.quadmesh import obj_text

    i, j = np.meshgrid(np.arange(n_major), np.arange(n_minor), indexing="ij")
    phi, theta = 2 * np.pi * i / n_major, 2 * np.pi * j / n_minor
    V = np.stack([(2 + 0.7 * np.cos(theta)) * np.cos(phi), (2 + 0.7 * np.cos(theta)) * np.sin(phi), 0.7 * np.sin(theta)], -1)
    idx = lambda a, b: (a % n_major) * n_minor + (b % n_minor)
    Q = np.stack([idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)], -1).reshape(-1, 4)
    return obj_text(V.reshape(-1, 3), np.concatenate([Q[:, [0, 1, 2]], Q[:, [0, 2, 3]]])).encode()


def _checkpoint() -> str | None:
    """The configured checkpoint, loaded here so job processes find it in core.learned.infer's cache."""
    try:
        from core.learned.infer import load_checkpoint
        from service.settings import get_settings

        path = get_settings().checkpoint
        if path.is_file():
            load_checkpoint(str(path))
            return str(path)
    except Exception:
        pass
    return None


def warm_up() -> bool:
    """A curvature quad mesh (quadrangulator, quality report) and, with a checkpoint, a learned field of a tiny torus."""
    from service.pipeline import JobInput, run

    try:
        run(JobInput(mesh=_tiny_torus_obj(), format="obj", method="curvature"))
        checkpoint = _checkpoint()
        if checkpoint is not None:
            run(JobInput(mesh=_tiny_torus_obj(), format="obj", method="learned", checkpoint=checkpoint, quadrangulate=False))
        return True
    except Exception:
        return False


WARMED = warm_up()
