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


def _import_time_work(tree) -> list[int]:
    """Lines of module-level statements that run a simulation or write a file (calls inside
    lambdas and definitions run later; set-up calls such as ``pytest.importorskip`` are fine)."""
    import ast

    def calls(node):
        if isinstance(node, (ast.Lambda, ast.FunctionDef, ast.ClassDef)):
            return
        if isinstance(node, ast.Call):
            yield getattr(node.func, "attr", getattr(node.func, "id", ""))
        for child in ast.iter_child_nodes(node):
            yield from calls(child)

    heavy = {"simulate", "simulate_batch", "response", "advance", "savez", "savez_compressed", "save", "write_text",
             "write_bytes", "umbmark", "experiment", "fit", "compare", "reproduce", "run_sweep", "min_time", "main"}
    return [node.lineno for node in tree.body
            if isinstance(node, (ast.Expr, ast.Assign, ast.AnnAssign, ast.AugAssign)) and set(calls(node)) & heavy]


def test_no_module_under_tests_computes_or_writes_at_import():
    """pytest imports every .py under tests/ (doctests): a script there must keep its work under
    ``if __name__ == "__main__"`` — else collection runs it in every worker (and a reference maker
    overwrites its own reference before the test that reads it)."""
    import ast

    found = {str(p.relative_to(ROOT)): _import_time_work(ast.parse(p.read_text()))
             for p in sorted((ROOT / "tests").rglob("*.py"))}
    assert {k: v for k, v in found.items() if v} == {}
    script = "import mipctl\nr = mipctl.simulate([0] * 7)\nf = lambda: mipctl.simulate([0] * 7)\nnp.savez('a', r=r)\n"
    assert _import_time_work(ast.parse(script)) == [2, 4]
