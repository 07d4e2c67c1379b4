"""``mipctl reproduce`` under attack: kill -9 and SIGTERM of a running reproduction, reruns that
reuse finished runs, a killed rerun, compact run files that draw the same figures, no machine
paths in the report, the transcription notes as package data."""

import dataclasses
import io
import json
import os
import signal
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import mipctl.reproduce.tasks as tasks
from _procs import alive as _alive, children as _children, wait_for as _wait
from mipctl.reproduce import make_config, plan_runs, reproduce
from mipctl.reproduce.store import load_run, setup_hash, write_run
from mipctl.reproduce.thin import compact_indices, envelope, path_indices, series, window

ROOT = Path(__file__).resolve().parents[1]
TINY = dataclasses.replace(make_config(True), homing_duration=4.0, toward_duration=6.0, integrated_duration=40.0,
                           sweep_k=(1e-2, 1e-1), sweep_scale=0.05, sweep_min=4.0, sweep_max=4.0,
                           sample_periods=(1e-2,), max_samples=100_000, record_min=0.002)
SCRIPT = """
import dataclasses, sys
from mipctl.reproduce import make_config, reproduce
cfg = dataclasses.replace(make_config(True), **{kw})
try:
    reproduce(sys.argv[1], config=cfg, jobs=2, figures={figures!r}, keep_runs={keep!r}, progress=False)
except KeyboardInterrupt:  # SIGTERM is turned into KeyboardInterrupt while the pool runs
    sys.exit(130)
"""


def _start(out, figures=("anim_integrated",), keep="compact", **over):
    kw = {f.name: getattr(TINY, f.name) for f in dataclasses.fields(TINY)} | over
    script = SCRIPT.format(kw=repr(kw), figures=list(figures), keep=keep)
    return subprocess.Popen([sys.executable, "-c", script, str(out)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc to list child processes")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_workers_die_with_their_parent(tmp_path, sig):
    proc = _start(tmp_path / "out")
    workers: list[int] = []
    try:
        assert _wait(lambda: len(_children(proc.pid)) >= 2), "the pool workers never started"
        workers = _children(proc.pid)
        os.kill(proc.pid, sig)
        proc.wait(timeout=30)
        assert _wait(lambda: not any(_alive(w) for w in workers), timeout=15), \
            f"orphaned workers {[w for w in workers if _alive(w)]} after {sig.name}"
    finally:  # never leave a process of this test behind, even when it fails
        for w in set(workers) | set(_children(proc.pid)):
            if _alive(w):
                os.kill(w, signal.SIGKILL)
        proc.kill()
    if sig == signal.SIGTERM:
        assert proc.returncode == 130, proc.stderr.read()


def _count_simulations(monkeypatch):
    calls = []
    real = tasks.simulate_spec

    def counted(spec):
        if spec.key != "warmup":
            calls.append(spec.key)
        return real(spec)
    monkeypatch.setattr(tasks, "simulate_spec", counted)
    return calls


def _strip(data):
    return {k: v for k, v in data.items() if k not in ("timing", "runs", "figures")}


def test_rerun_reuses_finished_runs(tmp_path, monkeypatch):
    out = tmp_path / "out"
    calls = _count_simulations(monkeypatch)
    log = io.StringIO()
    first = reproduce(out, config=TINY, jobs=1, figures=[], log=log)
    specs, _ = plan_runs(TINY)
    assert sorted(calls) == sorted(specs)
    lines = log.getvalue().strip().splitlines()  # one progress format, no library warnings
    assert all(line.startswith("mipctl reproduce: ") for line in lines), lines
    assert any(f"{len(specs)}/{len(specs)} tasks (100 %)" in line and "ETA" in line for line in lines)

    calls.clear()
    second = reproduce(out, config=TINY, jobs=1, figures=[], log=log)
    assert calls == []  # every run reused
    assert all(r.get("reused") for r in second["runs"].values())
    assert second["claims"] == first["claims"] and second["studies"] == first["studies"]
    for k in specs:
        assert second["runs"][k]["metrics"] == first["runs"][k]["metrics"]

    # a record whose set-up hash does not match is run again; so is a run whose file is gone
    rec = out / "runs" / "homing_q1_full.json"
    rec.write_text(rec.read_text().replace(setup_hash(specs["homing_q1_full"]), "0" * 64))
    (out / "runs" / "toward_q2_paper.npz").unlink()
    reproduce(out, config=TINY, jobs=1, figures=[], log=log)
    assert sorted(calls) == ["homing_q1_full", "toward_q2_paper"]
    # another --keep-runs is another kind of file: computed again
    calls.clear()
    reproduce(out, config=TINY, jobs=1, figures=[], keep_runs="full", log=log)
    assert sorted(calls) == sorted(specs)
    # a changed set-up (a longer run) is not reused
    calls.clear()
    longer = dataclasses.replace(TINY, homing_duration=5.0)
    reproduce(out, config=longer, jobs=1, figures=[], keep_runs="full", log=log)
    assert sorted(calls) == sorted(k for k in specs if "homing" in k)


def test_killed_rerun_leaves_the_old_complete_report(tmp_path):
    out = tmp_path / "out"
    reproduce(out, config=TINY, jobs=1, figures=["fig04_homing_q1"], progress=False)
    before = {n: (out / n).read_bytes() for n in ("report.md", "report.html", "metrics.json", "fig04_homing_q1.png")}
    assert json.loads(before["metrics.json"])["complete"] is True
    proc = _start(out, figures=("fig04_homing_q1", "anim_integrated"), keep="full")  # new runs: nothing reused
    try:
        assert _wait(lambda: (out / ".partial" / "metrics.json").exists()), "the rerun never started"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        proc.kill()
    for name, content in before.items():
        assert (out / name).read_bytes() == content, f"{name} changed by a killed rerun"
    reproduce(out, config=TINY, jobs=1, figures=[], progress=False)  # the next run starts clean
    assert not (out / ".partial").exists()


@pytest.fixture(scope="module")
def full_runs(tmp_path_factory):
    """The runs of the tiny configuration at full resolution, and the same runs compacted."""
    root = tmp_path_factory.mktemp("compact")
    reproduce(root / "full", config=TINY, jobs=1, figures=[], keep_runs="full", progress=False)
    specs, idx = plan_runs(TINY)
    cdir = root / "compact"
    cdir.mkdir()
    for k, s in specs.items():
        write_run(load_run(root / "full" / "runs" / f"{k}.npz"), s, cdir, "compact", {})
    return root, specs, idx


def test_compact_files_keep_what_the_figures_pick(full_runs):
    root, specs, idx = full_runs
    full_size = sum(p.stat().st_size for p in (root / "full" / "runs").glob("*.npz"))
    compact_size = sum(p.stat().st_size for p in (root / "compact").glob("*.npz"))
    assert compact_size < 0.6 * full_size
    for key in (idx["integrated"]["full"], idx["toward"]["q2"]["paper"], idx["sampling"]["100 Hz"]["full"]):
        f, c = load_run(root / "full" / "runs" / f"{key}.npz"), load_run(root / "compact" / f"{key}.npz")
        assert np.load(root / "compact" / f"{key}.npz")["states"].dtype == np.float32
        if "integrated" in key:
            assert len(c.t) < 0.75 * len(f.t)  # (the first 30 s of a 40 s run are kept densely)
        keys = ("x", "theta_dot", "u1", "tau_l", "z2", "distance") if "integrated" in key else ("distance", "theta")
        for view in ((None, "first", "last") if "integrated" in key else (None,)):  # the windows drawn
            sf, sc = window(f.t, view), window(c.t, view)
            np.testing.assert_array_equal(c.t[sc[[0, -1]]], f.t[sf[[0, -1]]])
            for k in keys:
                yf, yc = series(f, k)[sf], series(c, k)[sc]
                i, j = envelope(f.t[sf], yf), envelope(c.t[sc], yc)
                # the same samples picked, except where two samples of a bucket tie in float32
                tf, tc = f.t[sf][i], c.t[sc][j]
                common, a, b = np.intersect1d(tf, tc, return_indices=True)
                assert len(common) >= 0.99 * max(len(tf), len(tc)), (key, k, view)
                np.testing.assert_allclose(yc[j][b], yf[i][a], rtol=2e-6, atol=1e-12 + 2e-6 * np.abs(yf).max())
        if "sampling" not in key:  # drawn as paths too: the path samples are in the compact file
            i = path_indices(f.t, f.states[:, 0], f.states[:, 1])
            assert np.isin(f.t[i], c.t).all()
    np.testing.assert_array_equal(compact_indices(f, "homing"), np.arange(len(f.t)))


@pytest.mark.parametrize("name", ["fig14_x", "fig22_u1", "fig13_z2z5", "fig16_xy", "fig10_toward_q2", "sens_sampling"])
def test_compact_files_draw_the_same_figures(full_runs, tmp_path, name):
    from matplotlib.image import imread

    from mipctl.reproduce import FIGURES

    root, specs, idx = full_runs
    data = json.loads((root / "full" / "metrics.json").read_text())
    images = []
    for d in ("full/runs", "compact"):
        out = tmp_path / d.replace("/", "_")
        out.mkdir()
        ctx = {"runs_dir": str(root / d), "idx": idx, "runs": data["runs"], "config": data["setup"]["config"],
               "studies": data["studies"]}
        FIGURES[name]["draw"](out, ctx)
        images.append(imread(out / f"{name}.png"))
    a, b = images
    assert a.shape == b.shape
    differ = np.any(np.abs(a - b) > 0.02, axis=-1).mean()
    assert differ < 1e-3, f"{name}: {differ:.2%} of the pixels differ"


def test_keep_none_removes_the_runs(tmp_path):
    out = tmp_path / "none"
    data = reproduce(out, config=TINY, jobs=1, figures=["fig04_homing_q1"], keep_runs="none", progress=False)
    assert not (out / "runs").exists() and (out / "fig04_homing_q1.png").is_file()
    assert all(r["file"] is None for r in data["runs"].values())


def test_report_has_no_paths_of_the_machine(tmp_path, monkeypatch):
    """``mipctl reproduce --out /abs/path``: no path of the machine in the report, and its
    "Generated by" is a command equivalent to the one that ran (the same directory and options)."""
    import shlex

    import mipctl.reproduce as package
    from mipctl.cli import build_parser, main

    real = package.reproduce   # the command line's reproduction, on the tiny runs
    monkeypatch.setattr(package, "reproduce",
                        lambda out, **kw: real(out, **kw, config=TINY, figures=["fig04_homing_q1"]))
    out = tmp_path / "deep" / "my out"
    assert main(["reproduce", "--out", str(out), "--quick", "--jobs", "1", "--keep-runs", "none",
                 "--no-progress"]) == 0
    for name in ("report.md", "report.html", "metrics.json"):
        text = (out / name).read_text()
        for bad in (str(tmp_path), str(ROOT), os.path.expanduser("~") + "/"):
            assert bad not in text, (name, bad)
    md = (out / "report.md").read_text()
    cmd = "mipctl reproduce --out 'my out' --quick --jobs 1 --keep-runs none"
    assert f"Generated by `{cmd}`, run in the directory that holds `my out/` (mipctl" in md
    assert "Included from `mipctl/data/transcription.md`" in md
    monkeypatch.chdir(out.parent)   # that command, run there, is the one that ran
    args = build_parser().parse_args(shlex.split(cmd)[1:])
    assert Path(args.out).resolve() == out.resolve()
    assert (args.quick, args.jobs, args.keep_runs) == (True, 1, "none")


def test_transcription_notes_are_package_data():
    from mipctl.reproduce import transcription_path

    p = transcription_path()
    assert p.is_file() and p.parent.name == "data" and p.parent.parent.name == "mipctl"
    assert p.read_text().startswith("# Readings and corrections")
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    patterns = cfg["tool"]["setuptools"]["package-data"]["mipctl"]
    pkg = ROOT / "src" / "mipctl"
    for pattern in patterns:  # every declared pattern matches files (data/*.toml matched none)
        assert list(pkg.glob(pattern)), pattern
    assert any(p in pkg.glob(pattern) for pattern in patterns)


@pytest.fixture
def drawn(full_runs, monkeypatch):
    """Draw a figure of the tiny runs and hand back the matplotlib Figure (not saved)."""
    import mipctl.reproduce.fig_common as common
    import mipctl.reproduce.figures as F

    root, specs, idx = full_runs
    data = json.loads((root / "full" / "metrics.json").read_text())
    ctx = {"runs_dir": str(root / "full" / "runs"), "idx": idx, "runs": data["runs"],
           "config": data["setup"]["config"], "studies": data["studies"]}
    figs = []
    monkeypatch.setattr(common, "save", lambda fig, out_dir, stem: figs.append(fig) or [])

    def draw(name, **override):
        F.FIGURES[name]["draw"](root, {**ctx, **override})
        return figs[-1]
    return draw


def test_rounding_noise_is_not_drawn_as_spikes(drawn):
    """Figs 20 and 22: a window whose values are all rounding noise (below 1e-9, or 1e-8 of the
    run's peak) is drawn on a ±floor scale and says so."""
    for name in ("fig20_theta_dot", "fig22_u1"):
        fig = drawn(name)
        run_peak = max(np.nanmax(np.abs(ln.get_ydata())) for ln in fig.axes[0].lines)
        last = fig.axes[2]
        peak = max(np.nanmax(np.abs(ln.get_ydata())) for ln in last.lines)
        floor = max(1e-9, 1e-8 * run_peak)
        if peak < floor:
            assert last.get_ylim() == pytest.approx((-floor, floor), rel=1e-6)
            assert any("zero up to rounding" in t.get_text() for t in last.texts)
        else:  # the run is too short to have converged: an ordinary autoscaled panel
            assert max(np.abs(last.get_ylim())) >= peak and not last.texts


def test_theta_ref_is_masked_near_the_target(drawn):
    from mipctl.reproduce.thin import theta_ref_masked

    s = np.array([[1.0, 1.0, 0, 0, 0, 0, 0], [0.01, -0.02, 0, 0, 0, 0, 0], [-1e-4, 1e-3, 0, 0, 0, 0, 0]])
    ref = theta_ref_masked(s)
    assert ref[0] == pytest.approx(np.pi / 4) and np.isnan(ref[1:]).all()
    fig = drawn("fig10_toward_q2")
    theta_panel = fig.axes[1]
    for ref_line in (ln for ln in theta_panel.lines if ln.get_linestyle() == ":"):
        y = np.asarray(ref_line.get_ydata(), float)
        assert np.nanmax(np.abs(np.diff(y[np.isfinite(y)]))) < 1.0  # no jump of about pi


def test_legends_below_the_data_and_readable_titles(drawn):
    for name in ("fig14_x", "fig16_xy", "fig06_homing_q3"):
        fig = drawn(name)
        assert all(ax.get_legend() is None for ax in fig.axes), name   # one figure legend, outside the axes
        labels = [t.get_text() for lg in fig.legends for t in lg.get_texts()]
        assert "paper's model (1)-(2)" in labels and "complete model" in labels
        if name != "fig06_homing_q3":
            assert all(ax.title.get_fontsize() >= 11 for ax in fig.axes)
        if name == "fig16_xy":  # the black dots and the star are labelled
            assert "start of the window shown" in labels and "goal" in labels


def test_sens_k5k6_labels_do_not_overlap(drawn):
    # the full run's pattern: both models nearly on top of each other from k5 = 0.01 on
    rows = []
    for i, k in enumerate((1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1)):
        for model, f in (("paper", 1.0), ("full", 1.02)):
            rows.append({"k5": k, "model": model, "status": "ok", "t_end": 12000.0, "settled_amplitude": 24 * k * f,
                         "residual_amplitude": 24 * k * f, "t_first_5cm": 1.1 / k ** 0.9 * f,
                         "t_stay_5cm": 1.2 / k ** 0.9 * f})
    fig = drawn("sens_k5k6", studies={"k5k6": rows})
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    boxes = [t.get_window_extent(r) for t in fig.axes[0].texts]
    assert boxes
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            assert not a.overlaps(b), (a, b)
    for ax in fig.axes:  # legends under the axes, not over the points
        lg = ax.get_legend()
        assert lg is not None and lg.get_window_extent(r).y1 <= ax.get_window_extent(r).y0 + 1


def test_sens_sampling_is_drawn_as_bands(drawn):
    from matplotlib.collections import PolyCollection

    fig = drawn("sens_sampling")
    for ax in fig.axes:
        assert sum(isinstance(c, PolyCollection) for c in ax.collections) == 2  # continuous + 100 Hz
        assert all(len(ln.get_xdata()) <= 801 for ln in ax.lines)  # one point per time bucket, not 10^4


def test_floor_on_rounding_noise():
    """The full run's last 20 % of u1: noise up to 1.4e-9 against a peak of 2 rad/s² over the
    run is drawn on a ±2e-8 scale with a note; real residual motion is left alone."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import mipctl.reproduce.fig_integrated as F

    rng = np.random.default_rng(0)
    noise = rng.standard_normal(2000) * 1e-11
    noise[700] = -1.35e-9
    fig, (a, b) = plt.subplots(1, 2)
    a.plot(noise)
    F.noise_floor(a, [noise], "u1 [rad/s²]", run_peak=1.9)
    assert a.get_ylim() == pytest.approx((-1.9e-8, 1.9e-8)) and "zero up to rounding" in a.texts[0].get_text()
    motion = 0.024 * np.sin(np.linspace(0, 60, 2000))
    b.plot(motion)
    before = b.get_ylim()
    F.noise_floor(b, [motion], "x [m]", run_peak=5.0)
    assert b.get_ylim() == before and not b.texts
    plt.close(fig)


def test_every_figure_names_its_axes(drawn):
    """Every panel of the reproduction's figures has its x and y labels (x [m], t [s], ...): one
    figure of each drawing function (the quadrant figures and the panels of Figs 14-25 share
    theirs), and Fig. 16, the one panel of y against x."""
    import matplotlib.pyplot as plt

    from _axes import unlabelled_axes
    from mipctl.reproduce.figures import FIGURES

    names, seen = [], set()
    for name, f in FIGURES.items():
        code = f["draw"].__code__
        if not name.startswith("anim") and (code not in seen or name == "fig16_xy"):   # (anim: a video)
            seen.add(code)
            names.append(name)
    assert len(names) >= 9
    for name in names:
        fig = drawn(name)
        assert not unlabelled_axes(fig), (name, unlabelled_axes(fig))
        plt.close(fig)
