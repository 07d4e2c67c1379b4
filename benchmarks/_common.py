"""Shared helpers of the speed benchmarks (bench_single, bench_batch, bench_mujoco, bench_scaling)."""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from pathlib import Path

from mipctl.fileio import write_file

RESULTS = Path(__file__).resolve().parent / "results"


def machine() -> dict:
    """What the numbers were measured on (the machine may be shared: the load is recorded)."""
    import numba
    import numpy
    import scipy

    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": sys.version.split()[0], "numpy": numpy.__version__,
            "scipy": scipy.__version__, "numba": numba.__version__, "platform": platform.platform(),
            "load_average": list(os.getloadavg())}


def best_time(fn, repeat: int = 5, min_total: float = 0.0) -> tuple[float, list[float]]:
    """Best wall-clock time of ``repeat`` calls of ``fn`` (after one warm-up call)."""
    fn()
    times = []
    t_start = time.perf_counter()
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    while min_total and time.perf_counter() - t_start < min_total:
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times), times


def write(name: str, data: dict) -> Path:
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"{name}.json"
    data = {"benchmark": name, "machine": machine(), **data}
    write_file(path, json.dumps(data, indent=1) + "\n")   # atomic: an interrupted run leaves the old file whole
    print(f"-> {path}", file=sys.stderr)
    return path
