"""The comparison (compare.py, ``mipctl compare``): runner bookkeeping, scenario set, output
files, CLI errors."""

import json
import math
import os
import re

import numpy as np
import pytest

import mipctl
from mipctl.cli import main
from mipctl import BatchResult, HeldTorque, simulate_batch
from mipctl.compare import compare, random_set, render_markdown, scenarios, success_mask


def test_random_set_is_seeded_and_in_range():
    x0, g = random_set(300, seed=0)
    x1, _ = random_set(300, seed=0)
    np.testing.assert_array_equal(x0, x1)
    assert not np.array_equal(x0, random_set(300, seed=1)[0])
    assert np.all(np.abs(x0[:, :2]) <= 5) and np.all(np.abs(x0[:, 3]) <= 0.25)
    assert np.all(np.abs(x0[:, 4:]) <= 0.5) and np.all(np.abs(g[:, :2]) <= 5)
    assert np.ptp(x0[:, 2]) > 6.0 and np.ptp(g[:, 2]) > 6.0


def test_scenarios():
    sc = scenarios()
    assert sc["paper x(0)"][0] == tuple(mipctl.PAPER_X0)
    assert sc["sideways 1 m"][0][:3] == (0.0, 1.0, 0.0) and sc["turn 180°"][0][2] == pytest.approx(math.pi)
    assert len([k for k in sc if k.startswith("quadrant")]) == 4


def test_success_mask_and_settle_bookkeeping():
    # a controller-free check of the runner's settle time: a plant that is already at the goal
    # stays there (zero torque, upright, at rest): settled from t = 0
    x0 = np.array([[0.0, 0, 0, 0, 0, 0, 0], [0.005, 0, 0.001, 0, 0, 0, 0], [0.02, 0, 0, 0, 0, 0, 0],
                   [0.0, 0, 0.02, 0, 0, 0, 0]])
    for ctrl in (HeldTorque(), lambda t, s: np.zeros(s.shape[:-1] + (2,))):   # compiled and NumPy
        r = simulate_batch(x0, controller=ctrl, duration=0.1)
        np.testing.assert_array_equal(r.t_settle_pose, [0.0, 0.0, np.nan, np.nan])
        np.testing.assert_array_equal(r.t_settle[:, 1], [0.0, 0.0, np.nan, 0.0])   # 1 cm, position only
        assert list(success_mask(r, 0.05)) == [True, True, False, False]
        r.peak_torque[0] = 2.0
        assert not success_mask(r, 0.05)[0]
        assert isinstance(r, BatchResult) and r.n == 4


def test_compare_writes_table_json_and_figures(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    from _axes import unlabelled_axes

    import time

    import mipctl.compare as C

    drawn = []
    real_savefig = Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda fig, *a, **k: drawn.append(fig) or real_savefig(fig, *a, **k))
    real_compile = C._compile
    monkeypatch.setattr(C, "_compile", lambda *a: time.sleep(0.3) or real_compile(*a))
    monkeypatch.setattr(C, "TICK", 0.1)
    lines = []
    res = compare(tmp_path, controllers=("posture", "paper"), n_random=2, duration=2.0, by=1.0,
                  progress=lines.append, push=False)   # (the push scenario: tests/test_events.py)
    assert len(drawn) == 5   # paths nominal, realism, robot; paper x(0); T*
    for fig in drawn:   # every panel names its axes (x [m], y [m], t [s], ...)
        assert not unlabelled_axes(fig), unlabelled_axes(fig)
    # a line per finished task (6 groups, 7 T*), counted by their estimated work; first and last
    # lines at once (the compiles are the status of the lines while they run)
    done = [ln for ln in lines if re.match(r"mipctl compare: +\d+/13 tasks \( *\d+ %\), .* ETA [^:]+: "
                                           r"(\w+ / \w+: \d+ runs in|T\* [^:]+: [\d.]+ s$)", ln)]
    assert len(done) == 13 and lines[0].startswith("mipctl compare:  0/13 tasks (  0 %), 0 s elapsed, ETA ")
    assert any(ln.endswith("posture / nominal: 9 runs in " + ln.split(" runs in ")[1]) for ln in done)
    # (each compile made to last 0.3 s, a line every 0.1 s)
    assert any(ln.endswith(": compiling or loading the closed loop of posture (numba compiles once, then caches; "
                           "not in the ETA)") for ln in lines), lines
    assert re.match(r"mipctl compare: 13/13 tasks \(100 %\), .* ETA 0 s: wrote .*comparison.json", lines[-1])
    data = json.loads((tmp_path / "comparison.json").read_text())
    assert set(data["controllers"]) == {"posture", "paper"}
    runs = data["controllers"]["posture"]["runs"]
    assert set(runs) == {"nominal", "realism", "robot"}
    assert set(runs["nominal"]["scenarios"]) == set(scenarios())
    assert runs["realism"]["random"]["n"] == 2
    assert runs["robot"]["random"]["n"] == 2 and runs["robot"]["engine"].startswith("compiled")
    assert data["robot"]["estimator"]["kind"] == "ekf"
    assert data["controllers"]["posture"]["compute_time_per_step"]["mean_s"] > 0
    md = (tmp_path / "comparison.md").read_text()
    assert "| posture |" in md and "turn 180°" in md and "figures/comparison_paths_nominal.png" in md
    assert "### robot" in md and "figures/comparison_paths_robot.png" in md
    assert "The *robot* rows depend on the CPU that computed them" in md   # and why
    assert "quantised" in md.split("The *robot* rows depend on the CPU")[1].split("\n")[0]
    assert (tmp_path / "figures" / "comparison_paper_x0.png").stat().st_size > 1000
    assert res["n_random"] == 2
    # the summary at the top: each case's random-set success, as the random table has it
    summary = md.split("## Summary")[1].split("## Random set")[0]
    row = next(ln for ln in summary.splitlines() if ln.startswith("| posture |")).split(" | ")
    for k, case in enumerate(("nominal", "realism", "robot"), start=1):
        assert row[k].startswith(f"{100 * runs[case]['random']['success_rate']:.1f} % · ")
    # T*: the turn in place by 180° by hand (yaw a double integrator: |θ̈| ≤ 2 b τ_max/(R b4), |θ̇| ≤ 3)
    p = mipctl.Params.paper()
    b4 = (p.R**2 * (p.I_z + 2 * p.I_wd + 2 * p.b**2 * p.M_w) + 2 * p.b**2 * p.I_wa) / p.R**2
    acc = 2.0 * p.b * 1.5 / (p.R * b4)
    ts = data["t_star"]["seconds"]
    assert ts["turn 180°"] == pytest.approx(math.pi / 3.0 + 3.0 / acc, rel=5e-3)
    assert 3.0 < ts["paper x(0)"] < 8.3            # below the posture controller's 8.3 s
    turn = runs["nominal"]["scenarios"]["turn 180°"]
    assert turn["t_over_t_star"] is None or turn["t_over_t_star"] == pytest.approx(turn["t_settle"] / ts["turn 180°"])
    assert "## Time against the physical limit T*" in md and "| T* [s] |" in md
    assert (tmp_path / "figures" / "comparison_t_star.png").stat().st_size > 1000
    # rewritten from the JSON alone: the same text, figures in the same order
    render_markdown(tmp_path)
    assert (tmp_path / "comparison.md").read_text() == md


def test_cli_errors(capsys):
    assert main(["compare", "--controllers", "posture,bogus"]) == 2
    assert "bogus" in capsys.readouterr().err
    assert main(["compare", "--duration", "5"]) == 2


def test_random_set_prefix():
    a, ga = random_set(50, seed=0)
    b, gb = random_set(7, seed=0)
    np.testing.assert_array_equal(a[:7], b)
    np.testing.assert_array_equal(ga[:7], gb)


def _fake_t_star(x0, goal, starts):
    """A stand-in for T* (the solver is tested above): the straight-line distance at 1 m/s."""
    return float(math.hypot(x0[0] - goal[0], x0[1] - goal[1])) or None


def _pid_t_star(x0, goal, starts):
    """The process's pid for T*, with a warning."""
    import warnings

    warnings.warn("a worker's warning", UserWarning)
    return float(os.getpid())


def test_compare_on_a_pool_gives_the_same_numbers(tmp_path, monkeypatch):
    """jobs = 2 runs the groups and T* in worker processes: every number but the wall and
    compute times is the one the in-process run gives; a worker's warnings reach the caller."""
    import mipctl.compare as C

    monkeypatch.setattr(C, "t_star_of", _fake_t_star)
    kw = dict(controllers=("lqr", "paper"), n_random=3, duration=2.0, by=1.0, figures=False, quick=True)
    lines = []
    one = compare(tmp_path / "one", progress=lines.append, **kw)
    two = compare(tmp_path / "two", progress=lines.append, jobs=2, **kw)

    def strip(d):
        if isinstance(d, dict):
            return {k: strip(v) for k, v in d.items()
                    if k not in ("wall_s", "jobs", "command", "compute_time_per_step")}
        return d

    assert strip(one) == strip(two)
    assert two["jobs"] == 2 and two["t_star"]["seconds"]["sideways 1 m"] == pytest.approx(1.0)
    assert sum(" runs in " in ln for ln in lines) == 12   # a line per group, in each of the two runs
    monkeypatch.setattr(C, "t_star_of", _pid_t_star)
    with pytest.warns(UserWarning, match="a worker's warning"):
        three = compare(tmp_path / "three", jobs=2, **kw)
    pids = set(three["t_star"]["seconds"].values())
    assert pids and os.getpid() not in pids     # solved in the workers
    with pytest.raises(ValueError, match="jobs = 0"):
        compare(tmp_path / "bad", jobs=0, **kw)


def test_a_failed_group_keeps_the_finished_ones(tmp_path, monkeypatch):
    """One group raising: the others still run, the error is raised with a note, and the
    finished groups and T* are written to comparison.partial.json (a complete run removes it)."""
    import mipctl.compare as C

    real = C._run_group

    def failing(name, label, *args):
        if (name, label) == ("paper", "robot"):
            raise FloatingPointError("a broken group")
        return real(name, label, *args)

    monkeypatch.setattr(C, "t_star_of", _fake_t_star)
    monkeypatch.setattr(C, "_run_group", failing)
    kw = dict(controllers=("lqr", "paper"), n_random=2, duration=2.0, by=1.0, figures=False, quick=True)
    with pytest.raises(FloatingPointError, match="a broken group") as err:
        compare(tmp_path, **kw)
    assert any("paper / robot" in n and "comparison.partial.json" in n for n in err.value.__notes__)
    part = json.loads((tmp_path / "comparison.partial.json").read_text())
    assert part["complete"] is False and set(part["failed"]) == {"paper / robot"}
    assert set(part["groups"]) == {"lqr / nominal", "lqr / realism", "lqr / robot", "paper / nominal",
                                   "paper / realism"}
    assert part["groups"]["lqr / nominal"]["random"]["n"] == 2 and len(part["t_star_seconds"]) == 7
    assert not (tmp_path / "comparison.json").exists()
    monkeypatch.setattr(C, "_run_group", real)
    compare(tmp_path, **kw)
    assert (tmp_path / "comparison.json").exists() and not (tmp_path / "comparison.partial.json").exists()


def test_without_casadi_nmpc_and_t_star_are_skipped(tmp_path, monkeypatch):
    import mipctl.symbolic as S

    def missing():
        raise ImportError("CasADi is not installed (here on purpose)")

    monkeypatch.setattr(S, "require_casadi", missing)
    lines = []
    res = compare(tmp_path, controllers=("lqr", "nmpc"), n_random=2, duration=2.0, by=1.0, figures=False,
                  quick=True, progress=lines.append)
    assert res["controllers"]["nmpc"] == {"skipped": "CasADi is not installed (here on purpose)"}
    assert res["t_star"] == {"skipped": "CasADi is not installed (here on purpose)"}
    assert set(res["controllers"]["lqr"]["runs"]) == {"nominal", "realism", "robot"}
    assert "mipctl compare: nmpc skipped (CasADi is not installed (here on purpose))" in lines
    assert "| lqr |" in (tmp_path / "comparison.md").read_text()


@pytest.mark.skipif(not os.path.exists("/proc/self/stat"), reason="needs /proc to list child processes")
@pytest.mark.parametrize("sig, code", [("SIGTERM", 143), ("SIGINT", 130)])
def test_a_signal_stops_compare_and_keeps_what_finished(tmp_path, sig, code):
    """``mipctl compare`` (a real process, its pool of two workers) signalled once a group has
    finished: exit 143 (SIGTERM) or 130 (SIGINT), no worker left, and the groups that finished
    are in a valid ``comparison.partial.json`` with the rest listed as not run."""
    import signal
    import subprocess
    import sys
    import threading

    from _procs import alive, as_from_a_terminal, children, wait_for

    pytest.importorskip("casadi")   # (the T* solves keep the pool busy after the first groups)
    out = tmp_path / "cmp"
    proc = subprocess.Popen([sys.executable, "-m", "mipctl.cli", "compare", "--controllers", "lqr", "--quick",
                             "--n-random", "2", "--duration", "21", "--no-figures", "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=as_from_a_terminal)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stderr), daemon=True)
    reader.start()
    workers: list[int] = []
    try:
        assert wait_for(lambda: any(" runs in " in ln for ln in lines), timeout=600), lines
        workers = children(proc.pid)
        finished = {ln.split(": ")[-2] for ln in lines if " runs in " in ln}   # "... ETA 3 s: lqr / nominal: ..."
        os.kill(proc.pid, getattr(signal, sig))
        assert proc.wait(timeout=60) == code, lines
        reader.join(timeout=10)
        assert workers and not [w for w in workers if alive(w)]
    finally:   # never leave a process of this test behind, even when it fails
        for w in set(workers) | set(children(proc.pid)):
            if alive(w):
                os.kill(w, 9)
        proc.kill()
    part = json.loads((out / "comparison.partial.json").read_text())
    assert part["interrupted"] is True and part["complete"] is False
    assert finished <= set(part["groups"]) and part["not_run"], part
    for name, run in part["groups"].items():
        assert set(run["scenarios"]) == set(scenarios()) and run["random"]["n"] == 2, name
    assert not (out / "comparison.json").exists()
