"""``mipctl train``: train the learned policy ``"rl"`` with PPO (stable-baselines3) on
``mipctl/PointStabilize-v0`` and write its weights as the ``.npz`` the controller loads.

Needs the ``[rl]`` extra (stable-baselines3, torch CPU); the policy runs without it.  The
recipe (``docs/learned.md``): :data:`RECIPE` — the environment's configuration, the shaping of
its reward, the network (that of :mod:`mipctl._kernels.mlp`) and PPO's settings; each
environment draws its parameter mismatch, friction and sensor noise from ``Realism`` (a new
draw per episode: domain randomisation).  Progress lines on stderr, one per PPO iteration;
the iterations' log is a CSV (``--log``); the weights are written atomically at every
``--save-every`` iterations and at the end.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

from . import UsageError
from .common import check_out_file, integer, positive

#: the recipe of the shipped policy (``mipctl train`` with its defaults)
RECIPE = {
    # the environment: 100 Hz (RK4 at 1 ms, the comparison's step), episodes of 20 s, starts up
    # to 8 m from the goal, the arena of the observation 15 m
    "env": {"dt": 0.01, "substeps": 10, "max_episode_seconds": 20.0, "start_radius": 8.0, "arena": 15.0,
            "torque_limit": 1.5, "alpha_limit": 1.0, "noise": 0.3},
    # the realism of the training episodes (the environment's step is its sampling): the
    # defaults of Realism() (noise, saturation, friction, ±mismatch), drawn anew each episode
    "realism_share": 0.5,
    # the reward: the environment's plus the progress toward the goal [1/m] and the heading
    # error's decrease near it (potential-based shaping), plus a bonus at the goal pose:
    # precision · exp(−d/0.1 m) · exp(−|e_θ|/0.1 rad) per step
    "progress": 5.0, "heading_progress": 2.0, "heading_radius": 1.0, "precision": 2.0, "precision_scale": [0.1, 0.1],
    # the observation's fixed scale (the network's inputs near ±1)
    "obs_scale": [0.2, 0.2, 1.0, 1.0, 2.0, 0.2, 1.0, 0.3],
    "ppo": {"n_steps": 256, "batch_size": 4096, "n_epochs": 5, "learning_rate": 3e-4, "gamma": 0.998,
            "gae_lambda": 0.95, "clip_range": 0.2, "ent_coef": 0.0, "max_grad_norm": 0.5},
    "log_std_init": -0.5,
}
EXTRA = 'mipctl train: needs the [rl] extra (stable-baselines3 and torch): pip install -e ".[rl]"'


def add_parser(sub):
    p = sub.add_parser("train", help="train the learned policy rl (PPO; needs the [rl] extra)",
                       description="Train the learned policy 'rl' with PPO (stable-baselines3) on "
                                   "mipctl/PointStabilize-v0 with domain randomisation from Realism draws, and "
                                   "write its weights (.npz, what mipctl.controllers.RLController loads) and a "
                                   "CSV of the iterations. The shipped policy: the defaults (docs/learned.md).")
    p.add_argument("--steps", type=integer(1000), default=12_000_000, help="environment steps in all")
    p.add_argument("--seed", type=integer(0, 2 ** 31 - 1), default=0, help="seed of PPO and of the environments")
    p.add_argument("--envs", type=integer(1, 256), default=64, help="environments stepped side by side")
    p.add_argument("--minutes", type=positive("--minutes"), default=None,
                   help="stop after this many minutes of wall time (default: no limit)")
    p.add_argument("--out", default="rl_policy.npz", help="the weights (.npz)")
    p.add_argument("--log", default=None, help="CSV of the iterations (default: --out with .csv)")
    p.add_argument("--save-every", type=integer(1), default=20, metavar="N",
                   help="write the weights every N iterations")
    p.add_argument("--threads", type=integer(1, 64), default=1, help="torch's threads")
    return p


def _check(args) -> tuple[str, str]:
    out = str(check_out_file(args.out, "--out", (".npz",)))
    log = args.log if args.log is not None else (out[:-4] + ".csv")
    if log == out:
        raise UsageError(f"--log {log!r}: must differ from --out")
    check_out_file(log, "--log", (".csv",))
    if args.steps < RECIPE["ppo"]["n_steps"] * args.envs:
        raise UsageError(f"--steps {args.steps}: must be at least one iteration, n_steps × --envs = "
                         f"{RECIPE['ppo']['n_steps'] * args.envs}")
    return out, log


def _imports():
    try:
        import stable_baselines3
        import torch
    except ImportError:
        raise UsageError(EXTRA) from None
    return stable_baselines3, torch


def run(args) -> int:
    out, log = _check(args)
    sb3, torch = _imports()
    torch.set_num_threads(args.threads)
    say = lambda msg: print(msg, file=sys.stderr, flush=True)  # noqa: E731
    train(sb3, args.steps, args.seed, args.envs, out, log, args.minutes, args.save_every, say)
    return 0


def _potential(dist: np.ndarray, eth: np.ndarray) -> np.ndarray:
    """The shaping potential of the recipe: −progress · d − heading_progress · max(0, 1 − d/r) · |e_θ|."""
    r = RECIPE
    near = np.maximum(0.0, 1.0 - dist / r["heading_radius"])
    return -r["progress"] * dist - r["heading_progress"] * near * np.abs(eth)


def _bonus(dist: np.ndarray, eth: np.ndarray) -> np.ndarray:
    """The recipe's bonus per step at the goal pose: precision · exp(−d/s_d) · exp(−|e_θ|/s_θ)."""
    r = RECIPE
    sd, se = r["precision_scale"]
    return r["precision"] * np.exp(-dist / sd) * np.exp(-np.abs(eth) / se)


def _step_all(envs, actions: np.ndarray):
    """One step of the vector environments ``envs`` side by side: (observations, rewards,
    terminated, truncated, distances, heading errors), each concatenated over them."""
    out, i = [], 0
    for e in envs:
        out.append(e.step(actions[i:i + e.num_envs]))
        i += e.num_envs
    cat = lambda k: np.concatenate([o[k] for o in out])  # noqa: E731
    return (cat(0), cat(1), cat(2), cat(3), np.concatenate([o[4]["distance"] for o in out]),
            np.concatenate([o[4]["heading_error"] for o in out]))


def _sb3_vec(seed: int, n_envs: int):
    """The recipe's environments as one stable-baselines3 ``VecEnv``: two
    :class:`~mipctl.envs.PointStabilizeVectorEnv` (realism, nominal) side by side, the
    observation scaled, the reward shaped (:func:`_potential`).  The environment resets a robot
    at the step after its episode ends (its action ignored, reward 0); that step is reported as
    an episode of its own that ends at once with reward 0 (no bootstrap), so that stable-baselines3
    sees every real transition once and the ended episodes' final observations."""
    from gymnasium import spaces
    from stable_baselines3.common.vec_env import VecEnv

    from ..envs import PointStabilizeVectorEnv
    from ..realism import Realism

    r = RECIPE
    scale = np.asarray(r["obs_scale"], dtype=np.float32)
    n_real = min(n_envs, max(1, int(round(r["realism_share"] * n_envs))))
    envs = [PointStabilizeVectorEnv(n_real, **r["env"], realism=Realism(sampling=None, seed=seed))]
    if n_envs > n_real:
        envs.append(PointStabilizeVectorEnv(n_envs - n_real, **r["env"]))
    one = envs[0].single_observation_space

    class Vec(VecEnv):
        def __init__(self):
            super().__init__(n_envs, spaces.Box(one.low * scale, one.high * scale, dtype=np.float32),
                             envs[0].single_action_space)
            self.pending = np.zeros(n_envs, dtype=bool)
            self.ret, self.len, self.t0 = np.zeros(n_envs), np.zeros(n_envs, dtype=np.int64), time.perf_counter()

        def reset(self):
            obs, dist, eth = [], [], []
            for k, e in enumerate(envs):
                o, info = e.reset(seed=seed * 1000 + 500 * k)
                obs.append(o), dist.append(info["distance"]), eth.append(info["heading_error"])
            self.prev = _potential(np.concatenate(dist), np.concatenate(eth))
            self.pending[:] = False
            self.ret[:], self.len[:] = 0.0, 0
            return np.concatenate(obs) * scale

        def step_async(self, actions):
            self.actions = np.asarray(actions, dtype=np.float32)

        def step_wait(self):
            obs, rew, term, trunc, dist, eth = _step_all(envs, self.actions)
            obs = obs * scale
            pot = _potential(dist, eth)
            reset_step = self.pending
            shaped = np.where(reset_step, 0.0, rew + pot - self.prev + _bonus(dist, eth))
            self.prev = pot
            self.ret += np.where(reset_step, 0.0, rew)
            self.len += ~reset_step
            ended = (term | trunc) & ~reset_step
            infos = [{} for _ in range(n_envs)]
            for j in np.flatnonzero(ended):
                infos[j] = {"terminal_observation": obs[j], "TimeLimit.truncated": bool(trunc[j] and not term[j]),
                            "episode": {"r": float(self.ret[j]), "l": int(self.len[j]),
                                        "t": time.perf_counter() - self.t0}, "distance": float(dist[j])}
                self.ret[j], self.len[j] = 0.0, 0
            self.pending = ended
            return obs, shaped.astype(np.float32), ended | reset_step, infos

        def close(self):
            for e in envs:
                e.close()

        def get_attr(self, name, indices=None):
            return [getattr(self, name, None)] * len(self._get_indices(indices))

        def set_attr(self, name, value, indices=None):
            setattr(self, name, value)

        def env_method(self, name, *args, indices=None, **kwargs):
            return [None] * len(self._get_indices(indices))

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * len(self._get_indices(indices))

        def seed(self, seed=None):
            return [None] * n_envs

    return Vec()


def policy_arrays(model) -> dict[str, np.ndarray]:
    """The arrays of :data:`mipctl.controllers.rl.ARRAYS` of a stable-baselines3 PPO ``MlpPolicy``
    (two tanh layers, the action's mean)."""
    pol = model.policy
    net = pol.mlp_extractor.policy_net
    lin = [m for m in net if hasattr(m, "weight")]
    get = lambda t: t.detach().cpu().numpy().astype(np.float64)  # noqa: E731
    return {"obs_scale": np.asarray(RECIPE["obs_scale"], dtype=np.float64),
            "w1": get(lin[0].weight), "b1": get(lin[0].bias), "w2": get(lin[1].weight), "b2": get(lin[1].bias),
            "w3": get(pol.action_net.weight), "b3": get(pol.action_net.bias)}


def _save(model, out: str, meta: dict) -> None:
    from ..controllers.rl import pack_weights
    from ..fileio import write_npz

    arrays = policy_arrays(model)
    pack_weights(arrays, "the trained policy")   # (the controller's own checks, before the file is replaced)
    write_npz(out, **arrays, meta=np.array(json.dumps(meta)))


def _log_text(rows: list[dict]) -> str:
    keys = list(rows[0]) if rows else ["iteration"]
    return ",".join(keys) + "\n" + "".join(",".join(f"{row[k]:.6g}" if isinstance(row[k], float) else str(row[k])
                                                   for k in keys) + "\n" for row in rows)


def train(sb3, steps: int, seed: int, n_envs: int, out: str, log: str, minutes: float | None, save_every: int,
          say) -> dict:
    """PPO on the recipe's environments for ``steps`` environment steps (or ``minutes``); the
    weights to ``out``, the iterations to ``log`` (CSV); returns the metadata written."""
    from stable_baselines3.common.callbacks import BaseCallback

    from ..fileio import write_file

    venv = _sb3_vec(seed, n_envs)
    ppo = {**RECIPE["ppo"], "batch_size": min(RECIPE["ppo"]["batch_size"], RECIPE["ppo"]["n_steps"] * n_envs)}
    model = sb3.PPO("MlpPolicy", venv, seed=seed, verbose=0, device="cpu", **ppo,
                    policy_kwargs={"net_arch": {"pi": [32, 32], "vf": [64, 64]},
                                   "log_std_init": RECIPE["log_std_init"]})
    t0 = time.perf_counter()
    rows: list[dict] = []
    meta = {"algorithm": "PPO (stable-baselines3 " + sb3.__version__ + ")", "seed": seed, "envs": n_envs,
            "steps": 0, "wall_s": 0.0, "recipe": RECIPE, "torque_limit": RECIPE["env"]["torque_limit"],
            "arena": RECIPE["env"]["arena"]}

    class Progress(BaseCallback):
        def _on_step(self) -> bool:
            return minutes is None or time.perf_counter() - t0 < 60.0 * minutes

        def _on_rollout_end(self) -> None:
            eps = list(self.model.ep_info_buffer)
            rew = float(np.mean([e["r"] for e in eps])) if eps else float("nan")
            length = float(np.mean([e["l"] for e in eps])) if eps else float("nan")
            wall = time.perf_counter() - t0
            rows.append({"iteration": len(rows) + 1, "steps": int(self.num_timesteps), "wall_s": wall,
                         "episode_reward_mean": rew, "episode_steps_mean": length})
            say(f"mipctl train: iteration {len(rows)}, {self.num_timesteps} steps, {wall:.0f} s, "
                f"episode reward {rew:.1f}, episode length {length:.0f} steps")
            if len(rows) % save_every == 0:
                meta.update(steps=int(self.num_timesteps), wall_s=wall)
                _save(self.model, out, meta)
                write_file(log, _log_text(rows))

    model.learn(total_timesteps=steps, callback=Progress())
    meta.update(steps=int(model.num_timesteps), wall_s=time.perf_counter() - t0)
    _save(model, out, meta)
    write_file(log, _log_text(rows))
    say(f"mipctl train: {meta['steps']} steps in {meta['wall_s']:.0f} s; weights {out}, log {log}")
    return meta
