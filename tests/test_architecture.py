"""The shape of the source tree: no import cycle among the modules of src/, every module says its job first
and is short, and nobody outside CompiledProblem's own module reaches into its private attributes."""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"


def _modules() -> dict[str, tuple[Path, bool]]:
    """Dotted module name -> (file, is a package's __init__)."""
    out = {}
    for p in sorted(SRC.rglob("*.py")):
        parts = list(p.relative_to(SRC).with_suffix("").parts)
        pkg = parts[-1] == "__init__"
        out[".".join(parts[:-1] if pkg else parts)] = (p, pkg)
    return out


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    """ids of the nodes under ``if TYPE_CHECKING:`` (imports for type checkers only, never executed)."""
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skip.update(id(n) for n in ast.walk(node))
    return skip


def import_graph() -> dict[str, set[str]]:
    """Module -> the modules of src/ it imports, at module level or inside functions and methods (every
    ``import`` and ``from ... import`` statement that runs; ``if TYPE_CHECKING:`` blocks do not). ``from
    pkg import name`` is an edge to the module ``pkg.name`` when that is a module, else to ``pkg``. The
    implicit import of a module's parent packages is not an edge (every submodule of a package whose
    __init__ imports it would otherwise be a cycle)."""
    mods = _modules()
    graph: dict[str, set[str]] = {}
    for name, (path, pkg) in mods.items():
        tree = ast.parse(path.read_text(), str(path))
        skip = _type_checking_nodes(tree)
        here = name.split(".") if pkg else name.split(".")[:-1]
        edges: set[str] = set()
        for node in ast.walk(tree):
            if id(node) in skip:
                continue
            if isinstance(node, ast.Import):
                edges.update(a.name for a in node.names if a.name in mods)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = here[: len(here) - (node.level - 1)] if node.level > 1 else here
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                for a in node.names:
                    full = f"{target}.{a.name}"
                    if full in mods:
                        edges.add(full)
                    elif target in mods:
                        edges.add(target)
        edges.discard(name)
        graph[name] = edges
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle (as a closed path a -> b -> ... -> a) per strongly connected component of more than one
    module (Tarjan's algorithm, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    comps: list[list[str]] = []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    comps.append(sorted(comp))
    return [_path_in(graph, set(c)) for c in comps]


def _path_in(graph: dict[str, set[str]], comp: set[str]) -> list[str]:
    """A closed path through a strongly connected component, from its first module back to it."""
    start = min(comp)
    prev = {start: None}
    queue = [start]
    while queue:  # breadth first, inside the component, until an edge leads back to the start
        v = queue.pop(0)
        for w in sorted(graph[v] & comp):
            if w == start:
                path = [v]
                while prev[path[-1]] is not None:
                    path.append(prev[path[-1]])
                return [start] + path[::-1][1:] + [start] if len(path) > 1 else [start, v, start]
            if w not in prev:
                prev[w] = v
                queue.append(w)
    return sorted(comp)


def test_the_cycle_finder_names_a_cycle():
    g = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert cycles(g) == [["a", "b", "c", "a"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle_in_src():
    graph = import_graph()
    assert "spacetime.solver.solve" in graph and graph["spacetime.solver.solve"]  # (the walk found the modules)
    found = cycles(graph)
    assert not found, "import cycles in src/: " + "; ".join(" -> ".join(c) for c in found)


def _private_attributes_of(cls_name: str, path: Path) -> set[str]:
    """The ``_names`` class ``cls_name`` defines: methods and attributes assigned as ``self._name``."""
    tree = ast.parse(path.read_text())
    cls = next(n for n in ast.walk(tree) if isinstance(n, ast.ClassDef) and n.name == cls_name)
    names = {n.name for n in cls.body if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))}
    for n in ast.walk(cls):
        if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name) and n.value.id == "self" \
                and isinstance(n.ctx, ast.Store):
            names.add(n.attr)
    return {n for n in names if n.startswith("_") and not n.startswith("__")}


def test_nothing_outside_compiled_problem_reaches_into_its_private_attributes():
    own = SRC / "spacetime" / "solver" / "compiled.py"
    private = _private_attributes_of("CompiledProblem", own) | {"_logged"}
    assert {"_nlp", "_g", "_solver_for", "_direct"} <= private
    offenders = []
    for path in sorted(SRC.rglob("*.py")):
        if path == own:
            continue
        tree = ast.parse(path.read_text())
        for n in ast.walk(tree):
            # ``self._x`` inside another class is that class's own attribute (direct.py's _g, the
            # transcription's _nlp); anything else reading or writing one of these names reaches in
            if isinstance(n, ast.Attribute) and n.attr in private and not (
                    isinstance(n.value, ast.Name) and n.value.id in ("self", "cls")):
                offenders.append(f"{path.relative_to(SRC)}:{n.lineno}: {ast.unparse(n)}")
        for n in ast.walk(tree):
            if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id in ("getattr", "setattr") \
                    and len(n.args) >= 2 and isinstance(n.args[1], ast.Constant) and n.args[1].value in private:
                offenders.append(f"{path.relative_to(SRC)}:{n.lineno}: {ast.unparse(n)}")
    assert not offenders, "private attributes of CompiledProblem used outside solver/compiled.py:\n" + "\n".join(offenders)


MAX_LINES = 520
#: Modules allowed over MAX_LINES, each with its reason (a module back under the limit must leave the list).
LONG_MODULES: dict[str, str] = {}


def test_every_module_says_its_job_first_and_is_at_most_520_lines():
    """Every module of src/ opens with a docstring whose first line says its one job, and has at most
    MAX_LINES lines (but the LONG_MODULES, each with its reason)."""
    silent, long = [], {}
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).as_posix()
        text = path.read_text()
        doc = ast.get_docstring(ast.parse(text, rel))
        if not doc or not doc.splitlines()[0].strip():
            silent.append(rel)
        if len(text.splitlines()) > MAX_LINES:
            long[rel] = len(text.splitlines())
    assert not silent, "modules without a first docstring line saying their job: " + ", ".join(silent)
    over = {k: n for k, n in long.items() if k not in LONG_MODULES}
    assert not over, f"modules over {MAX_LINES} lines (split them, or list them with a reason): {over}"
    stale = sorted(set(LONG_MODULES) - set(long))
    assert not stale, f"LONG_MODULES lists modules that are not (or no longer) over {MAX_LINES} lines: {stale}"
