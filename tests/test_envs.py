"""The Gymnasium environment mipctl/PointStabilize-v0 and its vectorised twin."""

import math
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

import mipctl  # noqa: E402
import mipctl.envs  # noqa: E402,F401
from mipctl.envs import PointStabilizeEnv, PointStabilizeVectorEnv  # noqa: E402

ENV_ID = "mipctl/PointStabilize-v0"
ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_env_checker_passes_with_warnings_as_errors(render_mode):
    env = gym.make(ENV_ID, render_mode=render_mode)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    env.close()


def test_spaces_are_bounded_and_registered():
    env = gym.make(ENV_ID)
    u = env.unwrapped
    assert isinstance(u, PointStabilizeEnv)
    for space in (env.observation_space, env.action_space):
        assert np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))
    assert env.action_space.shape == (2,) and env.observation_space.shape == (8,)
    assert gym.spec(ENV_ID).vector_entry_point.endswith("PointStabilizeVectorEnv")
    with pytest.raises(ValueError, match="alpha_limit"):
        PointStabilizeEnv(alpha_limit=2.0)


def test_observation_is_the_state_in_the_goal_frame():
    env = PointStabilizeEnv(goal=(1.0, 2.0, 0.5))
    s = np.array([1.0 + 0.3, 2.0 - 0.4, 2.0, 0.1, -0.2, 0.3, -0.4])
    obs, info = env.reset(seed=0, options={"state": s})
    # by hand: rotate the offset by -θ_d
    c, sn = math.cos(0.5), math.sin(0.5)
    expect = [c * 0.3 + sn * -0.4, -sn * 0.3 + c * -0.4, math.sin(1.5), math.cos(1.5), 0.1, -0.2, 0.3, -0.4]
    np.testing.assert_allclose(obs, expect, atol=1e-6)
    np.testing.assert_allclose(info["state"], s)
    assert info["distance"] == pytest.approx(0.5) and info["heading_error"] == pytest.approx(1.5)
    # far-away states are clipped into the (finite) observation space
    obs, _ = env.reset(options={"state": [50.0, 0, 0, 0, 80.0, 0, 0]})
    assert env.observation_space.contains(obs)


def test_step_is_rk4_of_the_full_model():
    env = PointStabilizeEnv(dt=0.02, substeps=10)
    s0 = np.array([0.5, -0.2, 0.3, 0.05, 0.1, 0.2, -0.3])
    env.reset(options={"state": s0})
    action = np.array([0.2, -0.1], dtype=np.float32)
    obs, reward, terminated, truncated, info = env.step(action)
    tau = env.torque_limit * action.astype(float)
    ref = mipctl.simulate(s0, model="full", controller=lambda t, s: tau, duration=0.02, dt=0.002)
    np.testing.assert_allclose(info["state"], ref.final_state, rtol=0, atol=1e-12)
    assert 0.0 < reward <= 1.0 and not terminated and not truncated


def test_fall_terminates_and_time_truncates():
    env = PointStabilizeEnv(alpha_limit=0.8)
    env.reset(options={"state": [0, 0, 0, 0.3, 0, 0, 0]})
    for k in range(100):
        obs, reward, terminated, truncated, info = env.step(np.zeros(2, np.float32))
        if terminated:
            break
    assert terminated and not truncated and abs(info["state"][3]) >= 0.8 and k < 30
    # a balancing controller survives to the time limit
    env = PointStabilizeEnv(max_episode_seconds=1.0)
    obs, info = env.reset(options={"state": [0.5, 0.2, 0.3, 0.05, 0, 0, 0]})
    ctrl = mipctl.PaperController()
    for k in range(1000):
        a = env.action_from_torque(ctrl(0.0, info["state"]))
        obs, reward, terminated, truncated, info = env.step(a)
        if terminated or truncated:
            break
    assert truncated and not terminated and k + 1 == 50


def test_vector_env_equals_single_envs_step_for_step():
    kw = dict(alpha_limit=0.3, max_episode_seconds=0.4, noise=0.1)  # short episodes: autoresets
    n = 4
    venv = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **kw)
    assert isinstance(venv.unwrapped if hasattr(venv, "unwrapped") else venv, PointStabilizeVectorEnv)
    sync = gym.vector.SyncVectorEnv([lambda: PointStabilizeEnv(**kw) for _ in range(n)])
    obs_v, info_v = venv.reset(seed=7)
    obs_s, info_s = sync.reset(seed=7)
    np.testing.assert_allclose(obs_v, obs_s, rtol=0, atol=1e-6)
    np.testing.assert_allclose(info_v["state"], info_s["state"], rtol=0, atol=1e-12)
    rng = np.random.default_rng(3)
    ends = 0
    for _ in range(120):
        a = rng.uniform(-0.3, 0.3, size=(n, 2)).astype(np.float32)
        ov, rv, tv, uv, iv = venv.step(a)
        os_, rs, ts, us, is_ = sync.step(a)
        np.testing.assert_allclose(ov, os_, rtol=0, atol=1e-5)
        np.testing.assert_allclose(rv, rs, rtol=1e-9, atol=1e-12)
        np.testing.assert_array_equal(tv, ts)
        np.testing.assert_array_equal(uv, us)
        np.testing.assert_allclose(iv["state"], is_["state"], rtol=1e-9, atol=1e-9)
        ends += int(np.sum(tv | uv))
    assert ends >= 8  # the comparison went through several autoresets
    venv.close()
    sync.close()


def test_rgb_render_draws_the_robot():
    env = PointStabilizeEnv(render_mode="rgb_array")
    env.reset(seed=1)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 10  # not a blank image
    env.close()


def test_example_prints_the_mean_return():
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "gym_posture.py"), "--episodes", "1",
                          "--seconds", "2"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "mean return" in out.stdout


def test_vector_env_with_realism_equals_single_envs():
    """The realism chain (observation noise, a one-step action delay, torque limit, friction,
    per-episode mismatch) in the vector env = single envs seeded the same way."""
    R = mipctl.Realism(sampling=None, delay=0.02, seed=5)
    kw = dict(alpha_limit=0.3, max_episode_seconds=0.3, noise=0.1, realism=R)
    n = 3
    venv = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **kw)
    sync = gym.vector.SyncVectorEnv([lambda: PointStabilizeEnv(**kw) for _ in range(n)])
    ideal = gym.vector.SyncVectorEnv([lambda: PointStabilizeEnv(**{**kw, "realism": None}) for _ in range(n)])
    ov, _ = venv.reset(seed=7)
    os_, _ = sync.reset(seed=7)
    oi, _ = ideal.reset(seed=7)
    np.testing.assert_allclose(ov, os_, rtol=0, atol=1e-6)
    assert np.abs(ov - oi).max() > 1e-5              # the observation is noisy
    rng = np.random.default_rng(4)
    ends, diff = 0, 0.0
    for _ in range(60):
        a = rng.uniform(-0.3, 0.3, size=(n, 2)).astype(np.float32)
        ov, rv, tv, uv, iv = venv.step(a)
        os_, rs, ts, us, is_ = sync.step(a)
        _, _, _, _, ii = ideal.step(a)
        np.testing.assert_allclose(ov, os_, rtol=0, atol=1e-5)
        np.testing.assert_array_equal(tv, ts)
        np.testing.assert_allclose(iv["state"], is_["state"], rtol=1e-9, atol=1e-9)
        diff = max(diff, float(np.abs(iv["state"] - ii["state"]).max()))
        ends += int(np.sum(tv | uv))
    assert ends >= 3 and diff > 1e-4
    with pytest.raises(ValueError, match="sampling"):
        PointStabilizeEnv(realism=mipctl.Realism())
    venv.close()
    sync.close()
    ideal.close()


@pytest.mark.parametrize("action, needle", [
    (np.zeros(3), "action: must have shape (2,)"),
    ([np.nan, 0.0], "action: must be finite"),
    ([0.0, np.inf], "action: must be finite"),
    ("ab", "action 'ab': must be numbers"),
])
def test_a_bad_action_is_refused_not_taken_for_a_fall(action, needle):
    env = PointStabilizeEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=re.escape(needle)):
        env.step(action)
    # the episode goes on: the refused action changed nothing
    obs, reward, terminated, truncated, info = env.step(np.zeros(2))
    assert np.all(np.isfinite(info["state"])) and not terminated
    venv = PointStabilizeVectorEnv(num_envs=3)
    venv.reset(seed=0)
    bad = np.zeros((3, 2))
    bad[1, 0] = np.nan
    with pytest.raises(ValueError, match="action of robot 1: must be finite"):
        venv.step(bad)
    with pytest.raises(ValueError, match=re.escape("action: must have shape (3, 2)")):
        venv.step(np.zeros((2, 2)))


@pytest.mark.parametrize("make", [lambda: PointStabilizeEnv(), lambda: PointStabilizeVectorEnv(num_envs=2)])
def test_an_unknown_reset_option_is_refused(make):
    env = make()
    with pytest.raises(ValueError, match="options\\['stat'\\]: not an option of reset"):
        env.reset(seed=0, options={"stat": np.zeros(7)})
    env.reset(seed=0, options={"goal": (1.0, 0.0, 0.0)})   # the known ones work


def test_delay_ring_by_hand():
    """The delay ring (one definition, _kernels.realism.delayed_slot): hand-counted slots, and
    the environment's delayed action = the ideal environment's action two steps later (zero
    torque for the first two steps of every episode)."""
    from mipctl._kernels.realism import delayed_slot, ring_slot

    # sampled every 2 steps, delayed 3 steps, a ring of 3 // 2 + 2 = 3 slots
    got = [delayed_slot(k, 3, 2, 3) for k in range(12)]
    assert [bool(a) for _, a in got] == [False] * 3 + [True] * 9
    assert [int(s) for s, _ in got[3:]] == [0, 0, 1, 1, 2, 2, 0, 0, 1]
    assert [int(ring_slot(j, 3)) for j in range(6)] == [0, 1, 2, 0, 1, 2]
    only_delay = mipctl.Realism(sampling=None, delay=0.04, noise=None, saturation=None, friction=None, mismatch=None)
    env, ideal = PointStabilizeEnv(realism=only_delay), PointStabilizeEnv()
    rng = np.random.default_rng(0)
    s0 = [0.2, -0.1, 0.3, 0.05, 0.0, 0.1, 0.0]
    for _ in range(2):   # the second episode starts with an empty ring again
        env.reset(options={"state": s0})
        ideal.reset(options={"state": s0})
        acts = rng.uniform(-0.5, 0.5, (8, 2))
        shifted = np.vstack([np.zeros((2, 2)), acts[:-2]])
        for a, b in zip(acts, shifted):
            *_, info = env.step(a)
            *_, info_ideal = ideal.step(b)
            np.testing.assert_array_equal(info["state"], info_ideal["state"])


def test_envs_parts_use_each_other_through_public_names():
    """No object of mipctl.envs reaches into another's private attributes (``x._name`` with x
    not ``self``); every module at most 450 lines, every function at most 80."""
    import ast

    for path in sorted((ROOT / "src" / "mipctl" / "envs").glob("*.py")):
        text = path.read_text(encoding="utf-8")
        assert len(text.splitlines()) <= 450, path.name
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
                owner = node.value.id if isinstance(node.value, ast.Name) else ast.unparse(node.value)
                assert owner in ("self", "cls"), f"{path.name}:{node.lineno}: {owner}.{node.attr}"
            if isinstance(node, ast.FunctionDef):
                assert node.end_lineno - node.lineno + 1 <= 80, f"{path.name}: {node.name}"


@pytest.mark.parametrize("make, options, needle", [
    (lambda: PointStabilizeVectorEnv(num_envs=2), {"goal": np.zeros(4)}, "options['goal']"),
    (lambda: PointStabilizeVectorEnv(num_envs=2), {"state": np.zeros((3, 7))}, "options['state']"),
    (lambda: PointStabilizeEnv(), {"goal": "ab"}, "options['goal'] = 'ab': must be 3 finite numbers"),
])
def test_a_badly_shaped_reset_option_is_refused_in_the_error_family(make, options, needle):
    with pytest.raises(mipctl.EnvError, match=re.escape(needle)):
        make().reset(seed=0, options=options)
