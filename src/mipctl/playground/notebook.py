"""The playground in a notebook: :func:`show` (a server in a background thread, started once)."""

from __future__ import annotations

import threading
import time

from ..errors import PlaygroundError

__all__ = ["show", "Embed", "start_background"]

_SERVERS: dict[int, object] = {}


class Embed:
    """The page of a running playground, shown as an ``<iframe>`` in a notebook (``_repr_html_``).

    Attributes
    ----------
    url : str
        The page's address (with its configuration in the query).
    width, height : int
        The frame's size [px].
    """

    def __init__(self, url: str, width: int = 980, height: int = 720) -> None:
        self.url = url
        self.width = width
        self.height = height

    def _repr_html_(self) -> str:
        return (f'<iframe src="{self.url}" width="{self.width}" height="{self.height}" '
                'style="border:0" allow="fullscreen"></iframe>')

    def __repr__(self) -> str:
        return f"Embed({self.url!r})"


def start_background(port: int = 8765, host: str = "127.0.0.1", timeout: float = 20.0):
    """Start a uvicorn server of :func:`mipctl.playground.app` on ``host:port`` in a daemon
    thread, unless one started here already runs there; returns it once it listens."""
    srv = _SERVERS.get(port)
    if srv is not None and srv.started and not srv.should_exit:
        return srv
    import uvicorn

    from .server import LOCAL_HOSTS, app

    hosts = LOCAL_HOSTS if host in LOCAL_HOSTS else LOCAL_HOSTS + (host,)
    config = uvicorn.Config(app(hosts=hosts), host=host, port=port, log_level="warning", ws_max_size=65536,
                            lifespan="off")
    srv = uvicorn.Server(config)
    th = threading.Thread(target=srv.run, name=f"mipctl-playground-{port}", daemon=True)
    th.start()
    end = time.monotonic() + timeout
    while not srv.started:
        if not th.is_alive() or time.monotonic() > end:
            raise PlaygroundError("port", f"{port}: the playground's server did not start (in use?)")
        time.sleep(0.05)
    _SERVERS[port] = srv
    return srv


def show(port: int = 8765, width: int = 980, height: int = 720, **config) -> Embed:
    """Start the playground's server in the background (if not running) and embed its page.

    Parameters
    ----------
    port : int
        The port on 127.0.0.1 (8765 by default).
    width, height : int
        The frame's size [px].
    **config
        The page's configuration, as in its URL: ``controller``, ``realism``, ``speed``, ``goal``
        ((x, y, θ) or "x,y,theta"), ``x0``.

    Returns
    -------
    Embed
        An object a notebook shows as the page (its ``url`` is the address).
    """
    from urllib.parse import urlencode

    start_background(port)
    query = urlencode({k: ",".join(f"{v:g}" for v in val) if isinstance(val, (list, tuple)) else val
                       for k, val in config.items()})
    return Embed(f"http://127.0.0.1:{port}/" + (f"?{query}" if query else ""), width, height)
