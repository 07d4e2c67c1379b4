"""The robot chain of a simulated bench log (:func:`mipctl.identify.experiments.experiment`'s
``realism``): its sensors, and the plant side of its imperfections that acts on a bench
experiment's motor driver (:mod:`mipctl._kernels.imperfect`): the bridges' duty deadband and
gains (:func:`~mipctl._kernels.imperfect.effective_duty`, in the bench model itself), the
battery's sag under the motors' current (:func:`~mipctl._kernels.imperfect.bus_voltage`) and the
battery ADC that reads it (:func:`~mipctl._kernels.imperfect.adc_step`)."""

from __future__ import annotations

import numpy as np

from .._kernels import imperfect as KI
from ..errors import IdentifyError
from ..realism import Imperfections, Realism
from ..sensors import Sensors

__all__ = ["chain", "bus_voltages", "adc_readings"]


def chain(realism, sensors) -> tuple[Sensors, Imperfections | None, Realism | None]:
    """The sensors, the imperfections (None: none) and the robot :class:`~mipctl.Realism` (None:
    ``sensors`` alone) of ``experiment``'s ``realism`` (a robot realism or a preset name) or
    ``sensors`` (not both: one :class:`IdentifyError`)."""
    if realism is not None and sensors is not None:
        raise IdentifyError("realism and sensors: give one, not both (the realism's sensors read the log; "
                            "e.g. realism=Realism.robot(sensors=...))")
    if realism is None:
        return (Sensors() if sensors is None else sensors), None, None
    rl = Realism.preset(realism) if isinstance(realism, str) else realism
    if not isinstance(rl, Realism):
        raise IdentifyError(f"realism = {realism!r:.60}: must be a mipctl.Realism or a preset name ('robot')")
    if rl.sensors is None:
        raise IdentifyError(f"realism = {realism!r:.60}: the log is read by the robot's sensors; give a robot "
                            "realism (Realism.robot(...) or 'robot')")
    return rl.sensors, rl.imperfections, rl


def bus_voltages(armed, duties, speeds, voc, IP, motors, gains, deadbands) -> np.ndarray:
    """The battery's terminal voltage [V] per sample under the bridges' duties
    (:func:`~mipctl._kernels.imperfect.effective_duty` of ``duties``, 0 while ``armed`` is 0) at
    the wheels' ``speeds`` [rad/s] relative to the chassis: ``voc`` [V] less each wheel's sag
    (:func:`~mipctl._kernels.imperfect.bus_voltage` with its own motor vector of ``motors``);
    per wheel (right, left) lists."""
    armed = np.asarray(armed, dtype=float)
    v = np.full(armed.shape, float(voc))
    for d, w, M, g, db in zip(duties, speeds, motors, gains, deadbands):
        de = armed * KI.effective_duty(np.asarray(d, dtype=float), g, db)
        v += KI.bus_voltage(voc, de, 0.0, w, 0.0, 0.0, 0.0, 0.0, IP[KI.IP_RINT], M) - voc
    return v


def adc_readings(v, voc, IP) -> np.ndarray:
    """What the battery ADC reads [V] at each sample of the bus voltage ``v`` [V]: read at rest
    (``voc``) before the log, then every ``IP[IP_ADC_N]`` samples to ``IP[IP_ADC_LSB]``."""
    read, left = KI.adc_read(voc, IP[KI.IP_ADC_LSB]), IP[KI.IP_ADC_N] - 1.0
    out = np.empty(len(v))
    for k in range(len(v)):
        read, left = KI.adc_step(read, left, v[k], IP)
        out[k] = read
    return out
