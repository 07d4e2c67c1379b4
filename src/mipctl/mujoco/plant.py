"""The MIP stepped by MuJoCo (see :mod:`mipctl.mujoco` for the model and the state)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

import mujoco  # the engine (the package set MUJOCO_GL first)
from ..models import STATE_NAMES
from ..params import Params
from ..limits import whole_steps
from .mjcf import DEFAULTS, MjcfError, mjcf

__all__ = ["MujocoPlant"]


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class MujocoPlant:
    """The MIP stepped by MuJoCo, with the ODE plants' state convention.

    Parameters
    ----------
    params : Params, optional
        Physical parameters (Table 2 by default).
    **settings
        Engine settings overriding :data:`DEFAULTS` (``timestep`` [s], ``integrator``
        ("implicitfast", "RK4", "Euler", "implicit"), ``friction`` (sliding μ), ``wheel_geom``
        ("sphere" or "cylinder"), ``cone``, ``impratio``, ``noslip_iterations``, ``solref``,
        ``solimp``, ``wheel_width``).

    Examples
    --------
    >>> plant = MujocoPlant()
    >>> plant.reset([1.0, 2.0, 0.5, 0.1, 0.0, 0.3, 0.2])
    >>> np.round(plant.state(), 6).tolist()
    [1.0, 2.0, 0.5, 0.1, 0.0, 0.3, 0.2]
    >>> plant.step([0.1, 0.1], 0.01)
    >>> plant.time
    0.01
    """

    name = "mujoco"
    #: the engine steps it (:mod:`mipctl.engine.plants`)
    engine_kind = "stepped"

    def __init__(self, params: Params | None = None, **settings: Any) -> None:
        self.params = params if params is not None else Params.paper()
        self.settings = {**DEFAULTS, **settings}
        self.xml = mjcf(self.params, **settings)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self.timestep = float(self.model.opt.timestep)
        self._qr = self.model.jnt_qposadr[mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, "wheel_r")]
        self._ql = self.model.jnt_qposadr[mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, "wheel_l")]
        self._vr = self.model.jnt_dofadr[mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, "wheel_r")]
        self._vl = self.model.jnt_dofadr[mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, "wheel_l")]
        self._theta = 0.0
        self._sink = 0.0
        self.reset(np.zeros(7))
        # the soft contact holds the weight at a small penetration: find it once (the robot
        # at rest, upright) and start every run there, so no settling transient disturbs it
        self.step((0.0, 0.0), 200 * self.timestep)
        self._sink = float(self.params.R - self.data.qpos[2])
        self.reset(np.zeros(7))

    def __repr__(self) -> str:
        return f"MujocoPlant({self.params!r}, timestep={self.timestep!r})"

    # ------------------------------------------------------------------ set-up
    @staticmethod
    def _quat(theta: float, alpha: float) -> np.ndarray:
        """Quaternion (w, x, y, z) of Rz(θ)·Ry(α)."""
        qz = np.array([math.cos(theta / 2), 0.0, 0.0, math.sin(theta / 2)])
        qy = np.array([math.cos(alpha / 2), 0.0, math.sin(alpha / 2), 0.0])
        out = np.empty(4)
        mujoco.mju_mulQuat(out, qz, qy)
        return out

    def pose_qpos(self, state, wheel_angles=(0.0, 0.0)) -> np.ndarray:
        """``qpos`` that puts the robot at ``state`` (pose only), wheels at hinge angles given."""
        x, y, th, al = (float(v) for v in np.asarray(state, float)[:4])
        q = np.array(self.model.qpos0, dtype=float)
        q[0:3] = (x, y, self.params.R - self._sink)
        q[3:7] = self._quat(th, al)
        q[self._qr], q[self._ql] = wheel_angles
        return q

    def reset(self, state) -> None:
        """Put the robot at ``state`` = (x, y, θ, α, α̇, v, θ̇), rolling without slip."""
        s = np.asarray(state, dtype=float)
        if s.shape != (7,) or not np.all(np.isfinite(s)):
            raise MjcfError(f"state: must be 7 finite numbers {STATE_NAMES}")
        x, y, th, al, ald, v, thd = (float(c) for c in s)
        p = self.params
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = self.pose_qpos(s)
        # free joint: linear velocity of the body origin (axle midpoint) in the world frame,
        # angular velocity in the body frame
        qvel = np.zeros(self.model.nv)
        qvel[0:3] = (v * math.cos(th), v * math.sin(th), 0.0)
        w_world = np.array([-ald * math.sin(th), ald * math.cos(th), thd])  # θ̇ Z + α̇ A.y
        mat = np.empty(9)
        mujoco.mju_quat2Mat(mat, self.data.qpos[3:7])
        qvel[3:6] = mat.reshape(3, 3).T @ w_world
        # wheel hinge rates relative to the chassis: absolute spin (v ± bθ̇)/R minus the pitch rate
        qvel[self._vr] = (v + p.b * thd) / p.R - ald
        qvel[self._vl] = (v - p.b * thd) / p.R - ald
        self.data.qvel[:] = qvel
        self.data.ctrl[:] = 0.0
        self._theta = th
        mujoco.mj_forward(self.model, self.data)
        self._warn0 = self._warnings()

    def _warnings(self) -> int:
        return int(sum(self.data.warning[i].number for i in (mujoco.mjtWarning.mjWARN_BADQACC,
                                                             mujoco.mjtWarning.mjWARN_BADQPOS,
                                                             mujoco.mjtWarning.mjWARN_BADQVEL,
                                                             mujoco.mjtWarning.mjWARN_BADCTRL)))

    @property
    def time(self) -> float:
        return round(float(self.data.time), 12)

    @property
    def diverged(self) -> bool:
        """True once the engine reported a bad state or a non-finite/huge torque (it then resets
        the state, or zeroes the torque, by itself)."""
        return self._warnings() > self._warn0 or not np.all(np.isfinite(self.data.qpos))

    # ------------------------------------------------------------------ stepping
    def n_substeps(self, dt: float) -> int:
        return whole_steps("dt", dt, self.timestep, 1, MjcfError, of=f"the engine timestep {self.timestep!r}")

    def step(self, torque, dt: float | None = None) -> None:
        """Hold ``torque = (τ_r, τ_l)`` for ``dt`` (a whole number of engine timesteps; one by default)."""
        n = 1 if dt is None else self.n_substeps(dt)
        self.data.ctrl[0], self.data.ctrl[1] = float(torque[0]), float(torque[1])
        if n == 1:
            mujoco.mj_step(self.model, self.data)
        else:
            mujoco.mj_step(self.model, self.data, nstep=n)

    def _frames(self):
        """Heading θ (unwrapped), pitch α, roll φ and the world-frame unit vectors of the
        decomposition R = Rz(θ)·Rx(φ)·Ry(α): yaw, roll about the heading, pitch about the axle.

        The axle (body y axis) fixes θ and φ whatever the pitch, so α covers (−π, π] and a
        fall through the horizontal is seen as |α| ≥ π/2.
        """
        mat = np.empty(9)
        mujoco.mju_quat2Mat(mat, self.data.qpos[3:7])
        Rm = mat.reshape(3, 3)
        yb, zb = Rm[:, 1], Rm[:, 2]
        th_raw = math.atan2(-yb[0], yb[1])
        phi = math.asin(max(-1.0, min(1.0, yb[2])))
        xh = np.array([math.cos(th_raw), math.sin(th_raw), 0.0])
        e3 = np.cross(xh, yb)  # Rz Rx z
        al = math.atan2(float(zb @ xh), float(zb @ e3))
        return th_raw, al, phi, xh, yb, Rm

    def state(self) -> np.ndarray:
        """(x, y, θ, α, α̇, v, θ̇) of the robot now (θ continued from the previous reading)."""
        d = self.data
        th_raw, al, phi, xh, yb, Rm = self._frames()
        th = self._theta + _wrap(th_raw - self._theta)
        self._theta = th
        w = Rm @ d.qvel[3:6]  # world-frame angular velocity = θ̇ Z + φ̇ x_h + α̇ y_b
        thd, _phid, ald = np.linalg.solve(np.column_stack([(0.0, 0.0, 1.0), xh, yb]), w)
        v = d.qvel[0] * xh[0] + d.qvel[1] * xh[1]
        return np.array([d.qpos[0], d.qpos[1], th, al, ald, v, thd])

    def imu(self) -> np.ndarray:
        """(gyro x, y, z [rad/s], accelerometer x, y, z [m/s²]) at the IMU site (``imu=`` setting)."""
        if self.settings.get("imu") is None:
            raise MjcfError("imu: the plant has no IMU site (give imu=(x, y, z))")
        return np.array(self.data.sensordata[:6], dtype=float)

    def extras(self) -> dict[str, float]:
        """Diagnostics the ODE models have no state for: roll, lateral speed, axle height,
        slip speed of each wheel's contact point [m/s]."""
        d = self.data
        th, _al, phi, xh, _yb, _Rm = self._frames()
        out = {"roll": phi, "lateral_speed": -d.qvel[0] * xh[1] + d.qvel[1] * xh[0],
               "axle_height": float(d.qpos[2])}
        for name in ("wheel_r", "wheel_l"):
            bid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)
            centre = d.xpos[bid]
            point = centre - np.array([0.0, 0.0, self.params.R])
            vel = np.empty(6)
            # velocity of the wheel-fixed point at the contact, in the world frame
            mujoco.mj_objectVelocity(self.model, d, mujoco.mjtObj.mjOBJ_BODY, bid, vel, 0)
            w, vc = vel[:3], vel[3:]
            out[f"slip_{name[-1]}"] = float(np.linalg.norm((vc + np.cross(w, point - centre))[:2]))
        return out
