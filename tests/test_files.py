"""Files under attack: a failure at every write point (disk full, Ctrl-C, SIGTERM), a real full
file system, an immutable sidecar, run files that lie about their run, chunks and manifests of
sweeps tampered with, sweep configs refused before anything is written, an encoder and a
compiler that fail.  Nothing partial may be left and nothing wrong may be read as good."""

import base64
import errno
import json
import os
import re
import shutil
import subprocess
import tomllib
from pathlib import Path

import numpy as np
import pytest

import mipctl
from mipctl import Result
from mipctl.cli import main

SRC = Path(__file__).resolve().parents[1] / "src" / "mipctl"


def _run(n: int = 21, alpha=0.1, status: str = "ok", t=None) -> Result:
    """A hand-made run (nothing simulated): x moves from 0 to 1, α as given."""
    t = np.linspace(0.0, 0.2, n) if t is None else np.asarray(t, dtype=float)
    states = np.zeros((len(t), 7))
    states[:, 0] = np.linspace(0.0, 1.0, len(t))
    states[:, 3] = alpha
    return Result(t, states, np.zeros((len(t), 2)), status=status, t_end=float(t[-1]), meta={"model": "full"})


def _files(d: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())}


def _restore(d: Path, files: dict[str, bytes]) -> None:
    for p in d.iterdir():
        p.unlink()
    for name, data in files.items():
        (d / name).write_bytes(data)


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    return err[0]


# ------------------------------------------------------------------------------------ every write point
class Faults:
    """Counts the calls of :data:`mipctl.fileio.OPS` and makes the k-th one raise ``exc``."""

    def __init__(self, monkeypatch) -> None:
        from mipctl import fileio

        self.calls, self.at, self.exc = 0, None, None
        for name, real in vars(fileio.OPS).copy().items():
            monkeypatch.setattr(fileio.OPS, name, self._wrap(real))

    def _wrap(self, real):
        def op(*args):
            self.calls += 1
            if self.calls == self.at:
                raise self.exc
            return real(*args)
        return op

    def arm(self, at=None, exc=None) -> None:
        self.calls, self.at, self.exc = 0, at, exc


def _plan(shift: float):
    from mipctl.plan import Bounds
    from mipctl.plan.result import Plan

    t = np.linspace(0.0, 1.0, 5)
    states = np.zeros((5, 7))
    states[:, 0] = np.linspace(shift, 0.0, 5)
    return Plan(1.0, t, states, np.full((4, 2), 0.1), states[0], np.zeros(3), Bounds(), 4, mipctl.Params.paper(),
                "Solve_Succeeded", True, {})


def _chunk(d: Path, value: float) -> None:
    from mipctl.sweep.store import write_chunk

    write_chunk(d, 0, {"run": np.arange(3), "final_x": np.full(3, value)}, "0" * 64)


def _figure(d: Path, alpha: float) -> None:
    """A small figure through mipctl.fileio.write_figure, which every figure of the package is
    written by (test_every_writer_goes_through_fileio)."""
    from matplotlib.figure import Figure

    from mipctl.fileio import write_figure

    fig = Figure(figsize=(2, 1), dpi=50)
    fig.add_subplot().plot([0.0, alpha])
    write_figure(d / "f.png", fig)


#: writer -> (write the old files, write the new ones over them)
WRITERS = {
    "csv+sidecar": (lambda d: _run().to_csv(d / "r.csv"), lambda d: _run(alpha=0.2).to_csv(d / "r.csv")),
    "npz": (lambda d: _run().to_npz(d / "r.npz"), lambda d: _run(alpha=0.2).to_npz(d / "r.npz")),
    "plan csv+sidecar": (lambda d: _plan(1.0).save(d / "p.csv"), lambda d: _plan(2.0).save(d / "p.csv")),
    "figure": (lambda d: _figure(d, 0.1), lambda d: _figure(d, 0.3)),
    "sweep chunk": (lambda d: _chunk(d, 1.0), lambda d: _chunk(d, 2.0)),
}


@pytest.mark.parametrize("writer", list(WRITERS))
def test_a_failure_at_every_write_point_leaves_the_old_files(tmp_path, monkeypatch, writer):
    """ENOSPC at the k-th system call of the write, for every k: an OutputError naming the file,
    no temporary file, the old files byte for byte; SIGTERM there (a KeyboardInterrupt, as
    Ctrl-C): the same, and the interrupt goes on."""
    from mipctl import OutputError

    old, new = WRITERS[writer]
    old(tmp_path)
    before = _files(tmp_path)
    faults = Faults(monkeypatch)
    new(tmp_path)                    # a clean write: how many calls it makes, and that it changes the files
    n = faults.calls
    assert n >= 5 and _files(tmp_path).keys() == before.keys() and _files(tmp_path) != before
    for k in range(1, n + 1):
        for exc in (OSError(errno.ENOSPC, os.strerror(errno.ENOSPC)), mipctl.Terminated("signal 15")):
            _restore(tmp_path, before)
            faults.arm(k, exc)
            with pytest.raises(OutputError if isinstance(exc, OSError) else type(exc)) as info:
                new(tmp_path)
            if isinstance(exc, OSError):
                msg = str(info.value)
                assert "No space left on device" in msg and "\n" not in msg and str(tmp_path) in msg, msg
            assert _files(tmp_path) == before, (k, exc)


def test_every_writer_goes_through_fileio():
    """No module but mipctl.fileio writes a file itself (the lock files are locks, not data)."""
    pattern = re.compile(r"write_text\(|write_bytes\(|\.savefig\(|savez|os\.replace\(|os\.rename\(|"
                         r"open\([^)]*[\"'][wax]b?\+?[\"']")
    found = [f"{p.relative_to(SRC)}:{i}: {line.strip()}" for p in sorted(SRC.rglob("*.py")) if p.name != "fileio.py"
             for i, line in enumerate(p.read_text().splitlines(), 1)
             if pattern.search(line) and '"a+"' not in line]
    assert not found, "\n".join(found)


# ------------------------------------------------------------------------------------ real file systems
def _mount(d: Path, size: str) -> None:
    d.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(d)],
                      capture_output=True).returncode:
        pytest.skip("mount -t tmpfs is not permitted here (needs root): the real full-disk case cannot run")


@pytest.fixture
def small_fs(tmp_path):
    d = tmp_path / "fs"
    _mount(d, "2m")
    yield d
    subprocess.run(["umount", "-l", str(d)], check=False)


def test_a_full_filesystem_keeps_the_old_run(small_fs, capsys):
    good = small_fs / "good.csv"
    assert main(["simulate", "--duration", "0.5", "--out", str(good)]) == 0
    capsys.readouterr()
    before = _files(small_fs)
    assert main(["simulate", "--duration", "20", "--out", str(good)]) == 2     # about 5 MB of CSV on 2 MB
    line = _one_line(capsys)
    assert "No space left on device" in line and "good.csv" in line
    assert _files(small_fs) == before
    assert Result.load(good).t[-1] == 0.5


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_a_video_on_a_full_filesystem(tmp_path, capsys, suffix):
    pytest.importorskip("imageio_ffmpeg")
    run = tmp_path / "r.npz"
    _run(21).to_npz(run)
    d = tmp_path / "fs"
    _mount(d, "4k")
    try:
        assert main(["animate", str(run), "--out", str(d / f"a{suffix}"), "--fps", "25", "--no-progress"]) == 2
        line = _one_line(capsys)
        assert f"a{suffix}: cannot write" in line and "No space left on device" in line, line
        assert not list(d.iterdir())
    finally:
        subprocess.run(["umount", "-l", str(d)], check=False)


def test_a_failing_encoder_is_one_line(tmp_path, capsys, monkeypatch):
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    monkeypatch.setattr(imageio_ffmpeg, "get_ffmpeg_exe", lambda: shutil.which("false"))
    run = tmp_path / "r.npz"
    _run(21).to_npz(run)
    assert main(["animate", str(run), "--out", str(tmp_path / "a.mp4"), "--no-progress"]) == 2
    line = _one_line(capsys)
    assert "a.mp4: cannot write (ffmpeg exited with status 1" in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.npz"]


def test_an_immutable_sidecar_is_named_and_the_pair_stays(tmp_path, capsys):
    """Saving a run that fell over a good run whose sidecar cannot be replaced: exit 2 naming the
    sidecar, both old files kept (the old code replaced the CSV and kept the old sidecar: the
    fallen run then loaded as "ok")."""
    good = tmp_path / "r.csv"
    assert main(["simulate", "--duration", "0.5", "--out", str(good)]) == 0
    side = tmp_path / "r.csv.meta.json"
    if subprocess.run(["chattr", "+i", str(side)], capture_output=True).returncode:
        pytest.skip("chattr +i is not available here (needs root and a file system with attributes)")
    try:
        capsys.readouterr()
        before = _files(tmp_path)
        assert main(["simulate", "--duration", "0.5", "--x0", "0,0,0,1.4,3,0,0", "--out", str(good)]) == 2
        line = _one_line(capsys)
        assert "r.csv.meta.json: cannot write" in line, line
        assert _files(tmp_path) == before
    finally:
        subprocess.run(["chattr", "-i", str(side)], check=False)
    assert Result.load(good).status == "ok"


# ------------------------------------------------------------------------------------ run files that lie
def _fell(d: Path) -> Path:
    p = d / "fell.csv"
    _run(alpha=np.linspace(0.1, 1.6, 21), status="fell").to_csv(p)
    return p


def _no_sidecar(d):
    p = _fell(d)
    os.remove(f"{p}.meta.json")
    return p, "its sidecar fell.csv.meta.json is missing"


def _other_sidecar(d):
    p = _fell(d)
    _run().to_csv(d / "ok.csv")
    shutil.copy(d / "ok.csv.meta.json", f"{p}.meta.json")
    return p, "does not match its sidecar"


def _bad(kind: str, suffix: str, status="ok", alpha=0.1):
    t = np.arange(21) * 0.01
    if kind == "nan":
        t[7] = np.nan
    elif kind == "backwards":
        t[7] = t[5]
    elif kind == "inf":
        t[-1] = np.inf

    def make(d):
        p = d / f"{kind}{suffix}"
        r = _run(alpha=alpha, status=status, t=t)
        r.t_end = 0.2
        r.save(p)
        return p, {"nan": "t[7] = nan", "backwards": "t[7] = 0.05 after t[6]", "inf": "t[20] = inf",
                   "fell": "status 'ok', but |alpha| = 1.6 >= pi/2"}[kind]
    return make


LIES = {"fallen CSV without its sidecar": _no_sidecar, "the sidecar of another run": _other_sidecar,
        **{f"{k} t ({s})": _bad(k, s) for k in ("nan", "backwards", "inf") for s in (".csv", ".npz")},
        **{f"status ok, fell ({s})": _bad("fell", s, alpha=np.linspace(0.1, 1.6, 21)) for s in (".csv", ".npz")}}


@pytest.mark.parametrize("case", list(LIES))
def test_result_load_refuses_a_file_that_lies(tmp_path, capsys, case):
    from mipctl import ResultFileError

    p, needle = LIES[case](tmp_path)
    with pytest.raises(ResultFileError) as info:
        Result.load(p)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(str(p)) and needle in msg, msg
    # animate reads it the same way: one line naming the file and what is wrong
    assert main(["animate", str(p), "--out", str(tmp_path / "a.gif"), "--no-progress"]) == 2
    line = _one_line(capsys)
    assert str(p) in line and needle in line, line


@pytest.mark.parametrize("kind", ["nan", "backwards", "inf"])
def test_animate_refuses_times_that_are_not_times(tmp_path, kind):
    from mipctl import AnimationError
    from mipctl.animate import animate

    t = np.linspace(0.0, 0.2, 21)
    t[7] = {"nan": np.nan, "backwards": 0.0, "inf": np.inf}[kind]
    with pytest.raises(AnimationError, match=r"^run: t\[7\] = "):
        animate(_run(t=t), tmp_path / "a.gif")
    assert not list(tmp_path.iterdir())


# ------------------------------------------------------------------------------------ sweeps
SWEEP = "[run]\nduration = {duration}\ntolerances = [0.5]\n[sample]\nchunk_size = 1\n[initial]\nx = [0.0, 1.0]\n"


def _sweep(d: Path, duration: float = 0.05):
    from mipctl.sweep import parse_config, read_sweep, run_sweep

    cfg = parse_config(tomllib.loads(SWEEP.format(duration=duration)))
    run_sweep(cfg, d, progress=False)
    return cfg, read_sweep(d)


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory):
    root = tmp_path_factory.mktemp("sweeps")
    return root, _sweep(root / "a", 0.05), _sweep(root / "b", 0.1)


def _copy(sweeps, tmp_path) -> Path:
    root, _, _ = sweeps
    out = tmp_path / "a"
    shutil.copytree(root / "a", out)
    return out


def _refused_then_recomputed(cfg, out: Path, ref, chunk: int, why: str) -> None:
    """read_sweep refuses the bad chunk, naming it; a resume names it and computes it again."""
    from mipctl.sweep import SweepError, read_sweep, run_sweep

    name = f"chunk-{chunk:06d}.parquet: {why}"
    with pytest.raises(SweepError, match=re.escape(name)):
        read_sweep(out)
    warned = []
    assert run_sweep(cfg, out, progress=False, on_warning=warned.append).computed == [chunk]
    assert len(warned) == 1 and name in warned[0]
    np.testing.assert_array_equal(read_sweep(out)["final_x"], ref["final_x"])


def test_read_sweep_refuses_a_chunk_of_another_config(sweeps, tmp_path):
    root, (cfg, ref), _ = sweeps
    out = _copy(sweeps, tmp_path)
    shutil.copy(root / "b" / "chunk-000001.parquet", out / "chunk-000001.parquet")
    _refused_then_recomputed(cfg, out, ref, 1, "of a different config")


def test_a_chunk_with_damaged_schema_metadata_is_named_and_recomputed(sweeps, tmp_path):
    """One byte of the config hash inside the Arrow schema that Parquet's footer carries turned
    into a byte that is not UTF-8: the file still reads, its metadata does not decode."""
    import pyarrow.parquet as pq

    _, (cfg, ref), _ = sweeps
    out = _copy(sweeps, tmp_path)
    p = out / "chunk-000000.parquet"
    blob = pq.read_metadata(p).metadata[b"ARROW:schema"]
    raw = bytearray(base64.b64decode(blob))
    raw[raw.index(cfg.hash.encode())] = 0xFF
    data = p.read_bytes()
    assert data.count(blob) == 1
    p.write_bytes(data.replace(blob, base64.b64encode(bytes(raw))))
    _refused_then_recomputed(cfg, out, ref, 0, "its schema metadata does not decode")


@pytest.mark.parametrize("how", ["edited, its hashes kept", "a JSON list", "not JSON"])
def test_a_bad_manifest_is_refused(sweeps, tmp_path, how):
    from mipctl.sweep import MANIFEST, SweepError, read_sweep, run_sweep

    _, (cfg, _), _ = sweeps
    out = _copy(sweeps, tmp_path)
    m = out / MANIFEST
    if how == "a JSON list":
        m.write_text("[1, 2]")
    elif how == "not JSON":
        m.write_text("{")
    else:
        d = json.loads(m.read_text())
        d["config"]["run"]["duration"] = 0.1
        m.write_text(json.dumps(d))
    for call in (lambda: read_sweep(out), lambda: run_sweep(cfg, out, progress=False)):
        with pytest.raises(SweepError) as info:
            call()
        assert str(info.value).startswith(str(m)) and "\n" not in str(info.value), str(info.value)


@pytest.mark.parametrize("run, needle", [
    ({"tolerances": "[inf]"}, "tolerances"),
    ({"duration": "1e9"}, "duration = 1000000000.0"),
    ({"dt": "1e-320"}, "dt = 1e-320"),
    ({"duration": "2.0005"}, "duration = 2.0005: must be a whole multiple of dt"),
    ({"dt": "0.5"}, "shorter than one step of dt = 0.5"),
    ({"control_period": "1e308"}, "sampling.period = 1e+308: over 1e308 steps of dt = 0.001"),
    ({"control_period": "0.01", "delay": "1e308"}, "[run] delay = 1e+308: over 1e308 steps of control_period"),
])
def test_sweep_configs_refused_before_anything_is_written(tmp_path, capsys, run, needle):
    from mipctl.sweep import SweepError, parse_config

    keys = {"duration": "0.2", "tolerances": "[0.5]", **run}
    text = "[run]\n" + "".join(f"{k} = {v}\n" for k, v in keys.items()) + "[initial]\nx = [0.0, 1.0]\n"
    with pytest.raises(SweepError) as info:
        parse_config(tomllib.loads(text))
    assert needle in str(info.value) and "\n" not in str(info.value), str(info.value)
    f = tmp_path / "bad.toml"
    f.write_text(text)
    out = tmp_path / "out"
    assert main(["sweep", str(f), "--out", str(out), "--no-progress"]) == 2
    assert needle in _one_line(capsys)
    assert not out.exists()   # neither .lock nor _manifest.json: the corrected config can run there


@pytest.mark.parametrize("options, needle", [
    (["--tolerance", "0.3"], "--roa: tolerance 0.3: not in the sweep (have 0.5)"),
    (["--tolerance", "0.5"], "--roa: no (x0, y0) or (alpha0, alpha_dot0) pair varies in this sweep"),
])
def test_roa_options_refused_before_the_sweep_runs(tmp_path, capsys, monkeypatch, options, needle):
    import mipctl.batch

    def never(*a, **k):
        raise AssertionError("a chunk was computed before the --roa options were checked")
    monkeypatch.setattr(mipctl.batch, "simulate_batch", never)
    f = tmp_path / "c.toml"
    f.write_text(SWEEP.format(duration=0.05))
    out = tmp_path / "out"
    assert main(["sweep", str(f), "--out", str(out), "--roa", str(tmp_path / "roa.png"), *options,
                 "--no-progress"]) == 2
    assert needle in _one_line(capsys)
    assert not out.exists()


# ------------------------------------------------------------------------------------ C export
def test_a_failed_export_check_leaves_no_file(tmp_path, capsys, monkeypatch):
    if shutil.which("gcc") is None:
        pytest.skip("gcc not installed")
    import mipctl.export.cexport as cexport

    monkeypatch.setattr(cexport, "WARNING_FLAGS", (*cexport.WARNING_FLAGS, "-fno-such-option-of-gcc"))
    out = tmp_path / "fw"
    assert main(["export", "c", "--estimator", "cf", "--out", str(out), "--check"]) == 2
    assert "gcc failed" in _one_line(capsys)
    assert not out.exists() or not list(out.iterdir())


def test_npz_keeps_the_duty_estimates_and_safety_states(tmp_path):
    """A robot run's duty cycles, estimates and safety states survive to_npz/load; a safety
    array that is not a state code is refused."""
    r = _run(21)
    n = r.t.size
    duty = np.column_stack([np.linspace(-0.5, 0.5, n), np.linspace(0.2, -0.2, n)])
    safety = np.array([0] * 5 + [1] * 6 + [2] * 10, dtype=np.int8)
    est = r.states + 1e-3
    rr = Result(r.t, r.states, r.torques, status="ok", t_end=r.t_end, meta=r.meta, estimates=est, duty=duty,
                safety=safety)
    back = Result.load(rr.to_npz(tmp_path / "robot.npz"))
    np.testing.assert_array_equal(back.duty, duty)
    np.testing.assert_array_equal(back.safety, safety)
    np.testing.assert_array_equal(back.estimates, est)
    plain = Result.load(r.to_npz(tmp_path / "plain.npz"))        # no robot chain: NaN duty, no safety
    assert np.isnan(plain.duty).all() and plain.duty.shape == (n, 2) and plain.safety is None
    bad = Result(r.t, r.states, r.torques, status="ok", t_end=r.t_end, meta=r.meta, duty=duty,
                 safety=np.full(n, 7, dtype=np.int8))
    with pytest.raises(mipctl.ResultFileError, match="bad.npz"):
        Result.load(bad.to_npz(tmp_path / "bad.npz"))
