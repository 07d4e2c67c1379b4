"""The resource checks made before work starts, written once: a run's number of steps and
the memory its arrays need.  Used by the engine (:mod:`mipctl.engine.spec`) and by the
command line (:mod:`mipctl.commands`), which name their fields differently (``duration`` or
``--duration``) but apply the same rules.

>>> run_length(20.0, 1e-3)
(20.0, 0.001, 20000)
>>> run_length(1e308, 1e-3)  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
mipctl.errors.SimulationError: duration = 1e+308: over 1e308 steps of dt = 0.001, more than 2.15e+09
"""

from __future__ import annotations

import math
import os

from .errors import MipctlError, SimulationError

__all__ = ["MAX_STEPS", "STATE_BOUND", "MEMORY_FRACTION", "finite_positive", "whole_steps", "run_length",
           "available_memory", "size_text", "check_memory"]

#: the longest run, in steps (the loops' counters are 32-bit safe below this)
MAX_STEPS = 2**31 - 2
#: the largest magnitude of an entry of a state or a goal pose (m, rad, m/s, rad/s): far
#: beyond any manoeuvre of the robot (100 km, 1e5 rad), inside the range where the compiled
#: builds' sin and cos are accurate to 2 ulp (:mod:`mipctl.engine.fastmath`) and where squares
#: and sums of distances stay finite
STATE_BOUND = 1e5
#: work whose arrays need more than this fraction of the available memory is refused
MEMORY_FRACTION = 0.8
#: below this many bytes no check is needed (the system is not asked)
_SMALL = 1 << 26
#: relative tolerance of "a whole multiple of dt" (float32 inputs are exact to ~1e-7)
_MULTIPLE_RTOL = 1e-6


def finite_positive(name: str, value, error: type[MipctlError] = SimulationError) -> float:
    """``value`` as a float, finite and > 0 (else ``error`` naming ``name``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) and not hasattr(value, "__float__"):
        raise error(f"{name} = {value!r}: must be a number")
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise error(f"{name} = {value!r}: must be a number") from None
    if not (math.isfinite(v) and v > 0):
        raise error(f"{name} = {value!r}: must be a finite number > 0")
    return v


def whole_steps(name: str, seconds: float, dt: float, minimum: int = 1, error: type[MipctlError] = SimulationError,
                of: str | None = None) -> int:
    """``seconds`` as a whole number of steps of ``dt`` (at least ``minimum``; at most
    :data:`MAX_STEPS`): the one rule of every period, delay and horizon of the package.
    ``of`` names the step in the message (default ``"dt = <dt>"``).

    >>> whole_steps("sampling.period", 0.005, 1e-3)
    5
    >>> whole_steps("imu.period", 0.0025, 1e-3)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    mipctl.errors.SimulationError: imu.period = 0.0025: must be a whole multiple of dt = 0.001 (2.5 steps)
    """
    step = of or f"dt = {dt!r}"
    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not (math.isfinite(dt) and dt > 0):
        raise error(f"dt = {dt!r}: must be a finite number > 0")
    m = seconds / dt
    if not math.isfinite(m) or m > MAX_STEPS:
        many = f"{m:.3g}" if math.isfinite(m) else "over 1e308"
        raise error(f"{name} = {seconds!r}: {many} steps of {step}, more than {MAX_STEPS:.3g}")
    n = int(round(m))
    if n < minimum:
        least = "one step" if minimum == 1 else f"{minimum} steps"
        raise error(f"{name} = {seconds!r}: shorter than {least} of {step}")
    if abs(m - n) > _MULTIPLE_RTOL * max(1.0, m):
        raise error(f"{name} = {seconds!r}: must be a whole multiple of {step} ({m:.6g} steps)")
    return n


def run_length(duration, dt, names: tuple[str, str] = ("duration", "dt"),
               error: type[MipctlError] = SimulationError) -> tuple[float, float, int]:
    """(duration [s], dt [s], number of steps): ``duration`` a whole multiple of ``dt``, at
    least one step and at most :data:`MAX_STEPS`; ``names`` are how the caller calls them."""
    nd, nh = names
    d = finite_positive(nd, duration, error)
    h = finite_positive(nh, dt, error)
    return d, h, whole_steps(nd, d, h, 1, error, of=f"{nh} = {dt!r}")


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation (Linux: ``MemAvailable``), or None if
    this system does not say."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        return None


def size_text(n: float) -> str:
    """A byte count for people: ``size_text(3.2e9) == '3.2 GB'``."""
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if n < 1000 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1000.0
    return f"{n:.3g} PB"  # pragma: no cover


def check_memory(nbytes: float, what: str, hint: str, error: type[MipctlError] = SimulationError) -> None:
    """Refuse work whose arrays need more than :data:`MEMORY_FRACTION` of the available memory:
    ``error`` says ``what`` needs how much, and ``hint`` (what to change)."""
    if not math.isfinite(nbytes):
        raise error(f"{what} needs more memory than any machine has; {hint}")
    if nbytes < _SMALL:
        return
    have = available_memory()
    if have is not None and nbytes > MEMORY_FRACTION * have:
        raise error(f"{what} needs about {size_text(nbytes)}, more than the available memory ({size_text(have)}) "
                    f"allows; {hint}")
