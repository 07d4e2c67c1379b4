"""The robot as built in the closed loop: what :mod:`.spec` resolves from the robot parts of a
:class:`~mipctl.Realism` (sensors, motors, estimator) and the controller.

With the robot chain on, the loop (both paths) adds to each step (see
:mod:`mipctl.engine.numpy_loop`): the auxiliary plant states (wheel angles; motor currents
with inductance) integrated by the same RK4; the sensor state (biases, latest readings)
advanced at each sensor's sample; and, at each control sample, the on-board pipeline
(estimator → law → torque to duty, :mod:`mipctl._kernels.onboard`) on the readings only,
whose duty cycles are the plant's input.

The pipeline is either the kernel of the chosen estimator, generic in the law (paper, posture,
lqr, pathak: compiled or NumPy), or an *external pipeline* — an object with
``reset(x0, counts[, gyro0, accel0])`` (``gyro0``, ``accel0``: the start-up calibration's gyro
offsets and accelerometer means (x, z), given when there is one), ``step(readings, vbat) -> out``
(``out.duty``, ``out.estimate``) and
``onboard_info()`` (estimator, period, goal), such as the exported C of
:func:`mipctl.export.load_c` — called once per sample with the same readings (NumPy path).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._kernels import estimators as KE
from .._kernels import onboard as KO
from .._kernels import robot as KRB
from .._kernels.sensors import NS as KRB_NS
from .._kernels import imperfect as KIP
from .._kernels.imperfect import NIP, NW
from .layout import (NQ, NRV, Q_KD, Q_WHY, RV_EB, RV_FBURST, RV_FHOLD, RV_FON, RV_FV, RV_IND, RV_IP, RV_LAW, RV_MB,
                     RV_MT, RV_PB, RV_SB, RV_SF, RV_ST, RV_VBAT, RV_W)

__all__ = ["RobotChain", "LAW_IDS", "robot_vector", "is_external_pipeline", "last_disarm", "NRV",
           "RV_PB", "RV_MB", "RV_SB", "RV_EB", "RV_MT", "RV_ST", "RV_VBAT", "RV_LAW", "RV_IND", "RV_SF"]

#: the laws the on-board pipeline runs (:func:`mipctl._kernels.onboard.law_step`)
LAW_IDS = {"paper": KO.LAW_PAPER, "posture": KO.LAW_POSTURE, "lqr": KO.LAW_LQR, "pathak": KO.LAW_PATHAK,
           "lqr-basic": KO.LAW_LQR_BASIC, "pathak-basic": KO.LAW_PATHAK_BASIC}
#: sizes of the pipeline state per estimator
NPZ = {"ekf": KO.NP_EKF, "cf": KO.NP_CF}
assert RV_MT - RV_EB >= max(KE.NE_EKF, KE.NE_CF) and RV_ST - RV_MT == 7 and RV_VBAT - RV_ST == KRB_NS


def is_external_pipeline(obj: Any) -> bool:
    """An on-board pipeline object the loop calls per sample (e.g. :func:`mipctl.export.load_c`)."""
    return all(callable(getattr(obj, k, None)) for k in ("reset", "step", "onboard_info"))


@dataclass
class RobotChain:
    """The resolved robot chain of a loop (one configuration for every row)."""

    estimator: str               # "ekf" or "cf"
    law: float                   # law selector (LAW_IDS), -1 with an external pipeline
    PB: np.ndarray               # (11,) parameters the pipeline believes (with the wheel-diameter ratio)
    MB: np.ndarray               # (7,) motor vector the pipeline believes
    SB: np.ndarray               # (22,) sensor vector the pipeline believes
    EB: np.ndarray               # (15,) estimator tuning (zero-padded)
    MT: np.ndarray               # (7,) the true motors
    ST: np.ndarray               # (22,) the true sensors
    vbat: float                  # the battery's open-circuit voltage [V]
    inductive: bool              # motor currents are plant states
    imu_hold: int                # steps per IMU sample
    enc_hold: int                # steps per encoder sample
    pipeline: Any = None         # an external pipeline, or None (the kernel)
    SF: np.ndarray | None = None  # (NSF,) the safety machine's thresholds (mipctl.safety.Safety.vector)
    IP: np.ndarray | None = None  # (NIP,) the plant's imperfections (mipctl.realism.Imperfections.plant_vector)
    W: np.ndarray | None = None   # (NW,) the firmware's compensations (mipctl.realism.Imperfections.firmware_vector)
    FV: np.ndarray | None = None  # (NFV,) the position fix and its pose filter (PositionFix.vector); None: none
    fix_hold: int = 0             # steps per fix sample
    fix_burst: int = 1            # fix samples per dropout decision

    @property
    def backlash(self) -> bool:
        """The plant has gearbox backlash (:func:`mipctl._kernels.robot.geared_derivative`)."""
        return self.IP is not None and self.IP[KIP.IP_BL] > 0.0

    @property
    def npz(self) -> int:
        return NPZ[self.estimator]

    @property
    def nss(self) -> int:
        return KRB.NSS


def robot_vector(rb: RobotChain) -> np.ndarray:
    """The configuration vector RV of the compiled loop."""
    RV = np.zeros(NRV)
    RV[RV_PB:RV_PB + len(rb.PB)] = rb.PB
    RV[RV_MB:RV_MB + 7] = rb.MB
    RV[RV_SB:RV_SB + 22] = rb.SB
    RV[RV_EB:RV_EB + len(rb.EB)] = rb.EB
    RV[RV_MT:RV_MT + 7] = rb.MT
    RV[RV_ST:RV_ST + 22] = rb.ST
    RV[RV_VBAT] = rb.vbat
    RV[RV_LAW] = rb.law
    RV[RV_IND] = 1.0 if rb.inductive else 0.0
    RV[RV_SF:RV_SF + len(rb.SF)] = rb.SF
    RV[RV_IP:RV_IP + NIP] = rb.IP
    RV[RV_W:RV_W + NW] = rb.W
    if rb.FV is not None:
        RV[RV_FON] = 1.0
        RV[RV_FHOLD] = rb.fix_hold
        RV[RV_FBURST] = rb.fix_burst
        RV[RV_FV:RV_FV + len(rb.FV)] = rb.FV
    return RV


def last_disarm(Z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sample number, reason code) of the safety machine's last disarm (-1, 0: none) from
    pipeline states ``Z`` (..., NPZ): the safety state is its last NQ entries."""
    Z = np.asarray(Z, dtype=float)
    return Z[..., Z.shape[-1] - NQ + Q_KD], Z[..., Z.shape[-1] - NQ + Q_WHY]
