"""Test helper: the axes of a matplotlib figure that show data without naming what their axes carry."""

from __future__ import annotations


def unlabelled_axes(fig) -> list[str]:
    """Every axes of ``fig`` that draws something (lines, bars, points) and lacks a y label, or an
    x label on itself or on an axes it shares its x axis with (a column of panels labelled once at
    the bottom), as ``"title: what is missing"``."""
    bad = []
    for ax in fig.axes:
        if not ax.get_visible() or not ax.axison or not (ax.lines or ax.patches or ax.collections):
            continue
        shared = ax.get_shared_x_axes().get_siblings(ax)
        missing = [name for name, ok in (("x label", any(a.get_xlabel().strip() for a in shared)),
                                         ("y label", bool(ax.get_ylabel().strip()))) if not ok]
        if missing:
            bad.append(f"{ax.get_title() or fig.get_suptitle()}: {', '.join(missing)}")
    return bad
