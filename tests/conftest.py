import os

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

import mipctl


@pytest.fixture
def params():
    return mipctl.Params.paper()


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def random_states(rng, n, alpha_max=1.2):
    """Random states in the order (x, y, θ, α, α̇, v, θ̇) with |α| < alpha_max."""
    s = rng.uniform(-2, 2, size=(n, 7))
    s[:, 2] = rng.uniform(-np.pi, np.pi, n)
    s[:, 3] = rng.uniform(-alpha_max, alpha_max, n)
    return s


#: the compiled builds most of the suite runs, with a rough relative cost of compiling each cold
#: (law, build, kernels, cost); in a whole-suite run under xdist each worker compiles its share up
#: front, so that the workers compile side by side instead of one waiting on the other's compile
#: lock when both first need the same build (the numbers are the same either way: a build
#: compiles once, into the cache, and every process loads it)
WARM_BUILDS = (("robot-ekf", "exact", 400), ("robot-ekf", "fast", 290), ("robot-ekf+backlash", "fast", 290),
               ("robot-cf", "fast", 190),
               ("robot-ekf+events", "fast", 180), ("posture+events", "fast", 130), ("posture", "fast", 130),
               ("pathak", "fast", 110), ("rl", "fast", 60), ("held", "fast", 75), ("lqr", "fast", 75),
               ("paper", "fast", 70))
#: the kernels of a build compiled up front: the single run's and the serial batch's (the
#: threaded kernel is compiled by the few tests that run it, as a user's first large batch does);
#: the policy "rl" runs in batches only (tests/test_rl.py, compare): no fused single-run kernel
WARM_DEFAULT = ("rows", "serial")
WARM_KERNELS = {"rl": ("serial",)}
WHOLE_SUITE = 600     # items collected: fewer is a chosen subset, which compiles only what it runs


def warm_share(worker: int, workers: int) -> list[tuple[str, str]]:
    """The builds worker ``worker`` of ``workers`` compiles: the costliest first, each to the
    worker with the least so far."""
    load, share = [0.0] * workers, [[] for _ in range(workers)]
    for law, build, cost in sorted(WARM_BUILDS, key=lambda b: -b[2]):
        k = load.index(min(load))
        load[k] += cost
        share[k].append((law, build))
    return share[worker]


def pytest_collection_finish(session):
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")
    if not worker.startswith("gw") or len(session.items) < WHOLE_SUITE:
        return
    from mipctl.engine import compiled as CP

    for law, build in warm_share(int(worker[2:]), int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))):
        CP.prepare(law, build, WARM_KERNELS.get(law, WARM_DEFAULT), quiet=True)
