"""The package's layers (docs/CONTRIBUTING.md): each module imports only modules of its own
layer or below, never the package root, never a private name of another module.  Read from
the source with :mod:`ast` (nothing is imported), so a new upward import fails here."""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "mipctl"

#: top-level module or package -> layer (parameters → models → controllers → realism → engine →
#: simulation → analysis → CLI); an import may go to the same layer or below
LAYER = {
    "_version": 0, "errors": 0, "limits": 0, "params": 0, "_kernels": 0, "integrators": 0, "progress": 0,
    "fileio": 0, "taskpool": 0, "fields": 0,
    "derivation": 1, "models": 1, "transforms": 1, "sensors": 1, "actuators": 1, "symbolic": 1, "metrics": 1,
    "safety": 1,
    "estimators": 2,
    "controllers": 3,
    "realism": 4,
    "engine": 5,
    "simulate": 6,
    "batch": 7, "mujoco": 7, "export": 7, "animate": 7, "plots": 7, "roa": 7,
    "envs": 8, "plan": 8, "sweep": 8, "identify": 8,
    "compare": 9, "compare_report": 9, "compare_scenarios": 9, "reproduce": 9, "calibrate": 9, "playground": 9,
    "commands": 10,
    "cli": 11,
}
#: imports that go up, each inside a function and each for a stated reason
UPWARD = {
    # controller "plan" plans on its first call; the planner warm-starts from a posture run,
    # so it sits above the simulation layer
    ("mipctl.controllers.track", "plan"),
    # the NMPC's first solve is warm-started from a minimum-time plan (docs/planning.md)
    ("mipctl.controllers.nmpc", "plan"),
}


def _imports():
    """(module, imported top-level name, imported name or None, inside a function) of every
    import of a mipctl module."""
    out = []
    for path in sorted(SRC.rglob("*.py")):
        parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        if is_pkg:
            parts = parts[:-1]
        module = ".".join(parts)
        package = parts if is_pkg else parts[:-1]
        tree = ast.parse(path.read_text(encoding="utf-8"))
        top = {id(n) for n in tree.body}
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package[:len(package) - (node.level - 1)]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                if target.split(".")[0] == "mipctl":
                    out += [(module, target, a.name, id(node) not in top) for a in node.names]
            elif isinstance(node, ast.Import):
                out += [(module, a.name, None, id(node) not in top) for a in node.names
                        if a.name.split(".")[0] == "mipctl"]
    return out


IMPORTS = _imports()


def _top(dotted: str, name: str | None = None) -> str:
    parts = dotted.split(".")
    if len(parts) > 1:
        return parts[1]
    return name or "ROOT"           # "from mipctl import x" (or "from .. import x" at the top)


def test_the_scan_sees_the_package():
    modules = {m for m, *_ in IMPORTS}
    assert {"mipctl.simulate", "mipctl.engine.loop", "mipctl.controllers.posture", "mipctl.commands.plan"} <= modules
    assert set(LAYER) >= {_top(m) for m in modules if m != "mipctl"}, "a new top-level module needs a layer"


def test_nothing_inside_imports_the_package_root():
    bad = [(m, n) for m, t, n, _ in IMPORTS
           if m != "mipctl" and t == "mipctl"
           and (n is None or not (SRC / n).exists() and not (SRC / f"{n}.py").exists())]
    assert not bad


def test_no_private_name_crosses_a_module():
    bad = [(m, t, n) for m, t, n, _ in IMPORTS
           if n and n.startswith("_") and not n.startswith("__") and n not in ("_kernels", "_version")]
    assert not bad


@pytest.mark.parametrize("lazy", [False, True], ids=["module level", "inside functions"])
def test_imports_go_down_the_layers(lazy):
    bad = []
    for m, t, n, inner in IMPORTS:
        if m == "mipctl" or inner != lazy:
            continue
        src, dst = _top(m), _top(t, n)
        if dst in LAYER and LAYER[dst] > LAYER[src] and (m, dst) not in UPWARD:
            bad.append(f"{m} (layer {LAYER[src]}) imports {t}{'.' + n if n else ''} (layer {LAYER[dst]})")
    assert not bad, "\n".join(bad)
    if lazy:   # every exception is still needed (a stale one would hide a new import)
        used = {(m, _top(t, n)) for m, t, n, inner in IMPORTS if inner}
        assert UPWARD <= used


def _package_modules():
    """Every module of the package, imported (the optional extras are installed for the tests)."""
    import importlib
    import pkgutil

    import mipctl

    mods = [mipctl]
    for info in pkgutil.walk_packages(mipctl.__path__, "mipctl."):
        mods.append(importlib.import_module(info.name))
    return mods


def test_every_exception_of_the_package_is_one_family():
    """Every exception class defined in mipctl derives from MipctlError, but the interrupts
    (KeyboardInterrupts on purpose: `except Exception` must not swallow Ctrl-C); every one is
    exported at the top level."""
    import mipctl
    from mipctl.errors import MipctlError

    from mipctl.errors import MipctlWarning

    found = {}
    for mod in _package_modules():
        for obj in vars(mod).values():
            if isinstance(obj, type) and issubclass(obj, BaseException) and obj.__module__.startswith("mipctl"):
                found[f"{obj.__module__}.{obj.__qualname__}"] = obj
    assert len(found) >= 20, sorted(found)          # the scan sees the family
    warnings = {k: c for k, c in found.items() if issubclass(c, Warning)}
    assert all(issubclass(c, MipctlWarning) for c in warnings.values()), sorted(warnings)
    outside = sorted(k for k, c in found.items() if k not in warnings and not issubclass(c, MipctlError)
                     and not issubclass(c, KeyboardInterrupt))
    assert not outside, outside
    interrupts = sorted(c.__name__ for c in found.values() if issubclass(c, KeyboardInterrupt))
    assert interrupts == ["BatchInterrupted", "Terminated", "_Partial"]
    public = [c for k, c in found.items() if not c.__name__.startswith("_")]
    missing = sorted({c.__name__ for c in public} - set(mipctl.__all__))
    assert not missing, missing
    assert all(getattr(mipctl, c.__name__) is c for c in public)


#: the size limits of docs/CONTRIBUTING.md, so that a newcomer can read a module and a function
MAX_MODULE_LINES = 450
MAX_FUNCTION_LINES = 80
#: modules of src/mipctl over MAX_MODULE_LINES (path -> the reason): none
LONG_MODULES: dict[str, str] = {}
#: functions over MAX_FUNCTION_LINES, (path in src/mipctl, name) -> the reason
LONG_FUNCTIONS = {
    # numba-forced: the hot loop is one function so that LLVM sees the whole loop
    ("engine/block.py", "run_block"): "numba kernel",
    ("engine/row.py", "run_row"): "numba kernel",
}


def _sources():
    return [(p.relative_to(SRC).as_posix(), p.read_text(encoding="utf-8")) for p in sorted(SRC.rglob("*.py"))]


def test_no_module_of_src_above_450_lines():
    lines = {path: len(text.splitlines()) for path, text in _sources()}
    assert len(lines) > 100 and max(lines.values()) > MAX_MODULE_LINES / 2     # the scan sees the package
    over = sorted(f"{path}: {n} lines" for path, n in lines.items()
                  if n > MAX_MODULE_LINES and path not in LONG_MODULES)
    assert not over, "\n".join(over)
    stale = sorted(path for path in LONG_MODULES if lines.get(path, 0) <= MAX_MODULE_LINES)
    assert not stale, f"no longer over the limit, remove from LONG_MODULES: {stale}"


def test_no_function_of_src_above_80_lines():
    """Every def (functions, methods, nested functions), from its ``def`` line to its last line."""
    length = {}
    for path, text in _sources():
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                key = (path, node.name)
                length[key] = max(length.get(key, 0), node.end_lineno - node.lineno + 1)
    assert len(length) > 1000 and max(length.values()) > MAX_FUNCTION_LINES     # the scan sees the package
    over = sorted(f"{path} {name}: {n} lines" for (path, name), n in length.items()
                  if n > MAX_FUNCTION_LINES and (path, name) not in LONG_FUNCTIONS)
    assert not over, "\n".join(over)
    stale = sorted(k for k in LONG_FUNCTIONS if length.get(k, 0) <= MAX_FUNCTION_LINES)
    assert not stale, f"no longer over the limit, remove from LONG_FUNCTIONS: {stale}"
