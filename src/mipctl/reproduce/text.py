"""Number formatting of the report (one place, so the tests can re-derive every printed number)."""

from __future__ import annotations

__all__ = ["fmt", "fmt_t", "at", "stays"]


def fmt(x, unit: str = "", digits: int = 3) -> str:
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return f"{x:d}{unit}"
    x = float(x)
    if x == 0:
        s = "0"
    elif abs(x) >= 1e6 or abs(x) < 1e-3:
        s = f"{x:.{digits - 1}e}"
    elif abs(x) >= 10 ** digits:
        s = f"{x:.0f}"
    else:
        s = f"{x:.{digits}g}"
    return s + unit


def fmt_t(x) -> str:
    return "not reached" if x is None else fmt(x, " s", 4)



def at(t, event: str) -> str:
    """``"within 5 cm at 12.3 s"``; ``"never within 5 cm"`` when ``t`` is None (not reached in the run)."""
    return f"never {event}" if t is None else f"{event} at {fmt_t(t)}"


def stays(t, where: str) -> str:
    """``"stays within 1 cm from 12.3 s"``; ``"does not stay within 1 cm up to the end"`` when ``t`` is None."""
    return f"does not stay {where} up to the end" if t is None else f"stays {where} from {fmt_t(t)}"
