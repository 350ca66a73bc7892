"""Help that works in Jupyter: every native function, class and method carries its own
docstring and text signature (what ``help()`` and ``?`` show), and the signature agrees with
the type stub ``_native.pyi`` (what IDEs and mypy read) on every parameter's name, kind,
default and order."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path
from typing import Any, Optional

import pytest

import strut_kf
import strut_kf._native as native

STUB = Path(strut_kf.__file__).parent / "_native.pyi"
_TREE = ast.parse(STUB.read_text())

_KINDS = {
    "posonly": inspect.Parameter.POSITIONAL_ONLY,
    "args": inspect.Parameter.POSITIONAL_OR_KEYWORD,
    "vararg": inspect.Parameter.VAR_POSITIONAL,
    "kwonly": inspect.Parameter.KEYWORD_ONLY,
    "kwarg": inspect.Parameter.VAR_KEYWORD,
}
_NO_DEFAULT = object()


def _stub_params(fn: ast.FunctionDef, method: bool) -> list[tuple[str, Any, object]]:
    """(name, kind, default) of a stub's parameters, ``self``/``cls`` left out."""
    a = fn.args
    out: list[tuple[str, Any, object]] = []
    positional = [*a.posonlyargs, *a.args]
    defaults: list[object] = [_NO_DEFAULT] * (len(positional) - len(a.defaults))
    defaults += [ast.literal_eval(d) for d in a.defaults]
    for i, (p, d) in enumerate(zip(positional, defaults)):
        kind = _KINDS["posonly"] if i < len(a.posonlyargs) else _KINDS["args"]
        out.append((p.arg, kind, d))
    if a.vararg:
        out.append((a.vararg.arg, _KINDS["vararg"], _NO_DEFAULT))
    for p, d in zip(a.kwonlyargs, a.kw_defaults):
        out.append((p.arg, _KINDS["kwonly"], _NO_DEFAULT if d is None else ast.literal_eval(d)))
    if a.kwarg:
        out.append((a.kwarg.arg, _KINDS["kwarg"], _NO_DEFAULT))
    if method and out and out[0][0] in ("self", "cls"):
        out = out[1:]
    return out


def _native_params(obj: Any) -> list[tuple[str, Any, object]]:
    sig = inspect.signature(obj)
    out = []
    for p in sig.parameters.values():
        if p.name in ("self", "cls", "$self", "$cls"):
            continue
        default = _NO_DEFAULT if p.default is inspect.Parameter.empty else p.default
        out.append((p.name, p.kind, default))
    return out


def _is_overload(fn: ast.FunctionDef) -> bool:
    return any(isinstance(d, ast.Name) and d.id == "overload" for d in fn.decorator_list)


def _is_property(fn: ast.FunctionDef) -> bool:
    return any(isinstance(d, ast.Name) and d.id in ("property", "staticmethod") and d.id ==
               "property" for d in fn.decorator_list)


def _defs(body: list[ast.stmt]) -> dict[str, list[ast.FunctionDef]]:
    out: dict[str, list[ast.FunctionDef]] = {}
    for node in body:
        if isinstance(node, ast.FunctionDef):
            out.setdefault(node.name, []).append(node)
    return out


FUNCTIONS = _defs(_TREE.body)
CLASSES = {n.name: n for n in _TREE.body if isinstance(n, ast.ClassDef)}
METHODS = [
    (cls, name, defs)
    for cls, node in CLASSES.items()
    for name, defs in _defs(node.body).items()
    if not _is_property(defs[0]) and (not name.startswith("__") or name == "__new__")
]


def _agree(native_params: list[tuple[str, Any, object]],
           stub_defs: list[ast.FunctionDef], method: bool) -> Optional[str]:
    """None when the native signature agrees with the stub, else what differs. An overloaded
    stub narrows the native signature: each overload's parameters appear in the native
    signature in the same order and kind, and together they name every native parameter."""
    if len(stub_defs) == 1:
        stub = _stub_params(stub_defs[0], method)
        return None if stub == native_params else f"native {native_params}\n  stub {stub}"
    names = [n for n, _, _ in native_params]
    seen: set[str] = set()
    for d in stub_defs:
        stub = _stub_params(d, method)
        idx = [names.index(n) if n in names else -1 for n, _, _ in stub]
        if -1 in idx or idx != sorted(idx):
            return f"overload {[n for n, _, _ in stub]} is not in the order of {names}"
        for (n, kind, _), i in zip(stub, idx):
            if native_params[i][1] != kind:
                return f"{n}: kind {kind} in an overload, {native_params[i][1]} natively"
        seen |= {n for n, _, _ in stub}
    missing = set(names) - seen
    return f"no overload names {sorted(missing)}" if missing else None


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
def test_function_signature_matches_the_stub(name):
    obj = getattr(native, name)
    problem = _agree(_native_params(obj), FUNCTIONS[name], method=False)
    assert problem is None, f"{name}: {problem}"


@pytest.mark.parametrize("cls,name", [(c, n) for c, n, _ in METHODS])
def test_method_signature_matches_the_stub(cls, name):
    defs = dict(((c, n), d) for c, n, d in METHODS)[(cls, name)]
    klass = getattr(native, cls)
    obj = klass if name == "__new__" else getattr(klass, name)
    problem = _agree(_native_params(obj), defs, method=True)
    assert problem is None, f"{cls}.{name}: {problem}"


def test_every_stub_function_and_class_is_native_and_back():
    natives = {n for n in native.__all__ if callable(getattr(native, n))
               and not (isinstance(getattr(native, n), type)
                        and issubclass(getattr(native, n), Exception))}
    assert natives == set(FUNCTIONS) | set(CLASSES) - {
        n for n, c in CLASSES.items() if c.bases and isinstance(c.bases[0], ast.Name)
        and c.bases[0].id in ("ValueError", "StrutError")}


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
def test_help_shows_a_real_docstring(name):
    """More than a one-liner: ``help()`` in Jupyter shows arguments, returns or errors."""
    doc = inspect.getdoc(getattr(native, name)) or ""
    params = [n for n, _, _ in _native_params(getattr(native, name))]
    assert doc.strip(), name
    if params:
        assert any(h in doc for h in ("Arguments:", "Returns:", "Raises:")), (name, doc)


@pytest.mark.parametrize("name", sorted(CLASSES))
def test_every_class_has_a_docstring(name):
    assert (inspect.getdoc(getattr(native, name)) or "").strip(), name


@pytest.mark.parametrize("fn", [strut_kf.fuse, strut_kf.read_run, strut_kf.simulate,
                                strut_kf.Run.from_arrays, strut_kf.fuse_file])
def test_help_of_the_main_calls_names_every_argument(fn):
    doc = inspect.getdoc(fn) or ""
    for name, _, _ in _native_params(fn):
        assert name in doc, (fn.__name__, name)


def test_fuse_first_argument_is_named_for_what_it_takes():
    params = list(inspect.signature(strut_kf.fuse).parameters)
    assert params[0] == "run"
    assert "accel_t_ns" in params  # the arrays form, by keyword, as before
