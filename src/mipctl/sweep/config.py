"""A sweep's config: the TOML file read, every key and value checked, normalised into a
:class:`SweepConfig` (schema in ``docs/sweeps.md``) — and every set-up of it built once through
the engine's checks (:func:`mipctl.sweep.rows.check_runs`), all before anything is written."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any

from ..errors import SweepError
from ..fileio import read_toml
from ..limits import whole_steps
from ..models import STATE_NAMES
from .rows import GAIN_NAMES, GOAL_NAMES, PARAM_NAMES, axis_len, check_runs, n_runs, varying
from .store import FORMAT, config_hash

__all__ = ["SweepConfig", "load_config", "parse_config", "CONTROLLERS"]

#: the controllers a sweep can run (``mipctl.get_controller`` names)
CONTROLLERS = ("paper", "posture", "lqr", "pathak", "nmpc")
_RUN_KEYS = {"model": str, "controller": str, "stage": str, "duration": float, "dt": float,
             "control_period": float, "torque_limit": float, "tolerances": list,
             "stop_at_convergence": bool, "convergence_tol": float, "pfl_model": str,
             "controller_knows_params": bool, "noise_std": "noise", "delay": float,
             "friction": "friction", "noise_seed": int, "realism": str, "estimator": str}
_RUN_DEFAULTS = {"model": "full", "controller": "paper", "stage": "integrated", "duration": 20.0, "dt": 1e-3,
                 "control_period": None, "torque_limit": None, "tolerances": [0.05, 0.01],
                 "stop_at_convergence": False, "convergence_tol": 1e-3, "pfl_model": "paper",
                 "controller_knows_params": False, "noise_std": None, "delay": None, "friction": None,
                 "noise_seed": 0}
_SECTIONS = ("run", "sample", "initial", "gains", "params", "goal")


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


def load_config(path: str | os.PathLike) -> SweepConfig:
    """Read and check a sweep TOML file."""
    return parse_config(read_toml(path, "config", SweepError), source=str(path))


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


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
        if not spec or not all(_number(v) for v in spec):
            raise SweepError(f"{where}: a list must hold finite numbers")
        return {"values": [float(v) for v in spec]}
    if isinstance(spec, dict):
        unknown = sorted(set(spec) - {"min", "max", "num"})
        if unknown:
            raise SweepError(f"{where}: unknown key {unknown[0]!r} (expected min, max, num)")
        if "min" not in spec or "max" not in spec:
            raise SweepError(f"{where}: a range needs min and max")
        lo, hi = spec["min"], spec["max"]
        if not (_number(lo) and _number(hi)):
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


def _run_value(k: str, v):
    """One ``[run]`` value checked against its type in :data:`_RUN_KEYS`, normalised."""
    typ = _RUN_KEYS[k]
    if typ == "noise":
        vals = v if isinstance(v, list) else [v]
        if not (len(vals) in (1, 7) and all(_number(t) and t >= 0 for t in vals)):
            raise SweepError(f"[run] {k} = {v!r}: must be a number or a list of 7 numbers >= 0")
        return [float(t) for t in vals] if len(vals) == 7 else float(vals[0])
    if typ == "friction":
        if not (isinstance(v, list) and len(v) in (2, 3) and all(_number(t) and t >= 0 for t in v)):
            raise SweepError(f"[run] {k} = {v!r}: must be [viscous, coulomb] or [viscous, coulomb, smoothing], "
                             "numbers >= 0")
        return [float(t) for t in v]
    if typ is int and (isinstance(v, bool) or not isinstance(v, int) or v < 0):
        raise SweepError(f"[run] {k} = {v!r}: must be an integer >= 0")
    if typ is float:
        if not (_number(v) and v > 0):
            raise SweepError(f"[run] {k} = {v!r}: must be a number > 0")
        return float(v)
    if typ is bool and not isinstance(v, bool):
        raise SweepError(f"[run] {k} = {v!r}: must be true or false")
    if typ is str and not isinstance(v, str):
        raise SweepError(f"[run] {k} = {v!r}: must be a string")
    if typ is list:
        if not (isinstance(v, list) and v and all(isinstance(t, (int, float)) and not isinstance(t, bool)
                                                  and t > 0 for t in v)):
            raise SweepError(f"[run] {k} = {v!r}: must be a list of numbers > 0")
        return [float(t) for t in v]
    return v


def _parse_run(given: dict[str, Any]) -> dict[str, Any]:
    """The ``[run]`` section: known keys, typed values, the rules between them."""
    for k in given:
        if k not in _RUN_KEYS:
            raise SweepError(f"[run] {k}: unknown key (expected one of {', '.join(_RUN_KEYS)})")
    run = {**_RUN_DEFAULTS, **{k: _run_value(k, v) for k, v in given.items()}}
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
            if k in given:
                raise SweepError(f"[run] {k}: not with realism = 'robot' ({why})")
    if "estimator" in run:
        if run.get("realism") != "robot":
            raise SweepError("[run] estimator: only with realism = 'robot'")
        if run["estimator"] not in ("ekf", "cf"):
            raise SweepError(f"[run] estimator = {run['estimator']!r}: must be 'ekf' or 'cf'")
    robot = "realism" in run
    if not robot and (run["noise_std"] is not None or run["delay"] is not None) and run["control_period"] is None:
        raise SweepError("[run] noise_std / delay: need control_period (the sensors are read once per period)")
    if run["delay"] is not None and not robot:   # the package's rule of whole steps, the period as the step
        whole_steps("[run] delay", run["delay"], run["control_period"], 0, SweepError,
                    of=f"control_period = {run['control_period']!r}")
    return run


def _parse_sample(sample: dict[str, Any]) -> dict[str, Any]:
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
    return smp


def _parse_axes(raw: dict[str, Any], data: dict[str, Any]) -> None:
    """The quantity sections into ``data``, with the checks that need the values."""
    kind = data["sample"]["kind"]
    for section, names in (("initial", STATE_NAMES), ("gains", GAIN_NAMES), ("params", PARAM_NAMES),
                           ("goal", GOAL_NAMES)):
        sec = raw.get(section, {})
        for k in sec:
            if k not in names:
                raise SweepError(f"[{section}] {k}: unknown name (expected one of {', '.join(names)})")
        data[section] = {k: _axis(section, k, sec[k], kind) for k in names if k in sec}
    al = data["initial"].get("alpha")
    if al is not None:
        vals = al.get("values", [al.get("value", 0.0), al.get("min", 0.0), al.get("max", 0.0)])
        if max(abs(v) for v in vals) >= math.pi / 2:
            raise SweepError("[initial] alpha: |alpha| must be < pi/2")
    for k, ax in data["params"].items():
        for v in ax.get("values", [ax.get("value"), ax.get("min"), ax.get("max")]):
            if v is not None and not v > 0:
                raise SweepError(f"[params] {k}: values must be > 0")
    for k, ax in data["gains"].items():
        for v in ax.get("values", [ax.get("value"), ax.get("min"), ax.get("max")]):
            if v is not None and (v < 0 or (k in ("k1", "k2", "k3", "k4") and v <= 0)):
                raise SweepError(f"[gains] {k}: k1..k4 must be > 0, k5 and k6 >= 0")


def parse_config(raw: dict[str, Any], source: str = "<config>") -> SweepConfig:
    """Check a config mapping (as read from TOML) and normalise it; then build every set-up
    of it through the engine's checks (:func:`~mipctl.sweep.rows.check_runs`).  Raises a
    :class:`SweepError` of one line naming the key."""
    if not isinstance(raw, dict):
        raise SweepError(f"{source}: must be a table of sections ({', '.join(_SECTIONS)})")
    unknown = sorted(map(str, set(raw) - set(_SECTIONS)))
    if unknown:
        raise SweepError(f"{source}: unknown section [{unknown[0]}] (expected {', '.join(_SECTIONS)})")
    for sec in _SECTIONS:
        if sec in raw and not isinstance(raw[sec], dict):
            raise SweepError(f"[{sec}]: must be a table, not {type(raw[sec]).__name__}")
    run = _parse_run(dict(raw.get("run", {})))
    data: dict[str, Any] = {"format": FORMAT, "run": run, "sample": _parse_sample(dict(raw.get("sample", {})))}
    _parse_axes(raw, data)
    _check_applies(raw, run, data)
    cfg = SweepConfig(data, source)
    kind = data["sample"]["kind"]
    if not varying(cfg) and not (kind == "random" and (run["noise_std"] is not None or "realism" in run)):
        raise SweepError(f"{source}: nothing to sweep: no quantity varies (give a list or a range in [initial], "
                         "[gains], [params] or [goal])")
    n = n_runs(cfg)
    if n > 10**8 and kind == "random":
        raise SweepError(f"[sample] n = {n}: more than 1e8 runs")
    if n > 10**8:
        sec, k, ax = max(varying(cfg), key=lambda v: axis_len(v[2]))
        raise SweepError(f"{source}: {n} runs is more than 1e8 ([{sec}] {k} alone has {axis_len(ax)} values); "
                         "use a random sample")
    check_runs(cfg)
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
