"""The numeric formulas of mipctl, written once.

Each submodule is plain arithmetic on scalars or NumPy arrays through ``np.*`` names, with
states passed component by component; the same source serves the NumPy path (vectorised
over rows) and the compiled path (:mod:`mipctl.engine.compiled` executes every submodule again
under numba, with ``np`` rebound), and :mod:`mipctl.export.ctrans` translates it into C99.
Submodules:

* :mod:`.dynamics` — the model (1)-(3), the complete model's two extra terms, the input
  transformation (5) and its inverse, the transformation (4), the paper's laws;
* :mod:`.sensors` — IMU kinematics (body rates, specific force at a chassis point), the IMU
  error model (noise, bias walk, quantisation, clipping), wheel-angle rates and encoders;
* :mod:`.motors` — DC gear motors from an H-bridge: duty → torque and its inverse;
* :mod:`.estimators` — complementary filter and extended Kalman filter with odometry;
* :mod:`.onboard` — the on-board pipeline, one sample: estimator → law → duty;
* :mod:`.bench` — the bench experiments of system identification (:mod:`mipctl.identify`);
* :mod:`.robot` — the robot in the closed loop: the plant driven by duty cycles through its
  motors (with the wheel angles and currents as auxiliary states), its sensors' samples.
* :mod:`.fix` — an absolute position fix: its samples in the plant, and its pose filter on board
  (after the EKF pipeline's step: the odometry pose corrected, latency and outliers handled).

The kernel subset
-----------------
A kernel module contains only

* a docstring; ``import numpy as np``; ``from .<sibling> import <names>`` (kernel modules
  only; ``from __future__ import annotations`` is allowed);
* numeric constants ``NAME = <expression>`` or ``(A, B, ...) = (<expression>, ...)`` of
  literals, earlier constants, imported constants, ``np.pi`` and ``+ - * / **`` (the index
  constants of parameter vectors, sizes); other module-level values (tables for the Python
  side) are allowed but no kernel may read them;
* functions.

A kernel function has positional parameters only.  **A parameter whose name starts with an
upper-case letter is a vector** (``P``, ``M``, ``S``, ``E``, ``K``, ``G``, ``Z``, ``X``...;
in NumPy an array (k,) or (k, N) for one vector per row), read by subscripts; every other
parameter is a scalar (in NumPy an array over rows, broadcasting).  The body is a sequence
of

* assignments ``name = expr``, ``a, b = kernel_call(...)`` (unpacking the results of a
  kernel function), ``V[index] = expr`` and ``V[index] += expr`` on list locals;
* list locals: ``V = [0.0] * N`` (N a constant) or a list or tuple display
  ``V = [e0, e1, ...]`` — fixed-size vectors (a stack array in C); a call's tuple of scalar
  results assigned to one name is such a vector too; a local assigned an integer constant is
  an integer (usable in indices);
* ``for i in range(n)`` / ``range(a, n)`` with integer bounds (constants, loop variables and
  ``+ - *`` of them), no ``else``;
* ``if cond:`` / ``else:`` **only on configuration scalars** (the same for every row, such as
  the paper law's ``stage``), never on values of the state: selects are ``np.where``;
* exactly one ``return`` as the last statement: a scalar, a tuple of scalars and vectors
  (list locals or list displays), or one kernel call (its results are forwarded).

Expressions: numbers, names, ``+ - * /`` and ``**`` (integer constant exponents are exact
products in C), unary ``-``, single comparisons ``< <= > >= == !=``, ``&``, ``|`` and ``~``
on comparisons (never ``and``/``or``/``not``; ``np.where`` of two comparisons is one),
subscripts ``V[index]`` with integer
expressions of constants and loop variables, calls of sibling kernel functions (vectors are
passed by name), and ``np.sin, np.cos, np.tan, np.arctan2, np.arctan, np.sqrt, np.exp,
np.log, np.tanh, np.floor, np.abs, np.sign, np.where, np.minimum, np.maximum, np.isfinite``
and ``np.pi``.  No allocation other than list locals, no method calls, no attribute access
other than ``np.*``, no recursion, no Python ``if`` on a state value.  Division by a
quantity that may be zero must be guarded in every branch of a ``np.where`` (NumPy
evaluates both).

Filter and controller state is a fixed-size vector ``Z`` passed in and returned as a new
list (``Z_new``): no argument is modified.  Backends: NumPy runs the source as it is;
numba compiles it with ``np.where`` a scalar select and ``np.minimum``/``np.maximum``
scalar min/max (``tests/_kernel_check.py``); :mod:`mipctl.export.ctrans` refuses anything
outside this subset with the module, function and line.
"""

from .dynamics import (HALF_PI, accelerations, energy, from_z, paper_inputs, paper_law, pfl_torques,
                       theta_ref, to_goal_frame, to_z)
from .estimators import NZ_CF, NZ_EKF, cf_init, cf_step, ekf_init, ekf_step
from .motors import duty_for_torques, motor_current_rates, motor_torques, torques_from_currents, wheel_speeds
from .onboard import init_cf, init_ekf, law_init, law_step, step_cf, step_ekf, torque_command
from .sensors import (body_rates, encoder_angles, encoder_counts, imu_bias_init, imu_bias_step, imu_sample,
                      sensor_readings, specific_force, wheel_angle_rates)

__all__ = ["HALF_PI", "accelerations", "energy", "from_z", "paper_inputs", "paper_law", "pfl_torques",
           "theta_ref", "to_goal_frame", "to_z",
           "body_rates", "specific_force", "wheel_angle_rates", "encoder_counts", "encoder_angles",
           "imu_sample", "imu_bias_init", "imu_bias_step", "sensor_readings",
           "wheel_speeds", "motor_torques", "motor_current_rates", "torques_from_currents", "duty_for_torques",
           "ekf_init", "ekf_step", "cf_init", "cf_step", "NZ_EKF", "NZ_CF",
           "law_init", "law_step", "init_ekf", "step_ekf", "init_cf", "step_cf", "torque_command"]
