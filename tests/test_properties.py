"""Property-based tests (Hypothesis): generated bad input to the CLI and to the Python entry
points of the input layer gets the project's own answer — exit code 2 with one line naming
the option (CLI), or the project's own ValueError subclass naming the field (Python) — never
another exception, never a traceback, never a run.

Bounded and reproducible: ``derandomize=True`` (a fixed seed), a few dozen examples each.
"""

import importlib
import math

import numpy as np
import pytest

hyp = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from mipctl import Params, ParamsError  # noqa: E402
from mipctl.cli import main  # noqa: E402
from mipctl.sweep import SweepError, parse_config  # noqa: E402

SETTINGS = dict(derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

# ------------------------------------------------------------------------------------ values
NAN_INF = st.sampled_from(["nan", "inf", "-inf", "NaN", "+inf"])
WORDS = st.sampled_from(["", "abc", "1,,2", "1e", "--", "0x10", "1;2", "one", " "])
NEGATIVE = st.floats(min_value=-1e12, max_value=-1e-12).map(repr)
NONPOS = st.one_of(NEGATIVE, st.just("0"), st.just("-0.0"))


def _list(n_ok, elem=st.floats(-10, 10).map(lambda v: f"{v:g}")):
    """Comma-separated lists of the wrong length, or of the right length with a bad entry."""
    wrong = st.integers(1, 12).filter(lambda k: k not in n_ok).flatmap(
        lambda k: st.lists(elem, min_size=k, max_size=k)).map(",".join)
    bad_entry = st.tuples(st.lists(elem, min_size=max(n_ok) - 1, max_size=max(n_ok) - 1),
                          st.one_of(NAN_INF, WORDS)).map(lambda p: ",".join(p[0] + [p[1]]))
    return st.one_of(wrong, bad_entry)


#: option -> strategy of values that must be refused (on top of a valid short run)
BAD = {
    "--duration": st.one_of(NONPOS, NAN_INF, WORDS, st.just("1e300"), st.just("1e7")),
    "--dt": st.one_of(NONPOS, NAN_INF, WORDS, st.just("10"), st.just("0.3")),
    "--x0": st.one_of(_list((7,)), st.just("0,0,0,1.6,0,0,0"), st.just("0,0,0,-2,0,0,0")),
    "--goal": _list((3,)),
    "--record-every": st.one_of(st.just("0"), NEGATIVE, st.just("1.5"), WORDS),
    "--control-period": st.one_of(NONPOS, NAN_INF, WORDS, st.just("0.0015")),
    "--torque-limit": st.one_of(NONPOS, NAN_INF, WORDS),
    "--delay": st.one_of(NEGATIVE, NAN_INF, WORDS, st.just("0.0005")),
    "--noise": st.one_of(_list((1, 7)), NEGATIVE),
    "--friction": st.one_of(_list((2, 3)), st.just("-1,0"), st.just("0,-0.5,1")),
    "--mismatch": st.one_of(NEGATIVE, st.just("1"), st.just("5"), NAN_INF, WORDS),
    "--seed": st.one_of(st.integers(-10**6, -1).map(str), st.just("1.5"), WORDS, NAN_INF),
    "--model": st.sampled_from(["", "spaceship", "Full", "mujoco2"]),
    "--controller": st.sampled_from(["", "PAPER", "pid", "nmpc2"]),
    "--stage": st.sampled_from(["", "home", "INTEGRATED"]),
    "--method": st.sampled_from(["", "euler", "RK4"]),
    "--k5": st.one_of(NEGATIVE, NAN_INF, WORDS),
    "--gain": st.one_of(st.sampled_from(["k5", "=1", "bogus=1", "k5=", "k5=x", "k5=nan", "k5=-1", "v_max=1"]),
                        st.text("abcdefgh_", min_size=1, max_size=6).map(lambda s: f"zz{s}=1")),
    "--params": st.sampled_from(["/nonexistent/p.toml"]),
    "--out": st.sampled_from(["run.txt", "/nonexistent/r.csv", "/proc/nope/r.npz", "run"]),
    "--plot": st.sampled_from(["/nonexistent/p.png", "p.unknownformat", "/proc/nope/p.png"]),
}
#: what the error line must name (the option, or for a few, the field the option fills)
NAMES = {"--x0": ("--x0", "alpha"), "--gain": ("--gain",), "--params": ("params",), "--k5": ("k5",),
         "--delay": ("--delay", "delay"), "--control-period": ("--control-period", "control_period"),
         "--dt": ("--dt",), "--duration": ("--duration",)}


def _run(capsys, argv):
    rc = main(argv)
    err = capsys.readouterr().err
    return rc, err


def _check_one_line(err, names):
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    line = lines[0]
    assert line.startswith("mipctl: error: ") and "Traceback" not in err
    assert any(n in line for n in names), (names, line)


@settings(max_examples=150, **SETTINGS)
@given(data=st.data())
def test_simulate_refuses_bad_options(capsys, monkeypatch, data):
    sim = importlib.import_module("mipctl.simulate")
    ran = []
    real = sim.simulate

    def spy(*a, **k):
        ran.append(1)
        return real(*a, **k)
    monkeypatch.setattr(sim, "simulate", spy)
    option = data.draw(st.sampled_from(sorted(BAD)), label="option")
    value = data.draw(BAD[option], label="value")
    extra = ["--controller", "posture"] if option == "--gain" and value.startswith("v_max") is False else []
    if option == "--gain" and value == "v_max=1":
        extra = ["--controller", "paper"]  # a posture gain given to the paper controller
    rc, err = _run(capsys, ["simulate", "--duration", "0.01", *extra, option, value])
    assert rc == 2, (option, value, err)
    _check_one_line(err, NAMES.get(option, (option,)))


@settings(max_examples=40, **SETTINGS)
@given(option=st.sampled_from(["--fps", "--speed", "--max-frames", "--goal", "--out"]), data=st.data())
def test_animate_refuses_bad_options(capsys, tmp_path_factory, option, data):
    run = _saved_run(tmp_path_factory)
    value = data.draw({"--fps": st.one_of(NONPOS, NAN_INF, WORDS, st.just("1e9")),
                       "--speed": st.one_of(NONPOS, NAN_INF, WORDS, st.just("1e-9")),
                       "--max-frames": st.one_of(st.just("0"), NEGATIVE, WORDS),
                       "--goal": _list((3,)),
                       "--out": st.sampled_from(["a.avi", "/nonexistent/a.gif", "a"])}[option])
    argv = ["animate", str(run), "--no-progress", option, value]
    if option != "--out":
        argv += ["--out", str(run.with_suffix(".gif"))]
    rc, err = _run(capsys, argv)
    assert rc == 2, (option, value, err)
    _check_one_line(err, (option,))


_RUN = {}


def _saved_run(factory):
    if "npz" not in _RUN:
        d = factory.mktemp("prop")
        assert main(["simulate", "--duration", "0.5", "--out", str(d / "r.npz")]) == 0
        assert main(["simulate", "--duration", "0.5", "--out", str(d / "r.csv")]) == 0
        _RUN["npz"], _RUN["csv"] = d / "r.npz", d / "r.csv"
    return _RUN["npz"]


def _damage(data: bytes, how: str, where: float, n: int) -> bytes:
    i = int(where * len(data))
    if how == "truncate":
        return data[:i]
    if how == "flip":
        return data[:i] + bytes(b ^ 0xA5 for b in data[i:i + n]) + data[i + n:]
    return data[:i] + b"\x00" * n + data[i:]  # insert


DAMAGE = dict(how=st.sampled_from(["truncate", "flip", "insert"]), where=st.floats(0.0, 0.999),
              n=st.integers(1, 64), kind=st.sampled_from(["npz", "csv"]))


@settings(max_examples=40, **SETTINGS)
@given(**DAMAGE)
def test_animate_damaged_run_file(capsys, tmp_path_factory, how, where, n, kind):
    _saved_run(tmp_path_factory)
    src = _RUN[kind]
    bad = src.with_name(f"bad.{kind}")
    bad.write_bytes(_damage(src.read_bytes(), how, where, n))
    rc, err = _run(capsys, ["animate", str(bad), "--out", str(bad.with_suffix(".gif")), "--no-progress",
                            "--speed", "5", "--fps", "2"])
    if rc == 0:  # damage that left a readable run (e.g. inside a number) animates it
        assert err.count("\n") <= 2
        return
    assert rc == 2
    _check_one_line(err, ("run ",))


@settings(max_examples=30, **SETTINGS)
@given(**DAMAGE)
def test_result_load_damaged_file(tmp_path_factory, how, where, n, kind):
    from mipctl import Result
    from mipctl.engine import ResultFileError

    _saved_run(tmp_path_factory)
    src = _RUN[kind]
    bad = src.with_name(f"bad2.{kind}")
    bad.write_bytes(_damage(src.read_bytes(), how, where, n))
    try:
        Result.load(bad)
    except ResultFileError as exc:
        assert "\n" not in str(exc) and "bad2" in str(exc)
    except Exception as exc:  # noqa: BLE001 - the property: nothing else
        raise AssertionError(f"{type(exc).__name__}: {exc}") from None


# ------------------------------------------------------------------------------------ Params
FIELDS = [f for f in Params.__dataclass_fields__]
BAD_NUMBER = st.one_of(st.just(float("nan")), st.just(float("inf")), st.just(-float("inf")),
                       st.floats(max_value=0.0, allow_nan=False), st.just(True), st.just(None), st.text(max_size=5),
                       st.lists(st.floats(0.1, 1.0), max_size=3), st.just(10**400), st.just(1e308),
                       st.just(np.float64("nan")), st.dictionaries(st.text(max_size=2), st.integers(), max_size=2))


@settings(max_examples=120, **SETTINGS)
@given(field=st.sampled_from(FIELDS), value=BAD_NUMBER)
def test_params_refuse_bad_values(field, value):
    try:
        p = Params.from_dict({field: value})
    except ParamsError as exc:
        msg = str(exc)
        assert "\n" not in msg and field in msg
    else:  # only a huge but finite, positive number may pass, with every derived quantity finite
        assert value == 1e308 and all(math.isfinite(v) for v in p.as_array()), (field, value)


@settings(max_examples=30, **SETTINGS)
@given(data=st.one_of(st.dictionaries(st.text(min_size=1, max_size=6).filter(lambda k: k not in FIELDS),
                                      st.floats(0.1, 1.0), min_size=1, max_size=3),
                      st.lists(st.integers(), max_size=3), st.text(max_size=4), st.integers(), st.none()))
def test_params_from_dict_refuses_unknown_keys_and_non_mappings(data):
    with pytest.raises(ParamsError) as info:
        Params.from_dict(data)
    assert "\n" not in str(info.value)


# ------------------------------------------------------------------------------------ sweep config
BASE = {"run": {"duration": 0.05}, "initial": {"x": [0.0, 1.0]}}
ANY_BAD = st.one_of(st.just(float("nan")), st.just(float("inf")), st.just(-1.0), st.just(0), st.just(True),
                    st.just("x"), st.just([]), st.just({}), st.just([float("nan")]), st.just({"min": 1.0}),
                    st.just({"min": 2.0, "max": 1.0, "num": 2}), st.just({"min": 0.0, "max": 1.0, "num": 0}),
                    st.just({"lo": 0, "hi": 1}), st.just(None), st.just([1.0, "a"]))
#: (section, key, strategy of bad values)
SWEEP_BAD = [
    ("run", "duration", ANY_BAD), ("run", "dt", ANY_BAD), ("run", "model", st.sampled_from(["", "x", 3, None])),
    ("run", "controller", st.sampled_from(["", "pid", 1, None])), ("run", "stage", st.sampled_from(["", "home", 2])),
    ("run", "tolerances", st.sampled_from([[], [0.0], [-1.0], "0.1", [float("nan")], 0.1])),
    ("run", "control_period", ANY_BAD), ("run", "torque_limit", ANY_BAD),
    ("run", "noise_std", st.sampled_from([-1.0, [0.1, 0.2], "x", float("nan"), [0.1] * 8])),
    ("run", "friction", st.sampled_from([[0.1], [-1.0, 0.0], "x", 1.0, [float("inf"), 0.0]])),
    ("run", "noise_seed", st.sampled_from([-1, 1.5, "x", True])),
    ("run", "stop_at_convergence", st.sampled_from([1, "yes", None])),
    ("run", "bogus", st.just(1)),
    ("sample", "kind", st.sampled_from(["", "sobol", 1])),
    ("sample", "chunk_size", st.sampled_from([0, -1, 1.5, "x", True])),
    ("sample", "bogus", st.just(1)), ("sample", "n", st.sampled_from([0, -3, 1.5, "x", 10**9])),
    ("initial", "x", ANY_BAD),
    ("initial", "alpha", st.sampled_from([2.0, [0.0, 1.6], {"min": -2.0, "max": 0.0, "num": 2}])),
    ("initial", "speed", st.just(1.0)), ("initial", "y", st.just({"min": 0.0, "max": 1.0, "num": 10**12})),
    ("gains", "k1", st.sampled_from([0.0, -1.0, [0.0, 1.0], float("nan"), "x"])), ("gains", "k9", st.just(1.0)),
    ("params", "M_b", st.sampled_from([0.0, -1.0, [1.0, -1.0], float("inf"), "x", 1e308, [1e308, 1.0]])),
    ("params", "mass", st.just(1.0)),
    ("goal", "x", st.sampled_from([float("nan"), "x", [], {"min": 1.0, "max": 0.0, "num": 2}])),
    ("goal", "z", st.just(1.0)),
]


@settings(max_examples=150, **SETTINGS)
@given(data=st.data())
def test_sweep_config_refuses_bad_values(data):
    section, key, values = data.draw(st.sampled_from(SWEEP_BAD), label="field")
    value = data.draw(values, label="value")
    raw = {s: dict(v) for s, v in BASE.items()}
    if section == "sample" and key == "n":
        raw["sample"] = {"kind": "random"}
    raw.setdefault(section, {})[key] = value
    with pytest.raises(SweepError) as info:
        parse_config(raw)
    msg = str(info.value)
    assert "\n" not in msg and (key in msg or f"[{section}]" in msg), msg


@settings(max_examples=30, **SETTINGS)
@given(section=st.sampled_from(["run", "sample", "initial", "gains", "params", "goal"]),
       value=st.one_of(st.integers(), st.text(max_size=3), st.lists(st.integers(), max_size=2), st.none()))
def test_sweep_sections_must_be_tables(section, value):
    with pytest.raises(SweepError) as info:
        parse_config({**BASE, section: value})
    assert f"[{section}]" in str(info.value)


# ------------------------------------------------------------------------------------ simulate / simulate_batch
#: keyword -> strategy of bad values for the Python entry points (a valid short run otherwise)
BAD_PY = {
    "duration": st.one_of(st.floats(max_value=0.0), st.just(float("nan")), st.just(float("inf")), st.just(1e300),
                          st.just(1e7), st.just(0.0004), st.just(0.0105), st.just("1"), st.just(None), st.just(True)),
    "dt": st.one_of(st.floats(max_value=0.0), st.just(float("nan")), st.just(0.3), st.just("0.001"), st.just([1e-3])),
    "x0": st.one_of(st.lists(st.floats(-1, 1), min_size=0, max_size=6), st.just([0, 0, 0, 1.6, 0, 0, 0]),
                    st.just([0, 0, float("nan"), 0, 0, 0, 0]), st.just("abc"), st.just([[0] * 7] * 2)),
    "goal": st.one_of(st.lists(st.floats(-1, 1), min_size=0, max_size=2), st.just([0, float("inf"), 0]),
                      st.just("origin")),
    "control_period": st.one_of(st.floats(max_value=0.0), st.just(0.0015), st.just(float("nan")), st.just("x")),
    "record_every": st.one_of(st.integers(max_value=0), st.just(1.5), st.just("2"), st.just(True)),
    "controller": st.one_of(st.sampled_from(["", "PID", "Posture"]), st.just(3), st.just([1, 2])),
    "model": st.one_of(st.sampled_from(["", "spaceship", "Full"]), st.just(7)),
    "realism": st.one_of(st.just("robots"), st.just({"noise": 0.1}), st.just(3)),
    "method": st.sampled_from(["", "euler", "RK45"]),
    "compiled": st.just(True),
    "stage": st.just("homing"),
    "torque_limit": st.floats(0.1, 2.0),
    "bogus": st.integers(),
}
REALISM_BAD = {
    "sampling": st.one_of(st.floats(max_value=0.0), st.just(float("nan")), st.just("fast")),
    "delay": st.one_of(st.floats(max_value=-1e-9), st.just(float("inf"))),
    "noise": st.one_of(st.lists(st.floats(0, 1), min_size=2, max_size=6), st.just(-1.0), st.just([float("nan")] * 7)),
    "saturation": st.one_of(st.floats(max_value=0.0), st.just("big")),
    "friction": st.one_of(st.just((1.0,)), st.just((-1.0, 0.0)), st.just((0.0, 0.0, 0.0))),
    "mismatch": st.one_of(st.floats(min_value=1.0, max_value=10.0), st.floats(max_value=0.0)),
    "seed": st.one_of(st.integers(max_value=-1), st.just(1.5), st.just("a")),
}


def _one_line_naming(exc, names):
    msg = str(exc)
    assert "\n" not in msg and msg, msg
    assert any(n in msg for n in names), (names, msg)


@settings(max_examples=120, **SETTINGS)
@given(data=st.data())
def test_simulate_refuses_bad_values(data):
    import mipctl
    from mipctl.controllers import ControllerError
    from mipctl.realism import RealismError

    key = data.draw(st.sampled_from(sorted(BAD_PY)), label="keyword")
    value = data.draw(BAD_PY[key], label="value")
    kw = {"duration": 0.01, key: value}
    if key == "compiled":
        kw["controller"] = lambda t, s: np.zeros(2)          # a Python controller cannot compile
    names = {"x0": ("x0",), "controller": ("controller",), "model": ("model",), "compiled": ("compiled",),
             "torque_limit": ("torque_limit",), "control_period": ("period", "control_period")}.get(key, (key,))
    x0 = kw.pop("x0", mipctl.PAPER_X0)
    entries = (mipctl.simulate, mipctl.simulate_batch)
    if key == "x0" and np.ndim(x0) == 2:
        entries = (mipctl.simulate,)                         # two valid states are a valid batch
    for entry in entries:
        args = x0 if entry is mipctl.simulate else (np.atleast_2d(x0) if key != "x0" else x0)
        try:
            entry(args, **kw)
        except (mipctl.SimulationError, ControllerError, RealismError) as exc:
            _one_line_naming(exc, names if not (key == "x0" and entry is mipctl.simulate_batch) else ("X0",))
        else:
            raise AssertionError(f"{entry.__name__}({key}={value!r}) ran")


@settings(max_examples=60, **SETTINGS)
@given(data=st.data())
def test_realism_refuses_bad_parts(data):
    import mipctl
    from mipctl.realism import RealismError

    part = data.draw(st.sampled_from(sorted(REALISM_BAD)), label="part")
    value = data.draw(REALISM_BAD[part], label="value")
    try:
        mipctl.Realism(**{part: value})
    except RealismError as exc:
        _one_line_naming(exc, (part,))
    else:
        raise AssertionError(f"Realism({part}={value!r}) accepted")
