"""The core's exceptions: MeshError (a stable machine ``code`` and a sentence a person can act on) and CliError."""
from __future__ import annotations


class MeshError(ValueError):
    """A mesh, field or parameter that cannot be used, with a stable ``code`` and a human ``detail`` sentence."""

    def __init__(self, code: str, detail: str):
        super().__init__(detail)
        self.code = code
        self.detail = detail


class CliError(Exception):
    """A usage problem of a command, worth one line to the user."""
