"""The ``quadfield`` command line.

The core commands live in :mod:`core.commands`; the training and service packages add
theirs through the ``quadfield.commands`` entry-point group (see pyproject.toml), so core
never imports them. Every command module has ``register(subparsers)`` adding parsers whose
``func(args) -> int`` runs it, and imports what a command needs only when it runs, so that
``quadfield quad`` does not load torch. The entry points are read only when the command is
not a core one (or for the overall help), which keeps a core command's start-up short.
Errors print one line and exit non-zero.
"""
from __future__ import annotations

import argparse
import sys

from core.commands import fields, quad
from core.errors import CliError, MeshError


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser for ``argv`` (None: every command, the core ones and the entry points')."""
    parser = argparse.ArgumentParser(prog="quadfield", description="Learned frame fields and quad meshes.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    fields.register(sub)
    quad.register(sub)
    if _command(argv) not in sub.choices:
        from importlib.metadata import entry_points

        for ep in entry_points(group="quadfield.commands"):
            ep.load()(sub)  # a command module that cannot be imported is an error, not a missing command
    return parser


def _check_output_folders(args: argparse.Namespace) -> None:
    """A command's output files (``--output``, ``--report``) must go to folders that exist: said before any work."""
    from pathlib import Path

    for name in ("output", "report"):
        path = getattr(args, name, None)
        if isinstance(path, str) and not Path(path).resolve().parent.is_dir():
            raise MeshError("invalid_parameter", f"The folder of the {name} file '{path}' does not exist.")


def _command(argv: list[str] | None) -> str | None:
    """The command word of ``argv`` (its first argument that is not an option), or None."""
    if argv is None:
        return None
    return next((a for a in argv if not a.startswith("-")), None)


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    args = build_parser(argv).parse_args(argv)
    try:
        _check_output_folders(args)
        code = args.func(args)
    except MeshError as exc:
        print(f"quadfield: error: [{exc.code}] {exc.detail}", file=sys.stderr)
        sys.exit(2)
    except OSError as exc:  # a file the command reads or writes that the system refuses
        where = f" '{exc.filename}'" if exc.filename else ""
        print(f"quadfield: error: [io_error] {exc.strerror or exc}{where}.", file=sys.stderr)
        sys.exit(2)
    except (CliError, ValueError) as exc:
        print(f"quadfield: error: {exc}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        sys.exit(130)
    sys.exit(code or 0)


if __name__ == "__main__":
    main()
