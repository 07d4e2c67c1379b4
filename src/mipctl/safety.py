"""The thresholds of the on-board safety state machine (:mod:`mipctl._kernels.safety`).

The machine runs inside the on-board pipeline's step (Python, the compiled loop and the
exported C alike): DISARMED → ARMING → ARMED, arming when held upright, a soft start, and a
disarm — duty 0 from that sample — on tip-over, a saturation timeout, a pick-up, a
non-finite reading or estimate, or repeated loop overruns (rules in the kernel's docstring,
sources of the defaults in ``docs/robot.md``, "Safety").

This module sits in the models layer next to :mod:`mipctl.sensors` and
:mod:`mipctl.actuators`: like them it is a validated part of the robot as built, read both by
the closed loop (:mod:`mipctl.engine`, through the robot preset's ``arm``) and by the
exported software (:class:`mipctl.export.Pipeline`), which sit above it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ._kernels import safety as KS
from .errors import SafetyError
from .fields import check_fields

__all__ = ["Safety", "SafetyError", "ARM_MODES", "STATE_NAMES", "REASON_NAMES", "reason_name"]

#: how the machine starts: "start" — armed at the start, the soft start done (a run started
#: upright counts as held upright); "hold" — DISARMED until held upright
ARM_MODES = ("start", "hold")
#: state code -> name
STATE_NAMES = ("disarmed", "arming", "armed")
#: reason code of a disarm -> name
REASON_NAMES = ("none", "tip-over", "saturation", "pick-up", "non-finite", "overrun")


def reason_name(code: float) -> str:
    """The name of a disarm reason code (:data:`REASON_NAMES`)."""
    return REASON_NAMES[int(code)]


@dataclass(frozen=True)
class Safety:
    """Thresholds of the on-board safety machine.

    Attributes
    ----------
    arm : "start" (armed at the start) or "hold" (armed by holding the robot upright)
    arm_angle : |α̂| below which the body counts as upright [rad] (rc_balance START_ANGLE)
    arm_time : time held upright before arming [s] (rc_balance START_DELAY); after a disarm
        the body must first lie beyond ``arm_angle`` as long
    soft_start : time over which the duty limit ramps from 0 to 1 after arming [s]
        (rc_balance SOFT_START_SEC); 0: none
    tip_angle : |α̂| at which the motors are cut [rad] (rc_balance TIP_ANGLE)
    saturation_duty : |duty| above which a wheel counts as saturated (rc_balance's 0.95)
    saturation_time : saturated longer than this disarms [s] (rc_balance D1_SATURATION_TIMEOUT)
    pickup_speed : rotation rate of a wheel (relative to the chassis from the encoders, plus
        the estimated pitch rate) above which it counts as spinning free [rad/s] (on the
        ground it is v/R ± bθ̇/R, which a balancing robot keeps lower: docs/robot.md)
    pickup_accel : rotation acceleration of a wheel above which it counts as spinning free
        while the body does not respond [rad/s²] (lifted, the motor's torque accelerates only the
        wheel and rotor; on the ground it turns the body too: docs/robot.md)
    pickup_still : |α̂̇| below which the body does not respond [rad/s]
    pickup_filter : time constant of the wheel rate's and its acceleration's low-pass filters [s]
    pickup_time : spinning free this long disarms [s]
    overruns : missed periods in a row that disarm

    Examples
    --------
    >>> Safety().tip_angle, float(Safety(arm="hold").vector()[0])
    (0.85, 0.0)
    >>> Safety(tip_angle=0.2)
    Traceback (most recent call last):
    ...
    mipctl.errors.SafetyError: safety.tip_angle = 0.2: must be greater than safety.arm_angle = 0.3
    """

    arm: str = "start"
    arm_angle: float = 0.3
    arm_time: float = 0.4
    soft_start: float = 0.7
    tip_angle: float = 0.85
    saturation_duty: float = 0.95
    saturation_time: float = 0.4
    pickup_speed: float = 20.0
    pickup_time: float = 0.1
    overruns: int = 3
    pickup_accel: float = 100.0
    pickup_still: float = 0.3
    pickup_filter: float = 0.025

    def __post_init__(self) -> None:
        if self.arm not in ARM_MODES:
            raise SafetyError(f"safety.arm = {self.arm!r}: must be one of {', '.join(map(repr, ARM_MODES))}")
        check_fields(self, "safety", SafetyError, zero_ok=("soft_start",), integers=("overruns",), skip=("arm",))
        if self.tip_angle <= self.arm_angle:
            raise SafetyError(f"safety.tip_angle = {self.tip_angle!r}: must be greater than safety.arm_angle = "
                              f"{self.arm_angle!r}")
        if not 0.0 < self.saturation_duty < 1.0:
            raise SafetyError(f"safety.saturation_duty = {self.saturation_duty!r}: must be in (0, 1)")

    def vector(self) -> np.ndarray:
        """The kernel's safety vector ``SF`` (:mod:`mipctl._kernels.safety`)."""
        SF = np.zeros(KS.NSF)
        SF[KS.SF_START] = 1.0 if self.arm == "start" else 0.0
        SF[KS.SF_A_ARM] = self.arm_angle
        SF[KS.SF_T_ARM] = self.arm_time
        SF[KS.SF_T_SOFT] = self.soft_start
        SF[KS.SF_A_TIP] = self.tip_angle
        SF[KS.SF_D_SAT] = self.saturation_duty
        SF[KS.SF_T_SAT] = self.saturation_time
        SF[KS.SF_W_PICK] = self.pickup_speed
        SF[KS.SF_T_PICK] = self.pickup_time
        SF[KS.SF_N_OVR] = float(self.overruns)
        SF[KS.SF_A_PICK] = self.pickup_accel
        SF[KS.SF_W_STILL] = self.pickup_still
        SF[KS.SF_T_FILT] = self.pickup_filter
        return SF

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)
