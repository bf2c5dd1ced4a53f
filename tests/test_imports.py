"""The package's import graph, read from the source (ast, every import including those inside
functions): no module imports itself through others, the leaf tables import nothing of the
package but its errors, and the flight loop's estimator does not depend on its controllers."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "apogee_ctl"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph() -> dict[str, set[str]]:
    """``module -> modules of the package it imports`` (relative imports resolved)."""
    files = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {}
    for name, path in files.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                    base = ".".join(up + ([node.module] if node.module else []))
                for alias in node.names:
                    sub = f"{base}.{alias.name}"
                    deps.add(sub if sub in files else base)
            elif isinstance(node, ast.Import):
                deps.update(a.name for a in node.names)
        graph[name] = {d for d in deps if d in files and d != name}
    return graph


@pytest.fixture(scope="module")
def graph():
    return import_graph()


def cycles(graph) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_cycle_finder_finds_a_cycle():
    """Reference: a hand-made graph with one three-module cycle and a tail."""
    g = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert cycles(g) == [["a", "b", "c"]]


def test_no_import_cycles(graph):
    """Reference: the import graph of apogee_ctl/ has no cycle."""
    assert len(graph) > 50                       # the whole package was read
    assert cycles(graph) == []


def test_leaf_modules_import_only_errors(graph):
    """The signal tables, the file tables and the JSON helper are leaves."""
    for leaf in ("apogee_ctl.model.signals", "apogee_ctl.model.tables", "apogee_ctl.jsonsafe", "apogee_ctl.errors"):
        assert graph[leaf] <= {"apogee_ctl.errors"}, (leaf, graph[leaf])


def test_controllers_and_estimator_are_apart(graph):
    """The estimator imports no controller (neither the NMPC nor the flight's controllers), nor
    the controllers the flight computer (they see only its estimate)."""
    assert not graph["apogee_ctl.flight.controllers"] & {"apogee_ctl.flight.computer", "apogee_ctl.flight.loop"}
    assert not graph["apogee_ctl.control.estimator"] & {"apogee_ctl.control.mpc", "apogee_ctl.flight.controllers"}


def _public_modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        if not any(part.startswith("_") for part in path.relative_to(PACKAGE).with_suffix("").parts):
            yield path


def test_public_modules_declare_their_api():
    """Every public module lists its API in ``__all__``, and each name listed is defined or
    imported there (read from the source)."""
    missing, unknown = [], []
    for path in _public_modules():
        tree = ast.parse(path.read_text())
        defined, listed = set(), None
        for node in tree.body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                defined.add(node.name)
            elif isinstance(node, (ast.Import, ast.ImportFrom)):
                defined.update((a.asname or a.name).split(".")[0] for a in node.names)
            elif isinstance(node, (ast.Assign, ast.AnnAssign)):
                for t in node.targets if isinstance(node, ast.Assign) else [node.target]:
                    if isinstance(t, ast.Name):
                        defined.add(t.id)
                        if t.id == "__all__":
                            listed = ast.literal_eval(node.value)
        if listed is None:
            missing.append(str(path.relative_to(PACKAGE)))
            continue
        if path.name == "__init__.py" and any(isinstance(n, ast.FunctionDef) and n.name == "__getattr__" for n in tree.body):
            continue                              # names served on first use
        unknown += [f"{path.relative_to(PACKAGE)}: {n}" for n in listed if n not in defined]
    assert missing == [] and unknown == [], (missing, unknown)


#: The package's floors, lowest first: a module may import its own folder and any lower floor.
#: Folders on one floor do not import each other, except where named in EXCEPTIONS.
LAYERS = {
    "base": 0,          # constants, errors, jsonsafe, output: the leaves at the top of the package
    "numerics": 1,
    "model": 2,
    "control": 3, "logs": 3, "studies": 3,
    "flight": 4, "fc_export": 4,
    "identify": 5, "design": 5,
    "plotting": 6,
    "report": 7,
    "bench": 8,
    "cli": 9,
    "apogee_ctl": 10,   # the package's own __init__: the public names, served on first use
}
#: Arrows against the floors that are right where they are (each folder's __init__ says why).
#: ``"lazy"``: only inside a function (a result's ``.plot()`` hands off to the plotting layer).
EXCEPTIONS = {
    ("*", "plotting"): "lazy",
    ("flight", "fc_export"): "the closed-loop study flies the whole loop in C when asked (flight.study)",
    ("fc_export", "flight"): "the C flight computer is generated from the Python one, with its options",
}


def folder_of(module: str) -> str:
    """The layer folder of a module name (``apogee_ctl.model.dynamics`` -> ``model``)."""
    parts = module.split(".")
    if len(parts) == 1:
        return "apogee_ctl"
    if len(parts) == 2 and (PACKAGE / f"{parts[1]}.py").is_file():
        return "base"
    return parts[1]


def layer_violations() -> list[str]:
    """Every import that runs against the floors and is not named in :data:`EXCEPTIONS`."""
    files = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    bad = []
    for name, path in files.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        src = folder_of(name)
        tree = ast.parse(path.read_text())
        lazy = {n.lineno for fn in ast.walk(tree) if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef))
                for n in ast.walk(fn) if isinstance(n, (ast.Import, ast.ImportFrom))}
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                    base = ".".join(up + ([node.module] if node.module else []))
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in files else base for a in node.names]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                continue
            for t in targets:
                if t not in files or t == name:
                    continue
                dst = folder_of(t)
                if dst == src or LAYERS[dst] < LAYERS[src]:
                    continue
                rule = EXCEPTIONS.get((src, dst)) or EXCEPTIONS.get(("*", dst))
                if rule and (rule != "lazy" or node.lineno in lazy):
                    continue
                bad.append(f"{name} -> {t} ({src} floor {LAYERS[src]} -> {dst} floor {LAYERS[dst]})")
    return sorted(set(bad))


def test_every_folder_is_a_layer():
    """Reference: LAYERS names every folder of the package and nothing else; each folder's
    ``__init__`` says what the layer is."""
    folders = {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").is_file() and p.name != "data"}
    assert folders == set(LAYERS) - {"base", "apogee_ctl"}
    for f in folders:
        assert ast.get_docstring(ast.parse((PACKAGE / f / "__init__.py").read_text())), f


def test_no_import_runs_against_the_layers():
    """Reference: the floors of LAYERS. No module imports a higher floor or a sibling folder of its
    floor, except the arrows of EXCEPTIONS (the plotting hand-offs only inside functions)."""
    assert layer_violations() == []


def test_layer_check_finds_an_upward_import(tmp_path, monkeypatch):
    """The check itself: a model module importing the flight layer at its top is reported."""
    pkg = tmp_path / "apogee_ctl"
    for d in ("model", "flight", "plotting"):
        (pkg / d).mkdir(parents=True)
        (pkg / d / "__init__.py").write_text("")
    (pkg / "__init__.py").write_text("")
    (pkg / "flight" / "loop.py").write_text("X = 1\n")
    (pkg / "plotting" / "flight.py").write_text("X = 1\n")
    (pkg / "model" / "simulate.py").write_text("from ..flight import loop\n\ndef plot():\n    from ..plotting import flight\n")
    monkeypatch.setattr(__import__(__name__), "PACKAGE", pkg)
    assert layer_violations() == ["apogee_ctl.model.simulate -> apogee_ctl.flight.loop (model floor 2 -> flight floor 4)"]
