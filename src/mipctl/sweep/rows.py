"""The runs of a sweep: its axes expanded into input columns (grid or seeded random sample),
the arguments of :func:`mipctl.batch.simulate_batch` for a chunk of them, and the dry build
that puts every set-up of a config through the engine's own checks before anything runs."""

from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np

from ..errors import SweepError
from ..models import STATE_NAMES
from ..params import Params

__all__ = ["GAIN_NAMES", "GOAL_NAMES", "PARAM_NAMES", "varying", "n_runs", "axis_len", "column_name", "expand",
           "varying_columns", "realism_of", "batch_inputs", "corner_columns", "check_runs"]

_PAGE = 4096
GAIN_NAMES = ("k1", "k2", "k3", "k4", "k5", "k6")
GOAL_NAMES = ("x", "y", "theta")
PARAM_NAMES = tuple(f.name for f in fields(Params))


def varying(cfg) -> list[tuple[str, str, dict]]:
    return [(sec, k, ax) for sec in ("initial", "gains", "params", "goal")
            for k, ax in cfg.data[sec].items() if "value" not in ax]


def _axis_values(ax: dict) -> np.ndarray:
    if "values" in ax:
        return np.asarray(ax["values"], float)
    return np.linspace(ax["min"], ax["max"], ax["num"])


def axis_len(ax: dict) -> int:
    return len(ax["values"]) if "values" in ax else int(ax["num"])


def n_runs(cfg) -> int:
    """Number of runs (computed from the axis lengths: nothing is allocated)."""
    if cfg.data["sample"]["kind"] == "random":
        return int(cfg.data["sample"]["n"])
    n = 1
    for _, _, ax in varying(cfg):
        n *= axis_len(ax)  # Python ints: no overflow
    return n


def column_name(section: str, name: str) -> str:
    """Column of an input in the output table: ``x0`` ... ``theta_dot0`` for the initial state,
    ``k1`` ... for gains, ``p_M_b`` ... for parameters, ``goal_x`` ... for the goal."""
    return {"initial": f"{name}0", "gains": name, "params": f"p_{name}", "goal": f"goal_{name}"}[section]


def expand(cfg, start: int = 0, stop: int | None = None) -> dict[str, np.ndarray]:
    """Input columns of runs ``start .. stop-1`` (all runs by default), in the sweep's fixed
    order: grid = Cartesian product (the first varying quantity changes slowest); random =
    independent draws (uniform in a range, uniform choice in a list) from ``seed``, in the
    order of the quantities in the schema (so a run's values do not depend on the chunking)."""
    N = n_runs(cfg)
    stop = N if stop is None else min(stop, N)
    idx = np.arange(start, stop)
    cols: dict[str, np.ndarray] = {"run": idx.astype(np.int64)}
    var = varying(cfg)
    if cfg.data["sample"]["kind"] == "grid":
        axes = [_axis_values(ax) for _, _, ax in var]
        sizes = [len(a) for a in axes]
        rem = idx.copy()
        picks = []
        for size in reversed(sizes):
            picks.append(rem % size)
            rem //= size
        picks = picks[::-1]
        drawn = {(sec, k): axes[i][picks[i]] for i, (sec, k, _) in enumerate(var)}
    else:
        # pages of _PAGE runs, each drawn from its own generator seeded (seed, page): a run's
        # values depend on the seed and its index only, not on the chunking
        seed = cfg.data["sample"]["seed"]
        parts: dict[tuple[str, str], list[np.ndarray]] = {(sec, k): [] for sec, k, _ in var}
        for page in range(start // _PAGE, (stop - 1) // _PAGE + 1 if stop > start else 0):
            rng = np.random.default_rng([seed, page])
            m = min(_PAGE, N - page * _PAGE)
            lo = max(start - page * _PAGE, 0)
            hi = min(stop - page * _PAGE, m)
            for sec, k, ax in var:
                if "values" in ax:
                    v = np.asarray(ax["values"])[rng.integers(0, len(ax["values"]), m)]
                else:
                    v = rng.uniform(ax["min"], ax["max"], m)
                parts[(sec, k)].append(v[lo:hi])
        drawn = {key: (np.concatenate(v) if v else np.empty(0)) for key, v in parts.items()}
    n = len(idx)
    for sec, names in (("initial", STATE_NAMES), ("gains", GAIN_NAMES), ("params", PARAM_NAMES),
                       ("goal", GOAL_NAMES)):
        for k in names:
            ax = cfg.data[sec].get(k)
            if ax is None:
                continue
            col = column_name(sec, k)
            cols[col] = drawn[(sec, k)] if "value" not in ax else np.full(n, ax["value"])
    return cols


def varying_columns(cfg) -> list[str]:
    """The input columns that take more than one value in the sweep."""
    if n_runs(cfg) < 2:
        return []
    return [column_name(sec, k) for sec, k, ax in varying(cfg)
            if (len(set(ax["values"])) > 1 if "values" in ax else ax["max"] > ax["min"] and ax.get("num", 2) > 1)]


def realism_of(run: dict[str, Any]):
    """The :class:`~mipctl.Realism` of a sweep's [run] keys (None when none is set)."""
    from ..realism import Realism

    if run.get("realism") == "robot":   # the robot preset; delay and friction may be changed
        over = {k: run[key] for k, key in (("delay", "delay"), ("friction", "friction")) if run[key] is not None}
        return Realism.robot(run.get("estimator", "ekf"), seed=run["noise_seed"], **over)
    parts = {"sampling": run["control_period"], "delay": run["delay"], "noise": run["noise_std"],
             "saturation": run["torque_limit"], "friction": run["friction"]}
    if all(v is None for v in parts.values()):
        return None
    return Realism(mismatch=None, seed=run["noise_seed"], **parts)


def batch_inputs(cfg, cols: dict[str, np.ndarray]) -> dict[str, Any]:
    """Arguments of :func:`simulate_batch` for the runs of ``cols`` (run ids = the sweep's run
    numbers, so that each run's noise depends on the seed and its number only); with varying
    ``[params]`` the model is one plant per run."""
    from ..controllers import get_controller
    from ..controllers.paper import PaperController, PaperGains
    from ..models import get_model

    n = len(cols["run"])
    X0 = np.zeros((n, 7))
    for i, k in enumerate(STATE_NAMES):
        if f"{k}0" in cols:
            X0[:, i] = cols[f"{k}0"]
    run = cfg.run
    kw: dict[str, Any] = {"model": run["model"], "duration": run["duration"], "dt": run["dt"],
                          "realism": realism_of(run), "tolerances": tuple(run["tolerances"]),
                          "stop_at_convergence": run["stop_at_convergence"],
                          "convergence_tol": run["convergence_tol"], "run_ids": cols["run"]}
    gcols = [f"goal_{k}" for k in GOAL_NAMES]
    goals = np.column_stack([cols.get(c, np.zeros(n)) for c in gcols])
    kw["goal"] = goals
    # plant parameters: fixed ones replace Table 2; varying ones give one set per run
    pnames = [k for k in PARAM_NAMES if f"p_{k}" in cols]
    fixed = {k: cfg.data["params"][k]["value"] for k in pnames if "value" in cfg.data["params"][k]}
    try:
        nominal = Params.paper().replace(**fixed) if fixed else Params.paper()
        vary = [k for k in pnames if k not in fixed]
        plist = [nominal.replace(**{k: float(cols[f"p_{k}"][r]) for k in vary}) for r in range(n)] if vary else None
    except ValueError as exc:
        raise SweepError(f"[params]: {exc}") from None
    if plist is not None:
        kw["model"], kw["params"] = [get_model(run["model"], p) for p in plist], None
    else:
        kw["params"] = nominal
    rl = kw["realism"]
    if rl is not None and rl.is_robot:   # on board, the controller believes the rotor inertia on the axle
        nominal = rl.motors.motor.reflected_params(nominal)
    cparams = plist if (plist is not None and run["controller_knows_params"]) else [nominal] * n
    # the controller: one per run when anything of it varies, else one for all
    gains = None
    if any(k in cols for k in GAIN_NAMES):
        base = PaperGains().as_array()
        gains = np.tile(base, (n, 1))
        for i, k in enumerate(GAIN_NAMES):
            if k in cols:
                gains[:, i] = cols[k]
    try:
        per_run_params = plist is not None and run["controller_knows_params"]
        if run["controller"] == "paper" and (gains is not None or per_run_params):
            kw["controller"] = [PaperController(params=cparams[r], stage=run["stage"], pfl_model=run["pfl_model"],
                                                goal=tuple(goals[r]),
                                                gains=None if gains is None else dict(zip(GAIN_NAMES, gains[r])))
                                for r in range(n)]
        elif run["controller"] == "paper":
            kw["controller"] = PaperController(params=nominal, stage=run["stage"], pfl_model=run["pfl_model"])
        else:
            if gains is not None:
                raise SweepError("[gains]: k1..k6 are the paper controller's gains (run.controller = 'paper')")
            if per_run_params:
                kw["controller"] = [get_controller(run["controller"], params=cparams[r], goal=tuple(goals[r]))
                                    for r in range(n)]
            else:
                kw["controller"] = get_controller(run["controller"], params=nominal)
    except SweepError:
        raise
    except ValueError as exc:
        raise SweepError(f"[run] controller: {exc}") from None
    return {"X0": X0, **kw}




def corner_columns(cfg) -> dict[str, np.ndarray]:
    """Input columns of three runs: the sweep's first run, and every quantity at its lowest,
    then at its highest value (for :func:`check_runs`)."""
    cols = {k: np.repeat(v, 3) for k, v in expand(cfg, 0, 1).items()}
    for sec, k, ax in varying(cfg):
        vals = ax["values"] if "values" in ax else [ax["min"], ax["max"]]
        cols[column_name(sec, k)][1:] = (min(vals), max(vals))
    return cols


def check_runs(cfg) -> None:
    """Build the runs of :func:`corner_columns` as a chunk would (controller, plant, realism)
    and put them through the engine's own checks (:class:`mipctl.engine.options.RunOptions`:
    run length, tolerances; :func:`mipctl.engine.spec.build`: periods against the step,
    states, goals, parts), nothing simulated — so that a config error shows before the output
    directory is touched."""
    from ..engine.options import RunOptions
    from ..engine.spec import build, check_states

    try:
        kw = batch_inputs(cfg, corner_columns(cfg))
        X = check_states(kw.pop("X0"))
        opts = RunOptions(**{k: kw.pop(k) for k in ("duration", "dt", "tolerances", "stop_at_convergence",
                                                     "convergence_tol")})
        build(kw.pop("model"), kw.pop("controller"), kw.pop("realism"), X, opts, **kw)
    except SweepError:
        raise
    except (ValueError, TypeError, ImportError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise SweepError(f"{cfg.source}: {msg}") from None
