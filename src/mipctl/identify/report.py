"""An identification written out: ``params.toml`` (read by every ``--params`` option,
:meth:`mipctl.Params.from_toml`), ``motor.toml`` (the motors, the wheels' friction and the
bridges' deadband compensation, read by :func:`read_motor_toml` and :func:`read_compensation`:
``mipctl export c --motor``), ``identification.json``, ``report.md`` and
its figures (measured against predicted for each log, the residuals), all through
:func:`mipctl.fileio.write_group`: every file or none.  With a balance refinement the files hold
the refined parameters, and the report and the JSON the bench fit it started from as well."""

from __future__ import annotations

import json
import warnings
from dataclasses import fields
from pathlib import Path

import numpy as np

from ..actuators import DCMotor
from ..errors import IdentifyError, MipctlError, MipctlWarning
from ..fileio import figure_writer, read_toml, write_group
from ..realism import Imperfections, WheelFriction
from .log import UNITS
from .result import Identification

__all__ = ["write_identification", "params_toml", "motor_toml", "read_motor_toml", "read_compensation",
           "report_markdown", "FILES"]

#: the files of an identification's directory (figures apart: ``fit_<n>.png``, one per log)
FILES = ("params.toml", "motor.toml", "identification.json", "report.md")

_UNITS = {"c_z": "m", "I_y": "kg m²", "I_z": "kg m²", "M_b": "kg", "I_wa": "kg m²", "viscous": "N m s/rad",
          "coulomb": "N m", "torque_constant": "N m/A", "emf_constant": "V s/rad", "resistance": "Ω",
          "deadband": "duty"}


def _unit(name: str) -> str:
    return _UNITS.get(name, _UNITS.get(name.rsplit("_", 1)[0], ""))


def _toml_table(name: str, values: dict) -> str:
    lines = [f"[{name}]"]
    lines += [f"{k} = {float(v)!r}" for k, v in values.items()]
    return "\n".join(lines) + "\n"


def _params(idf: Identification):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MipctlWarning)
        return idf.to_params()


def params_toml(idf: Identification, sources) -> str:
    """The identified :class:`~mipctl.Params` as TOML (every field; ``[params]``)."""
    p = _params(idf)
    at_default = [f.name for f in fields(p) if f.name not in ("M_b", "c_z", "I_y", "I_z", "I_wa")
                  and f.name not in idf.known]
    at_default += [n for n in ("M_b", "c_z", "I_y", "I_z") if n in idf.defaults()]
    if "I_wa_r" in idf.defaults() or "I_wa_l" in idf.defaults():
        at_default.append("I_wa")
    head = (f"# identified by mipctl identify from {', '.join(map(str, sources))}\n"
            f"# not determined by these logs, at Table 2's values: {', '.join(at_default) or 'none'}\n"
            "# I_wa: the wheel's own axle inertia (the motors' reflected rotor inertia N² J apart)\n")
    return head + _toml_table("params", p.to_dict())


def _stem(name: str) -> str:
    return name[:-2] if name[-2:] in ("_r", "_l") else name


def _estimated(idf: Identification, name: str) -> bool:
    """``name`` (a per-wheel name, or a stem for both wheels) has an estimate."""
    return name in idf.estimates or f"{name}_r" in idf.estimates


def motor_toml(idf: Identification) -> str:
    """The motors (``[motor]`` the mean of the wheels, ``[motor_r]``, ``[motor_l]``: DCMotor
    fields), the friction (``[friction]``, ``[friction_r]``, ``[friction_l]``: WheelFriction) and
    the firmware's deadband compensation (``[compensation]`` ``deadband_comp``:
    :meth:`Identification.to_compensation`)."""
    undetermined = sorted(n for n in idf.defaults() if not _estimated(idf, n) and _stem(n) in
                          ("torque_constant", "emf_constant", "resistance", "viscous", "coulomb"))
    out = [f"# not determined by these logs, at their defaults: {', '.join(undetermined) or 'none'}\n"]
    for suffix, side in (("", None), ("_r", "r"), ("_l", "l")):
        out.append(_toml_table(f"motor{suffix}", idf.to_motor(side).to_dict()))
    for suffix, side in (("", None), ("_r", "r"), ("_l", "l")):
        f = idf.to_friction(side)
        out.append(_toml_table(f"friction{suffix}", dict(zip(("viscous", "coulomb", "smoothing"), f.as_tuple()))))
    est = {s: idf.estimates.get(f"deadband_{s}") for s in ("r", "l")}
    note = ("the wheels' mean deadband" if idf.to_compensation().deadband_comp > 0.0 else
            "none: " + ("the deadband is within 3σ of 0" if None not in est.values() else "no deadband estimated"))
    est_text = ", ".join(f"{s} {v:.4g}" for s, v in est.items() if v is not None) or "none"
    out.append(f"# the firmware's duty deadband compensation ({note}; estimates: {est_text})\n"
               + _toml_table("compensation", {"deadband_comp": idf.to_compensation().deadband_comp}))
    return "\n".join(out)


def read_motor_toml(path) -> tuple[DCMotor, WheelFriction]:
    """The motor (``[motor]``: :class:`~mipctl.DCMotor` fields) and the friction (``[friction]``:
    :class:`~mipctl.WheelFriction` fields) of a ``motor.toml`` (:func:`motor_toml`; the mean of the
    wheels: the firmware drives both with one motor model); one :class:`IdentifyError` line naming
    the file, the table and the rule."""
    data = read_toml(path, "motor file", IdentifyError)
    out = []
    for table, cls, names in (("motor", DCMotor, DCMotor().to_dict()),
                              ("friction", WheelFriction, ("viscous", "coulomb", "smoothing"))):
        values = data.get(table)
        if not isinstance(values, dict):
            raise IdentifyError(f"motor file {str(path)!r}: no [{table}] table (mipctl identify's motor.toml has "
                                "[motor] and [friction])")
        extra = sorted(set(values) - set(names))
        if extra:
            raise IdentifyError(f"motor file {str(path)!r}: [{table}] {extra[0]!r} is not a field (one of "
                                f"{', '.join(names)})")
        try:
            out.append(cls(**values))
        except (MipctlError, TypeError) as exc:
            raise IdentifyError(f"motor file {str(path)!r}: [{table}]: {exc}") from None
    return out[0], out[1]


def read_compensation(path) -> Imperfections:
    """The firmware's compensations of a ``motor.toml`` (:func:`motor_toml`): its optional
    ``[compensation]`` table (``deadband_comp``) as the firmware side of an
    :class:`~mipctl.realism.Imperfections` (none without the table); one :class:`IdentifyError`
    line naming the file and the rule."""
    values = read_toml(path, "motor file", IdentifyError).get("compensation", {})
    if not isinstance(values, dict) or set(values) - {"deadband_comp"}:
        extra = sorted(set(values) - {"deadband_comp"}) if isinstance(values, dict) else [values]
        raise IdentifyError(f"motor file {str(path)!r}: [compensation] {extra[0]!r} is not a field (deadband_comp)")
    try:
        return Imperfections(**values)
    except (MipctlError, TypeError) as exc:
        raise IdentifyError(f"motor file {str(path)!r}: [compensation]: {exc}") from None


def _as_dict(idf: Identification) -> dict:
    return {"estimates": idf.estimates, "stderr": idf.stderr, "names": list(idf.names),
            "correlation": np.asarray(idf.correlation).tolist(), "undetermined": idf.undetermined,
            "known": idf.known, "combinations": {k: list(v) for k, v in idf.combinations.items()},
            "residual_rms": idf.residual_rms, "whiteness": {k: list(v) for k, v in idf.whiteness.items()},
            "nuisance": idf.nuisance, "variance": idf.variance, "seconds": idf.seconds}


def _as_json(idf: Identification, bench: Identification | None) -> str:
    data = _as_dict(idf)
    if bench is not None:   # the refinement's start
        data["bench"] = _as_dict(bench)
    return json.dumps(data, indent=1, allow_nan=False) + "\n"


def report_markdown(idf: Identification, figures: list[str], title: str = "# Identification") -> str:
    """The report: the estimates with their 3σ intervals, what the logs do not determine and why,
    the known values, the combinations, the residuals and their whiteness, the figures (``title``:
    its heading; the sections one level below it)."""
    h = title.split(" ", 1)[0] + "#"
    out = [title, "", f"Fit in {idf.seconds:.1f} s; residual variance s² = {idf.variance:.3g} "
           "(1 when the residuals are the sensors' noise).", "",
           "| parameter | estimate | std. error | 3σ interval | unit |", "|---|---|---|---|---|"]
    for name in idf.estimates:
        v, e = idf.estimates[name], idf.stderr[name]
        out.append(f"| {name} | {v:.6g} | {e:.2g} | [{v - 3 * e:.6g}, {v + 3 * e:.6g}] | {_unit(name)} |")
    if idf.undetermined:
        out += ["", f"{h} Not determined by these logs", ""]
        out += [f"- `{k}` ({'estimated, poorly' if _estimated(idf, k) else 'kept at its default or known value'}): "
                f"{why}" for k, why in idf.undetermined.items()]
    if idf.known:
        out += ["", f"{h} Known", "", ", ".join(f"`{k}` = {v:g}" for k, v in idf.known.items())]
    if idf.combinations:
        out += ["", f"{h} Combinations the logs determine", "", "| combination | value | std. error |", "|---|---|---|"]
        out += [f"| {k} | {v:.6g} | {e:.2g} |" for k, (v, e) in idf.combinations.items()]
    out += ["", f"{h} Residuals", "",
            "RMS per column (its unit) and the Ljung–Box statistic Q over 20 lags with its χ²(20) p-value "
            "(p < 0.01: the residuals are not white — model error, or the encoders' quantisation of a slow wheel).",
            "", "| log:column | RMS | unit | Q | p |", "|---|---|---|---|---|"]
    for key, rms in idf.residual_rms.items():
        q, p = idf.whiteness[key]
        out.append(f"| {key} | {rms:.3g} | {UNITS.get(key.rsplit(':', 1)[1], '')} | {q:.1f} | {p:.2g} |")
    out += ["", f"{h} Measured and predicted", ""]
    out += [f"![{name}]({name})" for name in figures]
    return "\n".join(out) + "\n"


def _figure(trace):
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    src, kind, t, channels = trace
    fig = Figure(figsize=(10, 2.0 * len(channels) + 0.6))
    axes = fig.subplots(len(channels), 2, squeeze=False, sharex=True)
    for row, (c, (meas, model)) in enumerate(channels.items()):
        axes[row, 0].plot(t, meas, lw=0.8, label="measured")
        axes[row, 0].plot(t, model, lw=0.8, ls="--", label="predicted")
        axes[row, 0].set_ylabel(f"{c} [{UNITS.get(c, '')}]")
        axes[row, 1].plot(t, meas - model, lw=0.6, color="C3")
        axes[row, 1].set_ylabel(f"residual [{UNITS.get(c, '')}]")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[0, 0].set_title(f"{Path(src).name} ({kind})")
    axes[-1, 0].set_xlabel("t [s]")
    axes[-1, 1].set_xlabel("t [s]")
    fig.tight_layout()
    return fig


def write_identification(idf: Identification, out_dir, sources=None, figures: bool = True,
                         bench: Identification | None = None) -> list[Path]:
    """Write the identification into ``out_dir`` (an existing directory): :data:`FILES` and, with
    ``figures``, ``fit_<n>.png`` per log; every file or none (:func:`mipctl.fileio.write_group`).
    ``bench``: the bench fit a balance refinement ``idf`` started from (the files hold ``idf``;
    the report and the JSON both, the figures of both's logs).  Returns the paths written."""
    out = Path(out_dir)
    parts = [(idf, "# Identification" if bench is None else "# Identification: the balance refinement")]
    if bench is not None:
        parts.append((bench, "## The bench fit (the refinement's start)"))
    traces = [tr for part, _ in parts for tr in part.traces]
    sources = [tr[0] for tr in traces] if sources is None else list(sources)
    names = [f"fit_{i}.png" for i in range(len(traces))] if figures else []
    report, k = [], 0
    for part, title in parts:
        mine = names[k:k + len(part.traces)]
        k += len(part.traces)
        report.append(report_markdown(part, mine, title))
    written = []
    with write_group() as g:
        for name, trace in zip(names, traces):
            fig = _figure(trace)
            g.write(out / name, figure_writer(out / name, fig, dpi=90))
            written.append(out / name)
        for name, text in zip(FILES, (params_toml(idf, sources), motor_toml(idf), _as_json(idf, bench),
                                      "\n".join(report))):
            g.write(out / name, text)
            written.append(out / name)
    return written
