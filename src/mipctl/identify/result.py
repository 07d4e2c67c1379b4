"""The result of an identification (:class:`Identification`) and the parameter combinations the
experiments determine (:func:`combinations`)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from ..actuators import DCMotor
from ..errors import IdentifyError, MipctlWarning
from ..params import Params
from ..realism import Imperfections, WheelFriction
from .experiments import SIDES, robot_values

__all__ = ["Identification", "combinations"]


@dataclass(frozen=True)
class Identification:
    """The result of :func:`fit`.

    Attributes
    ----------
    estimates, stderr : dict
        Estimated parameter -> value, standard error (SI units of the field; per wheel
        ``_r`` / ``_l``; ``I_wa_*`` the wheel's own axle inertia, the rotor's N² J apart).
    names : tuple
        The estimated parameters, in the order of ``correlation``.
    correlation : ndarray
        Their correlation matrix.
    undetermined : dict
        Parameter -> why the logs do not determine it (kept at its default or known value).
    known : dict
        The values given as known.
    combinations : dict
        Name -> (value, stderr) of the combinations the logs determine (``docs/identification.md``).
    residual_rms, whiteness : dict
        ``"<log>:<column>"`` -> RMS of the residual (column units); (Ljung–Box Q, p-value).
    nuisance : dict
        The per-log unknowns (initial state, sensor biases) at the optimum.
    variance : float
        s², the residual variance of the weighted residuals (1 when the noise is as modelled).
    seconds : float
        Time of the fit [s].
    evaluations : int
        Residual evaluations of the optimiser (``least_squares``' ``nfev``).
    converged : bool
        The optimiser met its tolerances (False: it stopped at its evaluation limit).
    traces : tuple
        Per log: (source, kind, t, {column: (measured, predicted)}).
    """

    estimates: dict
    stderr: dict
    names: tuple
    correlation: np.ndarray
    undetermined: dict
    known: dict
    combinations: dict
    residual_rms: dict
    whiteness: dict
    nuisance: dict
    variance: float
    seconds: float
    evaluations: int = 0
    converged: bool = True
    traces: tuple = field(repr=False, default=())

    def value(self, name: str) -> float:
        """The estimate of ``name``, else its known value, else its default."""
        if name in self.estimates:
            return self.estimates[name]
        return self.known.get(name, robot_values()[name])

    def _side(self, stem: str, side: str | None) -> float:
        if side is None:
            return 0.5 * (self.value(f"{stem}_r") + self.value(f"{stem}_l"))
        if side not in SIDES:
            raise IdentifyError(f"side = {side!r}: must be 'r', 'l' or None (the mean of both)")
        return self.value(f"{stem}_{side}")

    def defaults(self) -> list[str]:
        """The Params / DCMotor / WheelFriction fields these logs leave at their defaults."""
        return sorted(n for n in self.undetermined if n not in self.known)

    def to_params(self) -> Params:
        """A :class:`Params` with the identified (or known) M_b, c_z, I_y, I_z and I_wa (the mean
        of the wheels; the wheel's own, the rotor's N² J apart), the known (else Table 2's) M_w, b,
        I_wd, R, g; every other field at Table 2's value.  Warns which identified fields are at
        their defaults."""
        at_default = [n for n in ("M_b", "c_z", "I_y", "I_z", "I_wa_r", "I_wa_l") if n in self.defaults()]
        if at_default:
            warnings.warn(f"to_params: {', '.join(at_default)} not determined by the logs: at the default",
                          MipctlWarning, stacklevel=2)
        return Params.paper().replace(M_b=self.value("M_b"), c_z=self.value("c_z"), I_y=self.value("I_y"),
                                      I_z=self.value("I_z"), I_wa=self._side("I_wa", None),
                                      **{k: self.value(k) for k in ("M_w", "b", "I_wd", "R", "g")})

    def to_motor(self, side: str | None = None) -> DCMotor:
        """A :class:`DCMotor` with the identified k_t, k_e, R_a of wheel ``side`` ("r", "l"; None:
        the mean), the other fields known or default."""
        base = DCMotor()
        extra = {k: self.known[k] for k in ("gear_ratio", "efficiency", "current_limit", "rotor_inertia")
                 if k in self.known}
        fitted = {k: self._side(k, side) for k in ("torque_constant", "emf_constant", "resistance")}
        return DCMotor(**{**base.to_dict(), **extra, **fitted})

    def to_compensation(self) -> Imperfections:
        """The firmware's duty deadband compensation (:class:`~mipctl.realism.Imperfections`,
        ``deadband_comp``, what ``mipctl export c --motor`` bakes in): the mean of the wheels'
        estimated deadbands if it is more than 3 standard errors above 0 (one duty for both
        bridges), else 0 (none: a deadband the logs do not show is not compensated)."""
        est = [self.estimates.get(f"deadband_{s}") for s in SIDES]
        if None in est:
            return Imperfections()
        mean = 0.5 * (est[0] + est[1])
        err = 0.5 * float(np.hypot(self.stderr[f"deadband_{SIDES[0]}"], self.stderr[f"deadband_{SIDES[1]}"]))
        return Imperfections(deadband_comp=float(min(mean, 0.5))) if mean > 3.0 * err else Imperfections()

    def to_friction(self, side: str | None = None) -> WheelFriction:
        """A :class:`WheelFriction` of wheel ``side`` (None: the mean of both)."""
        return WheelFriction(self._side("viscous", side), self._side("coulomb", side),
                             self.known.get("smoothing", WheelFriction().smoothing))


def combinations(values: dict) -> dict[str, float]:
    """The combinations of the parameters the experiments determine (``docs/identification.md``):
    the pendulum's length ``(I_y + M_b c_z² + 2 (N−1)² J)/(M_b c_z)`` [m] and, per wheel, with
    I_w = I_wa + N² J: ``accel_per_volt`` η N k_t/(R_a I_w) [rad/s²/V], ``emf_rate`` η N² k_t k_e/(R_a I_w)
    [1/s], ``viscous_rate`` c_v/I_w [1/s], ``coulomb_accel`` τ_c/I_w [rad/s²], ``torque_per_volt``
    η N k_t/R_a [N m/V], ``wheel_inertia`` I_w [kg m²], ``kt_over_ra`` k_t/R_a [N m/(A Ω)]; the
    yaw inertia about the vertical through the axle's middle, upright, ``yaw_inertia`` =
    I_z + 2 I_wd + 2 b² M_w + 2 b² Ī_w / R² (b4 of eq. 3, Ī_w the wheels' mean I_w) [kg m²]."""
    v = values
    N, J, eta = v["gear_ratio"], v["rotor_inertia"], v["efficiency"]
    out = {"pendulum_length": (v["I_y"] + v["M_b"] * v["c_z"] ** 2 + 2.0 * (N - 1.0) ** 2 * J) / (v["M_b"] * v["c_z"])}
    iw_mean = 0.5 * (v["I_wa_r"] + v["I_wa_l"]) + N ** 2 * J
    out["yaw_inertia"] = Params.paper().replace(I_z=v["I_z"], I_wd=v["I_wd"], M_w=v["M_w"], b=v["b"], R=v["R"],
                                                I_wa=iw_mean).b4
    for s in SIDES:
        iw = v[f"I_wa_{s}"] + N ** 2 * J
        tpv = eta * N * v[f"torque_constant_{s}"] / v[f"resistance_{s}"]
        out.update({f"accel_per_volt_{s}": tpv / iw, f"emf_rate_{s}": tpv * N * v[f"emf_constant_{s}"] / iw,
                    f"viscous_rate_{s}": v[f"viscous_{s}"] / iw, f"coulomb_accel_{s}": v[f"coulomb_{s}"] / iw,
                    f"torque_per_volt_{s}": tpv, f"wheel_inertia_{s}": iw,
                    f"kt_over_ra_{s}": v[f"torque_constant_{s}"] / v[f"resistance_{s}"]})
    return out
