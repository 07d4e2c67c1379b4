"""Every input bounded before work, and the command line says what happened: the cases a tester
found (overflowing numbers, constants the C cannot hold, an LQR design SciPy cannot solve, a
--help example that was refused, a summary line that hid a missed goal, the exit codes of the
README), each checked against an independent statement of the rule."""

import importlib
import math
import re
from pathlib import Path

import pytest

import mipctl
from mipctl.cli import EXIT_BUG, build_parser, main

ROOT = Path(__file__).resolve().parents[1]
SIM = importlib.import_module("mipctl.simulate")
PLAN = importlib.import_module("mipctl.plan")
PLAN_SOLVE = importlib.import_module("mipctl.plan.solve")
COMPILE_NOTICE = re.compile(r"^mipctl: compil(ing|ed) ")


def _run(capsys, *argv):
    rc = main([str(a) for a in argv])
    cap = capsys.readouterr()
    err = [ln for ln in cap.err.splitlines() if not COMPILE_NOTICE.match(ln)]
    assert "Traceback" not in cap.err, cap.err
    return rc, cap.out, err


def _refused(capsys, *argv) -> str:
    rc, _, err = _run(capsys, *argv)
    assert rc == 2 and len(err) == 1 and err[0].startswith("mipctl: error: "), (argv, rc, err)
    return err[0]


# ------------------------------------------------------------------------------------ 1. overflow
@pytest.mark.parametrize("argv, names", [
    (["simulate", "--dt", "1e-320"], ["--dt"]),
    (["simulate", "--duration", "1e308"], ["--duration"]),
    (["simulate", "--control-period", "1e308"], ["--control-period"]),
    (["simulate", "--delay", "1e308"], ["--delay"]),
    (["simulate", "--delay", "1e9"], ["--delay"]),                  # a delay line of 1e12 steps
    (["simulate", "--control-period", "1e29"], ["--control-period"]),
    (["simulate", "--record-every", "1" + "0" * 30], ["--record-every"]),
    (["simulate", "--x0", "1e308,0,0,0,0,0,0"], ["--x0"]),
    (["simulate", "--goal", "0,1e308,0"], ["--goal"]),
    (["plan", "--intervals", "1000000000"], ["--intervals", "needs about"]),
    (["plan", "--intervals", "100000"], ["--intervals", "needs about", "GB"]),
    (["plan", "--torque-limit", "1e308"], ["--torque-limit"]),
    (["plan", "--v-max", "5e-324"], ["--v-max"]),
])
def test_overflowing_input_is_one_line(capsys, argv, names):
    line = _refused(capsys, *argv)
    assert all(n in line for n in names), line


def test_overflowing_animation_rates(capsys, tmp_path):
    run = tmp_path / "r.npz"
    assert main(["simulate", "--duration", "0.2", "--out", str(run)]) == 0
    capsys.readouterr()
    for rates in (["--fps", "1e308", "--speed", "1e-10"], ["--speed", "1e-320", "--fps", "1e10"],
                  ["--fps", "1e-320"], ["--fps", "0.001"]):
        line = _refused(capsys, "animate", run, "--out", tmp_path / "a.gif", *rates)
        assert "fps" in line, line
    assert not (tmp_path / "a.gif").exists()
    # an MP4 stores any frame rate: one frame at 0.001 fps is a correct video
    assert _run(capsys, "animate", run, "--out", tmp_path / "a.mp4", "--fps", "0.001", "--no-progress")[0] == 0


def test_frame_count_at_the_ends_of_the_floats():
    from mipctl.animate import AnimationError, check_fps, frame_count

    assert frame_count(0.0, 2.0, 1.0, 10.0) == 21                     # 0, 0.1, ..., 2.0
    assert frame_count(0.0, 1.0, 1e308, 1.0) == 2                     # t = 0 and the end
    for speed, fps in ((1e-320, 1e10), (1e-10, 1e308), (1e308, 1e-10), (5e-324, 1.0)):
        with pytest.raises(AnimationError, match="speed"):
            frame_count(0.0, 1.0, speed, fps)
    check_fps(100.0 / 65535, ".mp4")
    check_fps(1.0 / 655.0, ".gif")
    with pytest.raises(AnimationError, match="GIF"):
        check_fps(1.0 / 656.0, ".gif")


def test_a_delay_line_too_long_for_memory_is_refused(capsys, monkeypatch):
    import mipctl.limits

    monkeypatch.setattr(mipctl.limits, "available_memory", lambda: 100_000_000)
    line = _refused(capsys, "simulate", "--duration", "0.01", "--delay", "1e4")   # 1e7 steps of 16 bytes
    assert "--delay" in line and "160 MB" in line


def test_the_plan_size_is_refused_before_casadi(monkeypatch):
    def never(*a, **k):
        raise AssertionError("the NLP was built")

    monkeypatch.setattr(PLAN_SOLVE, "transcription", never)
    with pytest.raises(mipctl.PlanError, match=r"N = 1000000000 with substeps = 6 .* needs about 7\.5 PB"):
        PLAN.min_time([0, 0.3, 0, 0, 0, 0, 0], N=10**9)
    # the estimate: the measured memory per RK4 step of the grid (benchmarks/results/plan_size.json)
    import json

    rows = json.loads((ROOT / "benchmarks" / "results" / "plan_size.json").read_text())["rows"]
    assert rows and all(r["bytes_per_step"] <= PLAN_SOLVE.BYTES_PER_STEP for r in rows)


# ------------------------------------------------------------------------------------ 2. C constants
def test_c_constants_must_fit_the_precision(tmp_path, capsys):
    from mipctl.export import ExportError, Pipeline, export_c

    far = Pipeline("posture", "cf", goal=(1e308, 0.0, 0.0))
    with pytest.raises(ExportError, match=r"mip_cfg_C\[\d+\] \(the goal's x\) = 1e\+308: outside the range of float"):
        export_c(far, tmp_path / "f")
    assert not (tmp_path / "f").exists()                            # checked before anything is written
    with pytest.raises(ExportError, match=r"the goal's y\) = 1e-40"):   # would be a float subnormal
        export_c(Pipeline("posture", "cf", goal=(0.0, 1e-40, 0.0)), tmp_path / "g")
    assert (export_c(far, tmp_path / "d", precision="double") / "mip_pipeline.c").exists()
    line = _refused(capsys, "export", "c", "--out", tmp_path / "cli", "--gain", "v_max=1e39")
    assert "mip_cfg_C[" in line and "1e+39" in line and not (tmp_path / "cli").exists()
    assert _run(capsys, "export", "c", "--out", tmp_path / "cli", "--gain", "v_max=1e39", "--precision",
                "double")[0] == 0


# ------------------------------------------------------------------------------------ 3. LQR design
@pytest.mark.parametrize("cls", [mipctl.PostureController, mipctl.LQRController], ids=["posture", "lqr"])
def test_an_impossible_lqr_design_names_its_parameters(cls):
    p = mipctl.Params.paper().replace(M_b=1e-9, I_x=0.021)           # I_x alone is harmless
    with pytest.raises(mipctl.ControllerError) as info:
        cls(p)
    msg = str(info.value)
    assert "\n" not in msg and "M_b = 1e-09" in msg and "I_x" not in msg, msg
    cls(mipctl.Params.paper().replace(I_x=0.021))                  # (which is why it is not named)


def test_an_impossible_design_by_a_gain_names_the_gain(capsys, tmp_path):
    with pytest.raises(mipctl.ControllerError, match="r_u = 1e-300"):
        mipctl.PostureController(gains={"r_u": 1e-300})
    toml = tmp_path / "p.toml"
    toml.write_text("M_b = 1e-9\n")
    line = _refused(capsys, "simulate", "--controller", "posture", "--params", toml, "--duration", "0.01")
    assert "M_b = 1e-09" in line


# ------------------------------------------------------------------------------------ 4. --help examples
def _examples(text: str, parser) -> list[list[str]]:
    """The option sequences a help text gives after "e.g." or "i.e." (joined by "or")."""
    tokens = text.split()
    found = []
    for i, tok in enumerate(tokens):
        if tok.rstrip(",") not in ("e.g.", "i.e."):
            continue
        j, seq = i + 1, []
        while j < len(tokens):
            opt = tokens[j].rstrip(",;)")
            name = opt.split("=", 1)[0]
            action = parser._option_string_actions.get(name)
            if action is None:
                if tokens[j] in ("or", "and") and seq:
                    found.append(seq)
                    seq, j = [], j + 1
                    continue
                break
            if "=" in opt or action.nargs == 0:
                seq.append(opt)
                j += 1
            else:
                seq += [name, tokens[j + 1].rstrip(",;)")]
                j += 2
        if seq:
            found.append(seq)
    return found


def test_every_help_example_is_accepted(capsys, tmp_path, monkeypatch):
    import mipctl.plots

    class Accepted(BaseException):
        pass

    def accept(*a, **k):
        raise Accepted

    monkeypatch.setattr(mipctl.plots, "plot_run", lambda *a, **k: None)
    monkeypatch.setattr(PLAN, "min_time", accept)            # plan: the parser and its checks only
    monkeypatch.chdir(tmp_path)                                     # examples name files like run.png
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    extra = {"simulate": ["--duration", "0.01"], "export": ["c", "--out", "fw"], "plan": [], "animate": None,
             "sweep": None, "compare": None, "reproduce": None}
    seen = []
    for name, parser in sub.choices.items():
        for example in _examples(parser.format_help(), parser):
            assert extra[name] is not None, (name, example)         # (run below for these commands)
            seen.append((name, example))
            try:
                rc, _, err = _run(capsys, name, *extra[name], *example)
            except Accepted:
                rc, err = 0, []
            assert rc == 0 and err == [], (name, example, err)
    assert ("simulate", ["--controller", "posture", "--gain", "v_max=0.5"]) in seen
    assert ("export", ["--controller", "posture", "--gain", "v_max=0.5"]) in seen
    assert ("simulate", ["--x0=-1,2,0,0.1,0,0,0"]) in seen and len(seen) >= 6


# ------------------------------------------------------------------------------------ 5. summary line
_LINE = re.compile(r"status=(.+?) goal=(reached|not reached) \(distance ([\d.]+) m, heading error (-?[\d.]+) rad; "
                   r"tolerance 1 cm, 1 deg\) t_end=[\d.]+ final x=(-?[\d.]+) y=(-?[\d.]+) theta=(-?[\d.]+) ")


@pytest.mark.parametrize("argv, goal, reached", [
    (["--controller", "posture", "--goal", "12.8,0,0", "--duration", "0.5"], (12.8, 0.0, 0.0), False),
    (["--x0", "0,0,0,1.2,0,0,0", "--duration", "20"], (0.0, 0.0, 0.0), False),   # runs away at 5 m/s
    (["--controller", "posture", "--x0", "0,0,0,0,0,0,0", "--goal", "0.3,0,7", "--duration", "12"], (0.3, 0.0, 7.0),
     True),
])
def test_the_summary_line_says_whether_the_goal_was_reached(capsys, argv, goal, reached):
    rc, out, _ = _run(capsys, "simulate", *argv)
    m = _LINE.match(out)
    assert m and rc == (0 if m.group(1) == "ok" else 1), out          # (0: the run ended "ok")
    assert (m.group(2) == "reached") is reached
    x, y, th = (float(m.group(i)) for i in (5, 6, 7))
    assert float(m.group(3)) == pytest.approx(math.hypot(x - goal[0], y - goal[1]), abs=2e-4)
    err = (th - goal[2] + math.pi) % (2 * math.pi) - math.pi           # wrapped into [-pi, pi)
    assert float(m.group(4)) == pytest.approx(err, abs=2e-4)
    if not reached:
        assert math.hypot(x - goal[0], y - goal[1]) > 0.01


# ------------------------------------------------------------------------------------ 6. README
def test_the_readme_lists_every_exit_code():
    text = (ROOT / "README.md").read_text()
    table = text[text.index("Exit codes:"):].split("\n\n")[1]
    codes = [int(c) for c in re.findall(r"^\| (\d+) \|", table, flags=re.M)]
    assert codes == [0, 1, 2, EXIT_BUG, 130, 143]
    src = (ROOT / "src" / "mipctl" / "cli.py").read_text()
    assert "return 130" in src and "return 143" in src
