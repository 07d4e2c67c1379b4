"""The playground's server (mipctl.playground): every message type, every bad input, the origin
and host checks, the session limit, path traversal, oversize and rate limits, a fall as a status,
and the download that `mipctl simulate --events` replays to the same numbers."""

import base64
import json
import shlex
import warnings

import numpy as np
import pytest

pytest.importorskip("starlette", reason="the serve extra (starlette) is not installed")
with warnings.catch_warnings():   # (starlette's note that its TestClient will move to httpx2)
    warnings.simplefilter("ignore")
    from starlette.testclient import TestClient  # noqa: E402
from starlette.websockets import WebSocketDisconnect  # noqa: E402

from mipctl import Result  # noqa: E402
from mipctl.cli import main  # noqa: E402
from mipctl.playground import app  # noqa: E402

PAUSED = {"type": "hello", "config": {"paused": True}}


@pytest.fixture(scope="module")
def client():
    with TestClient(app(hosts=("testserver",), max_sessions=3)) as c:
        # the runs of the controller these tests switch to, compiled (or loaded) first, by a
        # session of its own: a cold compile outlasts the frames `until` reads in the tests
        with c.websocket_connect("/ws") as ws:
            reply(ws, {"type": "hello", "config": {"controller": "lqr", "paused": True}})
            ws.send_text(json.dumps({"type": "step", "ms": 100}))
            until(ws, lambda m: "re" in m and m["type"] == "frame", n=100_000)
        yield c


def until(ws, pred, n=400):
    """The first message that ``pred`` accepts (frames stream at 50 Hz in between)."""
    for _ in range(n):
        m = json.loads(ws.receive_text())
        if pred(m):
            return m
    raise AssertionError("no such message")


def reply(ws, msg, kind=None):
    ws.send_text(msg if isinstance(msg, str) else json.dumps(msg))
    return until(ws, lambda m: "re" in m and (kind is None or m["type"] == kind))


def test_the_page_its_assets_and_nothing_else(client):
    r = client.get("/")
    assert r.status_code == 200 and "mipctl playground" in r.text
    assert "default-src 'self'" in r.headers["content-security-policy"]
    r = client.get("/static/main.js")
    assert r.status_code == 200 and "javascript" in r.headers["content-type"] and "mipctlPlayground" in r.text
    for path in ("/static/../server.py", "/static/%2e%2e/server.py", "/static/..%2fserver.py",
                 "/static/%2e%2e%2f%2e%2e%2fcli.py", "/static//etc/passwd", "/server.py"):
        r = client.get(path)
        assert r.status_code == 404 and "import" not in r.text, path
    assert client.get("/", headers={"host": "evil.example"}).status_code == 400   # a rebound DNS name


def test_every_message_type(client):
    with client.websocket_connect("/ws") as ws:
        assert json.loads(ws.receive_text())["type"] == "config"
        c = reply(ws, {"type": "hello", "config": {"controller": "lqr", "goal": [0.3, 0.1, 0.0], "paused": True,
                                                    "speed": 2}})
        assert (c["type"], c["controller"], c["goal"], c["speed"], c["paused"]) == ("config", "lqr", [0.3, 0.1, 0.0],
                                                                                  2, True)
        assert c["gains"]["q_p"] == 300.0 and "posture" in c["controllers"] and "robot" in c["realisms"]
        f = reply(ws, {"type": "step", "ms": 100}, "frame")
        assert f["t"] == pytest.approx(0.1) and f["paused"] and f["status"] == "ok"
        f = reply(ws, {"type": "set_goal", "x": 0.5, "y": -0.2, "theta": 0.4}, "frame")
        assert f["goal"] == [0.5, -0.2, 0.4]
        f = reply(ws, {"type": "push", "impulse": 0.8, "yaw": 0.1}, "frame")
        f = reply(ws, {"type": "step", "ms": 50}, "frame")
        assert f["t"] == pytest.approx(0.15) and f["state"][5] > 0.05   # pushed forward
        assert reply(ws, {"type": "speed", "value": 0.25}, "frame")["speed"] == 0.25
        c = reply(ws, {"type": "set_controller", "name": "posture"})
        assert c["controller"] == "posture" and c["goal"] == [0.5, -0.2, 0.4] and "k_gamma" in c["gains"]
        c = reply(ws, {"type": "set_gains", "gains": {"v_max": 0.5}})
        assert c["type"] == "config" and c["gains"]["v_max"] == 0.5
        c = reply(ws, {"type": "set_realism", "name": "robot"})
        assert c["realism"] == "robot"
        f = reply(ws, {"type": "step", "ms": 30}, "frame")
        assert f["realism"] == "robot" and len(f["estimate"]) == 7 and f["t"] == pytest.approx(0.18)
        d = reply(ws, {"type": "download", "format": "npz"})
        assert d["type"] == "download" and set(d["files"]) == {"run.npz", "events.json"}
        assert base64.b64decode(d["files"]["run.npz"]["base64"])[:2] == b"PK"
        c = reply(ws, {"type": "reset", "x0": [0.1, 0, 0, 0.05, 0, 0, 0]})
        assert c["x0"] == [0.1, 0, 0, 0.05, 0, 0, 0]
        f = reply(ws, {"type": "step"}, "frame")
        assert f["t"] == pytest.approx(0.02) and abs(f["state"][0] - 0.1) < 0.01
        reply(ws, {"type": "resume"}, "frame")
        f = until(ws, lambda m: m["type"] == "frame" and m["t"] > 0.1)
        assert not f["paused"]
        assert reply(ws, {"type": "pause"}, "frame")["paused"]


BAD = [
    ("{not json", "message"), ("[1, 2]", "message"), ('"push"', "message"), ("{}", "type"),
    ('{"type": "fly"}', "type"), ('{"type": "push", "impulse": 1, "colour": 2}', "colour"),
    ('{"type": "push"}', "impulse"), ('{"type": "push", "impulse": "1"}', "impulse"),
    ('{"type": "push", "impulse": true}', "impulse"), ('{"type": "push", "impulse": NaN}', "message"),
    ('{"type": "push", "impulse": 1e999}', "impulse"), ('{"type": "push", "impulse": 1e300}', "impulse"),
    ('{"type": "push", "impulse": 1' + "0" * 400 + '}', "impulse"),
    ('{"type": "set_goal", "x": 1, "y": [1]}', "y"), ('{"type": "speed", "value": 5}', "value"),
    ('{"type": "speed", "value": 0.1}', "value"), ('{"type": "step", "ms": 0}', "ms"),
    ('{"type": "set_controller", "name": "plan"}', "name"), ('{"type": "set_realism", "name": "mars"}', "name"),
    ('{"type": "set_gains", "gains": {"v_max": -1}}', "gains.v_max"),
    ('{"type": "set_gains", "gains": {"k1": 1}}', "gains.k1"),
    ('{"type": "set_gains", "gains": {"v_max": null}}', "gains.v_max"), ('{"type": "set_gains", "gains": {}}', "gains"),
    ('{"type": "reset", "x0": [0, 0, 0, 1.6, 0, 0, 0]}', "x0[3]"), ('{"type": "reset", "x0": [0, 0]}', "x0"),
    ('{"type": "download", "format": "exe"}', "format"), ('{"type": "hello", "config": {"speed": -1}}', "config.speed"),
    ('{"type": "hello", "config": {"fly": 1}}', "config.fly"), ("[" * 2000 + "]" * 2000, "message"),
    (json.dumps({"type": "push", "impulse": 1, "pad": "x" * 5000}), "message"),
]


def test_every_bad_message_gets_an_error_frame_and_the_session_goes_on(client):
    with client.websocket_connect("/ws") as ws:
        reply(ws, PAUSED)
        for text, field in BAD:
            e = reply(ws, text)
            assert e["type"] == "error" and e["field"] == field, (text[:60], e)
            assert e["message"].startswith(field + ":") and "\n" not in e["message"]
        ws.send_bytes(b"\x00\x01")
        assert reply(ws, b"" if False else '{"type": "pause"}', "frame")["paused"]
        f = reply(ws, {"type": "step", "ms": 40}, "frame")
        assert f["t"] == pytest.approx(0.04) and f["status"] == "ok"   # nothing above moved it


def test_rate_limit_and_origin_check(client):
    with client.websocket_connect("/ws") as ws:
        reply(ws, PAUSED)
        for _ in range(130):
            ws.send_text('{"type": "pause"}')
        errors = []
        for _ in range(400):
            m = json.loads(ws.receive_text())
            if m["type"] == "error":
                errors.append(m["field"])
            if len(errors) >= 30:
                break
        assert set(errors) == {"rate"} and len(errors) >= 29   # 100 in the second taken, the rest refused
    with client.websocket_connect("/ws", headers={"origin": "http://testserver"}) as ws:
        assert json.loads(ws.receive_text())["type"] == "config"
    for origin in ("http://evil.example", "http://testserver:9999", "null", "file://"):
        with pytest.raises(WebSocketDisconnect) as exc:
            with client.websocket_connect("/ws", headers={"origin": origin}) as ws:
                ws.receive_text()
        assert exc.value.code in (1008, 403, 1000), origin


def test_ipv6_loopback_host_and_origin():
    """The default hosts take the IPv6 loopback ([::1], with or without a port) as they take
    127.0.0.1; a WebSocket's Origin must then be that same [::1] host and port."""
    with TestClient(app()) as c:
        for host in ("[::1]:8765", "[::1]", "127.0.0.1:8765", "localhost:8765"):
            assert c.get("/", headers={"host": host}).status_code == 200, host
        for host in ("[::2]:8765", "evil.example:8765"):
            assert c.get("/", headers={"host": host}).status_code == 400, host
        with c.websocket_connect("/ws", headers={"host": "[::1]:8765", "origin": "http://[::1]:8765"}) as ws:
            assert json.loads(ws.receive_text())["type"] == "config"
        for origin in ("http://[::1]:9999", "http://127.0.0.1:8765"):
            with pytest.raises(WebSocketDisconnect) as exc:
                with c.websocket_connect("/ws", headers={"host": "[::1]:8765", "origin": origin}) as ws:
                    ws.receive_text()
            assert exc.value.code in (1008, 403, 1000), origin


def test_session_limit_and_a_fall_is_a_status():
    with TestClient(app(hosts=("testserver",), max_sessions=2)) as c:
        with c.websocket_connect("/ws") as a, c.websocket_connect("/ws") as b:
            with pytest.raises(WebSocketDisconnect) as exc:
                with c.websocket_connect("/ws") as third:
                    third.receive_text()
            assert exc.value.code == 1013 and "too many sessions (at most 2)" in exc.value.reason
            reply(a, {"type": "hello", "config": {"realism": "default", "paused": True}})
            reply(a, {"type": "step", "ms": 100}, "frame")
            reply(a, {"type": "push", "impulse": -30.0}, "frame")
            f = reply(a, {"type": "step", "ms": 500}, "frame")
            assert f["status"] == "fell" and abs(f["state"][3]) >= np.pi / 2
            e = reply(a, {"type": "push", "impulse": 1.0})
            assert e["type"] == "error" and "reset" in e["message"]
            assert reply(b, {"type": "step", "ms": 20}, "frame")["status"] == "ok"   # the other goes on
            c2 = reply(a, {"type": "reset"})
            assert c2["type"] == "config"
            assert reply(a, {"type": "step", "ms": 20}, "frame")["status"] == "ok"


@pytest.mark.parametrize("config", [{"realism": "robot", "controller": "posture", "gains": {"v_max": 0.8}},
                                    {"realism": "default", "controller": "lqr"}])
def test_download_replays_with_simulate_events(client, tmp_path, monkeypatch, config):
    with client.websocket_connect("/ws") as ws:
        reply(ws, {"type": "hello", "config": {**config, "paused": True, "x0": [0.05, 0, 0, 0.02, 0, 0, 0]}})
        reply(ws, {"type": "step", "ms": 200}, "frame")
        reply(ws, {"type": "push", "impulse": 1.2, "yaw": 0.3}, "frame")
        reply(ws, {"type": "step", "ms": 300}, "frame")
        reply(ws, {"type": "set_goal", "x": 0.3, "y": 0.2, "theta": 0.5}, "frame")
        f = reply(ws, {"type": "step", "ms": 500}, "frame")
        d = reply(ws, {"type": "download", "format": "csv"})
    assert json.loads(d["files"]["events.json"]) == [
        {"type": "push", "t": 0.201, "impulse": 1.2, "height": None, "yaw": 0.3},
        {"type": "goal", "t": 0.501, "goal": [0.3, 0.2, 0.5]}]
    for name, text in d["files"].items():
        (tmp_path / ("live_" + name if name.startswith("run.") else name)).write_text(text)
    monkeypatch.chdir(tmp_path)
    assert main(shlex.split(d["command"])[1:]) == 0
    live, replay = Result.load(tmp_path / "live_run.csv"), Result.load(tmp_path / "run.csv")
    assert live.t[-1] == pytest.approx(1.0) and len(live.t) == 1001
    np.testing.assert_allclose(live.states[-1], f["state"], rtol=0, atol=1e-9)   # the frame shown
    np.testing.assert_allclose(replay.states, live.states, rtol=0, atol=1e-9)
    np.testing.assert_allclose(replay.torques, live.torques, rtol=0, atol=1e-9)


def test_serve_refuses_a_port_in_use_and_warns_of_another_host(capsys):
    import socket

    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen()
    try:
        assert main(["serve", "--port", str(busy.getsockname()[1])]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--port" in err[0] and "cannot listen" in err[0]
    finally:
        busy.close()
    assert main(["serve", "--host", "no-such-host.invalid", "--port", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "warning: --host no-such-host.invalid" in err[0] and "--host" in err[1]
    assert main(["serve", "--max-sessions", "0"]) == 2


def test_show_starts_one_background_server_and_embeds_its_page():
    import socket
    import urllib.request

    from mipctl.playground import show
    from mipctl.playground.notebook import start_background

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    e = show(port=port, controller="lqr", goal=(0.5, 0, 0.25))
    assert e.url == f"http://127.0.0.1:{port}/?controller=lqr&goal=0.5%2C0%2C0.25"
    assert f'<iframe src="{e.url}"' in e._repr_html_()
    srv = start_background(port)
    assert show(port=port).url == f"http://127.0.0.1:{port}/" and start_background(port) is srv   # once
    with urllib.request.urlopen(e.url, timeout=10) as r:
        assert r.status == 200 and b"mipctl playground" in r.read()
    srv.should_exit = True
