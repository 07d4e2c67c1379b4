"""Physical parameters of the mobile inverted pendulum (Table 1, Table 2, eq. 3).

The bottom layer of mipctl: everything else takes a :class:`Params`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
from .errors import ParamsError
from .fileio import read_toml
from .fields import check_fields

__all__ = ["Params", "ParamsError", "PAPER_X0", "WHEEL_RATIO_RANGE", "NP_ROBOT"]

#: the paper's initial condition of Figs 14-25, in the state order (x, y, θ, α, α̇, v, θ̇)
PAPER_X0 = (1.0, -5.0, 0.3, -0.25, 0.25, 0.25, 0.25)
#: the range a wheel-diameter ratio E_d = D_R/D_L may take (a wheel pair 10 % apart is broken)
WHEEL_RATIO_RANGE = (0.9, 1.1)
#: length of the robot chain's parameter vector (:meth:`Params.as_array` with ``wheels=True``)
NP_ROBOT = 11


def _shown(val: Any) -> str:
    text = repr(val)
    return text if len(text) <= 40 else text[:37] + "..."


@dataclass(frozen=True)
class Params:
    """Physical parameters of the MIP (Table 1 of the paper).

    Attributes
    ----------
    M_b : mass of the pendulum body [kg]
    M_w : mass of each wheel [kg]
    R : wheel radius [m]
    c_z : height of the body's centre of mass above the wheel axle [m]
    b : half the distance between the wheels [m] (Table 1 lists 2b)
    g : gravitational acceleration [m/s^2] (Table 2 prints the unit "N")
    I_x, I_y, I_z : principal inertias of the body about its centre of mass [kg m^2];
        x forward, y along the axle (pitch), z up the pendulum
    I_wd : inertia of each wheel about a diameter [kg m^2] (Table 2's "I_w")
    I_wa : inertia of each wheel about its axle [kg m^2]
    E_d : wheel-diameter ratio D_R/D_L of the right to the left wheel [-] (Borenstein & Feng
        1996), 1 by default; ``R`` is then the mean radius, R_r = 2R E_d/(1 + E_d) and
        R_l = 2R/(1 + E_d) (:meth:`wheel_radii`).  Only the robot chain reads it (the plant's
        wheel kinematics and ground forces, the on-board odometry); the models' inertial terms
        use the mean radius (``docs/robot.md``)

    Examples
    --------
    >>> p = Params.paper()
    >>> round(p.b3, 4), round(p.b5, 3)
    (4.8404, 0.39)
    >>> Params.paper().replace(M_b=-1.0)
    Traceback (most recent call last):
    ...
    mipctl.errors.ParamsError: M_b = -1.0: must be finite and > 0
    """

    M_b: float
    M_w: float
    R: float
    c_z: float
    b: float
    g: float
    I_x: float
    I_y: float
    I_z: float
    I_wd: float
    I_wa: float
    E_d: float = 1.0

    # ------------------------------------------------------------------ construction
    def __post_init__(self) -> None:
        check_fields(self, "", ParamsError, ranges={"E_d": WHEEL_RATIO_RANGE})
        try:
            with np.errstate(over="raise"):
                derived = (self.b1, self.b2, self.b3, self.b4, self.b5)
            if not all(math.isfinite(v) for v in derived):
                raise OverflowError
            self.check_assumptions(*derived, self.R)
        except (OverflowError, FloatingPointError):
            big = self._most_extreme()
            raise ParamsError(f"{big} = {_shown(getattr(self, big))}: out of range (b1...b5 of eq. (3) "
                              "overflow or underflow)") from None
        except ParamsError as exc:
            # with positive masses, lengths and inertias T1, T2, g5, g6 > 0 hold exactly (see
            # check_assumptions): a failure here is rounding, from a value far out of scale
            big = self._most_extreme()
            raise ParamsError(f"{big} = {_shown(getattr(self, big))}: out of range ({exc} in floating point)") from None

    def _most_extreme(self) -> str:
        """The field farthest (in orders of magnitude) from Table 2."""
        ref = {"M_b": 3.9, "M_w": 0.375, "R": 0.1025, "c_z": 0.1, "b": 0.162, "g": 9.8, "I_x": 0.02,
               "I_y": 0.015, "I_z": 0.01, "I_wd": 0.002, "I_wa": 0.001}
        return max(ref, key=lambda k: abs(math.log(getattr(self, k) / ref[k])))

    @staticmethod
    def check_assumptions(b1: float, b2: float, b3: float, b4: float, b5: float, R: float) -> None:
        """The paper's standing assumptions T1, T2, g5, g6 > 0 on A_s = (−π/2, π/2).

        Each function is monotone in cos α or cos² α on A_s, so checking the two ends α = 0
        and |α| → π/2 is exact.  With positive masses, lengths and inertias they always hold
        (b2 b3 − b5² = M_b c_z² (2 M_w + 2 I_wa/R²) + I_y b3 > 0, b4 + b1 > 0, ...); the check
        guards parameter sets given through b1...b5 and documents the assumptions.

        Examples
        --------
        >>> Params.check_assumptions(0.05, 0.03, 4.8, 0.07, 0.39, 0.1)
        Traceback (most recent call last):
        ...
        mipctl.errors.ParamsError: T1(α) ≤ 0 at α=0.0: b2·b3 must exceed b5²
        """
        checks = [
            ("T1", b2 * b3 - b5**2, 0.0, "b2·b3 must exceed b5²"),
            ("T1", b2 * b3, math.pi / 2, "b2·b3 must be > 0"),
            ("T2", b4, 0.0, "b4 must be > 0"),
            ("T2", b4 + b1, math.pi / 2, "b4 + b1 must be > 0"),
            ("g5", b3 * R + b5, 0.0, "b3·R + b5 must be > 0"),
            ("g5", b3 * R, math.pi / 2, "b3·R must be > 0"),
            ("g6", b2 + R * b5, 0.0, "b2 + R·b5 must be > 0"),
            ("g6", b2, math.pi / 2, "b2 must be > 0"),
        ]
        for name, value, alpha, rule in checks:
            if not value > 0.0:
                where = "0.0" if alpha == 0.0 else "±pi/2"
                raise ParamsError(f"{name}(α) ≤ 0 at α={where}: {rule}")

    @classmethod
    def paper(cls) -> "Params":
        """Table 2 of the paper (taken there from its ref. [25]); one shared instance (frozen),
        made and checked once."""
        return _table2(cls)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Params":
        """Build from a mapping; missing keys default to Table 2, unknown keys are refused."""
        if not isinstance(data, dict):
            raise ParamsError(f"params: must be a mapping of parameter names to numbers, not {type(data).__name__}")
        names = {f.name for f in fields(cls)}
        unknown = sorted(map(str, set(data) - names))
        if unknown:
            raise ParamsError(f"unknown parameter {unknown[0]!r}: expected one of {sorted(names)}")
        return replace(cls.paper(), **data)

    @classmethod
    def from_toml(cls, path: str | Path) -> "Params":
        """Load from a TOML file with the fields at top level or under ``[params]``."""
        data = read_toml(path, "params file", ParamsError)
        data = data.get("params", data)
        return cls.from_dict(data)

    def replace(self, **changes: float) -> "Params":
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    def to_dict(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def to_toml(self, comment: str = "") -> str:
        """The parameters as a TOML ``[params]`` table (what :meth:`from_toml` reads), every
        float written exactly (``repr``); ``comment`` lines first, each prefixed with ``#``.

        >>> import tomllib
        >>> Params.from_dict(tomllib.loads(Params.paper().to_toml())["params"]) == Params.paper()
        True
        """
        head = "".join(f"# {line}\n" for line in comment.splitlines())
        return head + "[params]\n" + "".join(f"{k} = {float(v)!r}\n" for k, v in self.to_dict().items())

    # ------------------------------------------------------------------ eq. (3)
    @property
    def b1(self) -> float:
        """b1 = M_b c_z² + I_x − I_z (eq. 3): tilt dependence of the yaw inertia."""
        return self.M_b * self.c_z**2 + self.I_x - self.I_z

    @property
    def b2(self) -> float:
        """b2 = M_b c_z² + I_y (eq. 3): pitch inertia about the axle."""
        return self.M_b * self.c_z**2 + self.I_y

    @property
    def b3(self) -> float:
        """b3 = (M_b R² + 2(I_wa + M_w R²))/R² (eq. 3): effective translational mass."""
        return (self.M_b * self.R**2 + 2.0 * (self.I_wa + self.M_w * self.R**2)) / self.R**2

    @property
    def b4(self) -> float:
        """b4 = (R²(I_z + 2 I_wd + 2 b² M_w) + 2 b² I_wa)/R² (eq. 3): yaw inertia upright."""
        return (self.R**2 * (self.I_z + 2.0 * self.I_wd + 2.0 * self.b**2 * self.M_w)
                + 2.0 * self.b**2 * self.I_wa) / self.R**2

    @property
    def b5(self) -> float:
        """b5 = M_b c_z (eq. 3): first moment of the body about the axle."""
        return self.M_b * self.c_z

    def as_array(self, wheels: bool = False) -> np.ndarray:
        """Packed vector used by the compiled kernels: (b1, b2, b3, b4, b5, R, b, g, M_b, c_z),
        and with ``wheels`` the wheel-diameter ratio E_d after them (the robot chain's vector of
        :data:`NP_ROBOT` entries, read by :func:`mipctl._kernels.sensors.wheel_factors`).

        The layout is defined once here and read by :mod:`mipctl._kernels`.
        """
        base = [self.b1, self.b2, self.b3, self.b4, self.b5, self.R, self.b, self.g, self.M_b, self.c_z]
        return np.array(base + [self.E_d] if wheels else base, dtype=float)

    def wheel_radii(self) -> tuple[float, float]:
        """(R_r, R_l) [m]: the right and left wheel radii of mean ``R`` and ratio ``E_d``.

        >>> [round(r, 6) for r in Params.paper().replace(E_d=1.01).wheel_radii()]
        [0.10301, 0.10199]
        """
        return 2.0 * self.R * self.E_d / (1.0 + self.E_d), 2.0 * self.R / (1.0 + self.E_d)


@functools.cache
def _table2(cls: type) -> Params:
    return cls(M_b=3.9, M_w=0.375, R=0.1025, c_z=0.1, b=0.162, g=9.8, I_x=0.02, I_y=0.015, I_z=0.01, I_wd=0.002,
               I_wa=0.001)
