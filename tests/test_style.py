"""The code style of docs/CONTRIBUTING.md: ``ruff check`` with the configuration in
pyproject.toml passes on the package, the tests, the benchmarks and the examples."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_check_passes():
    res = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "src", "tests", "benchmarks",
                          "examples"], cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr


def _numpydoc_problems(obj) -> list[str]:
    import inspect

    doc = inspect.getdoc(obj) or ""
    if not doc:
        return ["no docstring"]
    if inspect.isclass(obj) and issubclass(obj, BaseException):
        return []
    try:
        names = [p for p in inspect.signature(obj).parameters if p not in ("self", "args", "kwargs")]
    except (TypeError, ValueError):
        names = []
    problems = []
    documented = "Parameters\n----------" in doc or (inspect.isclass(obj) and "Attributes\n----------" in doc)
    if names and not documented:
        problems.append(f"no Parameters section (takes {', '.join(names[:4])})")
    if inspect.isfunction(obj) and "Returns\n-------" not in doc:
        problems.append("no Returns section")
    return problems


def test_every_public_function_and_class_has_a_numpydoc_docstring():
    """Every class and function of ``mipctl.__all__``: a docstring with its Parameters (or a
    dataclass's Attributes) and, for a function, its Returns."""
    import inspect

    import mipctl

    bad = {}
    for name in mipctl.__all__:
        obj = getattr(mipctl, name)
        if inspect.isfunction(obj) or inspect.isclass(obj):
            if problems := _numpydoc_problems(obj):
                bad[name] = problems
    assert not bad, bad


def test_the_docstring_check_can_fail():
    def f(a):
        """Does something."""

    class C:
        """A class."""

        def __init__(self, x):
            self.x = x

    assert _numpydoc_problems(f) == ["no Parameters section (takes a)", "no Returns section"]
    assert _numpydoc_problems(C) == ["no Parameters section (takes x)"]
