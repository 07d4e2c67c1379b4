import subprocess
import sys

import numpy as np
import pytest

from mipctl.cli import main


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "mipctl.cli", *args], capture_output=True, text=True)


def test_simulate_writes_csv_and_plot(tmp_path):
    out, png = tmp_path / "run.csv", tmp_path / "run.png"
    assert main(["simulate", "--duration", "0.5", "--out", str(out), "--plot", str(png), "--k5", "0.01"]) == 0
    lines = out.read_text().splitlines()
    assert lines[0] == "t,x,y,theta,alpha,alpha_dot,v,theta_dot,tau_r,tau_l,u1,u2"
    first = np.array(lines[1].split(","), float)
    np.testing.assert_allclose(first[1:8], [1, -5, 0.3, -0.25, 0.25, 0.25, 0.25])  # the paper's x(0)
    assert png.stat().st_size > 10_000


@pytest.mark.parametrize("args, needle", [
    (["--x0", "1,2,3"], "--x0: expected 7"),
    (["--x0", "1,2,3,a,0,0,0"], "not a number"),
    (["--x0", "1,2,3,nan,0,0,0"], "finite"),
    (["--x0", "0,0,0,1.6,0,0,0"], "alpha"),
    (["--duration", "-1"], "--duration"),
    (["--dt", "0"], "--dt"),
    (["--model", "spaceship"], "--model"),
    (["--params", "/nonexistent.toml"], "params file"),
    (["--goal", "1,2"], "--goal"),
])
def test_bad_input_one_line_exit_2(args, needle):
    p = run_cli("simulate", "--duration", "0.1", *args)
    assert p.returncode == 2
    err = p.stderr.strip().splitlines()
    assert len(err) == 1 and needle in err[0] and "Traceback" not in p.stderr


def test_bad_params_file(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("I_y = -0.1\n")
    p = run_cli("simulate", "--duration", "0.1", "--params", str(f))
    assert p.returncode == 2 and "I_y" in p.stderr and len(p.stderr.strip().splitlines()) == 1


def test_gain_option_reaches_any_controller(tmp_path):
    """--gain NAME=VALUE sets a posture gain: a lower cruise speed gives a slower approach."""
    from mipctl import Result

    runs = {}
    for vmax in ("0.2", "0.8"):
        out = tmp_path / f"p{vmax}.npz"
        assert main(["simulate", "--controller", "posture", "--duration", "3", "--gain", f"v_max={vmax}",
                     "--out", str(out)]) == 0
        r = Result.load(out)
        assert r.meta["controller"]["gains"]["v_max"] == float(vmax)
        runs[vmax] = np.abs(r.states[:, 5]).max()
    assert runs["0.2"] < runs["0.8"]


# ------------------------------------------------------------------------------------------------
# every input gets a clear answer (issue: hardening)
def _main(capsys, *args):
    rc = main(list(args))
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _one_line(err):
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize("joined", [False, True])
def test_negative_first_values_in_both_forms(tmp_path, capsys, joined):
    from mipctl import Result

    def opt(name, value):
        return [f"{name}={value}"] if joined else [name, value]

    out = tmp_path / "neg.npz"
    rc, _, err = _main(capsys, "simulate", "--duration", "0.01", *opt("--x0", "-1,2,0.3,0,0,0,0"),
                       *opt("--goal", "-1,-2,-0.5"), "--out", str(out))
    assert rc == 0, err
    r = Result.load(out)
    np.testing.assert_allclose(r.states[0], [-1, 2, 0.3, 0, 0, 0, 0])
    np.testing.assert_allclose(r.meta["controller"]["goal"], [-1, -2, -0.5])


@pytest.mark.parametrize("option, value, needle", [
    ("--fric", "-1,0", "--friction -1,0: must be >= 0"),  # an abbreviation, as argparse allows
    ("--friction", "-1,0", "--friction -1,0: must be >= 0"),
    ("--noise", "-0.1", "--noise -0.1: must be >= 0"),
    ("--noise", "-0.1,0,0,0,0,0,0", "--noise"),
    ("--delay", "-0.01", "--delay -0.01: must be >= 0"),
    ("--mismatch", "-0.2", "--mismatch -0.2"),
    ("--seed", "-1", "--seed -1: must be an integer >= 0"),
    ("--x0", "-1,2", "--x0: expected 7"),
    ("--goal", "-1,2", "--goal: expected 3"),
    ("--torque-limit", "-1", "--torque-limit"),
    ("--k5", "-1", "k5"),
])
@pytest.mark.parametrize("joined", [False, True])
def test_negative_values_reach_the_option_check(capsys, option, value, needle, joined):
    args = [f"{option}={value}"] if joined else [option, value]
    rc, _, err = _main(capsys, "simulate", "--duration", "0.01", *args)
    line = _one_line(err)
    assert rc == 2 and needle in line and "expected one argument" not in line


def test_animate_goal_accepts_a_negative_first_value(tmp_path, capsys):
    run = tmp_path / "r.npz"
    assert main(["simulate", "--duration", "0.2", "--out", str(run)]) == 0
    rc, _, err = _main(capsys, "animate", str(run), "--out", str(tmp_path / "a.gif"), "--goal", "-1,0.5,0",
                       "--fps", "5", "--no-progress")
    assert rc == 0, err


def test_noise_one_number(tmp_path, capsys):
    from mipctl import Result

    out = tmp_path / "n.npz"
    rc, _, err = _main(capsys, "simulate", "--duration", "0.05", "--noise", "0.01", "--seed", "3", "--out", str(out))
    assert rc == 0, err
    assert Result.load(out).meta["realism"]["noise_std"] == [0.01] * 7


@pytest.mark.parametrize("args, needle", [
    (["--gain", "bogus=1"], "--gain bogus: not a gain of --controller paper"),
    (["--controller", "lqr", "--gain", "bogus=1"], "--gain bogus: not a gain of --controller lqr"),
    (["--controller", "pathak", "--gain", "k5=1"], "--gain k5: not a gain of --controller pathak"),
    (["--controller", "posture", "--gain", "nope=2"], "--gain nope: not a gain of --controller posture"),
    (["--controller", "lqr", "--k5", "0.1"], "--k5: a gain of the paper's controller"),
    (["--controller", "posture", "--stage", "homing"], "--stage homing: only with --controller paper"),
    (["--controller", "spaceship"], "--controller"),
    (["--duration", "1e6"], "--record-every"),      # 1e9 samples: more than the memory
    (["--duration", "1e7"], "--duration = 10000000.0: 1e+10 steps of --dt = 0.001, more than"),
    (["--dt", "10", "--duration", "1"], "shorter than one step"),
    (["--dt", "0.3", "--duration", "1"], "whole multiple of --dt"),
    (["--out", "/nonexistent/x.csv"], "--out '/nonexistent/x.csv': directory '/nonexistent' does not exist"),
    (["--plot", "/nonexistent/x.png"], "--plot '/nonexistent/x.png': directory '/nonexistent' does not exist"),
    (["--plot", "run.xyz"], "--plot 'run.xyz': must end in"),
    (["--record-every", "0"], "--record-every"),
])
def test_refused_before_the_run_with_one_line(capsys, monkeypatch, args, needle):
    import importlib

    def never(*a, **k):
        raise AssertionError("simulated before checking the input")
    monkeypatch.setattr(importlib.import_module("mipctl.simulate"), "simulate", never)
    rc, out, err = _main(capsys, "simulate", *args)
    line = _one_line(err)
    assert rc == 2 and needle in line and "meta.json" not in line
    assert line.startswith("mipctl: error: ") and "mipctl simulate:" not in line  # no doubled prefix


def test_tracebacks_are_gone_in_a_real_process():
    for args in (["--gain", "x=1", "--controller", "lqr"], ["--k5", "1", "--controller", "lqr"], ["--duration", "1e7"]):
        p = run_cli("simulate", *args)
        assert p.returncode == 2 and "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr


def test_animate_huge_fps_refused(tmp_path, capsys):
    run = tmp_path / "r.npz"
    assert main(["simulate", "--duration", "0.2", "--out", str(run)]) == 0
    capsys.readouterr()   # (a first compile of the loop says so on stderr)
    rc, _, err = _main(capsys, "animate", str(run), "--out", str(tmp_path / "a.gif"), "--fps", "1e9")
    assert rc == 2 and "--fps 1e+09" in _one_line(err)
    rc, _, err = _main(capsys, "animate", str(run), "--out", str(tmp_path / "a.gif"), "--fps", "1e9",
                       "--max-frames", "10000000000")
    assert rc == 2 and "available memory" in _one_line(err)  # 2e8 RGBA frames held for a GIF


def test_record_every(tmp_path, capsys):
    out = tmp_path / "r.csv"
    assert main(["simulate", "--duration", "1", "--record-every", "10", "--out", str(out)]) == 0
    assert len(out.read_text().splitlines()) == 1 + 1000 // 10 + 1


def test_fall_is_exit_1(capsys):
    rc, out, _ = _main(capsys, "simulate", "--x0", "0,0,0,1.5,3,0,0", "--duration", "2")
    assert rc == 1 and "status=fell" in out


def test_plot_title_names_the_set_up(tmp_path, monkeypatch):
    import mipctl.plots

    seen = {}
    monkeypatch.setattr(mipctl.plots, "plot_run", lambda res, path, title=None: seen.setdefault("title", title))
    assert main(["simulate", "--duration", "0.05", "--stage", "toward", "--goal", "1,2,0.5", "--model", "paper",
                 "--torque-limit", "2", "--plot", str(tmp_path / "p.png")]) == 0
    t = seen["title"]
    assert "paper" in t and "toward" in t and "1, 2, 0.5" in t and "paper model" in t and "2 N m" in t


@pytest.mark.parametrize("argv, needle", [
    (["simulate", "--out", ""], "--out ''"),
    (["simulate", "--params", " "], "--params ' '"),
    (["simulate", "--plot", ""], "--plot ''"),
    (["compare", "--out", ""], "--out ''"),
    (["reproduce", "--out", ""], "--out ''"),
    (["sweep", ""], "config ''"),
    (["sweep", "benchmarks/sweep_roa.toml", "--roa", ""], "--roa ''"),
    (["plan", "--out", ""], "--out ''"),
    (["export", "c", "--out", ""], "--out ''"),
    (["animate", "run.npz", "--out", ""], "--out ''"),
])
def test_an_empty_value_is_refused_not_taken_for_the_default(capsys, argv, needle):
    """``--out "$UNSET"`` must not mean the default (or the current directory) silently."""
    rc, _, err = _main(capsys, *argv)
    assert rc == 2 and _one_line(err) == f"mipctl: error: {needle}: must not be empty"


def test_compare_checks_out_first_and_defaults_to_compare_out(capsys, monkeypatch):
    import mipctl.compare
    from mipctl.cli import build_parser

    monkeypatch.setattr(mipctl.compare, "compare", lambda *a, **k: (_ for _ in ()).throw(AssertionError("ran")))
    rc, _, err = _main(capsys, "compare", "--out", "/proc/nope")
    assert rc == 2 and "--out '/proc/nope'" in _one_line(err)
    for value, needle in (("", "--controllers '': must not be empty"),
                          (" , ", "--controllers ' , ': name at least one"),
                          ("posture,pid", "--controllers: 'pid' is not one of posture,")):
        rc, _, err = _main(capsys, "compare", "--controllers", value)
        assert rc == 2 and needle in _one_line(err)
    assert build_parser().parse_args(["compare"]).out == "compare_out"
    for cmd in ("compare", "reproduce"):                      # each worker is a process: bounded
        rc, _, err = _main(capsys, cmd, "--jobs", "100000")
        assert rc == 2 and "'100000' must be an integer <= 256" in _one_line(err)


def test_help_lists_choices_and_defaults():
    import argparse

    from mipctl.cli import COMMANDS, HelpFormatter, build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    fmt = HelpFormatter("x")
    for name in COMMANDS:
        p = sub.choices[name]
        for a in p._actions:
            if not a.option_strings or a.nargs == 0 or a.required:  # positionals, flags, --help
                continue
            text = fmt._get_help_string(a) or ""
            assert a.help and "default" in text.lower(), (name, a.option_strings)
    sim = sub.choices["simulate"].format_help()
    assert "mujoco" in sim and "{paper,posture,lqr,pathak,nmpc,plan,lqr-basic,pathak-basic,rl}" in sim
    assert "--torque-limit 1.5" in " ".join(sim.split())  # what --realism sets
    assert "fell" in sim  # exit status 1 documented


def test_controller_choices_are_the_registered_ones():
    from mipctl import get_controller
    from mipctl.commands.common import CONTROLLERS

    for name in CONTROLLERS:
        if name == "nmpc":
            pytest.importorskip("casadi")
        assert get_controller(name).describe()["name"] == name


def test_progress_lines_share_one_format(tmp_path, capsys, monkeypatch):
    """animate, compare and sweep report progress in the same line format: count, percentage,
    elapsed time, ETA."""
    import re

    import mipctl.compare
    import mipctl.sweep.run

    fmt = re.compile(r"^mipctl (animate|compare|sweep): +\d+/\d+ \w+ \( *\d+ %\), [\dhmins ]+ elapsed, ETA ")
    run = tmp_path / "r.npz"
    assert main(["simulate", "--duration", "1", "--out", str(run)]) == 0
    capsys.readouterr()
    assert main(["animate", str(run), "--out", str(tmp_path / "a.gif"), "--fps", "10"]) == 0
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert lines and all(fmt.match(ln) for ln in lines), lines
    assert lines[-1].startswith("mipctl animate: 11/11 frames (100 %)")

    def fake_compare(out, progress=None, controllers=(), **kw):
        import warnings

        from mipctl.progress import Progress

        bar = Progress(2 * len(controllers), "mipctl compare", "groups", enabled=False)
        for c in controllers:
            for label in ("nominal", "realism"):
                bar.done += 1
                progress(bar.line(f"{c} / {label}: 5 runs in 0.1 s"))
        warnings.warn("Ignoring fixed y limits to fulfill fixed data aspect", UserWarning)  # as matplotlib does
        progress("mipctl compare: wrote comparison.json")
    monkeypatch.setattr(mipctl.compare, "compare", fake_compare)
    assert main(["compare", "--out", str(tmp_path / "cmp"), "--controllers", "lqr,posture"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert not any("UserWarning" in ln and "note:" not in ln for ln in err), err  # no raw library warning
    assert any(ln.startswith("mipctl compare: note: 1 library warning") for ln in err), err
    lines = [ln for ln in err if "/4 groups" in ln]
    assert len(lines) == 4 and all(fmt.match(ln) for ln in lines), lines  # one line per group
    assert lines[-1].startswith("mipctl compare: 4/4 groups (100 %)")

    monkeypatch.setattr(mipctl.sweep.run, "COMPILE_NOTE_AFTER", 0.05)
    real = mipctl.sweep.run.run_chunk

    def slow_first(*a, **k):  # a first chunk that takes a while, as numba's first compile does
        __import__("time").sleep(0.3)
        return real(*a, **k)
    monkeypatch.setattr(mipctl.sweep.run, "run_chunk", slow_first)
    cfg = tmp_path / "s.toml"
    cfg.write_text("[run]\nduration = 0.02\n[sample]\nchunk_size = 1\n[initial]\nx = [0.0, 1.0]\n")
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "sw")]) == 0
    err = capsys.readouterr().err.splitlines()
    assert any("numba compiles the batch loop on first use" in ln for ln in err), err
    counted = [ln for ln in err if "runs (" in ln]
    assert counted and all(fmt.match(ln) for ln in counted) and "2/2 runs (100 %)" in counted[-1]


def test_output_directories_are_git_ignored():
    from pathlib import Path

    lines = (Path(__file__).resolve().parents[1] / ".gitignore").read_text().splitlines()
    assert "/roa_out/" in lines and "/compare_out/" in lines and "/reproduce_out/" in lines


def test_an_error_outside_the_family_is_a_bug_not_bad_input(capsys, monkeypatch):
    """A ValueError that is not a MipctlError (a bug) is not answered as bad input: the
    traceback, a line asking to report it, exit code 70."""
    import mipctl.commands.simulate as cmd

    def broken(args):
        raise ValueError("an internal slip")

    monkeypatch.setattr(cmd, "run", broken)
    assert main(["simulate", "--duration", "1"]) == 70
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and "ValueError: an internal slip" in err
    assert "internal error" in err and "report" in err


def test_sigterm_exits_143_and_ctrl_c_130():
    """SIGTERM and SIGINT of a real process during a long run: 143 and 130, one line each."""
    import signal
    import subprocess
    import sys
    import time

    from _procs import as_from_a_terminal

    for sig, code in ((signal.SIGTERM, 143), (signal.SIGINT, 130)):
        p = subprocess.Popen([sys.executable, "-c", "import sys; from mipctl.cli import main; sys.exit(main())",
                              "simulate", "--method", "adaptive", "--duration", "3000", "--record-every", "1000"],
                             stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True,
                             preexec_fn=as_from_a_terminal)
        time.sleep(4.0)
        p.send_signal(sig)
        _, err = p.communicate(timeout=60)
        assert p.returncode == code, err
        assert "Traceback" not in err
