"""One progress-line format for every long command (reproduce, sweep, compare, animate).

Each line reads ``PREFIX: DONE/TOTAL UNIT (PCT %), ELAPSED elapsed, ETA REMAINING[: LABEL]``,
e.g. ``mipctl animate: 120/500 frames (24 %), 7 s elapsed, ETA 22 s``.  Lines, not a bar
redrawn in place, so that logs and captured stderr read the same as a terminal.

DONE/TOTAL counts the items; PCT is the share of the *work* done: items of very different sizes
carry their estimated cost (``work``: e.g. a simulation's steps, a figure's seconds), else each
counts one.  The ETA is the work left over the measured rate: the work of the finished items
over the worker-seconds they took (:meth:`Progress.start` marks an item started on one of
``workers`` parallel workers; without it the items run one after the other, each from the end
of the one before).  One-off time does not enter the rate: a :meth:`Progress.phase` (compiling)
and items of work 0.  Before anything is measured the ETA comes from ``rate`` (a prior
estimate, work per worker-second) or is ``?``.  :meth:`Progress.ticking` prints a line at least
every few seconds while nothing finishes, labelled with what runs (:meth:`Progress.running`).

Layer: parameters (imports nothing of mipctl).
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from typing import Callable, Hashable, Iterator, TextIO

__all__ = ["Progress", "duration_text", "cpu_share"]

#: an item past its estimated cost still has this share of it to go (an estimate, never "0 s")
_OVERRUN = 0.1


def duration_text(seconds: float) -> str:
    """``"7 s"``, ``"2 min 05 s"``, ``"1 h 02 min"``.

    Examples
    --------
    >>> duration_text(7.2), duration_text(125), duration_text(3720)
    ('7 s', '2 min 05 s', '1 h 02 min')
    """
    s = int(round(max(seconds, 0.0)))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {(s % 3600) // 60:02d} min"


def cpu_share(workers: int = 1) -> float:
    """The share of a core each of ``workers`` new busy processes can expect now: the cores over
    the 1-minute load average plus ``workers``, at most 1 (1 where the load is unknown) — a
    prior ``rate`` for work estimated in seconds on an idle core."""
    import os

    try:
        load = os.getloadavg()[0]
    except (OSError, AttributeError):   # pragma: no cover - not on this system
        return 1.0
    return min(1.0, (os.cpu_count() or 1) / (load + max(int(workers), 1)))


class Progress:
    """Count work done out of ``total`` items and print a line at most every ``every`` seconds
    (always the first line and the last item's; ``every=0``: every item).

    Parameters
    ----------
    total : number of items
    prefix : start of each line, e.g. ``"mipctl animate"``
    unit : what is counted, e.g. ``"frames"``
    work : the items' total estimated cost (any unit; default: one per item); pass each item's
        cost to :meth:`update` (and :meth:`start`)
    workers : items that run at the same time (a process pool's size)
    rate : prior estimate of the work one worker does per second, for the ETA until an item is
        measured (default: none, ``ETA ?``)
    file : stream (default ``sys.stderr``); ``enabled=False`` prints nothing
    sink : called with each line instead of printing it to ``file``

    Examples
    --------
    >>> import io
    >>> buf = io.StringIO()
    >>> p = Progress(2, "demo", "runs", file=buf, every=0)
    >>> p.update(label="first")
    >>> p.update(label="second")
    >>> buf.getvalue().splitlines()[-1].startswith("demo: 2/2 runs (100 %)")
    True
    >>> p = Progress(2, "demo", "tasks", work=10.0, file=buf, every=0)
    >>> p.update(work=9.0)
    >>> buf.getvalue().splitlines()[-1].startswith("demo: 1/2 tasks ( 90 %)")
    True
    """

    def __init__(self, total: int, prefix: str, unit: str = "", *, work: float | None = None, workers: int = 1,
                 rate: float | None = None, file: TextIO | None = None, every: float = 5.0,
                 enabled: bool = True, sink: Callable[[str], None] | None = None) -> None:
        self.total = max(int(total), 0)
        self.prefix = prefix
        self.unit = unit
        self.file = file
        self.sink = sink
        self.every = every
        self.enabled = enabled
        self.done = 0
        #: what runs now: the label of :meth:`ticking`'s lines (e.g. "compiling ...")
        self.status: str | None = None
        self.work_total = None if work is None else max(float(work), 0.0)
        self.work_done = 0.0
        self.workers = max(int(workers), 1)
        self.prior = rate if rate is not None and rate > 0 else None
        self.t0 = time.perf_counter()
        self._last = -float("inf")
        self._lock = threading.RLock()
        self._measured = 0.0   # work finished through update() (not set directly in .done)
        self._busy = 0.0       # the worker-seconds it took
        self._running: dict[Hashable, tuple[float, float]] = {}   # item -> (start, work)
        self._names: dict[Hashable, str] = {}
        self._mark = self.t0   # end of the last item or phase: the start of what runs next in this process
        self._in_phase = 0

    # ------------------------------------------------------------------ counting
    def _work(self) -> tuple[float, float]:
        """(work done, total work): the items themselves when they carry no cost."""
        if self.work_total is None:
            return float(self.done), float(self.total)
        return self.work_done, self.work_total

    def start(self, key: Hashable, work: float = 1.0, name: str | None = None) -> None:
        """Item ``key`` (of cost ``work``; ``name``, default ``str(key)``, in :meth:`ticking`'s
        lines) started on a worker now."""
        with self._lock:
            self._running[key] = (time.perf_counter(), float(work))
            self._names[key] = str(key) if name is None else name

    def running(self) -> str | None:
        """What runs now: :attr:`status`, else the names of the items started and not finished."""
        with self._lock:
            if self.status is not None or not self._names:
                return self.status
            return "running " + ", ".join(self._names.values())

    def update(self, n: int = 1, label: str | None = None, *, work: float | None = None,
               key: Hashable | None = None) -> None:
        """``n`` items of total cost ``work`` (default ``n``) finished (``key``: the one
        :meth:`start` named); a line if one is due."""
        with self._lock:
            now = time.perf_counter()
            w = float(n if work is None else work)
            begun = self._running.pop(key, None) if key is not None else None
            self._names.pop(key, None)
            busy = now - (begun[0] if begun is not None else self._mark)
            self._mark = now
            if w > 0 and busy > 0:
                self._measured += w
                self._busy += busy
            self.done += n
            self.work_done += w
            if self.done >= self.total or self._last == -float("inf") or now - self._last >= self.every:
                self.say(self.line(label))

    def rate(self) -> float | None:
        """Work per worker-second: measured, else the prior (None: unknown)."""
        with self._lock:
            return self._measured / self._busy if self._busy > 0 and self._measured > 0 else self.prior

    def eta(self) -> float | None:
        """Seconds to the end: the work left at :meth:`rate` (lower while a running item takes
        longer than its estimate at that rate: each is taken as at most 90 % done), the running
        items' elapsed time deducted (None: nothing measured and no prior)."""
        with self._lock:
            done, total = self._work()
            left = max(total - done, 0.0)
            if self.done >= self.total and left <= 1e-12 * max(total, 1.0):
                return 0.0
            r = self.rate()
            if r is None:
                return None
            now = time.perf_counter()
            if self._running:   # on a pool: each running item's share left, the rest spread over the workers
                # an item running for longer than its estimate at this rate says the rate is lower
                r = min([r] + [(1 - _OVERRUN) * w / (now - t) for t, w in self._running.values() if w > 0 and now > t])
                rest = [max(w - r * (now - t), _OVERRUN * w) for t, w in self._running.values()]
                queued = max(left - sum(w for _, w in self._running.values()), 0.0)
                return max((queued + sum(rest)) / (r * self.workers), max(rest) / r)
            # the work after the last item (a report) runs in this process alone
            est = left / (r * (1 if self.done >= self.total else self.workers))
            if self._in_phase:
                return est
            return max(est - (now - self._mark), _OVERRUN * est)

    # ------------------------------------------------------------------ one-off time
    @contextlib.contextmanager
    def phase(self, text: str) -> Iterator[None]:
        """One-off work (``text``, e.g. "compiling the closed loop"): a line saying so as it
        starts, the status while it runs, its time not counted in the rate."""
        with self._lock:
            previous, self.status = self.status, text
            self._in_phase += 1
            self.say(self.line(text))
        try:
            yield
        finally:
            with self._lock:
                self._in_phase -= 1
                self.status = previous
                self._mark = time.perf_counter()

    @contextlib.contextmanager
    def ticking(self, every: float = 10.0, first: float = 1.0) -> Iterator[None]:
        """Print a line (labelled with :meth:`running`) whenever ``every`` seconds pass without
        one, from a background thread, until the block ends; the first after ``first`` seconds
        (at most ``every``) if none came before."""
        stop = threading.Event()
        begin = time.perf_counter()
        first = min(first, every)

        def tick() -> None:
            while True:
                with self._lock:
                    now = time.perf_counter()
                    due = self._last + every if self._last > -float("inf") else begin + first
                    if now >= due:
                        self.say(self.line(self.running()))
                        due = now + every
                if stop.wait(due - now):
                    return

        if not self.enabled:
            yield
            return
        thread = threading.Thread(target=tick, name=f"{self.prefix} progress", daemon=True)
        thread.start()
        try:
            yield
        finally:
            stop.set()
            thread.join()

    # ------------------------------------------------------------------ lines
    def line(self, label: str | None = None) -> str:
        with self._lock:
            elapsed = time.perf_counter() - self.t0
            done, total = self._work()
            pct = 100.0 * done / total if total else 100.0
            if self.done < self.total or total - done > 1e-12 * max(total, 1.0):
                pct = min(pct, 99.0)   # "100 %" only at the end
            eta = self.eta()
            width = len(str(self.total))
            unit = f" {self.unit}" if self.unit else ""
            text = (f"{self.prefix}: {self.done:{width}d}/{self.total}{unit} ({pct:3.0f} %), "
                    f"{duration_text(elapsed)} elapsed, ETA {'?' if eta is None else duration_text(eta)}")
            return text + (f": {label}" if label else "")

    def say(self, text: str) -> None:
        """Print one line (a note between progress lines)."""
        if self.enabled:
            with self._lock:
                self._last = time.perf_counter()
                if self.sink is not None:
                    self.sink(text)
                    return
                f = self.file or sys.stderr
                print(text, file=f)
                f.flush()
