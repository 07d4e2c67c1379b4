"""The signal chain between controller and plant, resolved for a run: :func:`resolve_chain`.

From a :class:`~mipctl.Realism` (its loop-side parts) and the run's step: the control sample
every ``hold`` steps (0: continuous control), the delay in steps, the torque limit, the sensor
noise and its per-run keys, and the robot as built (:class:`mipctl.engine.robot.RobotChain`:
sensors, motors, the on-board pipeline).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import RealismError, SimulationError
from ..params import Params
from ..realism import Realism
from ..realism.imperfections import NONE as NO_IMPERFECTIONS
from ..safety import Safety
from . import robot as RB

__all__ = ["ChainSpec", "resolve_chain"]


@dataclass(frozen=True)
class ChainSpec:
    """The loop side of the realism, in steps of the run."""

    hold: int                       # control sample every `hold` steps, 0 = continuous
    n_delay: int                    # delay [steps]
    cap: int                        # the delay ring's size
    limit: float                    # torque limit [N m] (inf: none)
    noise: np.ndarray | None        # (7,) std of the sensor noise
    keys: np.ndarray                # (N,) uint64 keys of each run's draws
    robot: RB.RobotChain | None     # the robot as built


def _robot_chain(rl: Realism, controller, law, dt: float, believed: Params, external) -> RB.RobotChain:
    """The robot chain of ``rl`` (validated against the step ``dt``)."""
    motor = rl.motors.motor
    motor.check_step(dt)
    holds = rl.sensors.check_periods(dt)
    kind = rl.estimator.kind
    if external is not None:
        info = external.onboard_info()
        if info["estimator"] != kind:
            raise SimulationError(f"realism.estimator = {kind!r}: the on-board pipeline runs {info['estimator']!r}; "
                                  f"use Realism.robot(estimator={info['estimator']!r})")
        if abs(float(info["period"]) - rl.sampling.period) > 1e-12:
            raise SimulationError(f"realism.sampling.period = {rl.sampling.period!r}: the on-board pipeline runs "
                                  f"every {info['period']!r} s")
        law_id = -1.0
    else:
        if law not in RB.LAW_IDS:
            raise SimulationError(f"controller: the robot's on-board pipeline runs the laws "
                                  f"{', '.join(RB.LAW_IDS)} (or an exported pipeline, mipctl.export.load_c); "
                                  f"got {law or getattr(controller, 'name', controller)!r}")
        law_id = float(RB.LAW_IDS[law])
        params = getattr(controller, "params", None)
        if isinstance(params, Params):
            believed = params
    S = rl.sensors.as_array()
    M = motor.as_array()
    imp = rl.imperfections if rl.imperfections is not None else NO_IMPERFECTIONS
    if imp.backlash > 0.0 and motor.inductance > 0.0:
        raise RealismError(f"imperfections.backlash = {imp.backlash!r}: only with motors without inductance "
                           f"(motor.inductance = {motor.inductance!r}; the play takes the current's state)")
    fix = {}
    if rl.fix is not None:
        if external is not None:
            raise SimulationError("realism.fix: not with an exported pipeline (the fix is fused by the pipeline "
                                  "kernel of the compiled or NumPy loop)")
        fix = {"FV": rl.fix.vector(rl.sampling.period, believed.b), "fix_hold": rl.fix.check_steps(dt,
               rl.sampling.period)[0], "fix_burst": rl.fix.burst}
    return RB.RobotChain(estimator=kind, law=law_id, PB=believed.as_array(wheels=True), MB=M, SB=S,
                         EB=rl.estimator.vector(rl.sensors), MT=M.copy(), ST=S.copy(),
                         vbat=imp.open_circuit(motor.battery_voltage), inductive=motor.inductance > 0.0,
                         imu_hold=holds["imu"], enc_hold=holds["encoders"], pipeline=external,
                         SF=Safety(arm=rl.arm).vector(), IP=imp.plant_vector(rl.sensors.imu.period),
                         W=imp.firmware_vector(motor.battery_voltage), **fix)


def resolve_chain(rl: Realism, ids: np.ndarray, dt: float, hold_steps: int, *, stepped: bool, controller=None,
                  law: str | None = None, believed: Params | None = None) -> ChainSpec:
    """The chain of ``rl`` for the runs ``ids`` at step ``dt``; ``hold_steps`` the run
    options' control period in steps (0: none); ``stepped``: the plant is a stepped engine
    (which holds the torque over each step); on the robot, ``controller``/``law`` the
    controller and ``believed`` the parameters the on-board software believes."""
    if hold_steps and rl.sampling is not None:
        raise SimulationError("control_period: also set by realism.sampling; give one")
    hold = hold_steps or (rl.sampling.steps(dt) if rl.sampling is not None else 0)
    n_delay = rl.delay.steps(dt) if rl.delay else 0
    noise = np.asarray(rl.noise.std) if rl.noise else None
    robot = None
    if rl.is_robot:
        external = controller if RB.is_external_pipeline(controller) else None
        robot = _robot_chain(rl, controller, law, dt, believed, external)
    if (noise is not None or n_delay or stepped) and hold == 0:
        hold = 1   # noise and delay need a sampled loop, a stepped engine holds over each dt: every step
    cap = n_delay // hold + 2 if n_delay else 0
    limit = rl.saturation.limit if rl.saturation else math.inf
    if robot is not None:
        keys = rl.sensor_keys(ids)
    elif noise is not None:
        keys = rl.noise_keys(ids)
    else:
        keys = np.zeros(len(ids), dtype=np.uint64)
    return ChainSpec(hold, n_delay, cap, limit, noise, keys, robot)
