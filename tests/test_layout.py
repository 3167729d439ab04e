"""The package layout holds: core imports neither service nor training, no import cycles, layers import downwards."""
from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: each core package may import only from the packages listed before it (and itself)
CORE_LAYERS = ["core.errors", "core.linalg", "core.mesh", "core.fields", "core.learned", "core.quadrangulate",
               "core.quality", "core.pipeline", "core.commands", "core.cli"]


def module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path) -> list[tuple[str, bool]]:
    """(imported module, at module level) for every import of our packages in the file."""
    tree = ast.parse(path.read_text())
    top = set(map(id, tree.body))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        for name in names:
            if name.split(".")[0] in ("core", "service", "training"):
                found.append((name, id(node) in top))
    return found


def layer_of(name: str) -> int | None:
    for i, prefix in enumerate(CORE_LAYERS):
        if name == prefix or name.startswith(prefix + "."):
            return i
    return None


def test_core_imports_neither_service_nor_training():
    bad = [(module_name(p), name) for p in (REPO / "core").rglob("*.py") for name, _ in imports(p)
           if name.split(".")[0] in ("service", "training")]
    assert bad == []


def test_core_layers_import_downwards():
    bad = []
    for path in (REPO / "core").rglob("*.py"):
        own = layer_of(module_name(path))
        for name, _ in imports(path):
            other = layer_of(name)
            if other is not None and own is not None and other > own:
                bad.append((module_name(path), name))
    assert bad == []


def test_no_import_cycles_between_modules():
    modules = {module_name(p): p for pkg in ("core", "service", "training") for p in (REPO / pkg).rglob("*.py")}
    graph = {m: {n for n, top in imports(p) if top and n in modules and n != m} for m, p in modules.items()}
    state: dict[str, int] = {}

    def visit(m: str, stack: list[str]) -> list[str] | None:
        state[m] = 1
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                return stack + [m, n]
            if n not in state and (cycle := visit(n, stack + [m])):
                return cycle
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            assert visit(m, []) is None


def test_quad_and_curvature_field_commands_do_not_import_torch(tmp_path):
    """`quadfield quad --field` and `quadfield field --method curvature` never load the network's modules."""
    import subprocess
    import sys

    from meshes import torus

    from core.mesh.quadmesh import write_obj

    write_obj(tmp_path / "t.obj", *torus(16, 8))
    script = """
import sys
from core.cli import build_parser
for argv in (["field", sys.argv[1], "-o", sys.argv[2], "--method", "curvature"],
             ["quad", sys.argv[1], "--field", sys.argv[2], "-o", sys.argv[3]]):
    args = build_parser().parse_args(argv)
    assert args.func(args) == 0
print(sorted(m for m in ("torch", "training.losses", "core.learned.network") if m in sys.modules))
"""
    out = subprocess.run([sys.executable, "-c", script, str(tmp_path / "t.obj"), str(tmp_path / "f.json"), str(tmp_path / "q.obj")],
                         capture_output=True, text=True, timeout=300, cwd=REPO)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_runtime_dependencies_are_the_services_own():
    """pymeshlab is the peer of one benchmark, not a dependency of the service."""
    import tomllib

    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    runtime = {d.split(">")[0].split("=")[0].split(";")[0].strip() for d in project["dependencies"]}
    assert "pymeshlab" not in runtime and "pymeshlab" in " ".join(project["optional-dependencies"]["dev"])
