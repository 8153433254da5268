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

LAYERS = [
    ("foundation", {"schema", "upstream", "registry", "resumable", "finite", "outputs"}),
    ("graphs", {"graph", "graph_source"}),
    ("networks", {"nn"}),
    ("envs", {"envs"}),  # and every module of envs/: a new env is a file and its registry line, no edit here
    ("models", {"model_config", "networks", "transitions", "transition_model", "uct"}),
    ("algorithms", {"rl_modules", "catalog_models", "learners", "fast_dqn", "factored_mcts", "discovery",
                    "graph_screen", "discover_in_run", "graph_check_in_run"}),
    ("driver", {"trial", "schedulers", "wiring", "classic_keys", "experiment", "benchmark"}),
    ("results", {"seed_stats", "analysis", "plots", "compare", "evaluate", "export", "reference"}),
    ("commands", {"runner", "train_cli", "benchmark_cli", "evaluate_cli", "graph_cli", "cli"}),
    ("package", {""}),
]


def module_files(repo: Path = REPO) -> dict[str, Path]:
    """Module name (without ``rllib_factored.``; ``envs.x`` for the repo's envs/) -> file."""
    files = {}
    for folder, prefix in ((repo / "rllib_factored", ""), (repo / "envs", "envs.")):
        for path in sorted(folder.glob("*.py")):
            name = prefix + path.stem if path.stem != "__init__" else prefix.rstrip(".")
            files[name] = path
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
        parents = {name.rpartition(".")[0] if "." in name else "", ""} - {name}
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
    key = "envs" if name.startswith("envs.") else name
    for k, (_, members) in enumerate(LAYERS):
        if key in members:
            return k
    raise KeyError(name)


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


def guide_layers(guide: Path = REPO / "docs" / "guide.md") -> dict[str, set[str]]:
    """The layers as the guide's table "How the library is laid out" lists them: layer -> its modules."""
    text = guide.read_text().split("## How the library is laid out", 1)[1]
    rows = [line.split("|")[1:3] for line in text.splitlines() if line.startswith("| ") and "`" in line]
    return {layer.strip(): {m.strip("`/") for m in re.findall(r"`[\w/]+`", modules)} for layer, modules in rows}


def test_the_guides_table_lists_the_layers_as_they_are():
    listed = guide_layers()
    assert list(listed) == [name for name, _ in LAYERS if name != "package"]
    assert {name: members for name, members in listed.items()} == {name: set(members) for name, members in LAYERS
                                                                   if name != "package"}


def test_no_import_circles():
    assert circles(import_graph()) == []


def test_no_import_runs_from_a_lower_layer_up():
    assert upward(import_graph()) == []


def test_the_check_sees_a_circle_and_an_upward_import():
    graph = {"schema": {"cli"}, "cli": {"schema"}}
    assert circles(graph) == [["cli", "schema"]] and upward(graph) == [("schema", "cli")]


if __name__ == "__main__":
    repo = Path(sys.argv[1]) if len(sys.argv) > 1 else REPO
    files, graph = module_files(repo), import_graph(repo)
    sizes = sorted(((len(p.read_text().splitlines()), p.name) for p in files.values()), reverse=True)
    print(f"{len(files)} files, {sum(n for n, _ in sizes)} lines; longest file {sizes[0][1]} ({sizes[0][0]} lines); "
          f"longest function {longest_function(files.values())[1]} ({longest_function(files.values())[0]} lines)")
    print(f"circles: {circles(graph)}")
    try:
        print(f"upward imports: {upward(graph)}")
    except KeyError as e:
        print(f"a module with no layer: {e}")
