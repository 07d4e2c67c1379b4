"""One playground session without the network: its set-up, its live loop and its answers
(:class:`Session`).  The server (:mod:`mipctl.playground.server`) feeds it checked messages
(:func:`mipctl.playground.protocol.parse`) and the wall time; it answers with frames.

The controller of a session is built as ``mipctl simulate`` builds it (the gains through the
controller's own gains class; on the robot on the parameters the on-board software believes,
with the rotor inertia on the wheel axle), so that the run a session downloads is the run
that the command it names computes (:meth:`Session.download`).
"""

from __future__ import annotations

import base64
import json
import shlex
import tempfile
from pathlib import Path

from ..controllers import get_controller
from ..engine.live import LiveLoop
from ..errors import MipctlError, PlaygroundError
from ..params import Params
from ..realism import Realism
from .protocol import CONTROLLERS as CONTROLLER_NAMES
from .protocol import REALISMS as REALISM_NAMES

__all__ = ["Session", "MAX_SEGMENT"]

#: the longest segment of a session [s] (an event costs one run of the segment so far)
MAX_SEGMENT = 20.0
DEFAULTS = {"controller": "posture", "realism": "ideal", "goal": (0.0, 0.0, 0.0), "x0": (0.0,) * 7, "speed": 1.0,
            "paused": False}


def _realism(name: str) -> Realism | None:
    return None if name == "ideal" else Realism.preset(name)


def build_controller(name: str, realism: str, goal, gains: dict | None):
    """The controller ``name`` to ``goal`` with ``gains`` as ``mipctl simulate`` builds it."""
    params = Params.paper()
    if realism == "robot":   # what the on-board software believes (the simulate command's rule)
        params = _realism(realism).motors.motor.reflected_params(params)
    opts = {"params": params, "goal": tuple(goal)}
    if gains:
        opts["gains"] = dict(gains)
    if name == "paper":
        opts["stage"] = "integrated"
    return get_controller(name, **opts)


def gain_defaults(name: str) -> dict:
    """The gains of controller ``name`` (its gains class's fields and defaults)."""
    import dataclasses

    g = get_controller(name).gains
    return {f.name: getattr(g, f.name) for f in dataclasses.fields(g)}


def check_gains(name: str, gains: dict) -> list[PlaygroundError]:
    """Each gain of ``gains`` checked alone by the controller's gains class: one error per bad field."""
    known = gain_defaults(name)
    errors = []
    for k, v in gains.items():
        if k not in known:
            errors.append(PlaygroundError(f"gains.{k}", f"not a gain of {name} (one of {', '.join(known)})"))
            continue
        try:
            get_controller(name, gains={k: v})
        except MipctlError as exc:
            errors.append(PlaygroundError(f"gains.{k}", str(exc).splitlines()[0]))
    return errors


class Session:
    """A session's set-up and live loop.

    Parameters
    ----------
    config : dict, optional
        The checked ``hello`` configuration (controller, realism, goal, x0, speed, gains, paused).
    defer : bool
        The live loops' runs left to the caller (:class:`~mipctl.engine.live.LiveLoop`'s
        ``defer``: the server runs them on worker threads); False: computed in each call.
    """

    def __init__(self, config: dict | None = None, *, defer: bool = False) -> None:
        self.defer = defer
        self.cfg = dict(DEFAULTS)
        self.gains: dict[str, dict] = {}
        self.live: LiveLoop | None = None
        self.configure(config or {})

    # ---- set-up
    def configure(self, config: dict) -> list[dict]:
        """Apply a checked configuration; returns the error frames (none: all applied)."""
        cfg = {**self.cfg, **{k: v for k, v in config.items() if k != "gains"}}
        errs = []
        if "gains" in config:
            errs = check_gains(cfg["controller"], config["gains"])
            if not errs:
                self.gains[cfg["controller"]] = {**self.gains.get(cfg["controller"], {}), **config["gains"]}
        self.cfg = cfg
        self._new_loop(tuple(cfg["x0"]))
        return [error_frame(e) for e in errs]

    def _new_loop(self, x0=None) -> None:
        c = self.cfg
        ctrl = build_controller(c["controller"], c["realism"], c["goal"], self.gains.get(c["controller"]))
        if x0 is None and self.live is not None:   # a new segment from the state reached
            self.live.restart(controller=ctrl, realism=_realism(c["realism"]))
        else:
            self.live = LiveLoop(x0, ctrl, realism=_realism(c["realism"]), goal=tuple(c["goal"]),
                                 max_segment=MAX_SEGMENT, defer=self.defer)

    # ---- messages
    def handle(self, kind: str, f: dict) -> list[dict]:
        """The answers to a checked message ``kind`` with fields ``f`` (frames)."""
        live = self.live
        if kind == "hello":
            out = self.configure(f.get("config", {}))
            return out + [self.config_frame()]
        if kind == "set_goal":
            goal = (f["x"], f["y"], f.get("theta", 0.0))
            if live.ended:
                raise PlaygroundError("set_goal", f"the run has stopped ({live.frame()['status']}): reset it first")
            live.set_goal(goal)
            self.cfg["goal"] = goal
        elif kind == "push":
            if live.ended:
                raise PlaygroundError("push", f"the run has stopped ({live.frame()['status']}): reset it first")
            live.push(f["impulse"], yaw=f.get("yaw", 0.0))
        elif kind in ("set_controller", "set_realism"):
            key = "controller" if kind == "set_controller" else "realism"
            old = self.cfg[key]
            self.cfg[key] = f["name"]
            self.cfg["goal"] = live.goal_now
            try:
                self._new_loop(None if not live.ended else tuple(self.cfg["x0"]))
            except MipctlError as exc:
                self.cfg[key] = old
                raise PlaygroundError(f"{kind}.name", str(exc).splitlines()[0]) from None
            return [self.config_frame()]
        elif kind == "set_gains":
            errs = check_gains(self.cfg["controller"], f["gains"])
            if errs:
                return [error_frame(e) for e in errs]
            self.gains[self.cfg["controller"]] = {**self.gains.get(self.cfg["controller"], {}), **f["gains"]}
            self.cfg["goal"] = live.goal_now
            self._new_loop(None if not live.ended else tuple(self.cfg["x0"]))
            return [self.config_frame()]
        elif kind == "reset":
            if "x0" in f:
                self.cfg["x0"] = tuple(f["x0"])
            self._new_loop(tuple(self.cfg["x0"]))
            return [self.config_frame()]
        elif kind in ("pause", "resume"):
            self.cfg["paused"] = kind == "pause"
        elif kind == "step":
            live.advance(f.get("ms", 20.0) * 1e-3)
        elif kind == "speed":
            self.cfg["speed"] = f["value"]
        elif kind == "download":
            return [self.download(f["format"])]
        return [self.frame()]

    def tick(self, wall: float) -> dict:
        """Advance by ``wall`` [s] of wall time at the session's speed (none when paused); the frame."""
        if not self.cfg["paused"]:
            self.live.advance(wall * self.cfg["speed"])
        return self.frame()

    # ---- answers
    def frame(self) -> dict:
        f = self.live.frame()
        return {"type": "frame", **f, "goal": list(self.live.goal_now), "controller": self.cfg["controller"],
                "realism": self.cfg["realism"], "speed": self.cfg["speed"], "paused": self.cfg["paused"]}

    def config_frame(self) -> dict:
        c = self.cfg
        return {"type": "config", "controller": c["controller"], "realism": c["realism"], "goal": list(c["goal"]),
                "x0": list(c["x0"]), "speed": c["speed"], "paused": c["paused"],
                "gains": {**gain_defaults(c["controller"]), **self.gains.get(c["controller"], {})},
                "controllers": list(CONTROLLER_NAMES), "realisms": list(REALISM_NAMES)}

    def command(self, out: str, n: int | None = None) -> str:
        """The ``mipctl simulate`` command that computes the segment a download holds (its first
        ``n`` steps; None: up to the step shown)."""
        live, c = self.live, self.cfg
        n = max(live.k, live.every) if n is None else n
        args = ["mipctl", "simulate", "--model", live.model, "--controller", c["controller"],
                "--x0=" + ",".join(repr(float(v)) for v in live.x0), "--goal=" + ",".join(repr(v) for v in live.goal),
                "--duration", repr(round(n * live.dt, 9)), "--dt", repr(live.dt)]
        if c["realism"] != "ideal":
            args += ["--realism", c["realism"]]
        for k, v in sorted(self.gains.get(c["controller"], {}).items()):
            args += ["--gain", f"{k}={v!r}"]
        return shlex.join(args + ["--events", "events.json", "--out", out])

    def download(self, fmt: str, job=None, res=None) -> dict:
        """The segment so far as the files ``mipctl simulate`` writes (``run.csv`` with its
        sidecar, or ``run.npz``), its events (``events.json``) and the command that replays it;
        ``job``, ``res``: :meth:`LiveLoop.result_job <mipctl.engine.live.LiveLoop.result_job>`
        and its run, made on another thread (None: both made here).  The files are made in a
        private temporary directory, read, and removed."""
        if job is None:
            job = self.live.result_job()
            res = job.run()
        events = [e.to_dict() for e in res.events]
        files = {"events.json": json.dumps(events, indent=1)}
        with tempfile.TemporaryDirectory(prefix="mipctl-play-") as d:
            res.save(Path(d) / f"run.{fmt}")
            for p in sorted(Path(d).iterdir()):
                if p.name.startswith("run."):
                    data = p.read_bytes()
                    files[p.name] = (data.decode("utf-8") if fmt == "csv"
                                     else {"base64": base64.b64encode(data).decode()})
        return {"type": "download", "format": fmt, "files": files, "command": self.command(f"run.{fmt}", job.n),
                "t_end": res.t_end, "status": res.status}


def error_frame(exc: PlaygroundError) -> dict:
    """The error frame of a refused message: the field and the rule."""
    return {"type": "error", "field": exc.field, "message": str(exc)}

