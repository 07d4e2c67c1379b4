"""How honest the long commands' progress lines are: first-line latency, longest silence, ETA error.

    python benchmarks/bench_progress.py --label after            # compare --jobs 2, reproduce, animate
    python benchmarks/bench_progress.py --label cold --cold      # numba's cache emptied first (a fresh clone)
    python benchmarks/bench_progress.py --only animate --label x # one command

Each command runs in a fresh process in a temporary directory, its stderr read line by line
with the time each line arrived.  Per command: the wall time, the time to the first line and to
the first progress line (``DONE/TOTAL UNIT (PCT %), ... ETA ...``), the longest silence
(between two lines, or from the last line to the exit), and the ETA error: each progress
line's ETA against the time the command actually still took, as a factor (predicted/actual or
actual/predicted, whichever is >= 1), for the first line with an ETA and the worst of the lines
with at least 10 s still to go.  The numbers are merged into
``benchmarks/results/bench_progress.json`` under ``--label`` (the machine may be shared: its
load is recorded).
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import RESULTS, machine
from mipctl.fileio import write_file

COMMANDS = {
    "compare": ["compare", "--jobs", "2", "--out", "compare_out"],
    "reproduce": ["reproduce", "--out", "reproduce_out"],
    "animate": ["animate", "park.npz", "--out", "park.mp4"],
}
#: made before ``animate`` and not measured (the README's run)
_ANIMATE_INPUT = ["simulate", "--controller", "posture", "--goal", "1,2,0.5", "--realism", "--gain", "v_max=0.5",
                  "--duration", "20", "--out", "park.npz"]
_LINE = re.compile(r": +\d+/\d+ \w+ \( *\d+ %\), .* elapsed, ETA (?P<eta>\?|[\dhmins ]+?)(?::|$)")


def seconds(text: str) -> float | None:
    """``"2 min 05 s"`` -> 125.0 (``mipctl.progress.duration_text`` read back); ``"?"`` -> None."""
    if text.strip() == "?":
        return None
    total = 0.0
    for value, unit in re.findall(r"(\d+) (h|min|s)\b", text):
        total += int(value) * {"h": 3600, "min": 60, "s": 1}[unit]
    return total


def timed_lines(argv: list[str], cwd: Path) -> tuple[float, int, list[tuple[float, str]]]:
    """Run ``mipctl argv`` in ``cwd``: (wall seconds, exit code, [(arrival time, stderr line)])."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "mipctl.cli", *argv], cwd=cwd, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, bufsize=1)
    lines = [(time.perf_counter() - t0, ln.rstrip("\n")) for ln in proc.stderr]
    rc = proc.wait()
    return time.perf_counter() - t0, rc, lines


def judge(wall: float, lines: list[tuple[float, str]]) -> dict:
    """The numbers of one command's stderr (see the module docstring)."""
    stamps = [t for t, _ in lines]
    gaps = [b - a for a, b in zip([0.0, *stamps], [*stamps, wall])]
    progress = [(t, _LINE.search(ln)) for t, ln in lines]
    progress = [(t, m) for t, m in progress if m]
    factors = []
    for t, m in progress:
        eta = seconds(m["eta"])
        if eta is None:
            continue
        actual = wall - t
        factors.append((t, eta, actual, max(eta, 1.0) / max(actual, 1.0)))
    first = factors[0] if factors else None
    long = [f for f in factors if f[2] >= 10.0]
    worst = max(long, key=lambda f: max(f[3], 1 / f[3]), default=None)
    fac = lambda f: None if f is None else round(max(f[3], 1 / f[3]), 2)  # noqa: E731
    return {"wall_s": round(wall, 1), "first_line_s": round(stamps[0], 1) if stamps else None,
            "first_progress_line_s": round(progress[0][0], 1) if progress else None,
            "longest_silence_s": round(max(gaps), 1), "lines": len(lines), "progress_lines": len(progress),
            "first_eta": None if first is None else {"at_s": round(first[0], 1), "eta_s": first[1],
                                                     "actual_s": round(first[2], 1), "factor": fac(first)},
            "worst_eta_factor": fac(worst)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--label", required=True, help="key of these numbers in the results file")
    ap.add_argument("--only", default=",".join(COMMANDS), help="comma-separated subset of " + ",".join(COMMANDS))
    ap.add_argument("--cold", action="store_true", help="empty numba's cache of mipctl first (a fresh clone)")
    ap.add_argument("--keep", action="store_true", help="print the timed stderr lines")
    args = ap.parse_args()
    import mipctl

    if args.cold:
        pkg = Path(mipctl.__file__).resolve().parent
        for p in [*pkg.rglob("*.nbi"), *pkg.rglob("*.nbc")]:
            p.unlink()
    out = {}
    with tempfile.TemporaryDirectory(prefix="bench_progress_") as tmp:
        cwd = Path(tmp)
        for name in args.only.split(","):
            if name == "animate":
                subprocess.run([sys.executable, "-m", "mipctl.cli", *_ANIMATE_INPUT], cwd=cwd, check=True,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            wall, rc, lines = timed_lines(COMMANDS[name], cwd)
            out[name] = {"command": "mipctl " + " ".join(COMMANDS[name]), "exit": rc, **judge(wall, lines)}
            if args.keep:
                out[name]["stderr"] = [f"{t:7.1f} {ln}" for t, ln in lines]
            print(json.dumps({name: {k: v for k, v in out[name].items() if k != "stderr"}}), flush=True)
            for t, ln in lines if args.keep else ():
                print(f"  {t:7.1f}  {ln}")
    path = RESULTS / "bench_progress.json"
    data = json.loads(path.read_text()) if path.is_file() else {"benchmark": "bench_progress", "runs": {}}
    data["runs"].setdefault(args.label, {}).update(out)
    data["runs"][args.label]["cold"] = args.cold
    data["runs"][args.label]["machine"] = machine()
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_file(path, json.dumps(data, indent=1) + "\n")
    print(f"-> {path}", file=sys.stderr)


if __name__ == "__main__":
    main()
