"""Build the Blender add-on zip: clients/blender/*.py plus a copy of clients/quadfield_client.py, one package.

The client has one source (clients/quadfield_client.py); the add-on imports it as ``.quadfield_client`` from the
copy this build puts beside its modules. Usage: ``python3 clients/build_blender_addon.py [OUT.zip]`` (``make
blender-addon`` writes dist/quadfield_blender.zip).
"""
from __future__ import annotations

import argparse
import ast
import zipfile
from pathlib import Path

CLIENTS = Path(__file__).resolve().parent
#: the add-on's module name in Blender (its folder in the zip)
PACKAGE = "quadfield_blender"
DEFAULT_OUT = CLIENTS.parent / "dist" / f"{PACKAGE}.zip"


def sources() -> dict[str, Path]:
    """Zip member name -> source file."""
    members = {f"{PACKAGE}/{path.name}": path for path in sorted((CLIENTS / "blender").glob("*.py"))}
    members[f"{PACKAGE}/quadfield_client.py"] = CLIENTS / "quadfield_client.py"
    return members


def build(out: Path = DEFAULT_OUT) -> Path:
    """Write the zip (fixed timestamps, so the same sources give the same bytes)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, path in sources().items():
            info = zipfile.ZipInfo(name, date_time=(2020, 1, 1, 0, 0, 0))
            info.compress_type, info.external_attr = zipfile.ZIP_DEFLATED, 0o644 << 16
            archive.writestr(info, path.read_bytes())
    return out


def bl_info(init_source: str) -> dict:
    """The ``bl_info`` literal of an add-on's __init__.py, read as Blender reads it (without running the file)."""
    for node in ast.parse(init_source).body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "bl_info" for t in node.targets):
            return ast.literal_eval(node.value)
    raise ValueError("The add-on's __init__.py has no bl_info.")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", type=Path, default=DEFAULT_OUT)
    print(build(parser.parse_args().out))


if __name__ == "__main__":
    main()
