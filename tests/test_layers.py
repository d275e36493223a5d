"""The package's shape: the import layers hold, no import cycles, front ends without numerics,
reports without a backend switch."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import grimp

from tests.conftest import ROOT

PACKAGE = ROOT / "src" / "hp115id"


def _graph() -> grimp.ImportGraph:
    return grimp.build_graph("hp115id", exclude_type_checking_imports=True)


def test_no_import_cycles() -> None:
    graph = _graph()
    state: dict[str, int] = {}
    cycles: list[list[str]] = []

    def visit(module: str, stack: list[str]) -> None:
        state[module] = 1
        stack.append(module)
        for dep in sorted(graph.find_modules_directly_imported_by(module)):
            if state.get(dep) == 1:
                cycles.append([*stack[stack.index(dep):], dep])
            elif dep not in state:
                visit(dep, stack)
        stack.pop()
        state[module] = 2

    for module in sorted(graph.modules):
        if module not in state:
            visit(module, [])
    assert cycles == []


def test_layer_contracts_hold() -> None:
    done = subprocess.run([str(Path(sys.executable).parent / "lint-imports")], cwd=ROOT,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stdout[-3000:]
    assert "0 broken" in done.stdout


def test_every_module_is_in_a_layer() -> None:
    # a module the layers contract does not name is checked by nothing (hp115id.coupled_cycles
    # once imported hp115id.api, above it, unnoticed)
    import tomllib

    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    contract = next(c for c in config["tool"]["importlinter"]["contracts"]
                    if c["type"] == "layers")
    named = {part.strip() for layer in contract["layers"]
             for part in layer.replace(":", "|").split("|")}
    top = {f"hp115id.{p.stem}" for p in PACKAGE.glob("*.py") if p.stem != "__init__"}
    top |= {f"hp115id.{p.parent.name}" for p in PACKAGE.glob("*/__init__.py")}
    top -= {"hp115id.__main__"}
    assert sorted(top - named) == []


def _imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names.add(node.module.split(".")[0])
    return names


def test_command_line_holds_no_numerics() -> None:
    numerics = {"numpy", "pandas", "scipy", "cvxpy", "statsmodels", "filterpy", "matplotlib"}
    for module in sorted((PACKAGE / "cli").glob("*.py")):
        assert not (_imports(module) & numerics), module.name
        assert "json.dump" not in module.read_text(encoding="utf-8") or module.name in (
            "common.py", "records.py"), f"{module.name} serialises results itself"


def test_no_library_module_chooses_a_matplotlib_backend() -> None:
    offenders = [p.name for p in PACKAGE.rglob("*.py") if "matplotlib.use(" in p.read_text(
        encoding="utf-8")]
    assert offenders == []


def test_no_private_name_is_imported_across_modules() -> None:
    offenders = []
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module and \
                    node.module.startswith("hp115id"):
                offenders += [f"{path.name}: {node.module}.{a.name}" for a in node.names
                              if a.name.startswith("_") and a.name != "__version__"]
    assert offenders == []
