"""The package's import graph against the layer table of docs/ARCHITECTURE.md.

Every import of the package's own modules, at module level and inside functions, is read from the
source with ``ast`` (nothing is imported to check it) and held against the table itself, parsed
from the document, so that the document and the code cannot drift apart: a module imports at
module level only what its row's "imports" cell names, and inside a function only what the cell
names after "lazily". Also: no cycle between packages, no library module that imports a command
module, no private name imported from another module, and robot and vendor SDKs only where the
rules say, only inside functions.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "vlmexplore"
ARCHITECTURE = ROOT / "docs" / "ARCHITECTURE.md"

# Known breaks of the table, each to be deleted by the change that fixes it (the last test fails
# when an entry is no longer needed). Keys: (importing module, imported module).
KNOWN_EXCEPTIONS: dict[tuple[str, str], str] = {
}

# Robot middleware and vendor SDKs: imported only inside functions, only by these packages.
SDKS = ("rospy", "actionlib", "tf2_ros", "geometry_msgs", "nav_msgs", "sensor_msgs", "move_base_msgs",
        "rosgraph_msgs", "visualization_msgs", "std_msgs", "rclpy", "tf2_msgs", "nav2_msgs", "action_msgs",
        "google.genai", "openai", "anthropic", "ray")
SDK_HOMES = ("ros", "ros2", "vlm/providers", "eval/executors")


# -- the source ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Import:
    target: str  # dotted module name
    names: tuple[str, ...]  # the names taken from it (from-imports)
    line: int
    lazy: bool  # inside a function


def modules() -> Iterator[tuple[str, ast.Module]]:
    """(dotted module name, parsed source) of every module of the package."""
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = ["vlmexplore", *path.relative_to(PACKAGE).with_suffix("").parts]
        yield ".".join(parts).removesuffix(".__init__"), ast.parse(path.read_text(encoding="utf-8"), str(path))


def is_package(module: str) -> bool:
    return (PACKAGE.joinpath(*module.split(".")[1:]) / "__init__.py").is_file()


def is_module(module: str) -> bool:
    return is_package(module) or PACKAGE.joinpath(*module.split(".")[1:]).with_suffix(".py").is_file()


def all_imports(tree: ast.Module) -> Iterator[tuple[ast.Import | ast.ImportFrom, bool]]:
    """Every import statement with whether it sits inside a function (a lazy import)."""
    def walk(node: ast.AST, lazy: bool) -> Iterator[tuple[ast.Import | ast.ImportFrom, bool]]:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.Import | ast.ImportFrom):
                yield child, lazy
            yield from walk(child, lazy or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda))

    yield from walk(tree, False)


def imports(tree: ast.Module, module: str) -> Iterator[Import]:
    """Every import of the package's own modules. ``from a import b`` where ``a.b`` is a module
    counts as an import of ``a.b``."""
    for node, lazy in all_imports(tree):
        if isinstance(node, ast.ImportFrom):
            target = node.module or ""
            if node.level:  # relative: from the module's package, one level up per extra dot
                base = module.split(".") if is_package(module) else module.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                target = ".".join([*base, node.module] if node.module else base)
            if target.split(".")[0] != "vlmexplore":
                continue
            names = tuple(a.name for a in node.names)
            subs = [f"{target}.{n}" for n in names if is_module(f"{target}.{n}")]
            for sub in subs:
                yield Import(sub, (), node.lineno, lazy)
            if len(subs) < len(names):
                yield Import(target, tuple(n for n in names if f"{target}.{n}" not in subs), node.lineno, lazy)
        else:
            for a in node.names:
                if a.name.split(".")[0] == "vlmexplore":
                    yield Import(a.name, (), node.lineno, lazy)


def package_of(module: str) -> str:
    """``vlmexplore.core.config`` -> ``core``; the top-level ``vlmexplore`` is its own node."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "vlmexplore"


def path_of(module: str) -> tuple[str, ...]:
    """``vlmexplore.runner.stop`` -> ``("runner", "stop")``."""
    return tuple(module.split(".")[1:])


# -- the table ----------------------------------------------------------------------------------
@dataclass
class Row:
    layer: str
    units: list[tuple[str, ...]]  # what the row holds: packages and modules, as paths
    eager: list[tuple[str, ...]]  # what it may import at module level
    lazy: list[tuple[str, ...]]  # what it may import inside functions (the cell's "lazily" part)
    everything: bool = False


def unit(name: str) -> tuple[str, ...]:
    """```runner/stop.py``` or ```core/``` or ```core``` -> a path of the package."""
    return tuple(p for p in name.strip().removesuffix(".py").split("/") if p)


def names_in(text: str) -> list[tuple[str, ...]]:
    return [unit(n) for n in re.findall(r"`([^`]+)`", text)]


def parse_layer_table(text: str) -> list[Row]:
    """The rows of the table under "## Layers". Its "package" cell names what the row holds
    (backticked paths, a bare file name continuing the folder before it); its "imports" cell
    names what the row may import: backticked paths (or "everything"), and after the word
    "lazily" what it may import only inside functions. Text in parentheses is commentary."""
    section = text.split("\n## Layers", 1)[1].split("\n## ", 1)[0]
    lines = [ln for ln in section.splitlines() if ln.startswith("|")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    col = {name.split()[0]: i for i, name in enumerate(header)}
    rows: list[Row] = []
    layer = ""
    for ln in lines[2:]:
        cells = [c.strip() for c in ln.strip().strip("|").split("|")]
        layer = cells[col["layer"]] or layer
        units: list[tuple[str, ...]] = []
        for name in names_in(cells[col["package"]]):
            if len(name) == 1 and units and len(units[-1]) > 1 and "." not in name[0] \
                    and not (PACKAGE / name[0]).is_dir():
                name = (*units[-1][:-1], name[0])  # `runner/record.py`, `stop.py`
            units.append(name)
        cell = cells[col["imports"]]
        while re.search(r"\([^()]*\)", cell):
            cell = re.sub(r"\([^()]*\)", "", cell)
        eager_text, _, lazy_text = cell.partition("lazily")
        rows.append(Row(layer, units, names_in(eager_text), names_in(lazy_text),
                        everything=bool(re.search(r"\beverything\b", cell))))
    return rows


def under(path: tuple[str, ...], prefixes: list[tuple[str, ...]]) -> bool:
    return any(path[: len(p)] == p for p in prefixes)


def row_of(rows: list[Row], module: str) -> Row | None:
    """The row holding ``module``: the one naming the longest prefix of its path."""
    path = path_of(module)
    best: tuple[int, Row | None] = (-1, None)
    for row in rows:
        for u in row.units:
            if path[: len(u)] == u and len(u) > best[0]:
                best = (len(u), row)
    return best[1]


def breaks(rows: list[Row]) -> dict[tuple[str, str], str]:
    """(importing module, imported module) -> "module:line imports target (why)" for every import
    the table does not allow."""
    found: dict[tuple[str, str], str] = {}
    for module, tree in modules():
        row = row_of(rows, module)
        if row is None:
            continue  # test_every_module_has_a_row says so
        for imp in imports(tree, module):
            target = path_of(imp.target)
            if not target:
                continue  # the top-level package: its __version__
            if imp.lazy:
                ok = row.everything or under(target, row.lazy)
                why = "inside a function; the row allows it at module level: hoist it" \
                    if under(target, row.units + row.eager) else "inside a function; not in the row's lazily part"
            else:
                ok = row.everything or under(target, row.units + row.eager)
                why = "at module level; " + ("the row allows it only lazily" if under(target, row.lazy)
                                             else "not in the row's imports")
            if not ok:
                found.setdefault((module, imp.target), f"{module}:{imp.line} imports {imp.target} ({why})")
    return found


def table() -> list[Row]:
    return parse_layer_table(ARCHITECTURE.read_text(encoding="utf-8"))


# -- the tests ----------------------------------------------------------------------------------
def test_the_layer_table_is_read_from_the_document() -> None:
    rows = table()
    layers = [r.layer for r in rows]
    assert layers[0] == "helpers" and "strategies" in layers and layers[-1] == "commands"
    methods = row_of(rows, "vlmexplore.methods.frontier_loop")
    assert methods is not None and ("core",) in methods.eager and ("sim",) not in methods.eager + methods.lazy
    assert row_of(rows, "vlmexplore.runner.stop") is not row_of(rows, "vlmexplore.runner.episode")
    assert row_of(rows, "vlmexplore.commands.main").everything  # type: ignore[union-attr]


def test_the_table_parser_reads_the_cells() -> None:
    doc = ("x\n## Layers\n\n| layer | package | holds | imports (of this package) |\n|---|---|---|---|\n"
           "| low | `a/` | things (`b/` in passing) | – |\n"
           "| high | `b/x.py`, `y.py` | more | `a` (for `c`); lazily `c/`, `d` |\n"
           "| | `c/` | | everything |\n\n## Next\n| a | b |\n")
    rows = parse_layer_table(doc)
    assert [r.layer for r in rows] == ["low", "high", "high"]
    assert rows[0].units == [("a",)] and rows[0].eager == [] and rows[0].lazy == []
    assert rows[1].units == [("b", "x"), ("b", "y")]
    assert rows[1].eager == [("a",)] and rows[1].lazy == [("c",), ("d",)]
    assert rows[2].everything and not rows[1].everything


def test_every_module_has_a_row_and_every_name_in_the_table_exists() -> None:
    rows = table()
    missing = [m for m, _ in modules() if path_of(m) and row_of(rows, m) is None]
    assert not missing, "modules no row of docs/ARCHITECTURE.md's layer table holds: " + ", ".join(missing)
    named = [u for r in rows for u in r.units + r.eager + r.lazy]
    unknown = ["/".join(u) for u in named if not is_module(".".join(("vlmexplore", *u)))]
    assert not unknown, "the layer table names what the package does not have: " + ", ".join(unknown)


def test_every_import_follows_the_layer_table() -> None:
    found = breaks(table())
    new = [why for key, why in sorted(found.items()) if key not in KNOWN_EXCEPTIONS]
    assert not new, "imports against docs/ARCHITECTURE.md's layer table:\n" + "\n".join(new)


def test_the_layer_check_finds_a_break() -> None:
    """A strategy importing the simulator, or a lazy import the table does not name, is caught."""
    rows = table()
    methods = row_of(rows, "vlmexplore.methods.base")
    assert methods is not None
    sim = ("sim",)
    assert not under(sim, methods.units + methods.eager + methods.lazy)
    helpers = row_of(rows, "vlmexplore.util.jit")
    assert helpers is not None and not under(("core",), helpers.lazy)


def test_every_known_exception_is_still_needed() -> None:
    found = breaks(table())
    stale = [f"{a} -> {b}" for a, b in KNOWN_EXCEPTIONS if (a, b) not in found]
    assert not stale, "fixed: delete from KNOWN_EXCEPTIONS: " + ", ".join(stale)


def package_graph() -> dict[str, dict[str, list[str]]]:
    """package -> imported package -> ["module:line", ...] where the import is written."""
    graph: dict[str, dict[str, list[str]]] = {}
    for module, tree in modules():
        src = package_of(module)
        for imp in imports(tree, module):
            dst = package_of(imp.target)
            if dst != src:
                graph.setdefault(src, {}).setdefault(dst, []).append(f"{module}:{imp.line}")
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
    bad = [f"{module}:{imp.line} imports {imp.target}" for module, tree in modules()
           if package_of(module) != "commands"
           for imp in imports(tree, module) if package_of(imp.target) == "commands"]
    assert not bad, "\n".join(bad)


def test_no_private_name_is_imported_from_another_module() -> None:
    bad = [f"{module}:{imp.line} imports {name} from {imp.target}" for module, tree in modules()
           for imp in imports(tree, module) if imp.target != module
           for name in imp.names if name.startswith("_") and not name.startswith("__")]
    assert not bad, "\n".join(bad)


def test_robot_and_vendor_sdks_load_only_inside_functions_of_their_homes() -> None:
    bad = []
    for module, tree in modules():
        home = under(path_of(module), [unit(h) for h in SDK_HOMES])
        for node, lazy in all_imports(tree):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
            for name in names:
                if any(name == s or name.startswith(s + ".") for s in SDKS) and not (home and lazy):
                    bad.append(f"{module}:{node.lineno} imports {name}")
    assert not bad, "\n".join(bad)


def test_a_baseline_takes_nothing_from_another_method() -> None:
    """Each method module is its own page: what two methods share lives in methods/base.py, nav/
    or core/, not in one of them."""
    own = {"vlmexplore.methods.base"}
    bad = [f"{module}:{imp.line} imports {imp.target}" for module, tree in modules()
           if package_of(module) == "methods"
           for imp in imports(tree, module)
           if package_of(imp.target) == "methods" and imp.target not in own | {module}
           and not _same_family(module, imp.target)]
    assert not bad, "\n".join(bad)


def _same_family(module: str, target: str) -> bool:
    """The paper's loop and its parts (``frontier_*`` modules) are one family."""
    leaf = lambda m: m.rsplit(".", 1)[-1]  # noqa: E731
    return leaf(module).startswith("frontier") and leaf(target).startswith("frontier")
