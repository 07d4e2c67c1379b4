"""The playground's ASGI app (:func:`app`): the page, its assets and one WebSocket a session.

Rules (docs/playground.md): the page and its assets come from the package's ``static/``
directory only (Starlette's :class:`~starlette.staticfiles.StaticFiles` refuses a path out of
it); the ``Host`` of every request must be one the server answers to (``hosts``: a page of
another site that a DNS name points at 127.0.0.1 is refused) and a WebSocket's ``Origin``, when
a browser sends one, must be that same host and port (a page of another origin cannot drive the
simulator); a message is at most 4 KB and a session takes at most 100 a second, each checked
(:mod:`mipctl.playground.protocol`), a bad one answered with an error frame, the session going
on; at most ``max_sessions`` sessions, the next one closed with code 1013 and its reason.  A
session's fall or divergence is a status in its frames; an error in one session closes that
session (code 1011), never the server.  Nothing the page sends is written on the server.

Where the work is done: a session's runs of the engine (an event's rerun of its segment, the
horizon moved on, a download) go to a pool of :data:`WORKERS` threads (the compiled kernels
release the GIL), never on the event loop that sends every session's frames; a session waiting
for its run holds its present (:class:`~mipctl.engine.live.LiveLoop`'s ``defer``) and catches
up when the run lands.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import json
import logging
import os
import time
from pathlib import Path
from urllib.parse import urlsplit

from ..errors import MipctlError, PlaygroundError
from .protocol import RATE, parse
from .session import Session, error_frame

__all__ = ["app", "STATIC", "FRAME_HZ", "LOCAL_HOSTS", "WORKERS"]

STATIC = Path(__file__).parent / "static"
#: frames a second a session gets
FRAME_HZ = 50
#: the most wall time [s] one frame advances a session by: a server that was held up catches up
#: to this much (a frame later than that loses the rest)
CATCH_UP = 1.0
#: the host names of the loopback interface
LOCAL_HOSTS = ("127.0.0.1", "localhost", "[::1]", "::1")
#: the worker threads that run the sessions' segments (the machine's cores, at least 2)
WORKERS = max(2, os.cpu_count() or 2)
_LOG = logging.getLogger("mipctl.playground")
_HEADERS = {"Content-Security-Policy": "default-src 'self'; connect-src 'self'; img-src 'self' data: blob:; "
                                       "style-src 'self'; object-src 'none'; base-uri 'none'",
            "X-Content-Type-Options": "nosniff", "Referrer-Policy": "no-referrer", "Cache-Control": "no-store"}


def _host_name(host: str) -> str:
    return host.rsplit(":", 1)[0] if host.count(":") == 1 or host.startswith("[") else host


def origin_allowed(origin: str | None, host: str | None) -> bool:
    """Whether a WebSocket's ``Origin`` header is the page's own: ``http://`` + the ``Host`` it
    connects to (scheme http or https, the same host and port); no Origin (not a browser): yes."""
    if origin is None:
        return True
    o = urlsplit(origin)
    return o.scheme in ("http", "https") and host is not None and o.netloc.lower() == host.lower()


class _Limit:
    """At most ``rate`` messages in any second (a window of the last second's arrivals)."""

    def __init__(self, rate: int) -> None:
        self.rate = rate
        self.times: list[float] = []

    def take(self, now: float) -> bool:
        self.times = [t for t in self.times if now - t < 1.0]
        if len(self.times) >= self.rate:
            return False
        self.times.append(now)
        return True


def app(*, max_sessions: int = 64, hosts=LOCAL_HOSTS, frame_hz: int = FRAME_HZ):
    """The playground's Starlette app.

    Parameters
    ----------
    max_sessions : int
        The most WebSocket sessions at a time (the next is closed with code 1013 and its reason).
    hosts : sequence of str
        The host names the server answers to (the ``Host`` header without its port): the
        loopback names by default; ``mipctl serve --host`` adds its own.  ``("*",)``: any.
    frame_hz : int
        Frames a second a session gets.

    Returns
    -------
    starlette.applications.Starlette
        The ASGI app: ``/`` the page, ``/static/...`` its assets, ``/ws`` a session.
    """
    from starlette.applications import Starlette
    from starlette.middleware import Middleware
    from starlette.middleware.trustedhost import TrustedHostMiddleware
    from starlette.responses import FileResponse
    from starlette.routing import Mount, Route, WebSocketRoute
    from starlette.staticfiles import StaticFiles

    if isinstance(max_sessions, bool) or not isinstance(max_sessions, int) or max_sessions < 1:
        raise PlaygroundError("max_sessions", f"must be an integer >= 1, got {max_sessions!r}")
    pool = concurrent.futures.ThreadPoolExecutor(max_workers=WORKERS, thread_name_prefix="mipctl-playground")
    state = {"sessions": 0, "max": max_sessions, "sched": _Scheduler(pool)}

    async def page(request):
        return FileResponse(STATIC / "index.html", headers=_HEADERS)

    async def ws(websocket):
        await run_session(websocket, state, frame_hz)

    class _Static(StaticFiles):
        async def get_response(self, path, scope):
            resp = await super().get_response(path, scope)
            resp.headers.update(_HEADERS)
            return resp

    allowed = ["*"] if "*" in hosts else [h.strip("[]") for h in hosts] + [h for h in hosts if h.startswith("[")]
    @contextlib.asynccontextmanager
    async def lifespan(_app):
        pool.submit(_warm_default)   # (the default session's loops, loaded before the first page asks)
        try:
            yield
        finally:
            pool.shutdown(wait=False, cancel_futures=True)

    return Starlette(routes=[Route("/", page), Mount("/static", _Static(directory=STATIC)), WebSocketRoute("/ws", ws)],
                     middleware=[Middleware(TrustedHostMiddleware, allowed_hosts=allowed)], lifespan=lifespan)


async def _send(websocket, frame: dict) -> None:
    await websocket.send_text(json.dumps(frame, allow_nan=False, separators=(",", ":")))


async def run_session(websocket, state: dict, frame_hz: int) -> None:
    """One session: refused (bad origin, too many sessions) or run until the page leaves."""
    from starlette.websockets import WebSocketDisconnect

    if not origin_allowed(websocket.headers.get("origin"), websocket.headers.get("host")):
        await websocket.close(code=1008, reason="origin not allowed: the page must come from this server")
        return
    await websocket.accept()
    if state["sessions"] >= state["max"]:
        await websocket.close(code=1013, reason=f"too many sessions (at most {state['max']}): try again later")
        return
    state["sessions"] += 1
    try:
        run = _Runner(Session(defer=True), state["sched"])
        await _send(websocket, run.sess.config_frame())
        ticker = asyncio.create_task(_ticker(websocket, run, frame_hz))
        try:
            await _receive(websocket, run)
        finally:
            run.closed = True
            ticker.cancel()
    except WebSocketDisconnect:
        pass
    except Exception:   # a bug in one session closes it, never the server
        _LOG.exception("playground session failed")
        try:
            await websocket.close(code=1011, reason="internal error in this session")
        except Exception:  # noqa: BLE001 (already gone)
            pass
    finally:
        state["sessions"] -= 1


def _warm_default() -> None:
    try:
        Session(defer=True).live.warm_job().run()
    except Exception:  # noqa: BLE001 (a warm-up only: a session meets the error itself)
        _LOG.exception("playground warm-up failed")


class _Scheduler:
    """The pool's work: at most :data:`WORKERS` runs in flight, the next one for a session whose
    present is held (an event's run) before one that only moves a horizon on, else the oldest."""

    def __init__(self, pool) -> None:
        self.pool = pool
        self.free = WORKERS
        self.waiting: list[_Runner] = []

    def want(self, runner: "_Runner") -> None:
        if runner not in self.waiting:
            self.waiting.append(runner)
        self.dispatch()

    def dispatch(self) -> None:
        while self.free > 0 and self.waiting:
            i = next((i for i, r in enumerate(self.waiting) if r.sess.live.held), 0)
            if self.waiting.pop(i).start():
                self.free -= 1

    def done(self) -> None:
        self.free += 1
        self.dispatch()


class _Runner:
    """A session and the runs of its live loop on the pool's threads, one at a time."""

    def __init__(self, sess: Session, sched: _Scheduler) -> None:
        self.sess, self.sched = sess, sched
        self.busy = False
        self.closed = False
        self.failed: BaseException | None = None   # a run that raised: the session's bug
        self.warmed = None                          # the closed loop whose warm-up ran

    def kick(self) -> None:
        """Ask for a worker if the live loop has a run pending (or a new closed loop its
        warm-up, so that its first event finds its loop compiled) and none is running."""
        live = self.sess.live
        if not self.busy and self.failed is None and (live.pending is not None or self.warmed is not live.loop):
            self.sched.want(self)

    def start(self) -> bool:
        """Start the run wanted on a worker (False: none is wanted any more)."""
        live = self.sess.live
        job, warm = live.pending, False
        if self.warmed is not live.loop:
            job, warm, self.warmed = live.warm_job(), True, live.loop
        if job is None or self.busy or self.closed or self.failed is not None:
            return False
        self.busy = True
        fut = asyncio.get_running_loop().run_in_executor(self.sched.pool, job.run)

        def landed(f) -> None:
            self.busy = False
            self.sched.done()
            if f.cancelled():
                return
            if f.exception() is not None:
                if not warm:     # (a warm-up's error: the session meets it on its own run)
                    self.failed = f.exception()
                return
            if self.sess.live is live and not warm:
                live.install(job, f.result())
            self.kick()

        fut.add_done_callback(landed)
        return True

    def check(self) -> None:
        if self.failed is not None:
            raise self.failed

    async def settle(self) -> None:
        """Wait until the live loop has the run of its segment as it is (none pending)."""
        while True:
            self.check()
            if not self.busy:
                if self.sess.live.pending is None:
                    return
                self.kick()
            await asyncio.sleep(0.002)

    async def download(self, fmt: str) -> dict:
        job = self.sess.live.result_job()
        res = await asyncio.get_running_loop().run_in_executor(self.sched.pool, job.run)
        return self.sess.download(fmt, job, res)


async def _receive(websocket, run: _Runner) -> None:
    limit = _Limit(RATE)
    while True:
        msg = await websocket.receive()
        if msg["type"] == "websocket.disconnect":
            return
        text = msg.get("text")
        kind = "message"
        try:
            if not limit.take(time.monotonic()):
                raise PlaygroundError("rate", f"more than {RATE} messages a second: this one is dropped")
            kind, fields = parse(text if text is not None else msg.get("bytes"))
            run.check()
            if kind == "download":
                replies = [await run.download(fields["format"])]
            else:
                if kind == "step":   # (a single step shows the run with the events sent before it)
                    await run.settle()
                replies = run.sess.handle(kind, fields)
                run.kick()
        except PlaygroundError as exc:
            replies = [error_frame(exc)]
        except MipctlError as exc:   # a rule of the engine (e.g. a goal the law refuses)
            replies = [error_frame(PlaygroundError(kind, str(exc).splitlines()[0]))]
        for r in replies:
            r["re"] = kind   # the answer to a message of this type (frames of the clock have none)
            r["wall"] = time.time()
            await _send(websocket, r)


async def _ticker(websocket, run: _Runner, frame_hz: int) -> None:
    """A frame every 1/frame_hz s; its ``wall`` is when it was due (time.time() [s]): a client's
    receive time minus it is the frame's latency, the server's lateness included."""
    try:
        period = 1.0 / frame_hz
        last = time.monotonic()
        due = last + period
        while True:
            await asyncio.sleep(max(0.0, due - time.monotonic()))
            now = time.monotonic()
            run.check()
            frame = run.sess.tick(min(now - last, CATCH_UP))
            run.kick()
            last = now
            frame["wall"] = time.time() - (time.monotonic() - due)
            await _send(websocket, frame)
            due = max(due + period, time.monotonic())   # (behind: the next one as soon as possible)
    except asyncio.CancelledError:
        raise
    except Exception:   # the session's bug: close it (the receiver then ends)
        _LOG.exception("playground session failed")
        try:
            await websocket.close(code=1011, reason="internal error in this session")
        except Exception:  # noqa: BLE001 (already gone)
            pass
