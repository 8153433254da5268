"""The library's import structure: no circles, and no import from a lower layer up to a higher one.

LAYERS is the architecture, lowest first: a module may import from its own layer and those below. Every import
counts, top-level or inside a function, so a lazy import cannot hide a circle. ``python tests/test_imports.py
[REPO]`` prints the structure of a checkout (files, circles, upward imports, the longest file and function).
"""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

from conftest import REPO

LAYERS = [  # the folders of rllib_factored/ (and the repo's envs/), lowest first
    "core", "graphs", "envs", "models", "discovery", "algorithms", "results", "run", "commands",
]


def module_files(repo: Path = REPO) -> dict[str, Path]:
    """Module name (without ``rllib_factored.``: ``models.nn``; ``envs.x`` for the repo's envs/) -> file."""
    files = {}
    for root, prefix in ((repo / "rllib_factored", ""), (repo / "envs", "envs.")):
        for path in sorted(root.rglob("*.py")):
            parts = [*path.relative_to(root).parent.parts, path.stem]
            if parts[-1] == "__init__":
                parts = parts[:-1]
            files[(prefix + ".".join(parts)).rstrip(".")] = path
    return files


def imports(path: Path, known: set[str]) -> set[str]:
    """The library modules a file imports (a ``from rllib_factored import x`` of a module counts as that module)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            targets = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        else:
            continue
        for target in targets:
            if target == "rllib_factored" or target.startswith("rllib_factored."):
                name = target.removeprefix("rllib_factored").lstrip(".")
                while name not in known and "." in name:
                    name = name.rpartition(".")[0]
                if name in known:
                    found.add(name)
    return found


def import_graph(repo: Path = REPO) -> dict[str, set[str]]:
    """Each module's imports of other library modules, leaving out a package's own parents (importing
    ``rllib_factored.envs.x`` runs ``rllib_factored/__init__``; that is not a dependency)."""
    files = module_files(repo)
    graph = {}
    for name, path in files.items():
        parents = {name.rsplit(".", k)[0] for k in range(1, name.count(".") + 1)} | {""}
        graph[name] = imports(path, set(files)) - parents - {name}
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index, low, stack, on, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    return found


def layer_of(name: str) -> int:
    """A module's layer: its folder's place in LAYERS; the package's own ``__init__`` is above them all."""
    if name == "":
        return len(LAYERS)
    folder = name.split(".")[0]
    if folder not in LAYERS or (name not in LAYERS and "." not in name):
        raise KeyError(name)  # a module outside the folders
    return LAYERS.index(folder)


def upward(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    return sorted((a, b) for a, targets in graph.items() for b in targets if layer_of(b) > layer_of(a))


def longest_function(paths) -> tuple[int, str]:
    best = (0, "")
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                best = max(best, (node.end_lineno - node.lineno + 1, f"{path.name}:{node.name}"))
    return best


def has_layer(name: str) -> bool:
    try:
        return layer_of(name) >= 0
    except KeyError:
        return False


def test_every_module_has_a_layer():
    assert not [name for name in module_files() if not has_layer(name)]


def guide_table(guide: Path = REPO / "docs" / "guide.md") -> dict[str, list[str]]:
    """Folder -> its modules, as the guide's table "How the library is laid out" lists them, in its order."""
    text = guide.read_text().split("## How the library is laid out", 1)[1]
    rows = [line.split("|") for line in text.splitlines() if line.startswith("| `") and "/`" in line.split("|")[1]]
    return {re.findall(r"`(\w+)/`", row[1])[0]: re.findall(r"`(\w+)`", row[2]) for row in rows}


def test_the_guides_table_lists_the_layers_and_their_modules_as_they_are():
    table = guide_table()
    assert list(table) == LAYERS
    folders = sorted(p.name for p in (REPO / "rllib_factored").iterdir() if (p / "__init__.py").is_file())
    assert sorted(set(LAYERS) - {"envs"}) == folders
    for folder in folders:  # every module of a folder, in its row (envs/: its files are named in their own docs)
        modules = sorted(p.stem for p in (REPO / "rllib_factored" / folder).glob("*.py") if p.stem != "__init__")
        assert sorted(table[folder]) == modules, folder


def test_no_import_circles():
    assert circles(import_graph()) == []


def test_no_import_runs_from_a_lower_layer_up():
    assert upward(import_graph()) == []


def test_the_check_sees_a_circle_and_an_upward_import():
    graph = {"core.schema": {"commands.cli"}, "commands.cli": {"core.schema"}}
    assert circles(graph) == [["commands.cli", "core.schema"]] and upward(graph) == [("core.schema", "commands.cli")]


if __name__ == "__main__":
    repo = Path(sys.argv[1]) if len(sys.argv) > 1 else REPO
    files, graph = module_files(repo), import_graph(repo)
    sizes = sorted(((len(p.read_text().splitlines()), p.name) for p in files.values()), reverse=True)
    folders = sorted({name.split(".")[0] for name in files if "." in name})
    print(f"{len(folders)} folders ({', '.join(folders)}), {len(files)} files, {sum(n for n, _ in sizes)} lines; "
          f"longest file {sizes[0][1]} ({sizes[0][0]} lines); "
          f"longest function {longest_function(files.values())[1]} ({longest_function(files.values())[0]} lines)")
    print(f"circles: {circles(graph)}")
    try:
        print(f"upward imports: {upward(graph)}")
    except KeyError as e:
        print(f"a module with no layer: {e}")
