"""``mipctl serve``: the playground, the robot live in the browser (:mod:`mipctl.playground`)."""

from __future__ import annotations

import socket
import sys

from . import UsageError
from .common import integer

LOCAL = ("127.0.0.1", "localhost", "::1")


def add_parser(sub):
    p = sub.add_parser("serve", help="the playground: the robot live in the browser",
                       description="Serve the playground: a page where the robot runs live on the engine (push it, "
                                   "click goals, switch controllers and realism, download the run). "
                                   "docs/playground.md has the protocol and the security rules.",
                       epilog="Exit status: 0 stopped; 2 bad input or the port cannot be used; 130 Ctrl-C; "
                              "143 SIGTERM.")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to listen on; another than this machine's loopback serves every machine that "
                        "can reach it (a warning line says so)")
    p.add_argument("--port", type=integer(0, 65535), default=8765, help="TCP port (0: any free one)")
    p.add_argument("--open", action="store_true", help="open the page in the default browser")
    p.add_argument("--max-sessions", type=integer(1, 10000), default=64,
                   help="the most sessions at a time (the next is refused with its reason)")
    return p


def _listen(host: str, port: int) -> socket.socket:
    """The listening socket (bound here, so that an address in use is one line, exit 2)."""
    try:
        family = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0][0]
    except socket.gaierror as exc:
        raise UsageError(f"--host {host}: not an address of this machine ({exc.strerror})") from None
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        raise UsageError(f"--port {port}: cannot listen on {host}:{port} ({exc.strerror})") from None
    sock.listen(128)
    return sock


def run(args) -> int:
    try:
        import uvicorn

        from ..playground.server import LOCAL_HOSTS, app
    except ImportError as exc:
        raise UsageError(f"mipctl serve needs the serve extra (pip install \"mipctl[serve]\"): {exc}") from None
    hosts = LOCAL_HOSTS
    if args.host not in LOCAL:
        print(f"mipctl serve: warning: --host {args.host} serves the playground to every machine that can reach "
              "it, without authentication", file=sys.stderr)
        hosts = ("*",) if args.host in ("0.0.0.0", "::") else LOCAL_HOSTS + (args.host,)
    sock = _listen(args.host, args.port)
    port = sock.getsockname()[1]
    shown = f"[{args.host}]" if ":" in args.host else args.host
    url = f"http://{'127.0.0.1' if args.host in ('0.0.0.0', '::') else shown}:{port}/"
    print(f"mipctl serve: the playground at {url} (Ctrl-C stops it)", file=sys.stderr, flush=True)
    config = uvicorn.Config(app(max_sessions=args.max_sessions, hosts=hosts), log_level="warning",
                            ws_max_size=65536, lifespan="off")
    server = uvicorn.Server(config)
    if args.open:
        import threading
        import webbrowser

        threading.Timer(0.5, webbrowser.open, (url,)).start()
    server.run(sockets=[sock])
    return 0
