"""Hypothesis over the numeric options of every command: simulate, plan, animate, export, the
values of a sweep's config and its options, compare's and reproduce's.  Whatever the number —
0, −0, negatives, subnormals (1e-320, 5e-324), 1e308, ±inf, nan, huge integers, ordinary
values — the command ends with exit code 0, 1 or 2; for 2 exactly one line on stderr (after any
compile notice); no traceback, no RuntimeWarning, and no partial file in its output directory.

Bounded: derandomized, a few examples per command, no deadline.  Most examples are refused at
once.  An accepted one whose work would be long reaches a stand-in of the command's heavy call,
which checks that it receives the validated inputs (the engine's own rules hold for them) and
then stops the command (:class:`Accepted`), or runs the real call when that is short; each
command also has one real short run (:func:`test_a_real_short_run_of_every_command`).
"""

import functools
import importlib
import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

hyp = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import mipctl  # noqa: E402
from mipctl.cli import main  # noqa: E402
from mipctl.commands.common import MAX_INTEGER, STATE_BOUND  # noqa: E402
from mipctl.limits import MEMORY_FRACTION, available_memory, run_length  # noqa: E402

#: the modules whose heavy calls the stand-ins replace (``mipctl.simulate`` etc. are also functions)
SIM, ANIM, CMP, PLAN_SOLVE, REP, ROA, SWP = (importlib.import_module(f"mipctl.{m}") for m in (
    "simulate", "animate", "compare", "plan.solve", "reproduce", "roa", "sweep"))
REAL = {"simulate": SIM.simulate, "animate": ANIM.animate, "run_sweep": SWP.run_sweep, "reproduce": REP.reproduce}

SETTINGS = dict(derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

HUGE = "1" + "0" * 30
#: the hard values, as typed on a command line
HARD = ("0", "-0", "-1", "-2.5", "1e-320", "5e-324", "1e308", "-1e308", "inf", "-inf", "nan", HUGE, "2147483647",
        "1e9")
COMPILE_NOTICE = re.compile(r"^mipctl: compil(ing|ed) ")
#: a stand-in runs the real heavy call when the work is at most this many steps
SHORT = 5000


class Accepted(BaseException):
    """Raised by a stand-in: the command accepted its input and would now do its long work
    (a BaseException, so that the CLI's handlers let it through)."""


def number(lo: float, hi: float):
    """A hard value or an ordinary number in [lo, hi], as text."""
    return st.one_of(st.sampled_from(HARD), st.floats(lo, hi, allow_nan=False).map(lambda v: f"{v:.6g}"))


def whole(lo: int, hi: int):
    return st.one_of(st.sampled_from(HARD), st.integers(lo, hi).map(str))


def entries(n: int, value, fill: str = "0"):
    """``n`` comma-separated numbers, one of them drawn from ``value``."""
    return st.tuples(st.integers(0, n - 1), value).map(
        lambda iv: ",".join(iv[1] if i == iv[0] else fill for i in range(n)))


def check_cli(capsys, argv, out_dir: Path, outputs=()):
    """Run ``mipctl argv`` and hold the properties; returns (exit code or "accepted", stdout)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        try:
            rc = main([str(a) for a in argv])
        except Accepted:
            rc = "accepted"
    out, err = capsys.readouterr()
    lines = [ln for ln in err.splitlines() if not COMPILE_NOTICE.match(ln)]
    assert "Traceback" not in err, (argv, err)
    assert rc in (0, 1, 2, "accepted"), (argv, rc, err)
    files = sorted(p.relative_to(out_dir).as_posix() for p in out_dir.rglob("*") if p.is_file())
    if rc == 2:
        assert len(lines) == 1 and lines[0].startswith("mipctl: error: "), (argv, err)
        assert files == [], (argv, files)                     # refused: nothing written
    else:
        assert not any("warning" in ln.lower() for ln in lines), (argv, err)
        unexpected = [f for f in files if not any(re.fullmatch(o, f) for o in outputs)]
        assert unexpected == [], (argv, unexpected)           # no partial or temporary file
    return rc, out


def holds(check, *args):
    """``check(*args)`` of the engine's rules, for a stand-in: an input the command let through
    but the rule refuses fails the test (it is not answered as bad input)."""
    try:
        return check(*args)
    except mipctl.MipctlError as exc:
        raise AssertionError(f"the command let through what {check.__name__} refuses: {exc}") from None


def _fresh(factory) -> Path:
    return factory.mktemp("out")


def _bounded(values, bound=STATE_BOUND) -> bool:
    v = np.asarray(values, dtype=float)
    return bool(np.all(np.isfinite(v)) and np.all(np.abs(v) <= bound))


# ------------------------------------------------------------------------------------ simulate
SIMULATE = {
    "--duration": number(0.001, 0.05),
    "--dt": st.one_of(st.sampled_from(HARD), st.sampled_from(["0.001", "0.0005", "0.002", "0.01", "0.003"])),
    "--record-every": whole(1, 40),
    "--control-period": st.one_of(st.sampled_from(HARD), st.sampled_from(["0.001", "0.002", "0.005", "0.0015"])),
    "--torque-limit": number(0.01, 10.0),
    "--delay": st.one_of(st.sampled_from(HARD), st.sampled_from(["0", "0.001", "0.004", "1e5"])),
    "--noise": st.one_of(number(0.0, 0.01), entries(7, number(0.0, 0.01), "0.001")),
    "--friction": entries(2, number(0.0, 0.1), "0.01"),
    "--mismatch": number(0.0, 0.5),
    "--seed": whole(0, 10**6),
    "--k5": number(0.0, 1.0),
    "--gain": number(0.0, 1.0).map(lambda v: f"k6={v}"),
    "--x0": entries(7, number(-2.0, 2.0)),
    "--goal": entries(3, number(-5.0, 5.0)),
}


def _simulate_stand_in(real):
    @functools.wraps(real)
    def stand_in(x0, *, duration, dt, record_every, realism, **kw):
        assert _bounded(x0) and abs(x0[3]) < math.pi / 2
        n_steps = holds(run_length, duration, dt)[2]          # the engine's rules hold
        assert 1 <= record_every <= MAX_INTEGER
        n_delay = holds(realism.delay.steps, dt) if realism is not None and realism.delay is not None else 0
        if realism is not None and realism.sampling is not None:
            holds(realism.sampling.steps, dt)
        if n_steps > SHORT or n_delay > SHORT:
            raise Accepted
        return real(x0, duration=duration, dt=dt, record_every=record_every, realism=realism, **kw)
    return stand_in


@settings(max_examples=45, **SETTINGS)
@given(data=st.data())
def test_simulate_numeric_options(capsys, tmp_path_factory, monkeypatch, data):
    monkeypatch.setattr(SIM, "simulate", _simulate_stand_in(REAL["simulate"]))
    option = data.draw(st.sampled_from(sorted(SIMULATE)), label="option")
    value = data.draw(SIMULATE[option], label="value")
    out = _fresh(tmp_path_factory)
    argv = ["simulate", "--out", out / "run.npz"]
    if option != "--duration":
        argv += ["--duration", "0.02"]
    rc, text = check_cli(capsys, [*argv, option, value], out, outputs=("run.npz",))
    if rc in (0, 1):
        assert text.startswith(f"status={mipctl.Result.load(out / 'run.npz').status} goal=")


# ------------------------------------------------------------------------------------ plan
PLAN = {
    "--torque-limit": number(0.5, 3.0), "--alpha-limit": number(0.1, 1.5), "--v-max": number(0.5, 3.0),
    "--omega-max": number(1.0, 5.0), "--battery-voltage": number(5.0, 30.0), "--intervals": whole(4, 40),
    "--substeps": whole(1, 8), "--starts": whole(1, 5), "--x0": entries(7, number(-1.0, 1.0)),
    "--goal": entries(3, number(-2.0, 2.0)),
}


class _StandInNLP:
    """In place of the planner's NLP (:func:`mipctl.plan.transcription.transcription`): checks
    the grid passed the size check and the solve gets finite, bounded numbers; returns the
    warm start as an unsuccessful plan (no IPOPT)."""

    def __init__(self, params, N, substeps, motor=False):
        assert isinstance(N, int) and isinstance(substeps, int) and N >= 4 and substeps >= 1
        have = available_memory()
        assert have is None or PLAN_SOLVE.BYTES_PER_STEP * N * substeps <= MEMORY_FRACTION * have

    def solve(self, x0, xf, bounds, T0, X0, U0, **kw):
        from mipctl.plan.transcription import SolveOutput

        for name in ("torque_limit", "v_max", "omega_max"):
            assert 1e-6 <= getattr(bounds, name) <= 1e6, name
        assert 0 < bounds.alpha_limit < math.pi / 2
        assert _bounded(x0) and _bounded(xf) and math.isfinite(T0) and np.all(np.isfinite(X0))
        return SolveOutput(float(T0), np.asarray(X0, float), np.asarray(U0, float), "stand-in", False, 0, 0.0,
                           math.nan)


@settings(max_examples=30, **SETTINGS)
@given(data=st.data())
def test_plan_numeric_options(capsys, tmp_path_factory, monkeypatch, data):
    monkeypatch.setattr(PLAN_SOLVE, "transcription", _StandInNLP)
    option = data.draw(st.sampled_from(sorted(PLAN)), label="option")
    value = data.draw(PLAN[option], label="value")
    out = _fresh(tmp_path_factory)
    argv = ["plan", "--x0", "0,0.3,0,0,0,0,0", "--intervals", "8", "--out", out / "plan.npz"]
    if option == "--battery-voltage":
        argv.append("--motor")
    rc, text = check_cli(capsys, [*argv, option, value], out, outputs=("plan.npz",))
    assert rc in (1, 2), rc                                   # the stand-in's plans are unsuccessful
    if rc == 1:
        assert text.startswith("status=stand-in ")


# ------------------------------------------------------------------------------------ animate
ANIMATE = {"--speed": number(0.5, 20.0), "--fps": number(0.5, 30.0), "--max-frames": whole(1, 5000),
           "--goal": entries(3, number(-5.0, 5.0))}


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("run") / "r.npz"
    assert main(["simulate", "--duration", "0.5", "--out", str(path)]) == 0
    return path


def _animate_stand_in(real):
    @functools.wraps(real)
    def stand_in(result, out, speed, fps, *, goal, max_frames, **kw):
        n = holds(ANIM.frame_count, float(result.t[0]), float(result.t[-1]), speed, fps)
        holds(ANIM.check_fps, fps, Path(out).suffix)
        assert 1 <= n <= max_frames
        assert goal is None or _bounded(goal)
        if n > 3:
            raise Accepted
        return real(result, out, speed, fps, goal=goal, max_frames=max_frames, **kw)
    return stand_in


@settings(max_examples=25, **SETTINGS)
@given(data=st.data())
def test_animate_numeric_options(capsys, tmp_path_factory, monkeypatch, saved_run, data):
    monkeypatch.setattr(ANIM, "animate", _animate_stand_in(REAL["animate"]))
    option = data.draw(st.sampled_from(sorted(ANIMATE)), label="option")
    value = data.draw(ANIMATE[option], label="value")
    out = _fresh(tmp_path_factory)
    check_cli(capsys, ["animate", saved_run, "--out", out / "a.gif", "--no-progress", option, value], out,
              outputs=("a.gif",))


# ------------------------------------------------------------------------------------ export
EXPORT = {"--goal": entries(3, number(-5.0, 5.0)), "--gain": number(0.1, 2.0).map(lambda v: f"v_max={v}"),
          "--k5": number(0.0, 1.0)}
EXPORT_FILES = (r"fw/manifest\.json", r"fw/mip_pipeline\.[ch]")


@settings(max_examples=10, **SETTINGS)
@given(option=st.sampled_from(sorted(EXPORT)), precision=st.sampled_from(["float", "double"]), data=st.data())
def test_export_numeric_options(capsys, tmp_path_factory, option, precision, data):
    value = data.draw(EXPORT[option], label="value")
    out = _fresh(tmp_path_factory)
    argv = ["export", "c", "--out", out / "fw", "--precision", precision, option, value]
    argv += ["--controller", "paper"] if option == "--k5" else []
    rc, _ = check_cli(capsys, argv, out, outputs=EXPORT_FILES)
    assert rc in (0, 2)
    if rc == 0:   # every baked-in constant finite, and a float neither overflowing nor flushed to 0
        c = (out / "fw" / "mip_pipeline.c").read_text()
        values = [float(v.rstrip("f")) for arr in re.findall(r"static const \w+ \w+\[\d+\] = \{(.*?)\};", c)
                  for v in arr.split(", ")]
        f32 = np.finfo(np.float32)
        assert values and all(math.isfinite(v) for v in values), argv
        assert precision == "double" or all(v == 0 or f32.tiny <= abs(v) <= f32.max for v in values), argv


# ------------------------------------------------------------------------------------ sweep
SWEEP_BASE = {"run": {"duration": "0.02", "dt": "0.001", "control_period": "0.005"},
              "sample": {"kind": '"grid"', "chunk_size": "2"}, "initial": {"x": "[0.0, 0.5]"}}
#: what mipctl/sweep.py (not changed on this branch) still gets wrong: a strict xfail each,
#: in :func:`test_sweep_known_failures`; the strategies below leave these values out
#: sweep config values a careful tester found wrong once (exit 70, RuntimeWarnings, or refused only
#: after the output directory was prepared): each now refused with one line before any file
SWEEP_HARD_CASES = {
    ("run", "delay", "1e308"): "delay / control_period overflowed in parse_config (OverflowError)",
    ("run", "tolerances", "[inf, 0.1]"): "inf passed parse_config and was refused after _manifest.json and .lock",
    ("goal", "x", "1e308"): "a goal 1e308 away overflowed in the batch's final distance (RuntimeWarning)",
    ("initial", "y", "[1e308, 0.1]"): "a start 1e308 away overflowed in the batch's final distance (RuntimeWarning)",
}


def _hard_but(*left_out: str):
    return st.sampled_from([h for h in HARD if h not in left_out])


def _sweep_number(lo, hi, *left_out):
    return st.one_of(_hard_but(*left_out), st.floats(lo, hi, allow_nan=False).map(lambda v: f"{v:.6g}"))


#: (section, key) -> values, as TOML
SWEEP = {
    ("run", "duration"): number(0.005, 0.05), ("run", "dt"): st.sampled_from(HARD + ("0.001", "0.0025")),
    ("run", "control_period"): st.sampled_from(HARD + ("0.001", "0.002")), ("run", "torque_limit"): number(0.1, 5),
    ("run", "delay"): st.one_of(_hard_but(), st.sampled_from(["0.005", "0.01"])),
    ("run", "noise_std"): number(0.0, 0.01), ("run", "convergence_tol"): number(1e-4, 0.1),
    ("run", "noise_seed"): whole(0, 100),
    ("run", "friction"): entries(2, number(0.0, 0.1), "0.01").map(lambda s: f"[{s}]"),
    ("run", "tolerances"): entries(2, _sweep_number(0.01, 0.5), "0.1").map(lambda s: f"[{s}]"),
    ("sample", "chunk_size"): whole(1, 10), ("initial", "alpha"): number(-0.3, 0.3),
    ("initial", "y"): entries(2, _sweep_number(-1.0, 1.0)).map(lambda s: f"[{s}]"),
    ("initial", "theta"): whole(1, 4).map(lambda n: f"{{min = 0.0, max = 1.0, num = {n}}}"),
    ("gains", "k5"): number(0.0, 0.1), ("params", "M_b"): number(1.0, 5.0),
    ("goal", "x"): _sweep_number(-1.0, 1.0),
}
SWEEP_OPTIONS = {"--chunk-size": whole(1, 10), "--threads": whole(1, 2), "--tolerance": number(0.01, 1.0)}
SWEEP_FILES = (r"sw/chunk-\d+\.parquet", r"sw/_manifest\.json", r"sw/\.lock", r"roa\.png")


def _toml(data) -> str:
    return "\n".join(f"[{s}]\n" + "\n".join(f"{k} = {v}" for k, v in kv.items()) for s, kv in data.items()) + "\n"


def _sweep_stand_in(real):
    @functools.wraps(real)
    def stand_in(cfg, out, *, chunk_size=None, threads=None, **kw):
        run = cfg.run
        n_steps = holds(run_length, run["duration"], run["dt"])[2]    # the engine's rule holds
        n = SWP.n_runs(cfg)
        assert chunk_size is None or 1 <= chunk_size <= MAX_INTEGER
        assert threads is None or 1 <= threads <= MAX_INTEGER
        if n * n_steps > 4 * SHORT or n > 8 or (threads or 1) > 2:
            raise Accepted
        return real(cfg, out, chunk_size=chunk_size, threads=threads, **kw)
    return stand_in


def _roa_stand_in(cols, path, tolerance=None, **kw):
    assert tolerance is None or (math.isfinite(tolerance) and tolerance > 0)
    raise Accepted


@settings(max_examples=30, **SETTINGS)
@given(data=st.data())
def test_sweep_config_values_and_options(capsys, tmp_path_factory, monkeypatch, data):
    monkeypatch.setattr(SWP, "run_sweep", _sweep_stand_in(REAL["run_sweep"]))
    monkeypatch.setattr(ROA, "plot_roa", _roa_stand_in)
    raw = {s: dict(kv) for s, kv in SWEEP_BASE.items()}
    argv = []
    if data.draw(st.booleans(), label="option"):
        option = data.draw(st.sampled_from(sorted(SWEEP_OPTIONS)), label="which")
        argv = [option, data.draw(SWEEP_OPTIONS[option], label="value")]
    else:
        section, key = data.draw(st.sampled_from(sorted(SWEEP)), label="key")
        raw.setdefault(section, {})[key] = data.draw(SWEEP[(section, key)], label="value")
        if key == "delay" or key == "noise_std":
            raw["run"]["control_period"] = "0.005"
    out = _fresh(tmp_path_factory)
    cfg = out.parent / f"{out.name}.toml"
    cfg.write_text(_toml(raw))
    if "--tolerance" in argv:
        argv += ["--roa", out / "roa.png"]
    check_cli(capsys, ["sweep", cfg, "--out", out / "sw", "--no-progress", *argv], out, outputs=SWEEP_FILES)


@pytest.mark.parametrize("where", sorted(SWEEP_HARD_CASES), ids=lambda w: f"{w[0]}.{w[1]}={w[2]}")
def test_sweep_hard_cases(capsys, tmp_path_factory, monkeypatch, where):
    """The sweep config values found wrong once (SWEEP_HARD_CASES): exit 0, 1 or 2 with one
    line, no traceback, no RuntimeWarning, no partial file."""
    monkeypatch.setattr(SWP, "run_sweep", _sweep_stand_in(REAL["run_sweep"]))
    section, key, value = where
    raw = {s: dict(kv) for s, kv in SWEEP_BASE.items()}
    raw.setdefault(section, {})[key] = value
    out = _fresh(tmp_path_factory)
    cfg = out.parent / f"{out.name}.toml"
    cfg.write_text(_toml(raw))
    check_cli(capsys, ["sweep", cfg, "--out", out / "sw", "--no-progress"], out, outputs=SWEEP_FILES)


# ------------------------------------------------------------------------------------ compare, reproduce
def _compare_stand_in(out, *, quick, n_random, controllers, duration, figures, progress, jobs):
    assert math.isfinite(duration) and duration > 20
    holds(run_length, duration, 1e-3)                           # the batches' rule holds
    assert n_random is None or 1 <= n_random <= MAX_INTEGER
    assert 1 <= jobs <= MAX_INTEGER
    raise Accepted


@settings(max_examples=15, **SETTINGS)
@given(option=st.sampled_from(["--n-random", "--duration", "--jobs"]), data=st.data())
def test_compare_numeric_options(capsys, tmp_path_factory, monkeypatch, option, data):
    monkeypatch.setattr(CMP, "compare", _compare_stand_in)
    value = data.draw({"--n-random": whole(1, 100), "--duration": number(20.0, 30.0),
                       "--jobs": whole(1, 4)}[option], label="value")
    out = _fresh(tmp_path_factory)
    rc, _ = check_cli(capsys, ["compare", "--out", out / "cmp", "--no-progress", option, value], out)
    assert rc in ("accepted", 2)


def _reproduce_stand_in(out, *, quick, jobs, **kw):
    assert 1 <= jobs <= MAX_INTEGER
    raise Accepted


@settings(max_examples=20, **SETTINGS)
@given(value=st.sampled_from(HARD + ("1", "2", "3")))
def test_reproduce_numeric_options(capsys, tmp_path_factory, monkeypatch, value):
    monkeypatch.setattr(REP, "reproduce", _reproduce_stand_in)
    out = _fresh(tmp_path_factory)
    rc, _ = check_cli(capsys, ["reproduce", "--out", out / "rep", "--quick", "--jobs", value], out)
    assert rc in ("accepted", 2)


# ------------------------------------------------------------------------------------ one real run each
def test_a_real_short_run_of_every_command(capsys, tmp_path, monkeypatch, saved_run):
    """No stand-in: each command once on a short input, through its heavy call."""
    from test_reproduce_runs import TINY

    out = tmp_path / "sim"
    out.mkdir()
    rc, text = check_cli(capsys, ["simulate", "--duration", "0.05", "--delay", "0.002", "--control-period", "0.002",
                                  "--out", out / "run.npz"], out, ("run.npz",))
    assert rc == 0 and text.startswith("status=ok goal=not reached ")
    out = tmp_path / "plan"
    out.mkdir()
    rc, text = check_cli(capsys, ["plan", "--x0", "-0.2,0,0,0,0,0,0", "--intervals", "6", "--substeps", "2",
                                  "--out", out / "plan.npz"], out, ("plan.npz",))
    assert rc in (0, 1) and text.startswith("status=") and "stand-in" not in text
    out = tmp_path / "anim"
    out.mkdir()
    rc, _ = check_cli(capsys, ["animate", saved_run, "--out", out / "a.gif", "--speed", "5", "--fps", "2",
                               "--no-progress"], out, ("a.gif",))
    assert rc == 0 and (out / "a.gif").stat().st_size > 0
    out = tmp_path / "exp"
    out.mkdir()
    rc, _ = check_cli(capsys, ["export", "c", "--out", out / "fw", "--goal", "1,2,0.5"], out, EXPORT_FILES)
    assert rc == 0 and (out / "fw" / "mip_pipeline.c").exists()
    out = tmp_path / "sweep"
    out.mkdir()
    cfg = tmp_path / "s.toml"
    cfg.write_text(_toml(SWEEP_BASE))
    rc, text = check_cli(capsys, ["sweep", cfg, "--out", out / "sw", "--no-progress"], out, SWEEP_FILES)
    assert rc == 0 and "2 runs in 1 chunks" in text
    # compare on one named scenario and one random run, T* by a stand-in (as in tests/test_compare.py)
    full = CMP.scenarios()
    monkeypatch.setattr(CMP, "scenarios", lambda: {"sideways 1 m": full["sideways 1 m"]})
    monkeypatch.setattr(CMP, "t_star_of", lambda x0, goal, starts: 1.0)
    out = tmp_path / "cmp"
    out.mkdir()
    rc, _ = check_cli(capsys, ["compare", "--out", out / "c", "--controllers", "posture", "--n-random", "1",
                               "--duration", "20.001", "--no-figures", "--no-progress", "--jobs", "1"], out,
                      (r"c/comparison\.(json|md)",))
    assert rc == 0 and (out / "c" / "comparison.json").exists()
    # reproduce on the tiny configuration of tests/test_reproduce_runs.py, no figures
    monkeypatch.setattr(REP, "reproduce", functools.partial(REAL["reproduce"], config=TINY, figures=[]))
    out = tmp_path / "rep"
    out.mkdir()
    rc, _ = check_cli(capsys, ["reproduce", "--out", out / "r", "--quick", "--jobs", "1", "--no-progress"], out,
                      (r"r/.*",))
    assert rc in (0, 1) and (out / "r" / "metrics.json").exists()
