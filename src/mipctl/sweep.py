"""Resumable parameter sweeps: many closed-loop runs in chunks, stored as Parquet.

A sweep is described by a TOML file (schema in ``docs/sweeps.md``); :func:`load_config`
reads and checks it (everything is checked before anything is written), :func:`expand` turns
it into one row per run (grid or seeded random sample over initial conditions, gains,
physical parameters and goals), and :func:`run_sweep` simulates the rows in chunks with
:func:`mipctl.batch.simulate_batch`, locally or on a Dask cluster.

Output directory (``docs/sweeps.md``): one Parquet file per finished chunk, written atomically
(temporary file + fsync + rename), whose schema metadata names its chunk, the config hash and
a SHA-256 of its contents; ``_manifest.json`` (the config and its hash) and the lock file
``.lock`` start with ``_`` / ``.`` so that ``pyarrow.dataset.dataset(DIR)`` reads the chunks
only.  Running the same command again verifies every chunk and skips the good ones; a bad one
(unreadable, of another chunk or config, altered) is recomputed with a warning naming it.
One writer at a time: a second is refused while the first holds the lock.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import threading
import time
import tomllib
import warnings
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .errors import SweepWarning
from .models import STATE_NAMES
from .params import Params
from .sweep_store import (FORMAT, LOCK, MANIFEST, DirLock, SweepError, check_out, prepare_out, read_sweep,
                          table_checksum, write_chunk)

__all__ = ["SweepError", "SweepWarning", "SweepConfig", "load_config", "parse_config", "expand", "run_sweep",
           "run_chunk", "read_sweep", "config_hash", "table_checksum", "MANIFEST", "LOCK", "CONTROLLERS"]

_PAGE = 4096
#: seconds after which a first chunk still running is said to be compiling
COMPILE_NOTE_AFTER = 3.0
#: the controllers a sweep can run (``mipctl.get_controller`` names)
CONTROLLERS = ("paper", "posture", "lqr", "pathak", "nmpc")
GAIN_NAMES = ("k1", "k2", "k3", "k4", "k5", "k6")
GOAL_NAMES = ("x", "y", "theta")
PARAM_NAMES = tuple(f.name for f in fields(Params))
_RUN_KEYS = {"model": str, "controller": str, "stage": str, "duration": float, "dt": float,
             "control_period": float, "torque_limit": float, "tolerances": list,
             "stop_at_convergence": bool, "convergence_tol": float, "pfl_model": str,
             "controller_knows_params": bool, "noise_std": "noise", "delay": float,
             "friction": "friction", "noise_seed": int, "realism": str, "estimator": str}
_SECTIONS = ("run", "sample", "initial", "gains", "params", "goal")


# ----------------------------------------------------------------------------- config
@dataclass
class SweepConfig:
    """A checked sweep config (see ``docs/sweeps.md``)."""

    data: dict[str, Any]
    source: str = "<config>"

    @property
    def run(self) -> dict[str, Any]:
        return self.data["run"]

    @property
    def hash(self) -> str:
        return config_hash(self.data)


def config_hash(data: dict[str, Any]) -> str:
    """SHA-256 of the canonical JSON of a normalised config (key order and number spelling
    in the TOML file do not matter; the chunk size is checked on its own)."""
    data = {**data, "sample": {k: v for k, v in data.get("sample", {}).items() if k != "chunk_size"}}
    return hashlib.sha256(json.dumps(data, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def load_config(path: str | os.PathLike) -> SweepConfig:
    """Read and check a sweep TOML file."""
    try:
        with open(path, "rb") as fh:
            raw = tomllib.load(fh)
    except OSError as exc:
        raise SweepError(f"config {str(path)!r}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(f"config {str(path)!r}: invalid TOML ({exc})") from None
    return parse_config(raw, source=str(path))


def _axis(section: str, name: str, spec, kind: str) -> dict[str, Any]:
    """Normalise one quantity: a number (fixed), a list of numbers, or a range table
    ``{min, max, num}`` (grid: ``num`` evenly spaced values; random: uniform in [min, max])."""
    where = f"[{section}] {name}"
    if isinstance(spec, bool):
        raise SweepError(f"{where}: must be a number, a list of numbers or {{min, max, num}}")
    if isinstance(spec, (int, float)):
        if not math.isfinite(spec):
            raise SweepError(f"{where}: must be finite")
        return {"value": float(spec)}
    if isinstance(spec, list):
        if not spec or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                               for v in spec):
            raise SweepError(f"{where}: a list must hold finite numbers")
        return {"values": [float(v) for v in spec]}
    if isinstance(spec, dict):
        unknown = sorted(set(spec) - {"min", "max", "num"})
        if unknown:
            raise SweepError(f"{where}: unknown key {unknown[0]!r} (expected min, max, num)")
        if "min" not in spec or "max" not in spec:
            raise SweepError(f"{where}: a range needs min and max")
        lo, hi = spec["min"], spec["max"]
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in (lo, hi)):
            raise SweepError(f"{where}: min and max must be finite numbers")
        if hi < lo:
            raise SweepError(f"{where}: max = {hi} must be >= min = {lo}")
        out = {"min": float(lo), "max": float(hi)}
        if kind != "grid" and "num" in spec:
            raise SweepError(f"{where}: num applies to a grid only (a random sample draws uniformly in [min, max])")
        if kind == "grid":
            num = spec.get("num")
            if not (isinstance(num, int) and not isinstance(num, bool) and num >= 1):
                raise SweepError(f"{where}: a grid range needs num = an integer >= 1")
            out["num"] = num
        return out
    raise SweepError(f"{where}: must be a number, a list of numbers or {{min, max, num}}")


def parse_config(raw: dict[str, Any], source: str = "<config>") -> SweepConfig:
    """Check a config mapping (as read from TOML) and normalise it."""
    if not isinstance(raw, dict):
        raise SweepError(f"{source}: must be a table of sections ({', '.join(_SECTIONS)})")
    unknown = sorted(map(str, set(raw) - set(_SECTIONS)))
    if unknown:
        raise SweepError(f"{source}: unknown section [{unknown[0]}] (expected {', '.join(_SECTIONS)})")
    for sec in _SECTIONS:
        if sec in raw and not isinstance(raw[sec], dict):
            raise SweepError(f"[{sec}]: must be a table, not {type(raw[sec]).__name__}")
    run_in = dict(raw.get("run", {}))
    for k in run_in:
        if k not in _RUN_KEYS:
            raise SweepError(f"[run] {k}: unknown key (expected one of {', '.join(_RUN_KEYS)})")
    run: dict[str, Any] = {"model": "full", "controller": "paper", "stage": "integrated", "duration": 20.0,
                           "dt": 1e-3, "control_period": None, "torque_limit": None,
                           "tolerances": [0.05, 0.01], "stop_at_convergence": False,
                           "convergence_tol": 1e-3, "pfl_model": "paper", "controller_knows_params": False,
                           "noise_std": None, "delay": None, "friction": None, "noise_seed": 0}
    for k, v in run_in.items():
        typ = _RUN_KEYS[k]
        if typ == "noise":
            vals = v if isinstance(v, list) else [v]
            if not (len(vals) in (1, 7) and all(isinstance(t, (int, float)) and not isinstance(t, bool)
                                                 and math.isfinite(t) and t >= 0 for t in vals)):
                raise SweepError(f"[run] {k} = {v!r}: must be a number or a list of 7 numbers >= 0")
            v = [float(t) for t in vals] if len(vals) == 7 else float(vals[0])
        elif typ == "friction":
            if not (isinstance(v, list) and len(v) in (2, 3) and all(
                    isinstance(t, (int, float)) and not isinstance(t, bool) and math.isfinite(t) and t >= 0
                    for t in v)):
                raise SweepError(f"[run] {k} = {v!r}: must be [viscous, coulomb] or [viscous, coulomb, smoothing], "
                                 "numbers >= 0")
            v = [float(t) for t in v]
        elif typ is int:
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise SweepError(f"[run] {k} = {v!r}: must be an integer >= 0")
        elif typ is float:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise SweepError(f"[run] {k} = {v!r}: must be a number > 0")
            v = float(v)
        elif typ is bool and not isinstance(v, bool):
            raise SweepError(f"[run] {k} = {v!r}: must be true or false")
        elif typ is str and not isinstance(v, str):
            raise SweepError(f"[run] {k} = {v!r}: must be a string")
        elif typ is list:
            if not (isinstance(v, list) and v and all(isinstance(t, (int, float)) and not isinstance(t, bool)
                                                      and t > 0 for t in v)):
                raise SweepError(f"[run] {k} = {v!r}: must be a list of numbers > 0")
            v = [float(t) for t in v]
        run[k] = v
    if run["model"] not in ("full", "paper"):
        raise SweepError(f"[run] model = {run['model']!r}: must be 'full' or 'paper'")
    if run["stage"] not in ("homing", "toward", "integrated"):
        raise SweepError(f"[run] stage = {run['stage']!r}: must be homing, toward or integrated")
    if run["pfl_model"] not in ("paper", "full"):
        raise SweepError(f"[run] pfl_model = {run['pfl_model']!r}: must be 'paper' or 'full'")
    if "realism" in run:   # the robot as built (only when given: older configs keep their hash)
        if run["realism"] != "robot":
            raise SweepError(f"[run] realism = {run['realism']!r}: must be 'robot' (the other realism parts have "
                             "keys of their own)")
        for k, why in (("noise_std", "the robot's sensors model the noise"),
                       ("torque_limit", "the motors' current limit and the battery bound the torque"),
                       ("control_period", "the on-board pipeline runs at its estimator's period, 0.005 s")):
            if k in run_in:
                raise SweepError(f"[run] {k}: not with realism = 'robot' ({why})")
    if "estimator" in run:
        if run.get("realism") != "robot":
            raise SweepError("[run] estimator: only with realism = 'robot'")
        if run["estimator"] not in ("ekf", "cf"):
            raise SweepError(f"[run] estimator = {run['estimator']!r}: must be 'ekf' or 'cf'")
    robot = "realism" in run
    if not robot and (run["noise_std"] is not None or run["delay"] is not None) and run["control_period"] is None:
        raise SweepError("[run] noise_std / delay: need control_period (the sensors are read once per period)")
    if run["delay"] is not None and not robot:
        m = run["delay"] / run["control_period"]
        if abs(m - round(m)) > 1e-9 * max(1.0, m):
            raise SweepError(f"[run] delay = {run['delay']!r}: must be a whole multiple of control_period")

    sample = dict(raw.get("sample", {}))
    for k in sample:
        if k not in ("kind", "n", "seed", "chunk_size"):
            raise SweepError(f"[sample] {k}: unknown key (expected kind, n, seed, chunk_size)")
    kind = sample.get("kind", "grid")
    if kind not in ("grid", "random"):
        raise SweepError(f"[sample] kind = {kind!r}: must be 'grid' or 'random'")
    smp: dict[str, Any] = {"kind": kind}
    if kind == "random":
        n, seed = sample.get("n"), sample.get("seed", 0)
        if not (isinstance(n, int) and not isinstance(n, bool) and n >= 1):
            raise SweepError(f"[sample] n = {n!r}: a random sample needs n = an integer >= 1")
        if not (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0):
            raise SweepError(f"[sample] seed = {seed!r}: must be an integer >= 0")
        smp.update(n=n, seed=seed)
    elif "n" in sample or "seed" in sample:
        raise SweepError("[sample] n, seed: only for kind = 'random'")
    cs = sample.get("chunk_size", 1000)
    if not (isinstance(cs, int) and not isinstance(cs, bool) and cs >= 1):
        raise SweepError(f"[sample] chunk_size = {cs!r}: must be an integer >= 1")
    smp["chunk_size"] = cs

    data: dict[str, Any] = {"format": FORMAT, "run": run, "sample": smp}
    for section, names in (("initial", STATE_NAMES), ("gains", GAIN_NAMES), ("params", PARAM_NAMES),
                           ("goal", GOAL_NAMES)):
        sec = raw.get(section, {})
        if not isinstance(sec, dict):
            raise SweepError(f"[{section}]: must be a table")
        for k in sec:
            if k not in names:
                raise SweepError(f"[{section}] {k}: unknown name (expected one of {', '.join(names)})")
        data[section] = {k: _axis(section, k, sec[k], kind) for k in names if k in sec}
    # checks that need the values: |alpha| < pi/2 and valid physical parameters
    al = data["initial"].get("alpha")
    if al is not None:
        vals = al.get("values", [al.get("value", 0.0), al.get("min", 0.0), al.get("max", 0.0)])
        if max(abs(v) for v in vals) >= math.pi / 2:
            raise SweepError("[initial] alpha: |alpha| must be < pi/2")
    for k, ax in data["params"].items():
        vals = ax.get("values", [ax.get("value"), ax.get("min"), ax.get("max")])
        for v in vals:
            if v is not None and not v > 0:
                raise SweepError(f"[params] {k}: values must be > 0")
    for k, ax in data["gains"].items():
        vals = ax.get("values", [ax.get("value"), ax.get("min"), ax.get("max")])
        for v in vals:
            if v is not None and (v < 0 or (k in ("k1", "k2", "k3", "k4") and v <= 0)):
                raise SweepError(f"[gains] {k}: k1..k4 must be > 0, k5 and k6 >= 0")
    _check_applies(raw, run, data)
    cfg = SweepConfig(data, source)
    if not _varying(cfg) and not (kind == "random" and (run["noise_std"] is not None or "realism" in run)):
        raise SweepError(f"{source}: nothing to sweep: no quantity varies (give a list or a range in [initial], "
                         "[gains], [params] or [goal])")
    n = n_runs(cfg)
    if n > 10**8 and kind == "random":
        raise SweepError(f"[sample] n = {n}: more than 1e8 runs")
    if n > 10**8:
        sec, k, ax = max(_varying(cfg), key=lambda v: _axis_len(v[2]))
        raise SweepError(f"{source}: {n} runs is more than 1e8 ([{sec}] {k} alone has {_axis_len(ax)} values); "
                         "use a random sample")
    _dry_build(cfg)
    return cfg


def _check_applies(raw: dict[str, Any], run: dict[str, Any], data: dict[str, Any]) -> None:
    """Keys that do not apply to the chosen controller or realism are errors."""
    given = raw.get("run", {})
    if run["controller"] not in CONTROLLERS:
        raise SweepError(f"[run] controller = {run['controller']!r}: must be one of {', '.join(CONTROLLERS)}")
    if run["controller"] != "paper":
        for k in ("stage", "pfl_model"):
            if k in given:
                raise SweepError(f"[run] {k}: only for controller = 'paper' (not {run['controller']!r})")
        if data["gains"]:
            raise SweepError(f"[gains] {next(iter(data['gains']))}: k1..k6 are the paper controller's gains "
                             f"(not {run['controller']!r})")
    if "noise_seed" in given and run["noise_std"] is None and "realism" not in run:
        raise SweepError("[run] noise_seed: only with noise_std or realism")


def _dry_build(cfg: SweepConfig) -> None:
    """Build the inputs of the first run as a chunk would (controller, plant, realism), so that
    a config error shows before the output directory is touched."""
    try:
        args = _batch_inputs(cfg, expand(cfg, 0, 1))
        args.pop("X0")
        rl = args["realism"]
        if rl is not None:   # the periods against the step
            for part in (rl.sampling, rl.delay):
                if part is not None:
                    part.steps(cfg.run["dt"])
    except SweepError:
        raise
    except (ValueError, TypeError, ImportError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise SweepError(f"{cfg.source}: {msg}") from None


def _varying(cfg: SweepConfig) -> list[tuple[str, str, dict]]:
    return [(sec, k, ax) for sec in ("initial", "gains", "params", "goal")
            for k, ax in cfg.data[sec].items() if "value" not in ax]


def _axis_values(ax: dict) -> np.ndarray:
    if "values" in ax:
        return np.asarray(ax["values"], float)
    return np.linspace(ax["min"], ax["max"], ax["num"])


def _axis_len(ax: dict) -> int:
    return len(ax["values"]) if "values" in ax else int(ax["num"])


def n_runs(cfg: SweepConfig) -> int:
    """Number of runs (computed from the axis lengths: nothing is allocated)."""
    if cfg.data["sample"]["kind"] == "random":
        return int(cfg.data["sample"]["n"])
    n = 1
    for _, _, ax in _varying(cfg):
        n *= _axis_len(ax)  # Python ints: no overflow
    return n


def column_name(section: str, name: str) -> str:
    """Column of an input in the output table: ``x0`` ... ``theta_dot0`` for the initial state,
    ``k1`` ... for gains, ``p_M_b`` ... for parameters, ``goal_x`` ... for the goal."""
    return {"initial": f"{name}0", "gains": name, "params": f"p_{name}", "goal": f"goal_{name}"}[section]


def expand(cfg: SweepConfig, start: int = 0, stop: int | None = None) -> dict[str, np.ndarray]:
    """Input columns of runs ``start .. stop-1`` (all runs by default), in the sweep's fixed
    order: grid = Cartesian product (the first varying quantity changes slowest); random =
    independent draws (uniform in a range, uniform choice in a list) from ``seed``, in the
    order of the quantities in the schema (so a run's values do not depend on the chunking)."""
    N = n_runs(cfg)
    stop = N if stop is None else min(stop, N)
    idx = np.arange(start, stop)
    cols: dict[str, np.ndarray] = {"run": idx.astype(np.int64)}
    var = _varying(cfg)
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


def _realism(run: dict[str, Any]):
    """The :class:`~mipctl.Realism` of a sweep's [run] keys (None when none is set)."""
    from .realism import Realism

    if run.get("realism") == "robot":   # the robot preset; delay and friction may be changed
        over = {k: run[key] for k, key in (("delay", "delay"), ("friction", "friction")) if run[key] is not None}
        return Realism.robot(run.get("estimator", "ekf"), seed=run["noise_seed"], **over)
    parts = {"sampling": run["control_period"], "delay": run["delay"], "noise": run["noise_std"],
             "saturation": run["torque_limit"], "friction": run["friction"]}
    if all(v is None for v in parts.values()):
        return None
    return Realism(mismatch=None, seed=run["noise_seed"], **parts)


def _batch_inputs(cfg: SweepConfig, cols: dict[str, np.ndarray]) -> dict[str, Any]:
    """Arguments of :func:`simulate_batch` for the runs of ``cols`` (run ids = the sweep's run
    numbers, so that each run's noise depends on the seed and its number only)."""
    from .controllers import get_controller
    from .controllers.paper import PaperController, PaperGains

    n = len(cols["run"])
    X0 = np.zeros((n, 7))
    for i, k in enumerate(STATE_NAMES):
        if f"{k}0" in cols:
            X0[:, i] = cols[f"{k}0"]
    run = cfg.run
    kw: dict[str, Any] = {"model": run["model"], "duration": run["duration"], "dt": run["dt"],
                          "realism": _realism(run), "tolerances": tuple(run["tolerances"]),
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
        varying = [k for k in pnames if k not in fixed]
        plist = ([nominal.replace(**{k: float(cols[f"p_{k}"][r]) for k in varying}) for r in range(n)]
                 if varying else None)
    except ValueError as exc:
        raise SweepError(f"[params]: {exc}") from None
    kw["params"] = plist if plist is not None else nominal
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


def run_chunk(cfg_data: dict[str, Any], chunk: int, chunk_size: int,
              threads: int | None = None) -> dict[str, np.ndarray]:
    """Simulate chunk ``chunk`` of a sweep: its input columns + the result columns.

    A plain function of plain data, so that it can run on a Dask worker."""
    from .batch import simulate_batch

    cfg = SweepConfig(cfg_data)
    cols = expand(cfg, chunk * chunk_size, (chunk + 1) * chunk_size)
    args = _batch_inputs(cfg, cols)
    X0 = args.pop("X0")
    res = simulate_batch(X0, threads=threads, progress=False, **args)   # (the sweep reports its chunks)
    out = dict(cols)
    out.update(res.columns())
    return out


def _warn(msg: str) -> None:
    warnings.warn(msg, SweepWarning, stacklevel=3)


@dataclass
class SweepReport:
    out: Path
    n_runs: int
    n_chunks: int
    computed: list[int]
    skipped: int
    seconds: float


def run_sweep(cfg: SweepConfig, out: str | os.PathLike, *, chunk_size: int | None = None,
              dask: "str | Any | None" = None, threads: int | None = None, progress: bool = True,
              on_chunk: Callable[[int], None] | None = None,
              on_warning: Callable[[str], None] | None = None) -> SweepReport:
    """Run (or resume) a sweep into the directory ``out``.

    ``dask``: None (run the chunks here, each on all cores), a scheduler address
    ``"tcp://HOST:PORT"``, or a ``dask.distributed.Client``; chunks then run as tasks on
    the cluster (one core each unless ``threads``) and are written here as they finish.
    ``on_warning(message)`` hears of each chunk file that failed its check and is recomputed
    (default: a :class:`SweepWarning`).  Raises :class:`SweepError` for a bad directory, a
    second writer, or an OS error while writing (disk full, permissions).
    """
    out = Path(out)
    chunk_size = int(chunk_size or cfg.data["sample"]["chunk_size"])
    if chunk_size < 1:
        raise SweepError(f"--chunk-size {chunk_size}: must be >= 1")
    n = n_runs(cfg)
    n_chunks = -(-n // chunk_size)
    check_out(out)
    with DirLock(out):
        todo = prepare_out(out, cfg, chunk_size, n, n_chunks, on_warning or _warn)
        return _run_todo(cfg, out, todo, chunk_size, n, n_chunks, dask, threads, progress, on_chunk)


def _run_todo(cfg, out, todo, chunk_size, n, n_chunks, dask, threads, progress, on_chunk) -> SweepReport:
    from .progress import Progress

    chash = cfg.hash
    bar = Progress(n, "mipctl sweep", "runs", every=2.0, enabled=progress)
    bar.done = n - sum(min(chunk_size, n - c * chunk_size) for c in todo)
    t0 = time.perf_counter()
    done: list[int] = []
    # the first chunk of a session may compile the batch loop (numba, cached afterwards): say so
    slow = threading.Timer(COMPILE_NOTE_AFTER, bar.say,
                           ("mipctl sweep: the first chunk is slow: numba compiles the batch loop "
                            "on first use (cached afterwards) ...",))
    slow.daemon = True
    if progress and todo:
        bar.say(bar.line(f"{len(todo)} of {n_chunks} chunks to run"))
        slow.start()

    def finish(c: int, cols: dict[str, np.ndarray]) -> None:
        slow.cancel()
        write_chunk(out, c, cols, chash)
        done.append(c)
        if on_chunk:
            on_chunk(c)
        bar.update(len(cols["run"]), label=f"chunk {c} written ({n_chunks - len(todo) + len(done)}/{n_chunks} chunks)")

    try:
        if dask is None:
            for c in todo:
                finish(c, run_chunk(cfg.data, c, chunk_size, threads))
        else:
            _run_on_dask(dask, cfg, todo, chunk_size, threads, finish)
    finally:
        slow.cancel()
    return SweepReport(out, n, n_chunks, done, n_chunks - len(todo), time.perf_counter() - t0)


def _run_on_dask(dask, cfg, todo, chunk_size, threads, finish) -> None:
    try:
        from dask.distributed import Client, as_completed
    except ImportError:  # pragma: no cover - optional dependency
        raise SweepError("--dask: needs dask[distributed] (pip install 'mipctl[sweep]')") from None
    own = False
    if isinstance(dask, str):
        try:
            client = Client(dask, timeout=10)
        except (OSError, TimeoutError) as exc:
            raise SweepError(f"--dask {dask}: cannot connect ({exc})") from None
        own = True
    else:
        client = dask
    try:
        # scatter the config as one object (scattering the dict itself makes one future per
        # top-level key, named after it), under a random key: a content-hashed key is shared
        # by every client that scatters the same sweep, and one client's release of it can
        # drop the data another client's chunks wait for ("lost dependencies")
        [data] = client.scatter([cfg.data], broadcast=True, hash=False)
        futures = {client.submit(run_chunk, data, c, chunk_size, threads if threads else 1, pure=False): c
                   for c in todo}
        for fut in as_completed(futures):
            finish(futures[fut], fut.result())
    finally:
        if own:
            client.close()


