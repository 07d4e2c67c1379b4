"""Independent tasks on a process pool (or in this process): the runner of ``mipctl reproduce``
and ``mipctl compare``.

:func:`execute` runs :class:`Task` objects respecting their dependencies, at most ``jobs`` at a
time, the highest ``priority`` first.  Pool workers die with the process that started them:
each asks the kernel for SIGKILL when its parent dies (``prctl(PR_SET_PDEATHSIG)`` on Linux)
and also watches its parent pid (any POSIX system), so a ``kill -9`` of the command leaves no
orphaned worker.  SIGINT and SIGTERM of the parent (:class:`terminate_on_signals`) shut the
pool down and terminate its workers before the exception propagates.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any, Callable

from .errors import Terminated

__all__ = ["Task", "execute", "worker_init", "terminate_on_signals"]


@dataclass
class Task:
    """One unit of work: its ``name`` (unique), the names it waits for (``deps``), its
    ``priority`` (higher first: put the longest first) and anything the caller needs
    (``payload``)."""
    kind: str  # what the task is (the caller's label)
    name: str
    deps: frozenset = frozenset()
    priority: float = 0.0
    payload: Any = None


class _Schedule:
    """The tasks not yet run, those finished and those failed; which are ready, the highest
    priority first."""

    def __init__(self, tasks: list[Task], on_done: Callable[[Task, Any, BaseException | None], None],
                 on_start: Callable[[Task], None] | None) -> None:
        self.todo = {t.name: t for t in tasks}
        self.finished: set[str] = set()
        self.failed: set[str] = set()
        self.on_done = on_done
        self.started = on_start or (lambda t: None)

    def finish(self, t: Task, out, exc) -> None:
        self.on_done(t, out, exc)
        (self.failed if exc is not None else self.finished).add(t.name)

    def ready(self) -> list[Task]:
        for t in [t for t in self.todo.values() if t.deps & self.failed]:
            self.todo.pop(t.name)
            self.finish(t, None, RuntimeError(f"needs {', '.join(sorted(t.deps & self.failed))}, which failed"))
        r = [t for t in self.todo.values() if t.deps <= self.finished]
        return sorted(r, key=lambda t: -t.priority)

    def run_serial(self, submit_args: Callable[[Task], tuple]) -> None:
        """Run what is left in this process, one task at a time."""
        while self.todo:
            r = self.ready()
            if not r:
                for t in list(self.todo.values()):  # unknown dependencies: cannot run
                    self.todo.pop(t.name)
                    self.finish(t, None, RuntimeError(f"unmet dependencies {sorted(t.deps - self.finished)}"))
                return
            t = r[0]
            self.todo.pop(t.name)
            fn, args = submit_args(t)
            self.started(t)
            try:
                out = fn(*args)
            except Exception as exc:  # keep going: report the failure
                self.finish(t, None, exc)
            else:
                self.finish(t, out, None)


def execute(tasks: list[Task], jobs: int, submit_args: Callable[[Task], tuple],
            on_done: Callable[[Task, Any, BaseException | None], None], name: str = "mipctl",
            on_start: Callable[[Task], None] | None = None) -> None:
    """Run ``tasks`` respecting ``deps``; at most ``jobs`` in flight; of the tasks ready, the
    highest ``priority`` first (ties in the order given).
    ``submit_args(task)`` gives ``(function, args)``; ``on_start(task)`` is called as a task
    starts (is handed to a worker), ``on_done`` as it ends; ``name`` prefixes the one line
    printed when the pool breaks (the rest then runs in this process).

    A failing task is reported through ``on_done`` and the others go on; a task whose
    dependency failed is reported as failed without being run.  SIGINT or SIGTERM (under
    :class:`terminate_on_signals`) kill the workers at once (what they were computing is lost;
    what finished was reported) and the ``KeyboardInterrupt`` propagates.
    """
    sched = _Schedule(tasks, on_done, on_start)
    jobs = min(jobs, len(tasks))        # no more workers than tasks (each worker is a process)
    if jobs > 1:
        _run_pool(sched, jobs, submit_args, name)
    sched.run_serial(submit_args)


def _run_pool(sched: _Schedule, jobs: int, submit_args: Callable[[Task], tuple], name: str) -> None:
    """Run the schedule on ``jobs`` worker processes until nothing is runnable there; a broken
    pool puts its tasks back for :meth:`_Schedule.run_serial`."""
    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
    in_flight: dict[Any, Task] = {}
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=worker_init, initargs=(os.getpid(),))
    try:
        while sched.todo or in_flight:
            for t in sched.ready():
                if len(in_flight) >= jobs:
                    break
                sched.todo.pop(t.name)
                fn, args = submit_args(t)
                in_flight[pool.submit(fn, *args)] = t
                sched.started(t)
            if not in_flight:
                break  # nothing runnable: handled by run_serial
            done, _ = wait(list(in_flight), return_when=FIRST_COMPLETED)
            for fut in done:
                t = in_flight.pop(fut)
                try:
                    out = fut.result()
                except BrokenProcessPool:
                    sched.todo[t.name] = t
                    raise
                except Exception as exc:
                    sched.finish(t, None, exc)
                else:
                    sched.finish(t, out, None)
    except BrokenProcessPool:
        print(f"{name}: worker pool broke; running the rest in this process", file=sys.stderr)
        for t in in_flight.values():
            sched.todo[t.name] = t
        in_flight.clear()
        _stop_pool(pool)
    except BaseException:  # KeyboardInterrupt (SIGINT, SIGTERM), ...: no worker outlives us
        _stop_pool(pool)
        raise
    else:
        pool.shutdown(wait=True)


#: seconds a worker has to exit after SIGTERM before SIGKILL (its default action is to exit at once)
_TERM_GRACE = 1.0


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Terminate the pool's workers (SIGTERM, then SIGKILL for any still alive after
    :data:`_TERM_GRACE` seconds in all) and reap them."""
    workers = mp.active_children()
    for p in workers:
        p.terminate()
    deadline = time.monotonic() + _TERM_GRACE
    for p in workers:
        p.join(timeout=max(deadline - time.monotonic(), 0.0))
    for p in workers:
        if p.is_alive():
            p.kill()
            p.join(timeout=1.0)
    pool.shutdown(wait=False, cancel_futures=True)


# =============================================================================== worker lifetime
_PR_SET_PDEATHSIG = 1


def worker_init(parent: int) -> None:
    """Pool initializer: die with the parent.  SIGKILL on the parent's death (Linux), a thread
    that watches the parent pid (elsewhere, and for a parent that died before this ran), SIGINT
    left to the parent (which stops the pool), and SIGTERM's default action (exit at once): a
    handler inherited from the parent would only run once the compiled code running returns."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - no prctl: the watcher still works
            pass
    if os.getppid() != parent:
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(1.0)
            if os.getppid() != parent:
                os._exit(1)
    threading.Thread(target=watch, name="mipctl-parent-watch", daemon=True).start()


class terminate_on_signals:
    """Context manager: SIGTERM raises :class:`~mipctl.errors.Terminated` (a
    ``KeyboardInterrupt``, as SIGINT raises) in the main thread, so that ``execute`` stops the
    pool; the previous handler is restored on exit."""

    def __enter__(self):
        self._old = None
        if threading.current_thread() is threading.main_thread():
            def handler(signum, frame):
                raise Terminated(f"signal {signum}")
            self._old = signal.signal(signal.SIGTERM, handler)
        return self

    def __exit__(self, *exc) -> None:
        if self._old is not None:
            signal.signal(signal.SIGTERM, self._old)
