"""The playground's targets (issue 24): a ``mipctl serve`` process on loopback and a load
generator of WebSocket clients in this process.

1. ``--sessions`` (32) concurrent sessions for ``--seconds`` (60) s, each a user who sets a new
   goal every 8 s and pushes every 5 s: per session the real-time ratio (simulated time over
   wall time, from the frames' t; target ≥ 0.98), the frames' latency (a client's receive time
   minus the time the frame was due on the server, both on this machine's clock; target p99 ≤
   50 ms), and the server's memory per session (its resident set with the sessions minus
   without, over their number).
2. ``--fuzz`` (10,000) fuzzed messages on one session (malformed JSON, wrong types, NaN and
   Infinity, huge numbers, unknown types and fields, oversize, binary, deep nesting, bad gains)
   at 95 a second (under the limit of 100) while 8 other sessions run: the server stays up,
   every bad message gets its error frame, the others keep real time.

    nice -n 10 python benchmarks/bench_playground.py            # writes results/bench_playground.json
    python benchmarks/bench_playground.py --seconds 5 --fuzz 300 --sessions 4 --no-write   # a quick look
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import random
import socket
import subprocess
import sys
import time

import numpy as np

from _common import write

def free_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def start_server(port: int) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-m", "mipctl.cli", "serve", "--port", str(port), "--max-sessions", "64"],
                            stderr=subprocess.PIPE, text=True)
    end = time.monotonic() + 60
    while time.monotonic() < end:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
            return proc
        except OSError:
            time.sleep(0.2)
    proc.kill()
    raise SystemExit("the server did not start")


class Client:
    """One session: its frames' (t, receive time, latency) and its error frames."""

    def __init__(self, url: str, user: bool, seed: int) -> None:
        self.url, self.user, self.rng = url, user, random.Random(seed)
        self.frames: list[tuple[float, float, float]] = []
        self.errors = 0
        self.statuses: set[str] = set()
        self.closed = None

    async def run(self, seconds: float, sender=None) -> None:
        import websockets

        async with websockets.connect(self.url, max_size=None, origin=None) as ws:
            await ws.send(json.dumps({"type": "hello", "config": {"controller": "posture"}}))
            end = time.monotonic() + seconds
            tasks = [asyncio.create_task(self._reader(ws))]
            if self.user:
                tasks.append(asyncio.create_task(self._user(ws, end)))
            if sender is not None:
                tasks.append(asyncio.create_task(sender(ws)))
            await asyncio.sleep(max(0.0, end - time.monotonic()))
            for t in tasks:
                t.cancel()

    async def _reader(self, ws) -> None:
        try:
            async for raw in ws:
                now = time.time()
                m = json.loads(raw)
                if m["type"] == "frame" and "re" not in m:
                    self.frames.append((m["t"], now, now - m["wall"], m["wall"]))
                    self.statuses.add(m["status"])
                elif m["type"] == "error":
                    self.errors += 1
        except Exception as exc:  # noqa: BLE001 (a closed session is a result)
            self.closed = repr(exc)

    async def _user(self, ws, end: float) -> None:
        k = 0
        while time.monotonic() < end:
            await asyncio.sleep(1.0)
            k += 1
            if k % 8 == 0:
                await ws.send(json.dumps({"type": "set_goal", "x": self.rng.uniform(-1, 1),
                                          "y": self.rng.uniform(-1, 1), "theta": self.rng.uniform(-3, 3)}))
            elif k % 5 == 0:
                await ws.send(json.dumps({"type": "push", "impulse": self.rng.uniform(-1, 1)}))

    def ratio(self, skip: float = 2.0, clock: int = 1) -> float:
        """Simulated over wall time after the first ``skip`` seconds of frames; the wall time of
        the frames' receipt here (``clock`` 1) or of their being due on the server (3)."""
        f = [x for x in self.frames if x[1] >= self.frames[0][1] + skip] if self.frames else []
        if len(f) < 2:
            return float("nan")
        return (f[-1][0] - f[0][0]) / (f[-1][clock] - f[0][clock])


def fuzz_messages(n: int, seed: int = 1) -> list:
    """``n`` bad messages (str, or bytes for binary), each of which must get one error frame."""
    rng = random.Random(seed)
    good = [{"type": "push", "impulse": 0.5}, {"type": "set_goal", "x": 0.2, "y": 0.1, "theta": 0.0},
            {"type": "speed", "value": 1.0}, {"type": "set_gains", "gains": {"v_max": 1.0}}]
    kinds = ["truncated", "wrong_type", "nan", "huge", "unknown_field", "unknown_type", "oversize", "binary",
             "nested", "bad_gain", "missing", "not_object"]
    out = []
    for i in range(n):
        kind = kinds[i % len(kinds)]
        m = dict(rng.choice(good))
        key = next(k for k in m if k != "type")
        if kind == "truncated":
            out.append(json.dumps(m)[:rng.randint(1, len(json.dumps(m)) - 1)])
            continue
        if kind == "wrong_type":
            m[key] = rng.choice(["1", True, None, [1, 2], {"a": 1}])
        elif kind == "nan":
            out.append(json.dumps(m).replace(json.dumps(m[key]), rng.choice(["NaN", "Infinity", "-Infinity"]), 1))
            continue
        elif kind == "huge":
            m[key] = rng.choice([1e308, -1e300, 10 ** 400, 1e9]) if key != "gains" else {"v_max": 1e300}
        elif kind == "unknown_field":
            m["extra" + str(rng.randint(0, 99))] = 1
        elif kind == "unknown_type":
            m["type"] = rng.choice(["fly", "", "PUSH", "exec"])
        elif kind == "oversize":
            m["pad"] = "x" * rng.randint(4100, 6000)
        elif kind == "binary":
            out.append(bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 64))))
            continue
        elif kind == "nested":
            d = rng.randint(50, 1500)
            out.append("[" * d + "]" * d)
            continue
        elif kind == "bad_gain":
            m = {"type": "set_gains", "gains": {rng.choice(["v_max", "q_p", "zz", "k1"]): rng.choice([-1, 0, "a"])}}
        elif kind == "missing":
            del m[key]
        elif kind == "not_object":
            out.append(json.dumps(rng.choice([[1, 2], "push", 3, None])))
            continue
        out.append(json.dumps(m))
    return out


async def phase(url: str, n: int, seconds: float, fuzz: list | None = None, pid: int | None = None):
    """``n`` user sessions for ``seconds`` (and a fuzzer); the clients, the fuzzer and the
    server's peak resident set [bytes] sampled every second."""
    clients = [Client(url, user=True, seed=i) for i in range(n)]
    jobs = [c.run(seconds) for c in clients]
    peak = [0]

    async def sample():
        while True:
            peak[0] = max(peak[0], rss(pid) if pid else 0)
            await asyncio.sleep(1.0)

    sampler = asyncio.create_task(sample())
    fuzzer = None
    if fuzz is not None:
        fuzzer = Client(url, user=False, seed=999)

        async def sender(ws):
            await asyncio.sleep(1.0)
            t0 = time.monotonic()
            for i, m in enumerate(fuzz):
                await asyncio.sleep(max(0.0, t0 + i / 95.0 - time.monotonic()))
                await ws.send(m)
            fuzzer.sent = len(fuzz)

        fuzzer.sent = 0
        jobs.append(fuzzer.run(seconds, sender))
    await asyncio.gather(*jobs)
    sampler.cancel()
    return clients, fuzzer, peak[0]


def cpu_seconds(pid: int) -> float:
    """The process's user + system CPU time [s] (/proc/PID/stat)."""
    with open(f"/proc/{pid}/stat") as fh:
        f = fh.read().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")


def rss(pid: int) -> int:
    with open(f"/proc/{pid}/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


def stalls(frames) -> list[float]:
    """The spells [s] in which a session's picture stood still (consecutive frames with the same
    simulated time, from the first such frame's receipt to the receipt of the frame that moved
    on): how long an event's run took to land, as a user sees it."""
    out, start = [], None
    for (t0, r0, *_), (t1, r1, *_) in zip(frames, frames[1:]):
        if t1 == t0 and start is None:
            start = r0
        elif t1 != t0 and start is not None:
            out.append(r1 - start)
            start = None
    return out


def summary(clients) -> dict:
    ratios = [c.ratio() for c in clients]
    held = np.array([x for c in clients for x in stalls(c.frames)] or [0.0])
    on_server = [c.ratio(clock=3) for c in clients]
    lat = np.array([x[2] for c in clients for x in c.frames[100:]])   # (after the first 2 s)
    return {"sessions": len(clients), "ratio_min": float(np.nanmin(ratios)),
            "ratio_median": float(np.nanmedian(ratios)),
            "ratio_server_clock_min": float(np.nanmin(on_server)),
            "ratio_server_clock_median": float(np.nanmedian(on_server)),
            "latency_p50_ms": float(np.percentile(lat, 50) * 1e3),
            "latency_p99_ms": float(np.percentile(lat, 99) * 1e3), "latency_max_ms": float(lat.max() * 1e3),
            "stalls": int(held.size), "stall_p50_ms": float(np.percentile(held, 50) * 1e3),
            "stall_p99_ms": float(np.percentile(held, 99) * 1e3), "stall_max_ms": float(held.max() * 1e3),
            "frames": int(sum(len(c.frames) for c in clients)), "closed": [c.closed for c in clients if c.closed],
            "statuses": sorted(set().union(*[c.statuses for c in clients]))}


def event_costs() -> dict:
    """The cost [ms] of one event (a push: the segment run again from its start) near the end of
    a longest segment (posture; ideal and the robot), in this process."""
    from mipctl.engine.live import LiveLoop
    from mipctl.playground.session import MAX_SEGMENT

    out = {"segment_s": MAX_SEGMENT}
    for name, realism in (("ideal", None), ("robot", "robot")):
        live = LiveLoop([0.0] * 7, "posture", realism=realism, max_segment=MAX_SEGMENT)
        live.advance(MAX_SEGMENT - 0.5)
        times = []
        for _ in range(3):
            t = time.perf_counter()
            live.push(0.1)
            times.append(time.perf_counter() - t)
            live.advance(0.05)
        out[f"event_ms_{name}"] = 1e3 * float(np.median(times))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sessions", type=int, default=32)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--fuzz", type=int, default=10000)
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    costs = event_costs()
    print("event costs:", costs)
    port = free_port()
    proc = start_server(port)
    url = f"ws://127.0.0.1:{port}/ws"
    try:
        asyncio.run(phase(url, 1, 3.0))   # the kernels loaded once in the server
        base = rss(proc.pid)
        load0 = os.getloadavg()
        t, cpu = time.monotonic(), cpu_seconds(proc.pid)
        clients, _, peak = asyncio.run(phase(url, args.sessions, args.seconds, pid=proc.pid))
        wall, cpu = time.monotonic() - t, cpu_seconds(proc.pid) - cpu
        load = summary(clients)
        load.update(wall_s=wall, server_cpu_s=cpu, server_cpu_per_session_percent=100 * cpu / wall / args.sessions,
                    load_average_before=list(load0), load_average_after=list(os.getloadavg()),
                    rss_base_mb=base / 2**20, rss_peak_mb=peak / 2**20,
                    memory_per_session_mb=(peak - base) / args.sessions / 2**20)
        print("load:", json.dumps(load, indent=1))
        fuzz = fuzz_messages(args.fuzz)
        seconds = 1.0 + args.fuzz / 95.0 + 3.0
        t, cpu = time.monotonic(), cpu_seconds(proc.pid)
        others, fuzzer, _ = asyncio.run(phase(url, 8, seconds, fuzz))
        wall, cpu = time.monotonic() - t, cpu_seconds(proc.pid) - cpu
        fz = summary(others)
        fz.update(wall_s=wall, server_cpu_s=cpu)
        fz.update(fuzz_sent=fuzzer.sent, fuzz_error_frames=fuzzer.errors, fuzz_closed=fuzzer.closed,
                  server_up=proc.poll() is None, load_average_after=list(os.getloadavg()))
        print("fuzz:", json.dumps(fz, indent=1))
    finally:
        proc.terminate()
        proc.wait(20)
    if not args.no_write:
        cmd = "nice -n 10 python benchmarks/bench_playground.py " + " ".join(sys.argv[1:])
        write("bench_playground", {"command": cmd.strip(), "load": load, "fuzz": fz, "event_costs": costs,
                                   "targets": {"ratio_min": 0.98, "latency_p99_ms": 50.0}})


if __name__ == "__main__":
    main()
