"""Running the plan: one task per simulation or figure, on the process pool of
:mod:`mipctl.taskpool` or in-process."""

from __future__ import annotations

import time
import warnings
from pathlib import Path
from typing import Any

from .. import metrics as M
from ..controllers import PaperController, PaperGains
from ..taskpool import Task, execute, terminate_on_signals, worker_init
from .plan import PAPER_X0, RULES, RunSpec
from .store import write_run

__all__ = ["Task", "execute", "sim_task", "fig_task", "warm_up", "simulate_spec", "worker_init",
           "terminate_on_signals", "task_seconds", "REPORT_SECONDS"]

#: estimated seconds on an idle core (the tasks' work in the progress lines; only their ratios
#: matter, the lines measure the rate): per step of a run (``RunSpec.cost``) and per run, per figure (the
#: sensitivity figures twice), the animation of the integrated run, the report
STEP_SECONDS = 3e-7
RUN_SECONDS = 0.02
FIGURE_SECONDS = 1.5
ANIMATION_SECONDS = 40.0
REPORT_SECONDS = 0.5


def task_seconds(t: Task) -> float:
    """The estimated seconds of a task on one core (any scale: the progress lines measure the rate)."""
    if t.kind == "sim":
        return RUN_SECONDS + t.payload.cost * STEP_SECONDS
    if t.name.startswith("anim"):
        return ANIMATION_SECONDS
    return FIGURE_SECONDS * (2.0 if t.name.startswith("sens") else 1.0)


# =============================================================================== running
def simulate_spec(spec: RunSpec):
    from ..simulate import simulate

    ctrl = PaperController(stage=spec.stage, gains=PaperGains(*spec.gains), goal=spec.goal)
    # no run-away bound: the paper's studies follow a run wherever it goes (a sampled law that
    # wanders 60 m over its 600 s is what the sampling study shows)
    return simulate(spec.x0, model=spec.model, controller=ctrl, duration=spec.duration, dt=spec.dt,
                    control_period=spec.control_period, record_every=spec.record_every, runaway=None)


def _messages(caught) -> list[str]:
    return sorted({f"{w.category.__name__}: {w.message}" for w in caught})


def sim_task(spec: RunSpec, runs_dir: str, keep: str = "full") -> dict[str, Any]:
    """Worker: simulate; the metrics from the full-resolution result; then the trajectory file
    (full or compact) and its record, each written atomically (:func:`.store.write_run`)."""
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:  # kept in metrics.json, not on stderr
        warnings.simplefilter("always")
        res = simulate_spec(spec)
        wall = time.perf_counter() - t0
        metrics = M.summarize(res, fraction=RULES["fraction"], near=RULES["near"], close=RULES["close"])
    record = {"wall_s": wall, "status": res.status, "metrics": metrics, "warnings": _messages(caught)}
    return write_run(res, spec, Path(runs_dir), keep, record)


def fig_task(name: str, out_dir: str, context: dict[str, Any]) -> dict[str, Any]:
    """Worker: draw one figure (PNG + SVG); library warnings are kept, not printed."""
    t0 = time.perf_counter()
    from .figures import FIGURES  # matplotlib only where figures are drawn

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        files = FIGURES[name]["draw"](Path(out_dir), context)
    return {"wall_s": time.perf_counter() - t0, "files": files, "warnings": _messages(caught)}


def warm_up() -> None:
    """Run a two-step simulation so that forked workers inherit the compiled loop instead of
    each compiling it (numba's on-disk cache is invalidated whenever the kernels change)."""
    try:
        simulate_spec(RunSpec("warmup", "warmup", "warmup", tuple(PAPER_X0), "paper", "integrated", 2e-3, 1e-3, 1))
    except Exception:  # the real runs will report any problem
        pass
