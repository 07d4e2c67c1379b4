"""``reproduce()``: plan, run (reusing finished runs), judge, report — and publish the report
only once it is complete.

Everything an invocation writes besides ``runs/`` goes first to ``DIR/.partial/`` (figures,
the running ``metrics.json``); only when the report is complete are the files moved into
``DIR`` together (figures first, then ``report.md``, ``report.html`` and ``metrics.json``), by
atomic renames that are undone if one fails.  A killed rerun leaves the previous complete
report as it was.
"""

from __future__ import annotations

import dataclasses
import math
import os
import shlex
import shutil
import sys
import time
from pathlib import Path
from typing import Any, Iterable

from .claims import evaluate_claims
from .figures import FIGURES
from .plan import Config, make_config, package_version, plan_runs
from .report import TRANSCRIPTION_NAME, build_report, markdown_to_html, setup, transcription_path
from .store import KEEP, reusable, write_json
from .studies import findings, studies
from .tasks import REPORT_SECONDS, Task, execute, fig_task, sim_task, task_seconds, terminate_on_signals, warm_up
from ..errors import ReproduceError
from ..fileio import remove_temps, replace_all, write_file

__all__ = ["reproduce", "command_line", "PARTIAL"]

PARTIAL = ".partial"
#: the progress lines' longest silence [s]
TICK = 10.0


def _shown(out: Path) -> str:
    """The output directory as the report names it: relative as given, else its name only (the
    report must not carry absolute paths of the machine)."""
    return out.name if out.is_absolute() else str(out)


def command_line(out: str | Path, quick: bool = False, jobs: int = 2,
                 keep_runs: str = "compact") -> tuple[str, str | None]:
    """The ``mipctl reproduce`` command that writes ``out`` with these options, and where it runs:
    ``None`` (the current directory) for a relative ``out``; for an absolute one (the report
    carries no paths of the machine) the command names the directory and runs in the one that
    holds it, an equivalent of the command as typed.

    Examples
    --------
    >>> command_line("runs/out", quick=True)
    ('mipctl reproduce --out runs/out --quick', None)
    >>> command_line("/data/my runs", jobs=1)
    ("mipctl reproduce --out 'my runs' --jobs 1", 'the directory that holds `my runs/`')
    """
    out = Path(out)
    cmd = (f"mipctl reproduce --out {shlex.quote(_shown(out))}" + (" --quick" if quick else "")
           + (f" --jobs {jobs}" if jobs != 2 else "") + (f" --keep-runs {keep_runs}" if keep_runs != "compact" else ""))
    return cmd, (f"the directory that holds `{out.name}/`" if out.is_absolute() else None)


def reproduce(out_dir: str | Path, quick: bool = False, jobs: int = 2, command: str | None = None,
              log=sys.stderr, *, keep_runs: str = "compact", config: Config | None = None,
              figures: Iterable[str] | None = None, progress: bool = True) -> dict[str, Any]:
    """Run everything, write figures, ``metrics.json``, ``report.md``, ``report.html``.

    Parameters
    ----------
    out_dir : output directory (created if missing)
    quick : the short configuration of :func:`make_config`
    jobs : worker processes (1: everything in this process)
    command : the command line shown in the report (default: :func:`command_line`)
    keep_runs : "compact" (float32, decimated to what the figures draw), "full" (every recorded
        sample, float64) or "none" (removed once the figures are drawn)
    config : a :class:`Config` instead of :func:`make_config(quick) <make_config>`
    figures : names of :data:`FIGURES` to draw (default: all)
    progress : progress lines on ``log``

    Returns the metrics dict (also saved as ``metrics.json``).  Runs whose ``runs/<key>.json``
    record has the same set-up hash (:func:`mipctl.reproduce.store.setup_hash`) are reused.
    """
    from ..progress import Progress, cpu_share

    if keep_runs not in KEEP:
        raise ReproduceError(f"keep_runs = {keep_runs!r}: must be one of {', '.join(KEEP)}")
    t_start = time.perf_counter()
    out = Path(out_dir)
    runs_dir, stage = _directories(out)
    cfg = config or make_config(quick)
    quick = cfg.quick
    specs, idx = plan_runs(cfg)
    names = list(FIGURES) if figures is None else [n for n in figures]
    unknown = [n for n in names if n not in FIGURES]
    if unknown:
        raise ReproduceError(f"figures: unknown figure {unknown[0]!r}")
    cmd, where = (command, None) if command else command_line(out, quick, jobs, keep_runs)
    data = _start_data(cmd, where, cfg, specs, idx, keep_runs, jobs)
    metrics_stage = stage / "metrics.json"
    reused = _reuse(data["runs"], specs, runs_dir, keep_runs)
    sim_tasks = [Task("sim", k, frozenset(), s.cost, s) for k, s in specs.items() if "metrics" not in data["runs"][k]]
    # a figure runs as soon as its runs are done, before any further run (the highest priority)
    fig_tasks = [Task("fig", n, frozenset(FIGURES[n]["deps"](idx)) & {t.name for t in sim_tasks}, math.inf)
                 for n in names]
    work = {t.name: task_seconds(t) for t in sim_tasks + fig_tasks}
    bar = Progress(len(work), "mipctl reproduce", "tasks", work=sum(work.values()) + REPORT_SECONDS, workers=jobs,
                   rate=cpu_share(jobs), file=log, every=0.0, enabled=progress)
    if reused:
        bar.say(f"mipctl reproduce: {reused} of {len(specs)} runs reused from {_shown(runs_dir)}/ "
                "(same set-up hash)")

    def submit_args(t: Task):
        if t.kind == "sim":
            return sim_task, (t.payload, str(runs_dir), keep_runs)
        context = {"runs_dir": str(runs_dir), "idx": idx, "runs": data["runs"], "config": dataclasses.asdict(cfg),
                   "studies": studies(data["runs"], idx, specs)}
        return fig_task, (t.name, str(stage), context)

    def on_done(t: Task, res: dict | None, exc: BaseException | None) -> None:
        label = _record(data, specs, t, res, exc)
        bar.update(label=label, work=work[t.name], key=t.name)
        write_json(metrics_stage, data)

    def on_start(t: Task) -> None:
        bar.start(t.name, work[t.name], specs[t.name].label if t.kind == "sim" else f"figure {t.name}")

    with terminate_on_signals(), bar.ticking(TICK):
        data["timing"]["warmup_s"] = _warm_up(bar, bool(sim_tasks))
        execute(sim_tasks + fig_tasks, jobs, submit_args, on_done, name="mipctl reproduce", on_start=on_start)
        bar.status = "writing the report"
        _judge_and_report(data, specs, stage, t_start)
        _publish(stage, out)
    if keep_runs == "none":
        shutil.rmtree(runs_dir, ignore_errors=True)
    bar.update(0, work=REPORT_SECONDS, label=f"wrote {out / 'report.html'}, {out / 'report.md'}, "
               f"{out / 'metrics.json'} in {data['timing']['total_wall_s']:.1f} s")
    return data


def _start_data(cmd: str, where: str | None, cfg: Config, specs: dict, idx: dict[str, Any], keep_runs: str,
                jobs: int) -> dict[str, Any]:
    """The metrics dict before any task ran: the command, the set-up, every run's spec."""
    return {
        "command": cmd, "command_run_in": where, "version": package_version(), "quick": cfg.quick, "complete": False,
        "keep_runs": keep_runs, "setup": setup(cfg, specs, idx), "index": idx,
        "runs": {k: {"spec": s.to_dict()} for k, s in specs.items()},
        "figures": {}, "claims": [], "studies": {},
        "timing": {"jobs": jobs, "cpus": os.cpu_count()},
    }


def _warm_up(bar, compile_loop: bool) -> float:
    """Compile (or load from numba's cache) the compiled loop once, before the workers fork, if
    any run is to be made; the seconds this step took."""
    t0 = time.perf_counter()
    if compile_loop:
        with bar.phase("compiling the closed loop (numba: once, then cached; not in the ETA)"):
            warm_up()
    seconds = time.perf_counter() - t0
    if compile_loop:
        bar.say(f"mipctl reproduce: compiled loop ready in {seconds:.1f} s "
                "(numba compiles it after any change of the kernels, else loads it from its cache)")
    return seconds


def _directories(out: Path) -> tuple[Path, Path]:
    """Create ``out`` and ``out/runs`` (removing a killed run's leftovers there) and a fresh
    staging directory ``out/.partial``; return (runs directory, staging directory)."""
    out.mkdir(parents=True, exist_ok=True)
    runs_dir = out / "runs"
    runs_dir.mkdir(exist_ok=True)
    stage = out / PARTIAL
    shutil.rmtree(stage, ignore_errors=True)
    stage.mkdir()
    remove_temps(runs_dir)   # leftovers of a killed run
    return runs_dir, stage


def _reuse(runs: dict[str, dict], specs: dict, runs_dir: Path, keep_runs: str) -> int:
    """Fill ``runs`` with the finished runs of ``runs_dir`` that have the same set-up; their number."""
    reused = 0
    for k, s in specs.items():
        rec = reusable(s, runs_dir, keep_runs)
        if rec is not None:
            runs[k].update(rec, reused=True)
            reused += 1
    return reused


def _record(data: dict[str, Any], specs: dict, t: Task, res: dict | None, exc: BaseException | None) -> str:
    """Enter a finished task (a run or a figure, or its error) in ``data``; its progress label."""
    if t.kind == "sim":
        entry = data["runs"][t.name]
        if exc is not None:
            entry["error"] = f"{type(exc).__name__}: {exc}"
            return f"{specs[t.name].label} FAILED: {entry['error']}"
        entry.update(res)
        extra = "" if res["status"] == "ok" else f" ({res['status']} at t = {res['metrics']['t_end']:.1f} s)"
        return f"{specs[t.name].label} {res['wall_s']:.1f} s{extra}"
    f = FIGURES[t.name]
    entry = {"caption": f["caption"], "number": f["number"]}
    if exc is not None:
        entry["error"] = f"{type(exc).__name__}: {exc}"
        label = f"figure {t.name} FAILED: {entry['error']}"
    else:
        entry.update(res)
        label = f"figure {t.name} {res['wall_s']:.1f} s"
    data["figures"][t.name] = entry
    return label


def _judge_and_report(data: dict[str, Any], specs: dict, stage: Path, t_start: float) -> None:
    """Claims, studies, findings and timing into ``data``; ``report.md``, ``report.html`` and
    ``metrics.json`` written to ``stage``."""
    data["claims"] = evaluate_claims(data["runs"], data["index"])
    data["studies"] = studies(data["runs"], data["index"], specs)
    data["findings"] = findings(data)
    tp = transcription_path()
    data["transcription"] = {"path": TRANSCRIPTION_NAME, "text": tp.read_text() if tp.is_file() else None}
    data["timing"]["runs_wall_s_sum"] = sum(r.get("wall_s", 0.0) for r in data["runs"].values())
    data["timing"]["total_wall_s"] = time.perf_counter() - t_start
    data["complete"] = not any(r.get("error") for r in data["runs"].values())
    if data["keep_runs"] == "none":
        for r in data["runs"].values():
            r["file"] = None
    md = build_report(data)
    write_file(stage / "report.md", md)
    write_file(stage / "report.html", markdown_to_html(md, stage, title="mipctl reproduce — report"))
    write_json(stage / "metrics.json", data)


def _publish(stage: Path, out: Path) -> None:
    """Move the finished outputs (written and fsync'ed in ``stage``) into ``out`` together
    (:func:`mipctl.fileio.replace_all`): figures first, the report and metrics last; if one
    rename fails, the previous report stays as it was."""
    last = ("report.md", "report.html", "metrics.json")
    first = [p.name for p in sorted(stage.iterdir()) if p.name not in last and not p.name.startswith(".")]
    replace_all([(stage / name, out / name) for name in first + list(last)])
    shutil.rmtree(stage, ignore_errors=True)
