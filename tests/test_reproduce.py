"""``mipctl reproduce --quick``: outputs, self-contained report, metrics against an independent
recomputation from the saved trajectories, verdict rules, CLI errors."""

import copy
import fcntl
import json
import os
import re

import numpy as np
import pytest

from mipctl import reproduce as R
from mipctl.reproduce.tasks import Task, execute
from mipctl.reproduce.text import fmt
from mipctl.cli import main


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    """One ``mipctl reproduce --quick`` per test session, shared by the pytest-xdist workers
    (their base temp dirs share a per-session parent), guarded by a file lock."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = tmp_path_factory.getbasetemp().parent
    else:
        root = tmp_path_factory.mktemp("reproduce")
    out = root / "reproduce_quick"
    with open(root / "reproduce_quick.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            done = root / "reproduce_quick.rc"
            if not done.exists():
                rc = main(["reproduce", "--out", str(out), "--quick", "--keep-runs", "full", "--no-progress"])
                done.write_text(str(rc))
            rc = int(done.read_text())
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
    data = json.loads((out / "metrics.json").read_text())
    return out, rc, data


def test_runs_and_files_produced(quick):
    out, rc, data = quick
    assert rc == 0
    assert data["complete"] is True and data["quick"] is True
    for name in ("report.md", "report.html", "metrics.json"):
        assert (out / name).stat().st_size > 1000, name
    expected = {f"fig{n:02d}" for n in (2, 3, 4, 5, 6, 7, 9, 10, 11, 12, 13, *range(14, 26))}
    pngs = {p.name for p in out.glob("*.png")}
    assert {p[:5] for p in pngs if p.startswith("fig")} == expected
    for must in ("fig04_homing_q1", "fig13_z2z5", "fig14_x", "fig25_tau_l", "sens_k5k6", "sens_sampling"):
        assert (out / f"{must}.png").is_file() and (out / f"{must}.svg").is_file(), must
        assert (out / f"{must}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert b"<svg" in (out / f"{must}.svg").read_bytes()[:2000]
    for key, run in data["runs"].items():
        assert run["status"] in ("ok", "fell", "diverged"), key
        assert (out / run["file"]).is_file(), key
    assert not list(out.glob("**/*.tmp*"))  # atomic writes left nothing behind


def test_animation_of_the_integrated_run(quick):
    import imageio.v3 as iio

    out, rc, data = quick
    gif = out / "anim_integrated.gif"
    frames = iio.imread(gif, index=None)
    assert frames.ndim == 4 and frames.shape[0] >= 100  # about 20 s of video at 10 fps
    assert np.ptp(frames[0].astype(float)) > 0 and not np.array_equal(frames[0], frames[-1])
    assert (out / "anim_integrated.mp4").read_bytes()[4:8] == b"ftyp"
    assert "data:image/gif;base64," in (out / "report.html").read_text()


def test_html_is_self_contained(quick):
    out, _, data = quick
    page = (out / "report.html").read_text()
    srcs = re.findall(r'\bsrc\s*=\s*"([^"]*)"', page)
    assert srcs, "no images embedded"
    assert all(s.startswith(("data:image/png;base64,", "data:image/gif;base64,")) for s in srcs)
    assert not re.search(r"<(script|link|iframe)\b", page, re.I)
    assert "url(" not in page
    n_img = sum(1 for f in data["figures"].values() for x in f.get("files", []) if x.endswith((".png", ".gif")))
    assert page.count("<img ") == n_img
    assert "<table>" in page and "Claims of the paper" in page


def _first_below(t, d, thr):
    idx = np.flatnonzero(d < thr)
    return float(t[idx[0]]) if idx.size else None


def test_metrics_match_recomputation_from_trajectories(quick):
    """Recompute a few metrics straight from runs/*.npz with numpy (not with mipctl.metrics)."""
    out, _, data = quick
    for key, run in data["runs"].items():
        m = run["metrics"]
        z = np.load(out / run["file"])
        t, s, tau = z["t"], z["states"], z["torques"]
        assert m["n_samples"] == len(t)
        ok = np.all(np.isfinite(s), axis=1)
        t, s, tau = t[ok], s[ok], tau[ok]
        d = np.sqrt(s[:, 0] ** 2 + s[:, 1] ** 2)
        assert m["final_position_error"] == pytest.approx(d[-1], rel=1e-12, abs=1e-15), key
        assert m["initial_distance"] == pytest.approx(d[0], rel=1e-12), key
        assert m["max_distance"] == pytest.approx(d.max(), rel=1e-12), key
        assert m["peak_alpha"] == pytest.approx(np.abs(s[:, 3]).max(), rel=1e-12), key
        assert m["peak_tau_r"] == pytest.approx(np.nanmax(np.abs(tau[:, 0])), rel=1e-12), key
        assert m["peak_tau_l"] == pytest.approx(np.nanmax(np.abs(tau[:, 1])), rel=1e-12), key
        assert m["t_first_5cm"] == _first_below(t, d, 0.05), key
        assert m["t_first_1cm"] == _first_below(t, d, 0.01), key
        th = np.arctan2(np.sin(s[-1, 2]), np.cos(s[-1, 2]))
        assert m["final_heading_error"] == pytest.approx(th, abs=1e-12), key
        last = t >= t[-1] - 0.2 * (t[-1] - t[0])
        assert m["residual"]["amplitude"] == pytest.approx(d[last].max(), rel=1e-12), key
        assert m["residual"]["speed_max"] == pytest.approx(np.abs(s[last, 5]).max(), rel=1e-12), key
        if m["t_first_5cm"] is not None:
            t5 = m["t_first_5cm"]
            late = t >= t5 + 0.5 * (t[-1] - t5)
            assert m["settled_amplitude"] == pytest.approx(d[late].max(), rel=1e-12), key
        else:
            assert m["settled_amplitude"] is None, key
        assert m["t_end"] == pytest.approx(float(z["t_end"])), key
        assert str(z["status"]) == m["status"] == run["status"], key


def test_trajectories_are_the_requested_runs(quick):
    out, _, data = quick
    for key, run in data["runs"].items():
        spec = run["spec"]
        z = np.load(out / run["file"])
        meta = json.loads(str(z["meta"]))
        assert meta["model"] == spec["model"], key
        assert meta["controller"]["stage"] == spec["stage"], key
        assert meta["controller"]["gains"] == spec["gains"], key
        assert meta["control_period"] == spec["control_period"], key
        assert meta["dt"] == spec["dt"], key
        np.testing.assert_allclose(z["states"][0], spec["x0"])
        if run["status"] == "ok":
            assert z["t"][-1] == pytest.approx(spec["duration"]), key


def test_report_tables_come_from_metrics(quick):
    out, _, data = quick
    md = (out / "report.md").read_text()
    for c in data["claims"]:
        assert c["models"]["paper"]["verdict"] in R.VERDICTS
        assert c["models"]["full"]["verdict"] in R.VERDICTS
        row = (f"| {c['id']} | {c['claim']} | {c['source']} | {c['models']['paper']['verdict']} | "
               f"{c['models']['full']['verdict']} |")
        assert row in md
        assert c["models"]["full"]["why"] in md
    # the claims are re-derived identically from the saved metrics
    assert R.evaluate_claims(data["runs"], data["index"]) == data["claims"]
    m = data["runs"][data["index"]["integrated"]["full"]]["metrics"]
    assert fmt(m["final_heading_error"]) in md
    assert "transcription" in md.lower()
    tr = R.transcription_path()
    if tr.is_file():
        first = next(line for line in tr.read_text().splitlines() if line.strip())
        assert first.lstrip("#").strip() in md
    else:
        assert "is missing" in md


def _claims_metrics(data):
    return copy.deepcopy(data["runs"])


def test_verdict_rules_follow_the_metrics(quick):
    """Altering a metric moves the verdict the way the printed rule says."""
    _, _, data = quick
    runs = _claims_metrics(data)
    idx = data["index"]
    key = idx["integrated"]["paper"]
    m = runs[key]["metrics"]
    m.update(final_heading_error=0.01, final_heading=0.01, t_stay_1cm=10.0, t_stay_5cm=10.0, t_first_5cm=5.0,
             relay_switches_after_5cm=0, status="ok")
    m["residual"].update(theta_dot_max=0.0, speed_max=1e-4, amplitude=0.002, z2_amplitude=0.002, alpha_max=1e-4)
    verdict = {c["id"]: c["models"]["paper"]["verdict"] for c in R.evaluate_claims(runs, idx)}
    assert verdict["C4"] == verdict["C5"] == verdict["C6"] == verdict["C7"] == verdict["C8"] == "holds"
    m["final_heading_error"] = 0.1
    verdict = {c["id"]: c["models"]["paper"]["verdict"] for c in R.evaluate_claims(runs, idx)}
    assert verdict["C5"] == "holds with caveats" and verdict["C6"] == "holds with caveats"
    m["final_heading_error"] = 1.0
    m["residual"]["speed_max"] = 0.01
    verdict = {c["id"]: c["models"]["paper"]["verdict"] for c in R.evaluate_claims(runs, idx)}
    assert verdict["C5"] == "does not hold" and verdict["C6"] == "does not hold"
    assert verdict["C4"] == "holds with caveats" and verdict["C7"] == "holds with caveats"
    m["t_stay_5cm"] = None
    m["t_first_5cm"] = None
    verdict = {c["id"]: c["models"]["paper"]["verdict"] for c in R.evaluate_claims(runs, idx)}
    assert verdict["C3"] == verdict["C4"] == verdict["C8"] == "does not hold"
    # homing: no quadrant aligned -> does not hold
    for q in R.QUADRANTS:
        runs[idx["homing"][q]["full"]]["metrics"]["t_align"] = None
    verdict = {c["id"]: c["models"]["full"]["verdict"] for c in R.evaluate_claims(runs, idx)}
    assert verdict["C1"] == "does not hold"


def test_studies_tables(quick):
    _, _, data = quick
    st = data["studies"]
    ks = sorted({r["k5"] for r in st["k5k6"]})
    assert len(ks) >= 5 and ks[-1] / ks[0] >= 1e4
    assert {r["control"] for r in st["sampling"]} == {"continuous", "1000 Hz", "200 Hz", "100 Hz"}
    assert {(r["run"], r["model"]) for r in st["dt"]} >= {("integrated", "paper"), ("integrated", "full")}
    for r in st["dt"]:
        if r["value_dt"] is not None and r["value_dt_half"] is not None:
            assert r["difference"] == pytest.approx(r["value_dt_half"] - r["value_dt"])
    half = data["runs"][data["index"]["dt"]["integrated"]["paper"]["dt/2"]]["spec"]
    base = data["runs"][data["index"]["dt"]["integrated"]["paper"]["dt"]]["spec"]
    assert half["dt"] == base["dt"] / 2 and half["record_interval"] == pytest.approx(base["record_interval"])


def test_bad_out_is_a_usage_error(tmp_path, capsys):
    f = tmp_path / "a_file"
    f.write_text("x")
    assert main(["reproduce", "--out", str(f), "--quick"]) == 2
    err = capsys.readouterr().err
    assert "not a directory" in err and len(err.strip().splitlines()) == 1
    assert main(["reproduce", "--out", str(tmp_path / "d"), "--jobs", "0"]) == 2
    assert main(["reproduce"]) == 2


def test_markdown_to_html(tmp_path):
    import base64

    png = tmp_path / "p.png"
    png.write_bytes(b"\x89PNG\r\n\x1a\nfake")
    md = ("# Title\n\nSome *em* and **bold** and `a_b<c>`.\n\n| a | b |\n|---|---|\n| 1 | x \\| y |\n\n"
          "- one\n- two\n\n```\ncode <x>\n```\n\n![cap](p.png)\n\n![gone](missing.png) ![web](http://e.org/x.png)\n")
    page = R.markdown_to_html(md, tmp_path)
    assert "<h1>Title</h1>" in page
    assert "<em>em</em>" in page and "<strong>bold</strong>" in page
    assert "<code>a_b&lt;c&gt;</code>" in page
    assert "<td>x | y</td>" in page
    assert re.search(r"<li>one</li>\s*<li>two</li>", page)
    assert re.search(r"<pre><code>code &lt;x&gt;\s*</code></pre>", page)
    assert f'src="data:image/png;base64,{base64.b64encode(png.read_bytes()).decode()}"' in page
    assert page.count("src=") == 1  # the missing and the remote image become text
    assert "[image: web]" in page


def test_execute_runs_dependencies_and_survives_failures():
    order, results = [], {}

    def work(name):
        if name == "bad":
            raise RuntimeError("boom")
        order.append(name)
        return {"name": name}

    tasks = [Task("fig", "f", frozenset({"a", "b"})), Task("sim", "a", priority=1.0),
             Task("sim", "b", priority=2.0), Task("sim", "bad"), Task("fig", "g", frozenset({"bad"}))]

    def done(t, res, exc):
        results[t.name] = exc if exc is not None else res

    execute(tasks, 1, lambda t: (work, (t.name,)), done)
    assert order.index("f") > max(order.index("a"), order.index("b"))
    assert order[0] == "b"  # the costlier run first
    assert isinstance(results["bad"], RuntimeError)
    assert isinstance(results["g"], RuntimeError)  # its dependency failed: reported, not run
    assert set(results) == {"a", "b", "f", "bad", "g"}


_PARENT = __import__("os").getpid()


def _crash_in_worker(name):
    import os

    if name == "crash" and os.getpid() != _PARENT:
        os._exit(3)  # kills the worker: the pool breaks
    return {"name": name, "pid": os.getpid()}


def test_execute_falls_back_when_the_pool_breaks():
    results = {}

    def done(t, res, exc):
        results[t.name] = exc if exc is not None else res

    tasks = [Task("sim", "crash", priority=2.0), Task("sim", "a", priority=1.0),
             Task("fig", "f", frozenset({"crash", "a"}))]
    execute(tasks, 2, lambda t: (_crash_in_worker, (t.name,)), done)
    assert set(results) == {"crash", "a", "f"}
    assert all(isinstance(r, dict) for r in results.values()), results
    assert results["crash"]["pid"] == _PARENT  # re-run in this process after the pool broke


def test_execute_starts_no_more_workers_than_tasks(monkeypatch):
    import mipctl.taskpool as TP

    seen = []
    real = TP.ProcessPoolExecutor
    monkeypatch.setattr(TP, "ProcessPoolExecutor", lambda max_workers, **kw: seen.append(max_workers) or real(
        max_workers=max_workers, **kw))
    results = {}
    execute([Task("sim", "a"), Task("sim", "b")], 100000, lambda t: (_crash_in_worker, (t.name,)),
            lambda t, res, exc: results.setdefault(t.name, exc or res))
    assert seen == [2] and set(results) == {"a", "b"} and all(isinstance(r, dict) for r in results.values())


def _sigterm_disposition(name):
    import os
    import signal

    return {"pid": os.getpid(), "default": signal.getsignal(signal.SIGTERM) == signal.SIG_DFL}


def test_pool_workers_exit_at_once_on_sigterm():
    """Under ``terminate_on_signals`` (the parent's SIGTERM raises) the workers forked for the pool
    have SIGTERM's default action, so that stopping the pool ends them at once: the handler they
    would inherit runs only when the compiled code running returns.  ``on_start`` comes first."""
    from mipctl.taskpool import terminate_on_signals

    events = []
    tasks = [Task("sim", "a", priority=2.0), Task("sim", "b", priority=1.0)]
    with terminate_on_signals():
        execute(tasks, 2, lambda t: (_sigterm_disposition, (t.name,)),
                lambda t, res, exc: events.append(("done", t.name, exc if exc is not None else res)),
                on_start=lambda t: events.append(("start", t.name)))
    order = [(e[0], e[1]) for e in events]
    assert [name for kind, name in order if kind == "start"] == ["a", "b"]
    assert all(order.index(("start", n)) < order.index(("done", n)) for n in "ab"), order
    done = {e[1]: e[2] for e in events if e[0] == "done"}
    assert all(r["pid"] != _PARENT and r["default"] for r in done.values()), done


def _synthetic_metrics(approach: float | None):
    """Metrics (``mipctl.metrics.summarize``) of a made-up 100 s run that starts at the paper's x(0),
    5.1 m from the target: it stays there (``approach`` None) or comes to ``approach`` m of the target
    at 50 s and stays there."""
    from types import SimpleNamespace

    from mipctl import PAPER_X0, metrics as M

    t = np.linspace(0.0, 100.0, 1001)
    s = np.tile(np.array(PAPER_X0, dtype=float), (t.size, 1))
    s[:, 3:] = 0.0
    if approach is not None:
        w = np.clip((t - 40.0) / 10.0, 0.0, 1.0)[:, None]
        s[:, :2] = (1 - w) * s[:, :2] + w * np.array([approach, 0.0])
    res = SimpleNamespace(t=t, states=s, torques=np.zeros((t.size, 2)), status="ok", t_end=100.0, meta={})
    return M.summarize(res, fraction=R.RULES["fraction"], near=R.RULES["near"], close=R.RULES["close"])


@pytest.mark.parametrize("approach", [None, 0.03])
def test_claim_and_finding_sentences_read_right_when_a_time_is_not_reached(approach):
    """Every claim's sentence and every finding when the robot never comes within 5 cm, or comes
    within 5 cm but never within 1 cm: "never ...", "does not stay ...", no "at not reached", no "—"
    for a number that does not exist."""
    from mipctl.reproduce.studies import findings, studies

    m = _synthetic_metrics(approach)
    assert m["t_first_1cm"] is None and m["t_stay_1cm"] is None
    assert (m["t_first_5cm"] is None) == (approach is None)
    specs, idx = R.plan_runs(R.make_config(True))
    runs = {k: {"metrics": copy.deepcopy(m)} for k in specs}
    data = {"runs": runs, "index": idx, "studies": studies(runs, idx, specs)}
    texts = [mm["why"] for c in R.evaluate_claims(runs, idx) for mm in c["models"].values()]
    texts += findings(data)["sentences"]
    assert len(texts) == 2 * len(R.CLAIMS) + 11   # integrated, homing, toward, k5 = k6, sampling per model; dt
    for text in texts:
        assert not re.search(r"\b(at|from|after|to|in)\b:? (not reached|never\b|—)", text), text
        assert "—" not in text, text
    why = {c["id"]: c["models"]["full"]["why"] for c in R.evaluate_claims(runs, idx)}
    if approach is None:
        assert why["C3"].startswith("never within 5 cm;")
        assert why["C4"].startswith("does not stay within 5 cm (nor 1 cm) of the target up to the end;")
        assert "and it never comes within 5 cm" in why["C8"]
    else:
        assert why["C3"].startswith(f"within 5 cm at {fmt(m['t_first_5cm'], ' s', 4)}, never within 1 cm;")
        assert why["C4"].startswith(f"stays within 5 cm from {fmt(m['t_stay_5cm'], ' s', 4)} and does not stay "
                                    "within 1 cm up to the end;")
