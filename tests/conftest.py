"""Shared test set-up: the helper modules beside the tests, and fixtures several test files use.

The helpers (``meshes``, ``service_helpers``, ``service_inputs``, ``service_server``) are plain
modules in this folder, imported by name; this file puts the folder on ``sys.path`` so that
holds however pytest is started.
"""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
if str(TESTS) not in sys.path:
    sys.path.insert(0, str(TESTS))

from meshes import BASE_OBJ  # noqa: E402


@pytest.fixture(scope="session")
def makehuman_body() -> Path:
    """The MakeHuman base mesh (``../shared/makehuman``); the test is skipped where it is missing."""
    if not BASE_OBJ.is_file():
        pytest.skip("MakeHuman assets missing (../shared/makehuman)")
    return BASE_OBJ


@pytest.fixture
def keep_two_quads(monkeypatch):
    """Call it to make quad extraction keep only two of its quads (a map that folded away), on the first ``calls``
    extractions (all where None)."""
    import core.quadrangulate.extract as extract

    real, count = extract.extract_quads, [0]

    def install(calls: int | None = None) -> None:
        def two_quads(*args, **kwargs):
            out = real(*args, **kwargs)
            count[0] += 1
            if calls is None or count[0] <= calls:
                out.quads = out.quads[:2]
            return out

        monkeypatch.setattr(extract, "extract_quads", two_quads)

    return install
