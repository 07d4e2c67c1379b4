"""Sweeps: config, expansion, chunked Parquet output, resume, refusal, Dask, ROA plots."""

import json

import numpy as np
import pytest

from mipctl.batch import simulate_batch
from mipctl.cli import main
from mipctl.sweep import (MANIFEST, SweepError, expand, load_config, parse_config, read_sweep, run_sweep)

CONFIG = """
[run]
model = "full"
duration = 0.3
dt = 0.001
tolerances = [0.5, 0.1]

[sample]
kind = "grid"
chunk_size = 4

[initial]
x = {min = -1.0, max = 1.0, num = 3}
y = [0.0, 0.5]
alpha = {min = -0.2, max = 0.2, num = 2}
alpha_dot = [-0.5, 0.5]
theta = 0.3

[gains]
k5 = 0.01
"""

RANDOM = """
[run]
duration = 0.2
[sample]
kind = "random"
n = 10
seed = 3
chunk_size = 4
[initial]
x = {min = -1.0, max = 1.0}
alpha = {min = -0.3, max = 0.3}
[gains]
k1 = [0.5, 1.0, 2.0]
[params]
M_b = {min = 3.5, max = 4.3}
"""


@pytest.fixture
def cfg_file(tmp_path):
    p = tmp_path / "sweep.toml"
    p.write_text(CONFIG)
    return p


def test_expand_grid_order(cfg_file):
    cfg = load_config(cfg_file)
    cols = expand(cfg)
    assert len(cols["run"]) == 3 * 2 * 2 * 2 == 24
    # the first varying quantity changes slowest
    assert list(cols["x0"][:8]) == [-1.0] * 8 and cols["x0"][8] == 0.0
    assert list(cols["alpha_dot0"][:2]) == [-0.5, 0.5]
    assert np.all(cols["theta0"] == 0.3) and np.all(cols["k5"] == 0.01)
    part = expand(cfg, 5, 9)
    for k in cols:
        np.testing.assert_array_equal(part[k], cols[k][5:9])


def test_random_sample_reproducible_and_chunk_independent(tmp_path):
    cfg = parse_config(__import__("tomllib").loads(RANDOM))
    a = expand(cfg)
    b = expand(cfg)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    part = expand(cfg, 3, 7)
    for k in a:
        np.testing.assert_array_equal(part[k], a[k][3:7])
    assert set(np.unique(a["k1"])) <= {0.5, 1.0, 2.0}
    assert np.all((a["p_M_b"] >= 3.5) & (a["p_M_b"] <= 4.3))
    assert len(np.unique(a["x0"])) == 10


@pytest.mark.parametrize("text, msg", [
    ("[bogus]\na = 1", "unknown section"),
    ("[run]\ndt = -1", "dt"),
    ("[initial]\nx = {min = 1, max = 0, num = 2}", "max"),
    ("[initial]\nx = {min = 0, max = 1}", "num"),
    ("[initial]\nalpha = [0.0, 2.0]", "pi/2"),
    ("[initial]\nspeed = 1", "unknown name"),
    ("[gains]\nk1 = 0", "k1..k4"),
    ("[sample]\nkind = \"random\"", "n ="),
])
def test_bad_configs(text, msg):
    with pytest.raises(SweepError, match=msg):
        parse_config(__import__("tomllib").loads(text))


def _reference(cfg):
    from mipctl.sweep.rows import batch_inputs

    args = batch_inputs(cfg, expand(cfg))
    X0 = args.pop("X0")
    return simulate_batch(X0, **args)


def test_local_sweep_resume_and_refusals(cfg_file, tmp_path):
    out = tmp_path / "out"
    cfg = load_config(cfg_file)
    rep = run_sweep(cfg, out, progress=False)
    assert rep.n_runs == 24 and rep.n_chunks == 6 and rep.computed == list(range(6))
    cols = read_sweep(out)
    ref = _reference(cfg)
    np.testing.assert_array_equal(cols["run"], np.arange(24))
    np.testing.assert_allclose(cols["final_x"], ref.final_states[:, 0], rtol=0, atol=0)
    assert list(cols["status"]) == list(ref.status)
    manifest = json.loads((out / MANIFEST).read_text())
    assert manifest["config_hash"] == cfg.hash and manifest["chunk_size"] == 4

    # resume: only the missing chunk is recomputed
    (out / "chunk-000002.parquet").unlink()
    seen = []
    rep2 = run_sweep(cfg, out, progress=False, on_chunk=seen.append)
    assert seen == [2] and rep2.computed == [2] and rep2.skipped == 5
    cols2 = read_sweep(out)
    for k in cols:
        np.testing.assert_array_equal(cols2[k], cols[k])
    # nothing left to do
    assert run_sweep(cfg, out, progress=False).computed == []

    # a different config, or another chunk size, is refused
    other = load_config(cfg_file)
    other.data["run"]["duration"] = 0.4
    with pytest.raises(SweepError, match="different config"):
        run_sweep(other, out, progress=False)
    with pytest.raises(SweepError, match="chunk-size"):
        run_sweep(cfg, out, chunk_size=5, progress=False)
    # an unreadable chunk is recomputed, with a warning naming it
    (out / "chunk-000001.parquet").write_bytes(b"not parquet")
    warned = []
    assert run_sweep(cfg, out, progress=False, on_warning=warned.append).computed == [1]
    assert len(warned) == 1 and "chunk-000001.parquet: unreadable" in warned[0]
    for k in cols:
        np.testing.assert_array_equal(read_sweep(out)[k], cols[k])
    # a non-empty directory that is not a sweep is refused
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "x.txt").write_text("x")
    with pytest.raises(SweepError, match="not empty"):
        run_sweep(cfg, junk, progress=False)


def test_cli_sweep_roa_and_exit_codes(cfg_file, tmp_path, capsys):
    out = tmp_path / "cli"
    png = tmp_path / "roa.png"
    assert main(["sweep", str(cfg_file), "--out", str(out), "--no-progress", "--roa", str(png)]) == 0
    assert png.stat().st_size > 10_000
    assert "24 runs in 6 chunks (6 computed" in capsys.readouterr().out
    assert main(["sweep", str(cfg_file), "--out", str(out), "--no-progress"]) == 0
    assert "(0 computed, 6 already done" in capsys.readouterr().out
    other = tmp_path / "other.toml"
    other.write_text(CONFIG.replace("duration = 0.3", "duration = 0.2"))
    assert main(["sweep", str(other), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "different config" in err
    assert main(["sweep", str(tmp_path / "missing.toml"), "--no-progress"]) == 2


def test_dask_cluster_equals_local(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    cfg = parse_config(__import__("tomllib").loads(RANDOM))
    local = tmp_path / "local"
    run_sweep(cfg, local, progress=False)
    with distributed.LocalCluster(n_workers=2, processes=False, threads_per_worker=1,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        rep = run_sweep(cfg, tmp_path / "dask", dask=client, progress=False)
        assert sorted(rep.computed) == [0, 1, 2]
        # also by address, resuming after a lost chunk
        (tmp_path / "dask" / "chunk-000001.parquet").unlink()
        rep2 = run_sweep(cfg, tmp_path / "dask", dask=cluster.scheduler_address, progress=False)
        assert rep2.computed == [1]
    a, b = read_sweep(local), read_sweep(tmp_path / "dask")
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])


def test_dask_two_clients_same_sweep_at_once(tmp_path):
    """Two clients running the same sweep on one cluster do not share its scattered config:
    with a content-hashed key, one client releasing it dropped the other's ("lost
    dependencies")."""
    distributed = pytest.importorskip("dask.distributed")
    from concurrent.futures import ThreadPoolExecutor

    cfg = parse_config(__import__("tomllib").loads(RANDOM.replace("n = 10", "n = 24")))
    with distributed.LocalCluster(n_workers=2, processes=False, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        def one(i):
            return run_sweep(cfg, tmp_path / f"d{i}", dask=cluster.scheduler_address, progress=False)

        with ThreadPoolExecutor(4) as pool:
            reps = list(pool.map(one, range(8)))
    assert all(sorted(r.computed) == list(range(6)) for r in reps)
    first = read_sweep(tmp_path / "d0")
    for i in range(1, 8):
        other = read_sweep(tmp_path / f"d{i}")
        for k in first:
            np.testing.assert_array_equal(first[k], other[k])


def test_roa_maps(tmp_path):
    from mipctl.roa import grid_map, plot_roa, success_and_time

    cols = {"x0": np.array([0.0, 1.0, 0.0, 1.0]), "y0": np.array([0.0, 0.0, 1.0, 1.0]),
            "status": np.array(["ok", "fell", "ok", "ok"]), "t_settle_0.1": np.array([1.0, np.nan, np.nan, 3.0])}
    ok, t = success_and_time(cols)
    assert list(ok) == [True, False, False, True]
    ux, uy, Z = grid_map(cols["x0"], cols["y0"], ok.astype(float))
    np.testing.assert_array_equal(Z, [[1.0, 0.0], [0.0, 1.0]])
    assert plot_roa(cols, tmp_path / "m.png").stat().st_size > 5000
    with pytest.raises(ValueError, match="varies"):
        plot_roa({**cols, "y0": np.zeros(4)}, tmp_path / "n.png")


REALISM = """
[run]
controller = "posture"
duration = 0.6
control_period = 0.005
friction = [0.01, 0.03]
{extra}
[sample]
kind = "grid"
chunk_size = 3
[initial]
x = [-1.0, 0.5, 1.0]
y = [0.5, -0.5]
alpha = 0.1
[goal]
x = 0.3
theta = 0.5
"""


def _realism_sweep(tmp_path, name, extra=""):
    import tomllib

    cfg = parse_config(tomllib.loads(REALISM.format(extra=extra)))
    run_sweep(cfg, tmp_path / name, progress=False)
    return read_sweep(tmp_path / name)


def test_sweep_friction_equals_single_runs(tmp_path):
    """Friction in a sweep config: each row equals mipctl.simulate with the same friction."""
    import mipctl

    data = _realism_sweep(tmp_path, "fric")
    assert len(data["run"]) == 6
    for i in range(6):
        x0 = [data["x0"][i], data["y0"][i], 0.0, 0.1, 0.0, 0.0, 0.0]
        r = mipctl.simulate(x0, controller="posture", goal=(0.3, 0.0, 0.5), duration=0.6,
                            realism=mipctl.Realism.ideal().replace(sampling=0.005, friction=(0.01, 0.03)))
        final = [data[f"final_{k}"][i] for k in mipctl.STATE_NAMES]
        np.testing.assert_allclose(final, r.final_state, rtol=0, atol=1e-9)


def test_sweep_noise_and_delay_are_seeded_and_matter(tmp_path):
    a = _realism_sweep(tmp_path, "a", "noise_std = 0.01\ndelay = 0.01\nnoise_seed = 4")
    b = _realism_sweep(tmp_path, "b", "noise_std = 0.01\ndelay = 0.01\nnoise_seed = 4")
    c = _realism_sweep(tmp_path, "c")
    np.testing.assert_array_equal(a["final_x"], b["final_x"])      # reproducible
    assert np.abs(a["final_x"] - c["final_x"]).max() > 1e-6        # and noise/delay change the runs


def test_sweep_noise_is_per_run_not_per_chunk(tmp_path):
    """A run's noise depends on (seed, run id) only: other chunk sizes give the same rows, bit
    for bit; another seed gives other rows everywhere (no chunk of seed 7 equals one of seed 8)."""
    import tomllib

    text = REALISM.format(extra="noise_std = 0.01\nnoise_seed = 7")
    rows = {}
    for cs in (2, 6):
        cfg = parse_config(tomllib.loads(text.replace("chunk_size = 3", f"chunk_size = {cs}")))
        run_sweep(cfg, tmp_path / f"cs{cs}", progress=False)
        rows[cs] = read_sweep(tmp_path / f"cs{cs}")
    np.testing.assert_array_equal(rows[2]["final_x"], rows[6]["final_x"])
    cfg8 = parse_config(tomllib.loads(text.replace("noise_seed = 7", "noise_seed = 8")
                                      .replace("chunk_size = 3", "chunk_size = 2")))
    run_sweep(cfg8, tmp_path / "s8", progress=False)
    other = read_sweep(tmp_path / "s8")
    for k in range(0, 6, 2):                        # chunk k/2 of seed 8 against every chunk of seed 7
        for j in range(0, 6, 2):
            assert not np.array_equal(other["final_x"][k:k + 2], rows[2]["final_x"][j:j + 2])


@pytest.mark.parametrize("extra, needle", [
    ("noise_std = [0.1, 0.2]", "noise_std"),
    ("delay = 0.007", "delay"),
    ("friction", "friction"),
])
def test_sweep_realism_config_errors(extra, needle):
    import tomllib

    text = REALISM.format(extra=extra) if extra != "friction" else \
        REALISM.format(extra="").replace("friction = [0.01, 0.03]", "friction = [0.1]")
    with pytest.raises(SweepError, match=needle):
        parse_config(tomllib.loads(text))


def test_roa_time_map_shows_empty_cells_distinctly():
    """Cells in which no run reached the target are grey (not blank), the time scale starts at 0
    and ends at the run length, cells are flat (no interpolation) and say reached/runs."""
    import matplotlib.colors as mcolors
    from matplotlib.collections import QuadMesh

    from mipctl.roa import NO_TARGET, roa_figure

    x = np.repeat([0.0, 1.0], 4)
    y = np.tile(np.repeat([0.0, 1.0], 2), 2)
    cols = {"x0": x, "y0": y, "status": np.array(["ok"] * 8), "t_end": np.full(8, 60.0),
            "t_settle_0.5": np.array([10.0, np.nan, np.nan, np.nan, 20.0, 30.0, np.nan, 40.0])}
    fig = roa_figure(cols, success="settled")
    ax_t = fig.axes[1]
    mesh = next(c for c in ax_t.collections if isinstance(c, QuadMesh))
    assert mesh.norm.vmin == 0 and mesh.norm.vmax == 60.0
    assert np.allclose(mesh.cmap.get_bad(), mcolors.to_rgba(NO_TARGET))
    Z = mesh.get_array()
    assert np.ma.is_masked(Z) and Z.mask.sum() == 1          # cell (x=0, y=1): no run got there
    assert sorted(np.ma.compressed(Z)) == [10.0, 25.0, 40.0]  # medians of the runs that got there
    labels = sorted(t.get_text() for t in ax_t.texts)
    assert labels == ["0/2", "1/2", "1/2", "2/2"]
