"""The ``quadfield`` command line.

The core commands live in :mod:`core.commands`; the training and service packages add
theirs through the ``quadfield.commands`` entry-point group (see pyproject.toml), so core
never imports them. Every command module has ``register(subparsers)`` adding parsers whose
``func(args) -> int`` runs it, and imports what a command needs only when it runs, so that
``quadfield quad`` does not load torch. Errors print one line and exit non-zero.
"""
from __future__ import annotations

import argparse
import sys
from importlib.metadata import entry_points

from core.commands import fields, quad
from core.errors import CliError, MeshError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="quadfield", description="Learned frame fields and quad meshes.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    fields.register(sub)
    quad.register(sub)
    for ep in entry_points(group="quadfield.commands"):
        ep.load()(sub)  # a command module that cannot be imported is an error, not a missing command
    return parser


def main(argv: list[str] | None = None) -> None:
    args = build_parser().parse_args(argv)
    try:
        code = args.func(args)
    except MeshError as exc:
        print(f"quadfield: error: [{exc.code}] {exc.detail}", file=sys.stderr)
        sys.exit(2)
    except (CliError, FileNotFoundError, ValueError) as exc:
        print(f"quadfield: error: {exc}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        sys.exit(130)
    sys.exit(code or 0)


if __name__ == "__main__":
    main()
