"""The source tree's layout: no import circle among simpilco's modules, and
:mod:`simpilco.runs` below the learners. ``python tests/test_layout.py`` lists
the modules and classes over their length limits.

Every ``import`` counts, also one inside a function (a lazy import still
ties the two modules together). A module importing a package's name
(``from simpilco.runs import RunDirectory``) imports the package's
``__init__``; ``from simpilco.learners import plots`` imports the submodule.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import simpilco

SRC = Path(simpilco.__file__).parent
LONGEST_MODULE = 400
LONGEST_CLASS = 150


def module_names() -> dict[str, Path]:
    """``simpilco.x.y`` -> its file, for every module under ``src/simpilco``."""
    names = {}
    for path in sorted(SRC.rglob("*.py")):
        parts = ("simpilco", *path.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        names[".".join(parts)] = path
    return names


def imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The simpilco modules that module ``name`` imports, anywhere in its code."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            targets = [f"{base}.{alias.name}" for alias in node.names]
            targets = [t if t in modules else base for t in targets]
        else:
            continue
        found.update(t for t in targets if t in modules and t != name)
    return found | _packages_initialised(name, found, modules)


def _enclosing(name: str) -> set[str]:
    """The packages that enclose module ``name``: ``a.b.c`` -> ``{a, a.b}``."""
    return {name.rsplit(".", k)[0] for k in range(1, name.count(".") + 1)}


def _packages_initialised(name: str, found: set[str], modules: dict[str, Path]) -> set[str]:
    """The packages whose ``__init__`` an import of ``found`` runs: each one's enclosing
    packages, less ``name`` and its own (initialised before ``name`` runs)."""
    enclosing = set().union(*(_enclosing(t) for t in found))
    return {p for p in enclosing - _enclosing(name) - {name} if p in modules}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle through each strongly connected component with more than one module
    (Tarjan's algorithm), each as ``[a, b, ..., a]``."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return [_path_through(graph, set(c)) for c in components]


def _path_through(graph: dict[str, set[str]], component: set[str]) -> list[str]:
    """A cycle inside ``component`` starting at its first module (breadth first)."""
    start = min(component)
    previous: dict[str, str] = {}
    queue = [start]
    while queue:
        v = queue.pop(0)
        for w in sorted(graph[v] & component):
            if w == start:
                path = [v]
                while path[-1] != start:
                    path.append(previous[path[-1]])
                return [*reversed(path), start]
            if w not in previous:
                previous[w] = v
                queue.append(w)
    raise AssertionError(f"no cycle in {sorted(component)}")


def import_graph() -> dict[str, set[str]]:
    modules = module_names()
    return {name: imports(name, path, modules) for name, path in modules.items()}


def test_the_cycle_finder_finds_a_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert cycles(graph) == [["a", "b", "c", "a"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_circle_among_simpilco_modules():
    """No circle, counting the package ``__init__`` that importing a submodule runs: a
    module of ``learners`` importing ``learners.strategies.protocol`` runs
    ``learners.strategies``, which imports every strategy."""
    graph = import_graph()
    assert "simpilco.runs" in graph["simpilco.learners.api"]  # the graph sees imports
    assert "simpilco.learners.strategies" in graph["simpilco.learners.loop"]
    assert cycles(graph) == []


def test_runs_imports_no_learner():
    """The learners write runs through simpilco.runs, never the other way round."""
    graph = import_graph()
    reached, todo = set(), ["simpilco.runs"]
    while todo:
        for module in graph[todo.pop()] - reached:
            reached.add(module)
            todo.append(module)
    assert "simpilco.runs.records" in reached
    assert sorted(m for m in reached if m.startswith("simpilco.learners")) == []


def over_long_modules() -> list[tuple[str, int]]:
    """Modules of ``src/simpilco`` over :data:`LONGEST_MODULE` lines."""
    lengths = {n: len(p.read_text().splitlines()) for n, p in module_names().items()}
    return sorted((n, k) for n, k in lengths.items() if k > LONGEST_MODULE)


def class_lengths() -> dict[str, int]:
    """``simpilco.x.Class`` -> its length in lines (decorators included), for every class."""
    lengths = {}
    for name, path in module_names().items():
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ClassDef):
                first = min([node.lineno, *(d.lineno for d in node.decorator_list)])
                lengths[f"{name}.{node.name}"] = node.end_lineno - first + 1
    return lengths


def over_long_classes() -> list[tuple[str, int]]:
    """Classes of ``src/simpilco`` over :data:`LONGEST_CLASS` lines."""
    return sorted((n, k) for n, k in class_lengths().items() if k > LONGEST_CLASS)


def test_the_length_checks_see_the_modules_and_classes():
    assert "simpilco.learners.loop" in module_names()
    assert class_lengths()["simpilco.runs.directory.RunDirectory"] > 10


def test_no_module_over_the_longest_module():
    assert over_long_modules() == []


def test_no_class_over_the_longest_class():
    assert over_long_classes() == []


if __name__ == "__main__":
    for name, lines in over_long_modules() + over_long_classes():
        print(f"{name}: {lines} lines")


ROOT = Path(__file__).resolve().parents[1]
_TEXT = (".py", ".md", ".toml", ".txt", ".cfg", ".json", ".yaml", ".yml", "")
_STAGES = re.compile("sess" + r"ion[ -]?[0-9]+|iss" + r"ue [0-9]+", re.IGNORECASE)


def _project_text_files() -> list[Path]:
    skip = {".git", ".venv", "runs", "bench", "__pycache__", ".pytest_cache", ".ruff_cache"}
    return [
        p
        for p in ROOT.rglob("*")
        if p.is_file()
        and p.suffix in _TEXT
        and not skip & set(p.relative_to(ROOT).parts)
        and not p.name.endswith(".egg-info")
    ]


def test_the_project_speaks_of_versions_and_dates_not_of_stages_or_outside_files():
    files = _project_text_files()
    assert ROOT / "README.md" in files and Path(__file__) in files
    found = []
    for path in files:
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue
        for number, line in enumerate(text.splitlines(), start=1):
            if _STAGES.search(line) or "DESIGN" + ".md" in line:
                found.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    assert found == []
