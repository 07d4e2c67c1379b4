"""The README's Python example runs as written; its examples write only under git-ignored folders."""

import re
import shlex
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def test_readme_python_example_runs(tmp_path, monkeypatch, capsys):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    assert blocks, "README has a Python example"
    monkeypatch.chdir(tmp_path)
    exec(compile(blocks[0], "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert "ok" in out
    assert (tmp_path / "runs" / "run.csv").read_text().startswith("t,x,y,theta")


def test_readme_starts_with_the_two_setup_commands():
    text = README.read_text()
    first = re.search(r"```bash\n(.*?)```", text, re.S).group(1).strip().splitlines()
    assert len(first) == 2
    assert "pip install" in first[0] and "mipctl reproduce" in first[0]
    assert "pytest" in first[1]


#: what a command writes when it is not told where (``mipctl compare``; ``mipctl sweep CONFIG``:
#: ``<config stem>-sweep``)
_DEFAULT_OUT = {"compare": lambda argv: "compare_out", "sweep": lambda argv: Path(argv[2]).stem + "-sweep"}
_OUT_OPTIONS = ("--out", "--plot", "--roa")


def _outputs(text: str) -> list[str]:
    """Every path the README's example commands (bash blocks) and Python examples write."""
    paths = []
    for block in re.findall(r"```bash\n(.*?)```", text, re.S):
        for line in block.splitlines():
            argv = shlex.split(line, comments=True)
            for cmd in " ".join(argv).split("&&"):
                argv = cmd.split()
                if not argv or argv[0] != "mipctl":
                    continue
                outs = [argv[i + 1] for i, a in enumerate(argv[:-1]) if a in _OUT_OPTIONS]
                if not outs and argv[1] in _DEFAULT_OUT:
                    outs = [_DEFAULT_OUT[argv[1]](argv)]
                paths += outs
    for block in re.findall(r"```python\n(.*?)```", text, re.S):
        paths += re.findall(r"\.(?:to_csv|to_npz|save|savefig|write_text)\(\s*[\"']([^\"']+)", block)
    return paths


def test_readme_examples_write_only_under_ignored_folders():
    """Every output of the README's examples (its commands' --out, --plot, --roa, a command's
    default output directory, the Python example's files) lies in a folder .gitignore names from
    the root (``/runs/``, ...): running them leaves nothing untracked in the repository."""
    ignored = {ln.strip("/") for ln in (ROOT / ".gitignore").read_text().splitlines()
               if ln.startswith("/") and ln.endswith("/")}
    paths = _outputs(README.read_text())
    assert len(paths) >= 12 and "runs/park.mp4" in paths and "reproduce_out" in paths
    bad = [p for p in paths if Path(p).parts[0] not in ignored]
    assert not bad, f"README examples write outside the ignored folders {sorted(ignored)}: {bad}"
    # (an example writing into the root is seen: it would fail the test)
    assert _outputs("```bash\nmipctl simulate --out run.csv  # a run\nmipctl compare --quick\n```\n"
                    "```python\nres.to_csv('run.csv')\n```") == ["run.csv", "compare_out", "run.csv"]
