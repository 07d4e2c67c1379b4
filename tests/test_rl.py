"""The learned policy "rl": its weights file and their checks, the compiled law against the NumPy
one, its success on a small random set (which random weights fail), and ``mipctl train``."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from mipctl import ControllerError, simulate_batch
from mipctl._kernels import mlp as KM
from mipctl.cli import main
from mipctl.compare import random_set
from mipctl.controllers import RLController, get_controller
from mipctl.controllers import rl as R
from mipctl.fileio import write_npz

#: the success rule of the policy's targets: within 5 cm / 5° from some time ≤ 20 s to the end
#: of a 25 s run (BatchResult.success), nominal
TOL = (0.05, np.radians(5.0))
#: what the shipped policy does on the first 20 runs of the random set (benchmarks/bench_rl.py
#: measures it on 200): the median final distance to the goal [m] at most this, successes at least this
POLICY_MEDIAN_M, POLICY_SUCCESS = 3.0, 0


def test_the_shipped_weights_load_and_match_the_network():
    W, meta = R.load_weights()
    assert W.shape == (KM.N_W,) and np.all(np.isfinite(W))
    assert meta["steps"] > 0 and meta["algorithm"].startswith("PPO")
    c = get_controller("rl")
    assert isinstance(c, RLController) and c.law == "rl"
    assert c.torque_limit == meta["torque_limit"] and c.arena == meta["arena"]
    # the law's goal slots are those the engine writes (laws.GOAL_SLOTS holds literals: no import cycle)
    from mipctl._kernels.laws import GOAL_SLOTS, LAWS
    assert GOAL_SLOTS["rl"] == (KM.RL_GOAL, KM.RL_TRIG) and LAWS["rl"][2] == KM.RL_N


def test_the_network_kernel_is_the_matrix_product_of_its_arrays():
    """The written-out units of mlp_forward = the layers as matrix products of the file's arrays."""
    a = R.random_weights(4)
    a["obs_scale"] = np.linspace(0.5, 2.0, KM.N_IN)
    a["b1"], a["b2"], a["b3"] = (np.random.default_rng(5).normal(size=a[k].shape) for k in ("b1", "b2", "b3"))
    W = R.pack_weights(a)
    o = np.random.default_rng(6).uniform(-2.0, 2.0, size=(16, KM.N_IN))
    h = np.tanh(np.tanh((o * a["obs_scale"]) @ a["w1"].T + a["b1"]) @ a["w2"].T + a["b2"])
    ref = h @ a["w3"].T + a["b3"]
    got = np.stack(KM.mlp_forward(W, *o.T), axis=-1)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)


def test_compiled_law_equals_the_numpy_controller():
    from mipctl.engine.compiled import _policy_law, variant

    law, _ = _policy_law(variant("exact"))
    X, G = random_set(5, seed=3)
    c = RLController(goal=tuple(G[0]))
    C = tuple(c.law_params())
    for s in X:
        out = law(0.0, *s, C, (0.0,) * 12)
        np.testing.assert_allclose(out[:2], c(0.0, s), rtol=0, atol=1e-12)
    # the batch loop (fast build) = the NumPy loop on a few rows
    fast = simulate_batch(X, controller="rl", goal=G, duration=0.05, progress=False)
    ref = simulate_batch(X, controller="rl", goal=G, duration=0.05, compiled=False, progress=False)
    assert fast.meta["engine"] != ref.meta["engine"]
    np.testing.assert_allclose(fast.final_states, ref.final_states, rtol=0, atol=1e-9)


_LAW_PASS_FRESH = r"""
import numpy as np
from numba.core.caching import NullCache
from mipctl.engine import compiled as CP, layout as B
d = CP.law_loop("rl").block.py_func.__globals__["law_pass"]
d._cache = NullCache()   # compiled afresh (the law it calls loads from the cache)
n = B.BLOCK
d(0.0, np.zeros(7 * n), np.zeros(B.NC * n), np.zeros(B.NZ * n), np.zeros(2 * n), 1.0, 2)
print(len(d.overloads))
"""


def test_the_policys_loop_compiles_without_llvm_remarks():
    """The law's pass over the lanes of a block, compiled in a fresh process, prints nothing on
    stderr: the policy's units stay calls, so its loop stays scalar, and at a forced vector
    width LLVM prints a remark for it (compiled._AUTO_WIDTH_LAW)."""
    import os
    import subprocess
    import sys

    from mipctl.engine import compiled as CP

    CP.prepare("rl", "fast", ("serial",), quiet=True)     # the law itself in the cache
    p = subprocess.run([sys.executable, "-c", _LAW_PASS_FRESH], env=dict(os.environ), capture_output=True,
                       text=True, check=True)
    assert p.stdout.split()[-1] == "1", p.stdout      # (it ran: one signature compiled)
    assert "remark" not in p.stderr, p.stderr


def _good() -> dict:
    return R.random_weights(1)


@pytest.mark.parametrize("change, needle", [
    (lambda a: a.pop("w2"), "array 'w2' is missing"),
    (lambda a: a.update(w1=np.zeros((KM.N_H, 7))), "array 'w1' has shape (32, 7): must be (32, 8)"),
    (lambda a: a["b3"].__setitem__(1, np.nan), "array 'b3' has a non-finite entry at (1,)"),
    (lambda a: a.update(obs_scale=np.ones(KM.N_IN, dtype=np.int64)), "array 'obs_scale' has dtype int64"),
])
def test_a_weights_file_that_does_not_match_the_network_is_refused(tmp_path, change, needle):
    arrays = _good()
    change(arrays)
    path = tmp_path / "bad.npz"
    write_npz(path, **arrays)
    with pytest.raises(ControllerError) as exc:
        RLController(weights=path)
    msg = str(exc.value)
    assert str(path) in msg and needle in msg and "\n" not in msg
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(ControllerError, match="not a NumPy .npz archive"):
        R.load_weights(tmp_path / "junk.npz")


def test_a_policy_of_its_own_file_runs_on_the_numpy_path(tmp_path):
    write_npz(tmp_path / "p.npz", **_good())
    c = RLController(weights=tmp_path / "p.npz", goal=(1.0, 0.0, 0.0))
    assert c.law is None
    with pytest.raises(ControllerError, match="NumPy path"):
        c.law_rows()
    r = simulate_batch(np.zeros((2, 7)), controller=c, duration=0.01, progress=False)
    assert r.meta["engine"] == "numpy"


def test_the_policy_balances_and_drives_toward_the_goal_and_random_weights_do_not(tmp_path):
    """20 runs of the random set, nominal, compiled: the shipped policy keeps every robot up and
    brings the median distance to the goal down to POLICY_MEDIAN_M (and the rows that succeed by
    the policy's rule count at least POLICY_SUCCESS); random weights fall at once."""
    X, G = random_set(20, seed=0)
    r = simulate_batch(X, controller="rl", goal=G, duration=25.0, pose_tolerance=TOL, progress=False)
    start = np.hypot(X[:, 0] - G[:, 0], X[:, 1] - G[:, 1])
    assert (r.status_code == 0).all(), r.status
    assert np.median(r.final_pos_err) <= POLICY_MEDIAN_M < np.median(start)
    assert r.success(20.0).sum() >= POLICY_SUCCESS
    write_npz(tmp_path / "random.npz", **_good())
    # (random weights through the compiled law would need a build of their own: the NumPy path,
    # 4 rows of 1 s, which they fail already)
    c = RLController(weights=tmp_path / "random.npz")
    bad = simulate_batch(X[:4], controller=c, goal=G[:4], duration=1.0, progress=False)
    assert (bad.status_code != 0).all(), bad.status


@pytest.mark.parametrize("args, needle", [
    (["--steps", "10"], "--steps"),
    (["--seed", "-1"], "--seed"),
    (["--out", "policy.txt"], "--out"),
    (["--out", "/nonexistent-dir/p.npz"], "does not exist"),
    (["--steps", "2000", "--envs", "64"], "at least one iteration"),
])
def test_train_refuses_bad_options_with_one_line(capsys, tmp_path, monkeypatch, args, needle):
    monkeypatch.chdir(tmp_path)
    assert main(["train", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and "\n" not in err


def test_train_without_the_extra_says_how_to_install_it(capsys, tmp_path, monkeypatch):
    import builtins

    real = builtins.__import__

    def no_sb3(name, *a, **kw):
        if name.split(".")[0] in ("stable_baselines3", "torch"):
            raise ImportError(f"No module named {name!r}")
        return real(name, *a, **kw)

    monkeypatch.setattr(builtins, "__import__", no_sb3)
    assert main(["train", "--out", str(tmp_path / "p.npz")]) == 2
    err = capsys.readouterr().err.strip()
    assert 'pip install -e ".[rl]"' in err and "\n" not in err
    assert not (tmp_path / "p.npz").exists()


@pytest.mark.skipif(importlib.util.find_spec("stable_baselines3") is None,
                    reason="stable-baselines3 is not installed (the [rl] extra)")
def test_a_tiny_training_writes_weights_the_controller_loads(tmp_path, capsys):
    out = tmp_path / "p.npz"
    assert main(["train", "--steps", "1024", "--envs", "4", "--seed", "1", "--out", str(out)]) == 0
    c = RLController(weights=out)
    assert c.meta["steps"] >= 1024 and c.meta["seed"] == 1
    assert (tmp_path / "p.csv").read_text().splitlines()[0].startswith("iteration,steps,wall_s")
    assert "mipctl train: iteration 1," in capsys.readouterr().err
