"""The package's import graph: no cycle between packages, no library module that imports a
command-line module, no private name imported from another module.

Read from the source with ``ast`` (function-level imports included: they are real dependencies,
only deferred), so nothing is imported to check it.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "vlmexplore"


def modules() -> Iterator[tuple[str, ast.Module]]:
    """(dotted module name, parsed source) of every module of the package."""
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = ["vlmexplore", *path.relative_to(PACKAGE).with_suffix("").parts]
        yield ".".join(parts).removesuffix(".__init__"), ast.parse(path.read_text(encoding="utf-8"), str(path))


def is_package(module: str) -> bool:
    return (PACKAGE.joinpath(*module.split(".")[1:]) / "__init__.py").is_file()


def imports(tree: ast.Module, module: str) -> Iterator[tuple[str, list[str], int]]:
    """(imported module, names taken from it, line) for every import of the package's own modules."""
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            target = node.module or ""
            if node.level:  # relative: from the module's package, one level up per extra dot
                base = module.split(".") if is_package(module) else module.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                target = ".".join([*base, node.module] if node.module else base)
            if target.split(".")[0] == "vlmexplore":
                yield target, [a.name for a in node.names], node.lineno
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "vlmexplore":
                    yield a.name, [], node.lineno


def package_of(module: str) -> str:
    """``vlmexplore.core.config`` -> ``core``; the top-level ``vlmexplore`` is its own node."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "vlmexplore"


def package_graph() -> dict[str, dict[str, list[str]]]:
    """package -> imported package -> ["module:line", ...] where the import is written."""
    graph: dict[str, dict[str, list[str]]] = {}
    for module, tree in modules():
        src = package_of(module)
        for target, _, line in imports(tree, module):
            dst = package_of(target)
            if dst != src:
                graph.setdefault(src, {}).setdefault(dst, []).append(f"{module}:{line}")
    return graph


def find_cycle(graph: dict[str, dict[str, list[str]]]) -> list[str] | None:
    state: dict[str, int] = {}  # 1 = on the stack, 2 = done
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, {})):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def test_no_import_cycle_between_packages() -> None:
    graph = package_graph()
    cycle = find_cycle(graph)
    where = [f"{a} -> {b}: {', '.join(graph[a][b][:3])}" for a, b in zip(cycle or [], (cycle or [])[1:], strict=False)]
    assert cycle is None, "package import cycle " + " -> ".join(cycle or []) + "\n" + "\n".join(where)


def test_the_cycle_check_finds_a_cycle() -> None:
    assert find_cycle({"a": {"b": []}, "b": {"c": []}, "c": {"a": []}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b": []}, "b": {"c": []}}) is None


def test_no_library_module_imports_a_command_module() -> None:
    bad = [f"{module}:{line} imports {target}" for module, tree in modules()
           if package_of(module) != "commands"
           for target, _, line in imports(tree, module) if package_of(target) == "commands"]
    assert not bad, "\n".join(bad)


def test_no_private_name_is_imported_from_another_module() -> None:
    bad = [f"{module}:{line} imports {name} from {target}" for module, tree in modules()
           for target, names, line in imports(tree, module) if target != module
           for name in names if name.startswith("_") and not name.startswith("__")]
    assert not bad, "\n".join(bad)
