"""The package's imports point down its layers and close no cycle.

Every module of ``src/fbl_pin`` is parsed with ``ast``; every import counts, at module
level, inside functions and under ``TYPE_CHECKING`` alike, so that no cycle can hide behind
an import placed inside a function.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SOURCE = Path(__file__).resolve().parents[1] / "src" / "fbl_pin"

#: Rank of each top-level part of the package: a module may import only from a rank at or
#: below its own (architecture: toolchain → symbolic → robot, trajectory → neural models →
#: controllers → simulation → learning → codegen → studies → cli).
LAYERS: dict[str, int] = {
    "exceptions": 0,
    "_validation": 0,
    "_files": 0,
    "_buffered": 0,
    "_lazy": 0,
    "_version": 0,
    "toolchain": 1,
    "symbolic": 2,
    "robot": 3,
    "trajectory": 3,
    "gains": 3,
    "results": 3,
    "lie": 3,
    "formulas": 3,
    "differences": 3,
    "plotting": 3,
    "catalogue": 3,
    "neural": 4,
    "controllers": 5,
    "sim": 6,
    "learning": 7,
    "codegen": 8,
    "viz": 8,
    "studies": 9,
    "cli": 10,
    "__init__": 11,
    "rotations": 3,
    "task_kinematics": 3,
    "task_trajectory": 3,
    "urdf_physics": 3,
}


def _module_name(path: Path) -> str:
    parts = ("fbl_pin", *path.relative_to(SOURCE).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(path): path for path in sorted(SOURCE.rglob("*.py"))}


def _resolve(module: str, path: Path, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    base = package[: len(package) - node.level + 1]
    return ".".join([*base, node.module] if node.module else base)


def _imports(module: str) -> set[str]:
    """The fbl_pin modules ``module`` imports (a name that is a submodule counts as it)."""
    path = MODULES[module]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(module, path, node)
            targets = [
                f"{target}.{alias.name}" if f"{target}.{alias.name}" in MODULES else target
                for alias in node.names
            ]
        else:
            continue
        found.update(t for t in targets if t == "fbl_pin" or t.startswith("fbl_pin."))
    found.discard(module)
    return found


GRAPH = {module: _imports(module) for module in MODULES}


def _layer(module: str) -> int:
    parts = module.split(".")
    return LAYERS["__init__" if len(parts) == 1 else parts[1]]


def test_every_part_of_the_package_has_a_layer():
    tops = {module.split(".")[1] for module in MODULES if "." in module}
    assert tops <= set(LAYERS), f"give these a layer in LAYERS: {sorted(tops - set(LAYERS))}"
    # The parse sees the imports that matter: the simulation loop imports the controllers.
    assert "fbl_pin.controllers.base" in GRAPH["fbl_pin.sim.loop"]


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_point_down_the_layers(module):
    upward = sorted(t for t in GRAPH[module] if _layer(t) > _layer(module))
    assert not upward, f"{module} (layer {_layer(module)}) imports higher layers: {upward}"


def test_no_import_cycle():
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(node: str) -> None:  # Tarjan's strongly connected components
        index[node] = low[node] = len(index)
        stack.append(node)
        for target in sorted(GRAPH.get(node, ())):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for module in sorted(GRAPH):
        if module not in index:
            visit(module)
    assert not cycles, f"import cycles: {cycles}"


def test_the_checker_sees_a_cycle_and_an_upward_import(monkeypatch):
    """The checks can fail: a planted cycle and an upward arrow are reported."""
    planted = {**GRAPH, "fbl_pin.robot": GRAPH["fbl_pin.robot"] | {"fbl_pin.sim.loop"}}
    monkeypatch.setattr(f"{__name__}.GRAPH", planted)
    with pytest.raises(AssertionError, match="cycles"):
        test_no_import_cycle()
    with pytest.raises(AssertionError, match="imports higher layers"):
        test_imports_point_down_the_layers("fbl_pin.robot")
