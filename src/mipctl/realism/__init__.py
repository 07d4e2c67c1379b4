"""Realism: the loop and plant imperfections a real MIP has and the ideal simulation lacks.

A :class:`Realism` is a signal chain between controller and plant, made of parts, each
``None`` (absent) or an object:

* loop side — :class:`Sampler` (sampled-and-held control), :class:`Delay` (computation
  delay), :class:`SensorNoise` (seeded Gaussian noise on the state the controller sees),
  :class:`Saturation` (torque limit per wheel);
* plant side — :class:`WheelFriction` (viscous and Coulomb friction in the wheels) and
  :class:`ParamMismatch` (the plant's parameters drawn within ±rel of the controller's, one
  range for all or one per field);
* the robot as built — :class:`~mipctl.sensors.Sensors` (IMU and wheel encoders),
  :class:`~mipctl.actuators.Motors` (DC gear motors: the plant input is the duty cycle) and
  :class:`~mipctl.estimators.Estimator` (the on-board filter), together: the controller then
  runs inside the on-board pipeline (estimator → law → torque to duty) and sees only the
  sensor readings (:meth:`Realism.robot`, the string ``"robot"`` wherever a Realism goes).

The same object serves :func:`mipctl.simulate`, :func:`mipctl.simulate_batch`, sweeps, the
comparison and the Gymnasium environment; the closed loop (:mod:`mipctl.engine`) implements
every part once, in the kernels (:mod:`mipctl._kernels.realism`), on both its paths.
``Realism()`` is the benchmark's profile (200 Hz, noise, 1.5 N m, friction, ±20 %);
``Realism.ideal()`` has no part; ``Realism.robot()`` is the robot as built.

Randomness is per run: run ``i`` of a seed draws its noise from the key
``SeedSequence([seed, i, 0])`` and its parameter mismatch from ``SeedSequence([seed, i, 1])``,
and its sensors' (biases, white noise, bias walk) from ``SeedSequence([seed, i, 2])``, so a
run's draws depend on (seed, run id) only — not on batching, chunking or threads.

Friction model
--------------
The relative speed of each wheel with respect to the body is (right, left)
``ω = (v ± b θ̇)/R − α̇``.  The friction torque on each wheel is
``τ_f = −c_v ω − τ_c tanh(ω / ω_ε)``: viscous ``c_v`` [N m s/rad] plus Coulomb ``τ_c`` [N m]
with ``sign`` smoothed by ``tanh`` over ``ω_ε`` [rad/s] (keeps the ODE Lipschitz, so fixed-step
RK4 stays accurate).  It acts between body and wheel exactly where the motor torque does, and
removes power ``τ_f,r ω_r + τ_f,l ω_l ≤ 0`` (tested).
"""

from ..errors import RealismError
from ..actuators import Motors
from ..estimators import Estimator
from ..sensors import Sensors
from .imperfections import BUILDER, COMPENSATIONS, EFFECTS, Imperfections
from .parts import (DEFAULT_NOISE_STD, PERTURBED, Delay, ParamMismatch, Sampler, Saturation, SensorNoise,
                    WheelFriction)
from .plant import FrictionPlant, perturb_params, wheel_speeds
from .preset import REALISTIC, ROBOT_MISMATCH, ROBOT_MISMATCH_UNCALIBRATED, ROBOT_PARTS, Realism, run_keys

__all__ = ["Realism", "RealismError", "Sampler", "Delay", "SensorNoise", "Saturation", "WheelFriction",
           "ParamMismatch", "Sensors", "Motors", "Estimator", "FrictionPlant", "perturb_params", "run_keys",
           "wheel_speeds", "DEFAULT_NOISE_STD", "REALISTIC", "PERTURBED", "ROBOT_MISMATCH",
           "ROBOT_MISMATCH_UNCALIBRATED", "ROBOT_PARTS", "Imperfections", "BUILDER", "EFFECTS", "COMPENSATIONS"]
