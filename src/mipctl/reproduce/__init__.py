"""Reproduction of the paper's section 4, with an audit of every claim.

:func:`reproduce` runs, on the paper's model and on the complete model,

* homing (17) from one initial condition in each quadrant (Figs 4-7, 2, 3);
* moving toward the target (24) in each quadrant (Figs 9-12);
* the integrated controller (28) from the paper's x(0) with Table 3 gains (Figs 13-25);
* sensitivity studies: k5 = k6 over four decades, sampled-and-held control, halved dt;

then writes the trajectories (``runs/*.npz``), the figures (PNG + SVG), ``metrics.json`` and
``report.md`` / ``report.html``.  Every number of the report is read from the metrics dict that
is saved as ``metrics.json``; every verdict comes from the explicit rules in :data:`RULES`.

Modules: :mod:`.plan` (what runs), :mod:`.tasks` (running them), :mod:`.claims` (verdicts),
:mod:`.studies` (sensitivity tables, findings), :mod:`.figures`, :mod:`.report` (Markdown and
HTML), :mod:`.driver` (:func:`reproduce`).
"""

from .claims import CLAIMS, evaluate_claims
from .driver import command_line, reproduce
from .figures import FIGURES
from .plan import QUADRANTS, RULES, VERDICTS, Config, RunSpec, make_config, plan_runs
from .report import build_report, markdown_to_html, transcription_path

__all__ = ["Config", "RunSpec", "make_config", "plan_runs", "reproduce", "command_line", "evaluate_claims", "RULES",
           "markdown_to_html", "FIGURES", "VERDICTS", "QUADRANTS", "CLAIMS", "build_report", "transcription_path"]
