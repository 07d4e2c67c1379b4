"""The kernels the compiled loop calls, bound per build.

The loop's modules (:mod:`~mipctl.engine.passes`, :mod:`~mipctl.engine.robot_passes`,
:mod:`~mipctl.engine.row`, :mod:`~mipctl.engine.block`) are plain Python functions that call
kernels by the names defined here and import them from here.  Here those names are stubs that
say what they stand for; the loop never runs as plain Python.  A build is a
:class:`BuildKernels` (what ``np`` means, the compiled kernels of one build and one law, the
robot chain's of one estimator): :func:`mipctl.engine.compiled.bind_loop` compiles copies of
the loop's functions whose globals hold it (:func:`mipctl.engine.compiled.law_loop` makes the
:class:`BuildKernels` of a law; numba compiles against whatever the globals hold, and prunes
``if ROBOT:`` from every build where it is false).

Follow a run: ``mipctl.simulate`` → :meth:`mipctl.engine.loop.ClosedLoop.response` →
``loop.run_spec`` → ``loop._run_compiled`` (:class:`~mipctl.engine.kernel_args.KernelArgs` of
the run, :func:`~mipctl.engine.kernel_args.choose_kernel`) → :func:`mipctl.engine.compiled.prepare`
→ ``law_loop`` → ``bind_loop`` → ``row.run_rows`` / ``block.run_serial`` / ``block.run_parallel``,
which call the names below.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy

from ..errors import CompileError

__all__ = ["BuildKernels", "LAW", "LAW_INIT", "ROBOT", "EVENTS", "NPZ", "PIPE_INIT", "PIPE_STEP", "derivative",
           "derivative_friction", "saturate", "state_noise", "status_step", "tolerance_step", "goal_trig",
           "impulse_jump", "observation", "reward_end", "robot_derivative", "sensors_start", "imu_read",
           "encoders_read",
           "fix_start", "fix_capture", "fix_deliver", "fix_init", "fix_update", "pipeline_pose"]


def _unbound(name: str) -> CompileError:
    return CompileError(f"mipctl.engine.bound.{name}: bound per build by mipctl.engine.compiled.bind_loop; the "
                        "loop's plain functions are never called")


# ---- the law (one per build of a law's loop)
def LAW(t, x, y, th, al, ald, v, thd, C, Z):
    """The control law: ``LAWS[law][0]`` of :mod:`mipctl._kernels.laws` (e.g.
    ``posture_controller``) in the build → (τ_r, τ_l, z0, ..., z11)."""
    raise _unbound("LAW")


def LAW_INIT(t, x, y, th, al, ald, v, thd, C):
    """The law's initial state: ``LAWS[law][1]`` (e.g. ``posture_init``) → (z0, ..., z11)."""
    raise _unbound("LAW_INIT")


# ---- the kernels of every build (``_kernels/realism.py``, ``metrics.py``, ``laws.py``, ``task.py``)
def derivative(x, y, th, al, ald, v, thd, tau_r, tau_l, P, extra):
    """:func:`mipctl._kernels.realism.derivative` in the build: the plant's state derivative."""
    raise _unbound("derivative")


def derivative_friction(x, y, th, al, ald, v, thd, tau_r, tau_l, P, extra, viscous, coulomb, smoothing):
    """:func:`mipctl._kernels.realism.derivative_friction` in the build."""
    raise _unbound("derivative_friction")


def saturate(tau, limit):
    """:func:`mipctl._kernels.realism.saturate` in the build."""
    raise _unbound("saturate")


def state_noise(key, sample):
    """:func:`mipctl._kernels.realism.state_noise` in the build: seven standard normal draws."""
    raise _unbound("state_noise")


def status_step(s, tau_r, tau_l, g, alive, first, final, cfg, fstep, m):
    """:func:`mipctl._kernels.metrics.status_step` in the build."""
    raise _unbound("status_step")


def tolerance_step(d2, tol2, alive, fstep, reach, last):
    """:func:`mipctl._kernels.metrics.tolerance_step` in the build."""
    raise _unbound("tolerance_step")


def goal_trig(th_d):
    """:func:`mipctl._kernels.laws.goal_trig` in the build: (cos θ_d, sin θ_d)."""
    raise _unbound("goal_trig")


def impulse_jump(al, impulse, moment, yaw, P):
    """:func:`mipctl._kernels.dynamics.impulse_jump` in the build: the velocity jump of the pushes of a step."""
    raise _unbound("impulse_jump")


def observation(x, y, th, al, ald, v, thd, gx, gy, gth, arena):
    """:func:`mipctl._kernels.task.observation` in the build (the environment's passes)."""
    raise _unbound("observation")


def reward_end(x, y, th, al, ald, v, thd, gx, gy, gth, tau_r, tau_l, W):
    """:func:`mipctl._kernels.task.reward_end` in the build (the environment's passes)."""
    raise _unbound("reward_end")


# ---- the robot chain (``realism="robot"``): true in the robot builds, which bind the rest
#: True in the loops with the events' code (``law_loop("posture+events")``, ...), False (and
#: pruned) in all others
EVENTS = False

#: True in the robot builds (``law_loop("robot-ekf")``, ``"robot-cf"``), False (and pruned) in all others
ROBOT = False
#: the on-board pipeline's state size of the robot build (``_kernels.onboard.NP_EKF``, ``NP_CF``)
NPZ = 1


def PIPE_INIT(x, y, th, al, ald, v, thd, cnt_r, cnt_l, g0x, g0y, g0z, a0x, a0z, P, S, E, SF, C, W, law):
    """The on-board pipeline's start: ``init_ekf`` or ``init_cf`` of :mod:`mipctl._kernels.onboard`."""
    raise _unbound("PIPE_INIT")


def PIPE_STEP(Z, gx, gy, gz, ax, ay, az, cnt_r, cnt_l, vbat, ovr, P, M, S, E, SF, C, W, law):
    """One sample of the on-board pipeline (with the safety machine): ``step_ekf`` or ``step_cf``."""
    raise _unbound("PIPE_STEP")


def robot_derivative(x, y, th, al, ald, v, thd, phi_r, phi_l, i_r, i_l, duty_r, duty_l, vbat, P, M, IP, extra, fv,
                     fc, fs, inductive):
    """:func:`mipctl._kernels.robot.robot_derivative` in the build."""
    raise _unbound("robot_derivative")


def sensors_start(phi_r, phi_l, al, key, c0, S, IP, vbat, g):
    """:func:`mipctl._kernels.robot.sensors_start` in the build."""
    raise _unbound("sensors_start")


def imu_read(SS, al, ald, v, thd, aldd, vd, thdd, vb, key, cw, cb, S, IP, g):
    """:func:`mipctl._kernels.robot.imu_read` in the build."""
    raise _unbound("imu_read")


def encoders_read(SS, phi_r, phi_l, al, S, IP):
    """:func:`mipctl._kernels.robot.encoders_read` in the build."""
    raise _unbound("encoders_read")


def fix_start(x, y, th):
    """:func:`mipctl._kernels.fix.fix_start` in the build."""
    raise _unbound("fix_start")


def fix_capture(FS, t, x, y, th, key, cm, cb, FV):
    """:func:`mipctl._kernels.fix.fix_capture` in the build."""
    raise _unbound("fix_capture")


def fix_deliver(FS, t, dt):
    """:func:`mipctl._kernels.fix.fix_deliver` in the build."""
    raise _unbound("fix_deliver")


def fix_init(x, y, th, FV):
    """:func:`mipctl._kernels.fix.fix_init` in the build."""
    raise _unbound("fix_init")


def fix_update(Z, F, fx, fy, fth, ftc, fn, P, E, FV):
    """:func:`mipctl._kernels.fix.fix_update` in the build."""
    raise _unbound("fix_update")


def pipeline_pose(Z, P, E):
    """:func:`mipctl._kernels.fix.pipeline_pose` in the build."""
    raise _unbound("pipeline_pose")


class BuildKernels(NamedTuple):
    """What the loop's functions call, for one build: each field binds the name of this module
    it is called (``np``: what ``np.*`` means in the loop's functions)."""

    np: Any = numpy
    LAW: Any = LAW
    LAW_INIT: Any = LAW_INIT
    derivative: Any = derivative
    derivative_friction: Any = derivative_friction
    saturate: Any = saturate
    state_noise: Any = state_noise
    status_step: Any = status_step
    tolerance_step: Any = tolerance_step
    goal_trig: Any = goal_trig
    impulse_jump: Any = impulse_jump
    observation: Any = observation
    reward_end: Any = reward_end
    ROBOT: bool = ROBOT
    EVENTS: bool = EVENTS
    NPZ: int = NPZ
    PIPE_INIT: Any = PIPE_INIT
    PIPE_STEP: Any = PIPE_STEP
    robot_derivative: Any = robot_derivative
    sensors_start: Any = sensors_start
    imu_read: Any = imu_read
    encoders_read: Any = encoders_read
    fix_start: Any = fix_start
    fix_capture: Any = fix_capture
    fix_deliver: Any = fix_deliver
    fix_init: Any = fix_init
    fix_update: Any = fix_update
    pipeline_pose: Any = pipeline_pose
