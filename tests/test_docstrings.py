"""Every public function of the model, simulation, optimisation and identification modules carries
a numpydoc docstring that names each argument and the result, with units for physical quantities.

The rule, after python-control's docstring test (``control/tests/docstrings_test.py``):

* public = listed in the module's ``__all__`` (or, without one, not starting with ``_``) and
  defined in that module; for a public class, every method defined in its body whose name does
  not start with ``_`` (properties excepted: a property reads like an attribute);
* a ``Parameters`` section that names every argument except ``self``/``cls`` (``*args`` and
  ``**kwargs`` by their names, ``x, y : float`` names both);
* a ``Returns`` (or ``Yields``) section when the function returns a value: its return annotation
  is not ``None`` and its body has a ``return <value>`` (or a ``yield``);
* units: a parameter documented with a numeric type (``float``, ``array``, ``ndarray``, a CasADi
  type) or named with a unit suffix (``_m``, ``_s``, ``_rad``, ``_deg``, ``_mps``, ``_kg``, ``_n``,
  ``_pa``, ``_hz``, ...) carries a bracketed unit in its entry: ``[m]``, ``[rad/s]``, ``[-]`` for a
  dimensionless number; the same for each entry of a ``Returns`` section of such a type.

The reference is the numpydoc format specification (numpydoc.readthedocs.io, "Style guide");
the test is exact (a missing name is a failure), there is no tolerance.
"""
from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
import re
import textwrap

import pytest

import apogee_ctl.identify

MODULES = ["model.dynamics", "model.aero", "model.geometry", "model.atmosphere", "model.motor", "model.simulate",
           "numerics.integrators", "control.brakeproblem", "control.ocp", "control.optimize", "control.mpc", "control.qp", "model.reduced",
           "model.accept", "model.batch", "model.rocketfile", "design.envelope", "design.search"]
MODULES += ["model.descent", "model.recovery", "model.landing"]
MODULES = [f"apogee_ctl.{m}" for m in MODULES] + ["apogee_ctl.identify"] + [
    f"apogee_ctl.identify.{m.name}" for m in pkgutil.iter_modules(apogee_ctl.identify.__path__)]

# Functions still to document, by qualified name. The list may only shrink: a function that is
# documented and still listed fails the test, as does any new undocumented function.
TO_DOCUMENT: frozenset[str] = frozenset()

UNIT_SUFFIXES = ("_m", "_s", "_rad", "_deg", "_mps", "_mps2", "_kg", "_n", "_pa", "_hz", "_k", "_m2", "_m3",
                 "_rad_s", "_deg_s", "_kg_m3", "_kg_m2", "_ns", "_c")
NUMERIC_TYPE = re.compile(r"\b(float|floats|array|arrays|ndarray|array_like|SX|MX|DM)\b")
SECTION = re.compile(r"^(\w[\w ]*)\n-{3,}\s*$", re.M)


def _sections(doc: str) -> dict[str, str]:
    """Section title -> body of a cleaned numpydoc docstring."""
    heads = list(SECTION.finditer(doc))
    return {h.group(1).strip(): doc[h.end():heads[i + 1].start() if i + 1 < len(heads) else len(doc)]
            for i, h in enumerate(heads)}


def _entries(body: str) -> dict[str, str]:
    """Parameter name -> its entry (type line and description) of a Parameters section."""
    body = textwrap.dedent(body.strip("\n"))
    out, current = {}, []
    for line in body.splitlines():
        if line and not line[0].isspace():
            head = line.split(" : ", 1)
            current = [n.strip().lstrip("*") for n in head[0].split(",")]
            for n in current:
                out[n] = line + "\n"
        else:
            for n in current:
                out[n] += line + "\n"
    return out


def _returns(body: str) -> list[tuple[str, str]]:
    """(type line, whole entry) of each entry of a Returns section."""
    out = []
    for line in textwrap.dedent(body.strip("\n")).splitlines():
        if line and not line[0].isspace():
            out.append([line, line + "\n"])
        elif out:
            out[-1][1] += line + "\n"
    return [(h.split(" : ", 1)[-1], e) for h, e in out]


def _returns_value(fn) -> bool:
    """True when the function's annotation is not None and its own body returns a value or yields."""
    ann = inspect.signature(fn).return_annotation
    if ann is None or ann == "None":
        return False
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
    except (OSError, TypeError, SyntaxError):
        return ann is not inspect.Signature.empty
    func = tree.body[0]

    def walk(node):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
                continue
            if isinstance(child, ast.Return) and child.value is not None and not (
                    isinstance(child.value, ast.Constant) and child.value.value is None):
                return True
            if isinstance(child, (ast.Yield, ast.YieldFrom)) or walk(child):
                return True
        return False
    return walk(func)


def _public(module):
    """(qualified name, function) for every public function and method defined in ``module``."""
    names = getattr(module, "__all__", None) or [n for n in vars(module) if not n.startswith("_")]
    for name in names:
        obj = getattr(module, name)
        if getattr(obj, "__module__", None) != module.__name__:
            continue
        if inspect.isfunction(obj):
            yield f"{module.__name__}.{name}", obj
        elif inspect.isclass(obj):
            for attr, member in vars(obj).items():
                if attr.startswith("_") or isinstance(member, property):
                    continue
                if isinstance(member, (staticmethod, classmethod)):
                    member = member.__func__
                if inspect.isfunction(member):
                    yield f"{module.__name__}.{name}.{attr}", member


def _problems(fn) -> list[str]:
    """What is missing from ``fn``'s docstring (empty when complete)."""
    doc = inspect.getdoc(fn)
    if not doc:
        return ["no docstring"]
    sections = _sections(doc)
    out = []
    params = [p for p in inspect.signature(fn).parameters.values() if p.name not in ("self", "cls")]
    entries = _entries(sections.get("Parameters", ""))
    if params and "Parameters" not in sections:
        out.append("no Parameters section")
    else:
        missing = [p.name for p in params if p.name not in entries]
        if missing:
            out.append(f"Parameters does not name {', '.join(missing)}")
        extra = [n for n in entries if n not in {p.name for p in params}]
        if extra and not any(p.kind is p.VAR_KEYWORD for p in params):
            out.append(f"Parameters names {', '.join(extra)}, not arguments")
    for p in params:
        entry = entries.get(p.name)
        if entry is None:
            continue
        type_line = entry.splitlines()[0].split(" : ", 1)[1] if " : " in entry.splitlines()[0] else ""
        physical = NUMERIC_TYPE.search(type_line) or p.name.lower().endswith(UNIT_SUFFIXES)
        if physical and not re.search(r"\[[^\]]+\]", entry):
            out.append(f"{p.name}: no unit in brackets ([m], [rad/s], [-] ...)")
    if _returns_value(fn) and "Returns" not in sections and "Yields" not in sections:
        out.append("no Returns section")
    for head, entry in _returns(sections.get("Returns", "")):
        if NUMERIC_TYPE.search(head) and not re.search(r"\[[^\]]+\]", entry):
            out.append(f"Returns {head.strip()!r}: no unit in brackets")
    return out


FUNCTIONS = dict(fn for m in MODULES for fn in _public(importlib.import_module(m)))


def test_the_rule_covers_every_module():
    # each module listed contributes functions (a renamed module would silently drop out otherwise)
    for m in MODULES:
        if m.endswith("__init__"):
            continue
        assert any(q.startswith(m + ".") for q in FUNCTIONS) or not list(_public(importlib.import_module(m))), m
    assert len(FUNCTIONS) > 100
    assert TO_DOCUMENT <= set(FUNCTIONS), sorted(TO_DOCUMENT - set(FUNCTIONS))


def test_the_rule_finds_what_is_missing():
    def f(height_m: float, angle, n: int = 2) -> float:
        """Something.

        Parameters
        ----------
        height_m : float
            Height.
        angle : float
            Brake angle [rad].
        """
        return height_m

    def g(x):
        """Something.

        Parameters
        ----------
        x : str
            A name.

        Returns
        -------
        float
            A height.
        """
        return 1.0
    assert _problems(f) == ["Parameters does not name n", "height_m: no unit in brackets ([m], [rad/s], [-] ...)",
                            "no Returns section"]
    assert _problems(g) == ["Returns 'float': no unit in brackets"]


@pytest.mark.parametrize("qualname", sorted(FUNCTIONS))
def test_docstring(qualname):
    problems = _problems(FUNCTIONS[qualname])
    if qualname in TO_DOCUMENT:
        assert problems, f"{qualname} is documented now: take it off TO_DOCUMENT"
        pytest.xfail("still to document: " + "; ".join(problems))
    assert not problems, f"{qualname}: " + "; ".join(problems)
