"""The playground: the robot live in the browser, on the engine (``mipctl serve``).

:func:`app` is the ASGI app (Starlette): the page at ``/``, its assets from the package, a
WebSocket a session at ``/ws``; each session runs a :class:`~mipctl.engine.live.LiveLoop`
(the compiled loop, 1 kHz physics, the controller at its period) in real time or at a chosen
speed and streams frames at 50 Hz.  :func:`show` starts a server in the background (once) and
embeds the page in a notebook.  The protocol, the page's JavaScript API and the security rules
are in docs/playground.md.  Needs the ``serve`` extra (``pip install "mipctl[serve]"``).
"""

from __future__ import annotations

from .notebook import show
from .protocol import CONTROLLERS, MAX_BYTES, RATE, REALISMS, parse
from .server import app
from .session import Session

__all__ = ["app", "show", "Session", "parse", "CONTROLLERS", "REALISMS", "MAX_BYTES", "RATE"]
