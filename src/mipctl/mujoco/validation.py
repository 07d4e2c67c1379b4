"""Cross-validation of the MuJoCo plant against both ODE models (``docs/validation.md``).

``python -m mipctl.mujoco.validation`` prints the tables of ``docs/validation.md``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..controllers import PaperController
from ..params import PAPER_X0, Params
from ..simulate import simulate
import mujoco
from .plant import MujocoPlant
from ..errors import SimulationError

__all__ = ["OPEN_LOOP_CASES", "SLIP_CASE", "SPIN_CASE", "OPEN_BOUND", "CLOSED_BOUND", "open_loop_errors",
           "closed_loop_errors", "slip_sweep", "report"]

#: open-loop cases of ``docs/validation.md``: (name, x0, (τ_r, τ_l), horizon [s])
OPEN_LOOP_CASES = (
    ("tilted fast turn", (0.0, 0.0, 0.0, 0.3, 0.0, 1.0, 2.0), (0.0, 0.0), 0.2),
    ("tilted turn, torques", (0.0, 0.0, 0.0, 0.1, 0.0, 0.5, 1.0), (0.1, 0.2), 0.3),
    ("tilted back, reversing turn", (0.0, 0.0, 1.0, -0.2, 0.5, -0.8, -3.0), (-0.2, 0.1), 0.25),
    ("spin in place", (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), (0.3, -0.3), 1.0),
    ("heading across ±π", (0.5, -0.3, 3.0, 0.0, 0.0, 0.5, 2.0), (0.05, -0.05), 0.5),
    ("forward push", (0.0, 0.0, 0.0, 0.05, 0.0, 0.0, 0.0), (0.05, 0.05), 0.5),
)

#: slip cases: the tilted fast turn needs a lateral friction force of about 0.2 × the weight
#: (centripetal M v θ̇); the hard spin about 0.3 × the load on each wheel
SLIP_CASE = OPEN_LOOP_CASES[0]
SPIN_CASE = ("hard spin in place", (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), (0.8, -0.8), 0.5)

#: max |MuJoCo − FullModel| accepted in open loop (every case of OPEN_LOOP_CASES):
#: x, y [m], θ, α [rad], α̇ [rad/s], v [m/s], θ̇ [rad/s]
OPEN_BOUND = np.array([1e-3, 1e-3, 1e-3, 5e-3, 5e-2, 2e-3, 2e-2])
#: ... in closed loop (10 s of the paper's controller from PAPER_X0, control held 1 ms)
CLOSED_BOUND = np.array([1e-3, 1e-2, 5e-4, 2e-4, 2e-4, 2e-3, 5e-4])


def _ode(model: str, x0, tau, duration: float, dt: float, params: Params | None):
    tau = np.asarray(tau, dtype=float)
    return simulate(x0, model=model, controller=lambda t, s: tau, duration=duration, dt=dt,
                    params=params, compiled=False)


def _max_err(a, b) -> np.ndarray:
    n = min(len(a), len(b))
    return np.abs(np.asarray(a)[:n] - np.asarray(b)[:n]).max(axis=0)


def open_loop_errors(x0, tau, duration: float, params: Params | None = None, dt: float = 1e-3,
                     ode_dt: float = 1e-4, ref_params: Params | None = None, **settings: Any) -> dict[str, Any]:
    """Constant torques from ``x0``: max |MuJoCo − model| over the horizon, per state component.

    The references are :func:`mipctl.simulate` with RK4 at ``ode_dt`` on ``ref_params``
    (default: the plant's ``params``), sampled every ``dt``.  Returns a dict with ``full``,
    ``paper``, ``full_vs_paper`` (each (7,)), ``status``, ``max_slip`` (largest slip speed of a
    wheel's contact point [m/s]), ``max_roll`` [rad] and the trajectories.
    """
    tau = np.asarray(tau, dtype=float)
    plant = MujocoPlant(params, **settings)
    diag = {"slip": 0.0, "roll": 0.0}

    def ctrl(t, s):
        e = plant.extras()
        diag["slip"] = max(diag["slip"], e["slip_r"], e["slip_l"])
        diag["roll"] = max(diag["roll"], abs(e["roll"]))
        return tau
    # the engine's own timestep, so that the diagnostics see every engine step; compared every dt
    h = plant.timestep
    m = simulate(x0, model=plant, controller=ctrl, duration=duration, dt=h, compiled=False)
    j = int(round(dt / h))
    m = m.subset(slice(None, None, j))
    k = int(round(dt / ode_dt))
    rp = ref_params if ref_params is not None else params
    full = _ode("full", x0, tau, duration, ode_dt, rp).states[::k]
    paper = _ode("paper", x0, tau, duration, ode_dt, rp).states[::k]
    return {"full": _max_err(m.states, full), "paper": _max_err(m.states, paper),
            "full_vs_paper": _max_err(full, paper), "status": m.status, "max_slip": diag["slip"],
            "max_roll": diag["roll"], "t": m.t, "mujoco": m.states, "ref_full": full, "ref_paper": paper}


def closed_loop_errors(duration: float = 10.0, control_period: float = 1e-3, x0=None,
                       params: Params | None = None, reference: str = "held", **settings: Any) -> dict[str, Any]:
    """The paper's controller (28) from the paper's initial state on MuJoCo and on both ODE
    models.  ``reference="held"``: the ODE runs get the same sampled control (zero-order hold
    at ``control_period``); ``"continuous"``: the ODE runs evaluate the controller at every RK4
    stage (the continuous-time loop)."""
    if reference not in ("held", "continuous"):
        raise SimulationError(f"reference {reference!r}: must be 'held' or 'continuous'")
    x0 = PAPER_X0 if x0 is None else x0
    m = simulate(x0, model=MujocoPlant(params, **settings), controller=PaperController(params),
                 duration=duration, dt=control_period)
    ref = {}
    for name in ("full", "paper"):
        r = simulate(x0, model=name, controller=PaperController(params), duration=duration,
                     dt=control_period / 2, params=params,
                     control_period=control_period if reference == "held" else None)
        ref[name] = r.states[::2]
    return {"full": _max_err(m.states, ref["full"]), "paper": _max_err(m.states, ref["paper"]),
            "full_vs_paper": _max_err(ref["full"], ref["paper"]), "status": m.status,
            "final": m.final_state, "final_full": ref["full"][-1], "t": m.t, "mujoco": m.states,
            "ref_full": ref["full"]}


def slip_sweep(frictions=(2.0, 0.5, 0.3, 0.25, 0.2, 0.15, 0.1, 0.05), case=SLIP_CASE,
               params: Params | None = None, **settings: Any) -> list[dict[str, Any]]:
    """Lower the floor's friction: error against the (no-slip) complete model and the largest
    slip speed of a wheel's contact point, for each coefficient."""
    _name, x0, tau, duration = case
    out = []
    for mu in frictions:
        e = open_loop_errors(x0, tau, duration, params, friction=mu, **settings)
        out.append({"friction": mu, "full": e["full"], "max_slip": e["max_slip"], "status": e["status"]})
    return out


def _row(cells) -> str:
    return "| " + " | ".join(cells) + " |"


def report() -> str:
    """The tables of ``docs/validation.md`` (``python -m mipctl.mujoco.validation``)."""
    from ..models import FullModel

    names = ("x", "y", "θ", "α", "α̇", "v", "θ̇")
    p = Params.paper()
    lam = float(np.max(np.linalg.eigvals(FullModel(p).linearize()[0]).real))
    lines = ["## Set-up", "",
             f"- MuJoCo {mujoco.__version__}; unstable eigenvalue of the upright robot {lam:.2f} 1/s "
             f"(time constant {1 / lam:.3f} s)",
             f"- axle sunk by the soft floor at rest: {MujocoPlant()._sink:.2e} m", ""]
    lines += ["## Open loop: max |MuJoCo − model| over the horizon", "",
              _row(["case", "T [s]", "ref"] + list(names)), _row(["---"] * 10)]
    roll, self_check = 0.0, 0.0
    for name, x0, tau, T in OPEN_LOOP_CASES:
        e = open_loop_errors(x0, tau, T)
        roll = max(roll, e["max_roll"])
        coarse = _ode("full", x0, tau, T, 2e-4, None).states[::5]
        self_check = max(self_check, float(_max_err(e["ref_full"], coarse).max()))
        for ref in ("full", "paper", "full_vs_paper"):
            label = {"full": "MuJoCo−full", "paper": "MuJoCo−paper", "full_vs_paper": "full−paper"}[ref]
            lines.append(_row([name if ref == "full" else "", f"{T:g}" if ref == "full" else "", label]
                              + [f"{v:.1e}" for v in e[ref]]))
    lines += ["", f"- bound asserted on MuJoCo−full: {', '.join(f'{n} {b:.0e}' for n, b in zip(names, OPEN_BOUND))}",
              f"- largest |roll| of the chassis over these cases: {roll:.1e} rad",
              f"- ODE reference self-check, max |RK4(0.1 ms) − RK4(0.2 ms)| over these cases: {self_check:.1e}"]
    lines += ["", "## Open loop: perturbed plant parameters (the reference keeps Table 2)", "",
              _row(["MuJoCo built with", "cases beyond the bound", "largest error / bound"]), _row(["---"] * 3)]
    perturbed = [("I_wa and I_wd swapped", p.replace(I_wa=p.I_wd, I_wd=p.I_wa)),
                 ("I_z + 10 %", p.replace(I_z=1.1 * p.I_z)), ("c_z + 5 %", p.replace(c_z=1.05 * p.c_z)),
                 ("I_x + 10 %", p.replace(I_x=1.1 * p.I_x)), ("M_w + 10 %", p.replace(M_w=1.1 * p.M_w))]
    for label, q in perturbed:
        worst = [float(np.max(open_loop_errors(x0, tau, T, q, ref_params=p)["full"] / OPEN_BOUND))
                 for _n, x0, tau, T in OPEN_LOOP_CASES]
        lines.append(_row([label, f"{sum(w > 1 for w in worst)} of {len(worst)}", f"{max(worst):.1f}"]))
    lines += ["", "## Closed loop: paper's controller (28), 10 s from PAPER_X0, control held 1 ms", "",
              _row(["ref"] + list(names)), _row(["---"] * 8)]
    c = closed_loop_errors()
    for ref in ("full", "paper", "full_vs_paper"):
        lines.append(_row([ref] + [f"{v:.1e}" for v in c[ref]]))
    lines += ["", f"- bound asserted on MuJoCo−full: {', '.join(f'{n} {b:.0e}' for n, b in zip(names, CLOSED_BOUND))}",
              f"- final state MuJoCo: {np.array2string(c['final'], precision=4)}",
              f"- final state full:   {np.array2string(c['final_full'], precision=4)}", "",
              "## Engine settings (open loop 'tilted fast turn': max Δθ̇; closed loop: max Δy)", "",
              _row(["settings", "open: vs full", "open: vs paper", "closed: vs full", "closed: vs paper",
                    "closed, continuous-time reference: vs full"]),
              _row(["---"] * 6)]
    name, x0, tau, T = OPEN_LOOP_CASES[0]
    variants = [("default (RK4, 0.5 ms, solref 1 ms)", {}),
                ("RK4, 0.5 ms, solref 2 ms", {"solref": (0.002, 1.0)}),
                ("RK4, 0.25 ms, solref 0.5 ms", {"timestep": 2.5e-4, "solref": (5e-4, 1.0)}),
                ("RK4, 1 ms, solref 2 ms", {"timestep": 1e-3, "solref": (0.002, 1.0)}),
                ("implicitfast, 0.5 ms, solref 1 ms", {"integrator": "implicitfast"}),
                ("implicitfast, 0.25 ms, solref 1 ms", {"integrator": "implicitfast", "timestep": 2.5e-4}),
                ("Euler, 0.5 ms, solref 1 ms", {"integrator": "Euler"}),
                ("pyramidal cone, impratio 1", {"cone": "pyramidal", "impratio": 1.0}),
                ("noslip_iterations 0", {"noslip_iterations": 0}),
                ("cylinder wheels (line contact)", {"wheel_geom": "cylinder"})]
    for label, kw in variants:
        e = open_loop_errors(x0, tau, T, **kw)
        cp = 1e-3 if kw.get("timestep", 5e-4) <= 5e-4 else 2e-3
        c = closed_loop_errors(control_period=cp, **kw)
        cc = closed_loop_errors(control_period=cp, reference="continuous", **kw)
        lines.append(_row([label, f"{e['full'][6]:.1e}", f"{e['paper'][6]:.1e}", f"{c['full'][1]:.1e}",
                           f"{c['paper'][1]:.1e}", f"{cc['full'][1]:.1e}"]))
    for case in (SLIP_CASE, SPIN_CASE):
        lines += ["", f"## Wheel slip: '{case[0]}' (x0 = {case[1]}, τ = {case[2]}, {case[3]} s), "
                  "lower friction: max |MuJoCo − full|", "",
                  _row(["μ", "status", "max slip speed [m/s]"] + list(names)), _row(["---"] * 10)]
        for row in slip_sweep(case=case):
            lines.append(_row([f"{row['friction']:g}", row["status"], f"{row['max_slip']:.1e}"]
                              + [f"{v:.1e}" for v in row["full"]]))
    lines += ["", "## Wheel slip in closed loop: paper's controller (28), 10 s from PAPER_X0, lower friction", "",
              _row(["μ", "status", "t_end [s]", "max Δy vs full [m]", "max Δα vs full [rad]"]),
              _row(["---"] * 5)]
    for mu in (2.0, 0.15, 0.12, 0.1, 0.05):
        c = closed_loop_errors(friction=mu)
        lines.append(_row([f"{mu:g}", c["status"], f"{c['t'][-1]:.3f}", f"{c['full'][1]:.1e}", f"{c['full'][3]:.1e}"]))
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    print(report())
