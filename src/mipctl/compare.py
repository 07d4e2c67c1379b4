"""The controller comparison (``mipctl compare``): every controller, the named scenarios and a
seeded random set, with and without realism, on the one closed-loop engine.

:func:`compare` runs each controller's scenarios and random set as one batch
(:func:`mipctl.simulate_batch`: compiled for the built-in controllers, NumPy for NMPC), with
the engine's metrics (:class:`mipctl.BatchResult`, the success rule of
:func:`mipctl._kernels.metrics.success`), and writes ``comparison.json``, ``comparison.md``
and figures.
"""

from __future__ import annotations

import json
import math
import sys
import time
import warnings
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from . import compare_report as report
from ._kernels.metrics import LIMIT_ALPHA, LIMIT_TAU, TOL_ANG, TOL_POS
from .actuators import DCMotor
from .batch import simulate_batch
from .compare_scenarios import PUSH, QUADRANT_RADIUS, push_entry, push_tasks, random_set, scenarios
from .compare_report import render_markdown
from .controllers import get_controller
from .engine import BatchResult
from .fileio import write_file
from .params import PAPER_X0, Params
from .plan import Bounds
from .progress import Progress, cpu_share
from .realism import REALISTIC, Realism
from .taskpool import Task, execute, terminate_on_signals
from .errors import CompareError

__all__ = ["random_set", "scenarios", "compare", "render_markdown", "success_mask", "TOL_POS", "TOL_ANG",
           "LIMIT_TAU", "LIMIT_ALPHA", "CONTROLLERS", "QUADRANT_RADIUS"]


def success_mask(r: BatchResult, by: float, limit_tau: float = LIMIT_TAU,
                 limit_alpha: float = LIMIT_ALPHA) -> np.ndarray:
    """Runs within 1 cm and 1° of the goal from some time ≤ ``by`` to the end, within the limits."""
    return r.success(by, limit_tau, limit_alpha)


# ---------------------------------------------------------------------------- scenarios
CONTROLLERS = ("posture", "plan", "lqr", "pathak", "paper", "nmpc", "rl", "lqr-basic", "pathak-basic")
#: the controllers that run the named scenarios only (each row solves or plans on its own)
NAMED_ONLY = ("nmpc", "plan")
#: what a run that failed or was interrupted leaves in its output directory (the finished tasks)
PARTIAL = "comparison.partial.json"
#: estimated seconds on an idle core (the tasks' work in the progress lines, and their order on a
#: pool: the longest first; measured on 2 cores, CPython 3.11): a group's per run and simulated
#: second, and its overhead; T* of a scenario; the report's compute time per controller (plus
#: NMPC's solves, the plan's planning) and figures
_COST = {"nmpc": 0.63, "plan": 0.27, "robot": 2e-3, "realism": 3e-4, "nominal": 2e-4, "group": 0.5}
_T_STAR_COST = {1: 2.0, 3: 4.0}
_REPORT_COST = {"controller": 0.5, "nmpc": 3.0, "plan": 5.0, "figures": 4.0}
#: the progress lines' longest silence [s]
TICK = 10.0
#: the bounds of T* (:func:`mipctl.plan.t_star`): the success rule's torque and tilt limits and the
#: posture controller's cruise limits (the defaults of :class:`mipctl.plan.Bounds`)
T_STAR_BOUNDS = {k: v for k, v in Bounds(torque_limit=LIMIT_TAU, alpha_limit=LIMIT_ALPHA).to_dict().items()
                 if k in ("torque_limit", "alpha_limit", "v_max", "omega_max")}
#: the controllers that also run as the robot's on-board software (label "robot")
ROBOT_CONTROLLERS = ("posture", "lqr", "pathak", "paper", "lqr-basic", "pathak-basic")
#: the robot as built (``docs/robot.md``): the third case of the comparison
ROBOT = Realism.robot()


def labels(name: str) -> tuple[str, ...]:
    """The cases a controller runs: nominal, realism, and robot for the on-board laws."""
    return report.CASES if name in ROBOT_CONTROLLERS else report.CASES[:2]
#: how each controller's law changes structure
SWITCHING = {"posture": "no (one smooth law + observers)", "lqr": "no (LQI, blended final heading)",
             "pathak": "no (PFL + disturbance observers, blended final heading)", "lqr-basic": "yes (2 modes)",
             "pathak-basic": "yes (2 modes)", "paper": "sign terms", "nmpc": "no",
             "plan": "no (time-varying LQR along a plan, then an LQR hold)", "rl": "no (one network, no state)"}


def compute_time(name: str, n_calls: int = 200, period: float = 0.005) -> dict[str, float]:
    """Wall time of one control step on a single state (mean and max over ``n_calls`` calls
    at ``period`` spacing along a held state; NMPC's solves are included when they fall due)."""
    ctrl = get_controller(name, params=Params.paper(), goal=(0.0, 0.0, 0.0))
    s = np.array(PAPER_X0, dtype=float)
    ctrl(0.0, s)
    times = []
    for k in range(1, n_calls + 1):
        t0 = time.perf_counter()
        ctrl(k * period, s)
        times.append(time.perf_counter() - t0)
    return {"mean_s": float(np.mean(times)), "max_s": float(np.max(times))}


def _row_metrics(r: BatchResult, i: int, by: float) -> dict[str, Any]:
    ts = float(r.t_settle_pose[i])
    return {"success": bool(r.success(by)[i]), "t_settle": ts if math.isfinite(ts) else None,
            "final_pos_err": float(r.final_pos_err[i]), "final_ang_err_deg": float(np.degrees(r.final_ang_err[i])),
            "peak_tau": float(r.peak_torque[i]), "int_tau2": float(r.int_tau2[i]),
            "peak_alpha": float(r.peak_alpha[i]), "tv_tau": float(r.tv_tau[i]), "status": str(r.status[i])}


def _agg_metrics(r: BatchResult, idx: np.ndarray, by: float) -> dict[str, Any]:
    ok = r.success(by)[idx]
    ts = r.t_settle_pose[idx]
    fin = np.isfinite(ts)
    med = lambda a: float(np.median(a)) if len(a) else None  # noqa: E731
    return {"n": int(len(idx)), "success_rate": float(ok.mean()) if len(idx) else None,
            "t_settle_median": med(ts[fin]), "t_settle_max": float(ts[fin].max()) if fin.any() else None,
            "final_pos_err_median": med(r.final_pos_err[idx]),
            "final_ang_err_deg_median": med(np.degrees(r.final_ang_err[idx])),
            "peak_tau_max": float(r.peak_torque[idx].max()), "int_tau2_median": med(r.int_tau2[idx]),
            "peak_alpha_max": float(r.peak_alpha[idx].max()), "tv_tau_median": med(r.tv_tau[idx]),
            "fell": int((r.status_code[idx] != 0).sum())}


def compare(out: str | Path = "compare_out", quick: bool = False, n_random: int | None = None,
            controllers: Sequence[str] = CONTROLLERS, duration: float = 25.0, by: float = 20.0,
            progress: Callable[[str], None] | None = None, figures: bool = True, jobs: int = 1,
            push: bool | None = None) -> dict[str, Any]:
    """Run the comparison and write ``comparison.json``, ``comparison.md`` and figures to ``out``.

    Every controller runs the named scenarios and the random set (:func:`random_set`, seed 0;
    ``n_random`` runs, default 200, 20 with ``quick``) on the complete model, without realism
    (continuous-time loop), with :data:`~mipctl.realism.REALISTIC`, and — posture, lqr,
    pathak, paper — as the on-board software of the robot as built (:data:`ROBOT`,
    ``Realism.robot()``: the controller sees the EKF's estimate from IMU and encoders and
    drives DC motors; it believes Table 2 with the rotor inertia on the wheel axle).  NMPC (if CasADi is
    installed) runs the named scenarios only (the first three with ``quick``): its rows are
    solved one after the other.  ``progress`` receives one line per finished group (default:
    stderr).  ``jobs``: worker processes for the groups and the T* solves (1: all in this
    process, in order); the numbers do not depend on it.  A task that fails does not stop the
    others; its error is raised at the end, and what finished (or, interrupted, what had
    finished) is written to :data:`PARTIAL` in ``out``.  ``push`` (default: not ``quick``): the push
    scenario (:mod:`mipctl.compare_push`) for each controller but NMPC and plan, in every case.
    """
    if isinstance(jobs, bool) or not isinstance(jobs, (int, np.integer)) or jobs < 1:
        raise CompareError(f"jobs = {jobs!r}: must be an integer >= 1")
    out = Path(out)
    n_random = n_random if n_random is not None else (20 if quick else 200)
    sc = scenarios()
    names = list(sc)
    X_sc = np.array([sc[k][0] for k in names], dtype=float)
    G_sc = np.array([sc[k][1] for k in names], dtype=float)
    x_r, g_r = random_set(n_random, seed=0)
    say = progress or (lambda msg: print(msg, file=sys.stderr, flush=True))
    results = _header(out, quick, jobs, duration, by, n_random, sc)
    traces: dict[Any, BatchResult] = {}
    ran = _runnable(controllers, results, say)
    tstar = _t_star_needed(quick, say)
    tasks = _tasks(ran, names, np.vstack([X_sc, x_r]), np.vstack([G_sc, g_r]), quick, duration, by, tstar, jobs)
    tasks += push_tasks(tasks, NAMED_ONLY, jobs) if (not quick if push is None else push) else []
    work = {t.name: t.payload[2] for t in tasks}
    counted = [t for t in tasks if t.kind != "compile"]
    rest = sum(_REPORT_COST["controller"] + _REPORT_COST.get(c, 0.0) for c in ran) + figures * _REPORT_COST["figures"]
    bar = Progress(len(counted), "mipctl compare", "tasks", work=sum(work.values()) + rest, workers=jobs,
                   rate=cpu_share(jobs), every=0.0, sink=say)
    pool = _Pool(bar, work)
    done, errors = pool.done, pool.errors
    t0 = time.perf_counter()
    try:
        with terminate_on_signals(), bar.ticking(TICK):
            execute(tasks, jobs, lambda t: (_task, t.payload[:2]), pool.finish, name="mipctl compare",
                    on_start=pool.start)
            bar.status = "measuring each controller's compute time per step"
            if not errors:
                for name in ran:
                    results["controllers"][name] = _entry(name, done, traces)
    except BaseException as exc:   # interrupted (or a bug): keep what finished
        _write_partial(out, results, tasks, done, errors, say, interrupted=isinstance(exc, KeyboardInterrupt))
        raise
    if errors:   # the first failure, as raised (the others ran to the end and are kept)
        path = _write_partial(out, results, tasks, done, errors, say)
        name, exc = errors[0]
        exc.add_note(f"mipctl compare: in {name}; the finished tasks are in {path}")
        raise exc
    results["wall_s"] = time.perf_counter() - t0
    results.update({"push": {**PUSH, "grid": list(PUSH["grid"])}} if any(t.kind == "push" for t in tasks) else {})
    results["jobs"] = jobs
    results["t_star"] = _t_star_column(results, tstar, {k: done.get(f"T* {k}") for k in sc}, say)
    _write(out, results, traces, names, figures, bar, rest)
    return results


def _header(out: Path, quick: bool, jobs: int, duration: float, by: float, n_random: int,
            sc: dict[str, Any]) -> dict[str, Any]:
    """The set-up part of comparison.json (its controllers filled in later)."""
    return {
        "command": (f"mipctl compare --out {out}" + (" --quick" if quick else "")
                    + (f" --jobs {jobs}" if jobs != 2 else "")),
        "model": "full", "duration": duration, "success_by": by, "dt": 1e-3,
        "tolerance": {"pos_m": TOL_POS, "ang_deg": math.degrees(TOL_ANG)},
        "limits": {"tau_Nm": LIMIT_TAU, "alpha_rad": LIMIT_ALPHA},
        "realism": REALISTIC.describe(), "robot": ROBOT.describe(), "n_random": n_random,
        "scenarios": {k: {"x0": list(v[0]), "goal": list(v[1])} for k, v in sc.items()},
        "controllers": {},
    }


def _runnable(controllers: Sequence[str], results: dict[str, Any], say) -> list[str]:
    """The controllers that can run (a named-only one without CasADi is skipped, said and noted)."""
    ran = []
    for name in controllers:
        missing = _casadi_missing() if name in NAMED_ONLY else None
        if missing:
            say(f"mipctl compare: {name} skipped ({missing})")
            results["controllers"][name] = {"skipped": missing}
            continue
        ran.append(name)
    return ran


def _entry(name: str, done: dict[str, Any], traces: dict[Any, BatchResult]) -> dict[str, Any]:
    """A controller's entry of comparison.json from its finished tasks (its traces kept for the figures)."""
    entry: dict[str, Any] = {"switching": SWITCHING.get(name, "?"), "runs": {}}
    for label in labels(name):
        run, r, rtf = done[f"{name} / {label}"]
        if rtf is not None:
            entry["real_time_factor_" + label] = rtf
        entry["runs"][label] = run
        traces[(name, label)] = r
    entry.update(push_entry(done, name, labels(name)))
    entry["compute_time_per_step"] = compute_time(name)
    return entry


def _write(out: Path, results: dict[str, Any], traces: dict[Any, BatchResult], names: list[str], figures: bool,
           bar: Progress, rest: float) -> None:
    """comparison.json, the figures and comparison.md (the partial file removed)."""
    out.mkdir(parents=True, exist_ok=True)
    write_file(out / "comparison.json", json.dumps(results, indent=1))
    (out / PARTIAL).unlink(missing_ok=True)
    with bar.ticking(TICK):
        bar.status = "drawing the figures"
        figs = report.figures(traces, names, out / "figures", CONTROLLERS) if figures else []
        if figures and "seconds" in results["t_star"]:
            figs.append(report.t_star_figure(results, out / "figures"))
        figs += [report.push_figure(results, out / "figures")] if figures and "push" in results else []
    write_file(out / "comparison.md", report.markdown(results, figs, out))
    bar.update(0, work=rest, label=f"wrote {out / 'comparison.json'}, {out / 'comparison.md'}"
               + (f" and {len(figs)} figures" if figs else ""))


def _tasks(ran: Sequence[str], names: list[str], X: np.ndarray, G: np.ndarray, quick: bool, duration: float,
           by: float, tstar: dict[str, Any], jobs: int) -> list[Task]:
    """Every group and T* of every scenario, a task of its own, and before the groups of a
    compiled law the compile of its loop (once per build, by a worker: numba's threads must not
    start before the pool forks).  Payload: (function, args, estimated seconds).  In this
    process (``jobs`` = 1) in this order, on a pool the compiles first, then the longest first."""
    sc = scenarios()
    tasks, compiles = [], {}

    def compiled(name: str, label: str) -> frozenset:   # (the planner's warm start is a posture run)
        name = name if name in ROBOT_CONTROLLERS else "posture"
        key = "compile the robot chain" if label == "robot" else f"compile {name}"
        compiles.setdefault(key, Task("compile", key, priority=math.inf, payload=(_compile, (name, label), 0.0)))
        return frozenset({key})

    for name in ran:
        n_sc = 3 if (name in NAMED_ONLY and quick) else len(names)
        rows = slice(0, n_sc) if name in NAMED_ONLY else slice(None)
        for label in labels(name):
            cost = _COST["group"] + len(X[rows]) * duration * _COST[name if name in NAMED_ONLY else label]
            tasks.append(Task("group", f"{name} / {label}", compiled(name, label), cost if jobs > 1 else 0.0,
                              (_run_group, (name, label, X[rows], G[rows], names[:n_sc], duration, by), cost)))
    if "skipped" not in tstar:
        cost = _T_STAR_COST.get(tstar["starts"], 4.0)
        for k, (x0, goal) in sc.items():
            tasks.append(Task("tstar", f"T* {k}", compiled("plan", "nominal"), cost if jobs > 1 else 0.0,
                              (t_star_of, (x0, goal, tstar["starts"]), cost)))
    return [*compiles.values(), *tasks]


class _Pool:
    """The pool's ``on_start`` and ``on_done`` of a comparison: each task's start and end on the
    progress lines (the compiles as their status), its result (a worker's warnings raised again
    here) or its error."""

    def __init__(self, bar: Progress, work: dict[str, float]) -> None:
        self.bar, self.work = bar, work
        self.done: dict[str, Any] = {}
        self.errors: list[tuple[str, BaseException]] = []
        self.compiling: list[str] = []

    def _status(self) -> None:
        self.bar.status = (f"compiling or loading the closed loop of {', '.join(self.compiling)} (numba compiles "
                           "once, then caches; not in the ETA)" if self.compiling else None)

    def start(self, t: Task) -> None:
        self.bar.start(t.name, self.work[t.name])
        if t.kind == "compile":
            self.compiling.append(t.name.removeprefix("compile "))
            self._status()

    def finish(self, t: Task, out, exc) -> None:
        if exc is not None:
            self.errors.append((t.name, exc))
            label = f"{t.name} FAILED ({type(exc).__name__})"
        else:
            out, caught = out
            for category, message in caught:
                warnings.warn(message, category, stacklevel=2)
            self.done[t.name] = out
            label = (f"{t.name}: {out[1].n} runs in {out[1].wall_time:.1f} s" if t.kind == "group"
                     else f"{t.name}: {'no plan' if out is None else f'{out:.3f} s'}" if t.kind == "tstar"
                     else f"{t.name}: {out['impulse_Ns']:.3g} N s" if t.kind == "push"
                     else f"compiled {t.name.removeprefix('compile ')}'s closed loop")
        if t.kind == "compile":
            self.compiling.remove(t.name.removeprefix("compile "))
            self._status()
        self.bar.update(0 if t.kind == "compile" else 1, label, work=self.work[t.name], key=t.name)


def _write_partial(out: Path, results: dict[str, Any], tasks: list[Task], done: dict[str, Any],
                   errors: list[tuple[str, BaseException]], say, interrupted: bool = False) -> Path:
    """:data:`PARTIAL` in ``out``: the run entries of the groups and the T* of the scenarios
    that finished, and what failed or did not run (a complete run removes the file)."""
    part = {k: v for k, v in results.items() if k != "controllers"}
    part["complete"] = False
    part["interrupted"] = interrupted
    part["groups"] = {}
    part["t_star_seconds"] = {}
    for t in tasks:
        if t.name not in done or t.kind == "compile":
            continue
        if t.kind == "group":
            run, _, rtf = done[t.name]
            part["groups"][t.name] = {**run, **({"real_time_factor": rtf} if rtf is not None else {})}
        elif t.kind == "push":
            part.setdefault("push_survived", {})[t.name.removeprefix("push ")] = done[t.name]
        else:
            part["t_star_seconds"][t.name.removeprefix("T* ")] = done[t.name]
    part["failed"] = {name: f"{type(exc).__name__}: {exc}" for name, exc in errors}
    part["not_run"] = [t.name for t in tasks if t.name not in done and t.name not in part["failed"]
                       and t.kind != "compile"]
    out.mkdir(parents=True, exist_ok=True)
    path = out / PARTIAL
    write_file(path, json.dumps(part, indent=1))
    say(f"mipctl compare: {len(part['groups'])} groups and {len(part['t_star_seconds'])} T* finished, kept in {path}")
    return path


def _task(fn: Callable, args: tuple) -> tuple[Any, list[tuple[type, str]]]:
    """``fn(*args)`` and the warnings it gave (a pool worker's would go to its stderr)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = fn(*args)
    return out, [(w.category, str(w.message)) for w in caught]


def _casadi_missing() -> str | None:
    """Why CasADi (NMPC, plan and track, T*) cannot be used here, or None."""
    try:
        from .symbolic import require_casadi

        require_casadi()
    except ImportError as exc:
        return str(exc)
    return None


def _t_star_needed(quick: bool, say) -> dict[str, Any]:
    """Whether T* can be solved here (CasADi installed) and with how many warm starts."""
    missing = _casadi_missing()
    if missing:
        say(f"mipctl compare: T* skipped ({missing})")
        return {"skipped": missing}
    return {"starts": 1 if quick else 3}


def t_star_of(x0, goal, starts: int) -> float | None:
    """T* [s] of one scenario with :data:`T_STAR_BOUNDS` (:func:`mipctl.plan.t_star`)."""
    from .plan import t_star

    return t_star(x0, goal, **T_STAR_BOUNDS, starts=starts)


def _t_star_column(results: dict[str, Any], tstar: dict, ts: dict[str, float | None],
                   say) -> dict[str, Any]:
    """T* of every named scenario and each run's time to 1 cm/1° divided by it
    (``"t_over_t_star"`` in the scenario metrics; None: never)."""
    if "skipped" in tstar:
        return tstar
    for e in results["controllers"].values():
        for run in e.get("runs", {}).values():
            for k, m in run["scenarios"].items():
                m["t_over_t_star"] = (m["t_settle"] / ts[k] if m["t_settle"] is not None and ts.get(k) else None)
    say(f"mipctl compare: T* of {len(ts)} scenarios")
    return {"bounds": dict(T_STAR_BOUNDS), "starts": tstar["starts"], "seconds": ts}


def case_parts(name: str, label: str):
    """(controller, realism) of controller ``name`` in case ``label`` (nominal, realism, robot)."""
    believed = Params.paper() if label != "robot" else DCMotor().reflected_params(Params.paper())
    return (get_controller(name, params=believed, goal=(0.0, 0.0, 0.0)),
            {"nominal": None, "realism": REALISTIC, "robot": ROBOT}[label])


def _batch(name: str, label: str, X: np.ndarray, G: np.ndarray, duration: float):
    """The batch of a group (a controller in one case) and its controller."""
    ctrl, realism = case_parts(name, label)
    r = simulate_batch(X, controller=ctrl, goal=G, duration=duration, realism=realism,
                       mode="trajectories", record_every=20, progress=False)   # (compare reports its groups)
    return r, ctrl


def _compile(name: str, label: str) -> None:
    """Compile (or load from numba's cache) the compiled loops of ``name`` in case ``label``: a
    batch of two runs of 20 steps (every nominal and realism group of a law runs one build, the
    robot's groups another) and, for the posture law, a single run (the planner's warm start)."""
    _batch(name, label, np.tile(np.asarray(PAPER_X0, dtype=float), (2, 1)), np.zeros((2, 3)), 0.02)
    if name == "posture" and label != "robot":
        from .simulate import simulate

        simulate(PAPER_X0, model="full", controller=get_controller("posture"), duration=0.02)


def _run_group(name: str, label: str, X: np.ndarray, G: np.ndarray, subset: list[str], duration: float,
               by: float) -> tuple[dict[str, Any], BatchResult, float | None]:
    """One group (a controller in one case): its run entry, the batch (for the figures) and
    NMPC's real-time factor (None for the others)."""
    r, ctrl = _batch(name, label, X, G, duration)
    rtf = ctrl.real_time_factor() if name == "nmpc" else None
    n_sc = len(subset)
    run = {"wall_s": r.wall_time, "engine": r.meta.get("engine"),
           "scenarios": {subset[i]: _row_metrics(r, i, by) for i in range(n_sc)}}
    if name not in NAMED_ONLY:
        run["random"] = _agg_metrics(r, np.arange(n_sc, len(X)), by)
    return run, r, rtf
