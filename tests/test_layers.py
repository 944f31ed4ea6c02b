"""The package's layering: each part imports only parts below it, and no modules import in a cycle.

Read from the source (ast), so it holds for imports a test run never executes. Imports inside
functions count for the layers (they are still dependencies) but not for cycles (a deferred import
is how a module breaks one on purpose).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "lerobot_hop"
# bottom to top; a part may import any part of a lower layer (the package's own __init__ registers
# the envs and the policy, and sits above them all)
LAYERS = (
    {"constants", "choices"},
    {"robot"},
    {"features"},
    {"datasets", "contact_sheet"},
    {"envs"},
    {"retarget", "policies"},
    {"experiment"},
    {"rl"},
)
LAYER_OF = {part: level for level, parts in enumerate(LAYERS) for part in parts}


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path, top_level_only: bool) -> set[str]:
    """The lerobot_hop modules a file imports (`from a import b` counts a.b when that is a module)."""
    tree = ast.parse(path.read_text())
    package = module_name(path) if path.name == "__init__.py" else module_name(path).rsplit(".", 1)[0]
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    found = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([node.module] if node.module else [])])
            found.add(base)
            found |= {f"{base}.{alias.name}" for alias in node.names}
    return {name for name in found if name.split(".")[0] == "lerobot_hop" and exists(name)}


def exists(name: str) -> bool:
    path = PACKAGE.parent.joinpath(*name.split("."))
    return path.with_suffix(".py").exists() or (path / "__init__.py").exists()


def part_of(name: str) -> str | None:
    """The package part (`envs`, `features`, ...) a module belongs to; None for the package itself."""
    parts = name.split(".")
    return parts[1] if len(parts) > 1 else None


MODULES = sorted(PACKAGE.rglob("*.py"))


def test_every_part_has_a_layer():
    parts = {part_of(module_name(p)) for p in MODULES} - {None}
    assert parts <= set(LAYER_OF), f"place {sorted(parts - set(LAYER_OF))} in LAYERS"


@pytest.mark.parametrize("path", MODULES, ids=lambda p: module_name(p))
def test_imports_go_only_downward(path):
    source = part_of(module_name(path))
    if source is None:
        return
    upward = [
        name
        for name in imports(path, top_level_only=False)
        if (target := part_of(name)) not in (None, source) and LAYER_OF[target] >= LAYER_OF[source]
    ]
    assert not upward, (
        f"{module_name(path)} (layer {LAYER_OF[source]}) imports {upward} from its layer or above"
    )


def test_no_module_imports_in_a_cycle():
    graph = {module_name(p): imports(p, top_level_only=True) for p in MODULES}
    state: dict[str, str] = {}

    def visit(module: str, trail: list[str]) -> None:
        state[module] = "open"
        for nxt in sorted(graph.get(module, ())):
            if state.get(nxt) == "open":
                cycle = [*trail[trail.index(nxt) :], nxt] if nxt in trail else [module, nxt]
                pytest.fail(f"import cycle: {' -> '.join(cycle)}")
            if nxt not in state:
                visit(nxt, [*trail, nxt])
        state[module] = "done"

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])
