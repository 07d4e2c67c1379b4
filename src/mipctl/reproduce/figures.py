"""The report's figures: the paper's Figs 2-25 redrawn from the runs, and the sensitivity plots.

:data:`FIGURES` names each figure, the runs it needs, its number and caption and the function
that draws it; the drawings are by family: :mod:`~mipctl.reproduce.fig_paths` (homing and
toward, Figs 2-12), :mod:`~mipctl.reproduce.fig_integrated` (the integrated run, Figs 13-25 and
the animation), :mod:`~mipctl.reproduce.fig_sensitivity`; what they share is in
:mod:`~mipctl.reproduce.fig_common`.
"""

from __future__ import annotations

from typing import Any

from .fig_common import FLOOR, FLOOR_REL, LEGEND, TITLE  # noqa: F401  (importable here as before)
from .fig_integrated import anim_integrated, fig13, panel_fig
from .fig_paths import fig02, fig03, quadrant_fig
from .fig_sensitivity import sens_k, sens_sampling
from .plan import HOMING_FIG, MODELS, QUADRANT_NAME, QUADRANTS, TOWARD_FIG

__all__ = ["FIGURES"]


def _figure_table() -> dict[str, dict[str, Any]]:
    from ..plots import PANELS

    figs: dict[str, dict[str, Any]] = {}

    def deps_q(group, qs=tuple(QUADRANTS)):
        return lambda idx: {idx[group][q][m] for q in qs for m in MODELS}

    figs["fig02_homing_geometry"] = {"draw": fig02, "deps": deps_q("homing", ("q1", "q3")), "number": 2,
                                     "caption": "Homing of MIP toward the target (geometry of (14)-(16), drawn "
                                                "from the homing runs in quadrants III and I)."}
    figs["fig03_homing_trajectory"] = {"draw": fig03, "deps": deps_q("homing", ("q3",)), "number": 3,
                                       "caption": "The trajectory followed by the MIP when it aligns with the line "
                                                  "z3 = 0 (homing run, quadrant III; heading arrows every second)."}
    for q in QUADRANTS:
        figs[f"fig{HOMING_FIG[q]:02d}_homing_{q}"] = {
            "draw": (lambda g, qq: (lambda o, c: quadrant_fig(o, c, g, qq)))("homing", q),
            "deps": deps_q("homing", (q,)), "number": HOMING_FIG[q],
            "caption": f"Response of homing control (17) when the MIP is in quadrant {QUADRANT_NAME[q]}."}
    for q in QUADRANTS:
        figs[f"fig{TOWARD_FIG[q]:02d}_toward_{q}"] = {
            "draw": (lambda g, qq: (lambda o, c: quadrant_fig(o, c, g, qq)))("toward", q),
            "deps": deps_q("toward", (q,)), "number": TOWARD_FIG[q],
            "caption": f"Response for moving toward the target (24) when the MIP is in quadrant {QUADRANT_NAME[q]}."}
    integ = lambda idx: set(idx["integrated"].values())  # noqa: E731
    figs["fig13_z2z5"] = {"draw": fig13, "deps": integ, "number": 13,
                          "caption": "Stable reach and repulsive reach region in the z2–z5 plane, with the trajectory "
                                     "of the integrated run (28)."}
    for num, key, ylabel, caption in PANELS:
        figs[f"fig{num:02d}_{key}"] = {"draw": panel_fig(num, key, ylabel, caption), "deps": integ, "number": num,
                                       "caption": f"{caption} (integrated controller (28), Table 3 gains, "
                                                  "paper's x(0))."}
    figs["anim_integrated"] = {"draw": anim_integrated, "deps": integ, "number": None,
                               "caption": "Animation of the integrated run (28) on the complete model: top view "
                                          "(path, footprint, goal) and side view (tilt), the whole run sped up."}
    figs["sens_k5k6"] = {"draw": sens_k,
                         "deps": lambda idx: {idx["sweep"][t][m] for t in idx["sweep"] for m in MODELS},
                         "number": None, "needs_studies": True,
                         "caption": "Sensitivity (a): k5 = k6 over four decades — time to come within 5 cm against the "
                                    "residual oscillation amplitude, and both against k5."}
    figs["sens_sampling"] = {"draw": sens_sampling,
                             "deps": lambda idx: {v[m] for v in idx["sampling"].values() for m in MODELS},
                             "number": None,
                             "caption": "Sensitivity (b): control sampled and held at 1 kHz, 200 Hz and 100 Hz "
                                        "against the continuous-time loop."}
    return figs


FIGURES = _figure_table()

