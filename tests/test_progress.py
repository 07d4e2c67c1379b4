"""The progress lines (mipctl.progress.Progress) on a made-up clock: the share of the work done and
the ETA with items of very different sizes, one-off time (compiling) left out of the rate,
parallel workers, lines while nothing finishes."""

import re
import time

import pytest

import mipctl.progress as P
from mipctl.progress import Progress

LINE = re.compile(r"^demo: +(\d+)/(\d+) tasks \( *(\d+) %\), [\dhmins ]+ elapsed, ETA (?P<eta>\?|[\dhmins ]+?)(: .*)?$")


@pytest.fixture
def clock(monkeypatch):
    """``mipctl.progress``'s clock, moved by hand: ``clock.t += 10``."""
    class Clock:
        t = 1000.0

        def __call__(self):
            return self.t
    c = Clock()
    monkeypatch.setattr(P.time, "perf_counter", c)
    return c


def seconds(text: str) -> float:
    return sum(int(v) * {"h": 3600, "min": 60, "s": 1}[u] for v, u in re.findall(r"(\d+) (h|min|s)\b", text))


def test_items_of_very_different_sizes_count_by_their_work(clock):
    """Ten runs, the first nine times longer than the nine others together (as the reproduction
    runs its longest first): after it, 90 % of the work is done and the ETA is the time the rest
    takes, not nine times the first run's (counted one each, it was 81 times too long)."""
    lines = []
    costs = [90.0] + [10.0 / 9] * 9          # seconds of work, known as estimates
    bar = Progress(10, "demo", "tasks", work=sum(costs), sink=lines.append, every=0)
    for c in costs:
        clock.t += 2.0 * c                   # the machine is twice as slow as estimated: measured
        bar.update(work=c, label="a run")
    first = LINE.match(lines[0])
    assert first and first[1] == "1" and first[3] == "90"
    assert seconds(first["eta"]) == pytest.approx(20.0, abs=1.0)   # 10 s of work at the measured rate
    assert LINE.match(lines[-1])[3] == "100" and LINE.match(lines[-1])["eta"] == "0 s"

    plain = Progress(10, "demo", "tasks", sink=lines.append, every=0)   # no costs: one each
    clock.t += 180.0
    plain.update()
    assert seconds(LINE.match(lines[-1])["eta"]) == pytest.approx(9 * 180.0, abs=60)


def test_compiling_is_not_in_the_rate_and_says_so(clock):
    """A phase (numba compiling for 100 s) before ten items of 1 s: a line says so as it starts,
    it is the status of the lines while it runs, and the ETA after the first item is 9 s, not
    9 × 101 s."""
    lines = []
    bar = Progress(10, "demo", "tasks", sink=lines.append, every=0)
    with bar.phase("compiling the closed loop"):
        assert lines[-1].endswith("0 s elapsed, ETA ?: compiling the closed loop")   # said as it starts
        assert bar.running() == "compiling the closed loop"
        clock.t += 100.0
        assert bar.eta() is None                 # nothing measured, no prior
    assert bar.running() is None
    clock.t += 1.0
    bar.update(label="first")
    m = LINE.match(lines[-1])
    assert m[1] == "1" and seconds(m["eta"]) == pytest.approx(9.0, abs=1.0)
    assert "1 min 41 s elapsed" in lines[-1]     # the elapsed time is the real one


def test_parallel_workers_and_the_running_items(clock):
    """Two workers, a prior rate of 1: the items started count by their age; the ETA is the work
    left over the workers (at least the longest item's rest); the lines name what runs."""
    bar = Progress(3, "demo", "tasks", work=100.0, workers=2, rate=1.0, sink=lambda s: None)
    bar.start("a", 60.0, "nmpc / nominal")
    bar.start("b", 30.0)
    assert bar.eta() == pytest.approx(max((60 + 30 + 10) / 2, 60.0))
    assert bar.running() == "running nmpc / nominal, b"
    clock.t += 20.0
    assert bar.eta() == pytest.approx(max((40 + 10 + 10) / 2, 40.0))
    clock.t += 20.0                              # b took 40 s for 30 s of work: the rate is 0.75
    bar.update(work=30.0, key="b")
    bar.start("c", 10.0)
    assert bar.rate() == pytest.approx(0.75)
    left_a = 60.0 - 0.75 * 40.0
    assert bar.eta() == pytest.approx(max((left_a + 10.0) / (2 * 0.75), left_a / 0.75))
    assert bar.running() == "running nmpc / nominal, c"
    before = bar.eta()
    clock.t += 1000.0    # far past every estimate: the rate is lower than measured, never "0 s"
    r = 0.9 * 10.0 / 1000.0                      # c, 10 s of work, taken as at most 90 % done
    rest = [max(60.0 - r * 1040.0, 6.0), max(10.0 - r * 1000.0, 1.0)]
    assert bar.eta() == pytest.approx(max(sum(rest) / (2 * r), max(rest) / r)) and bar.eta() > 10 * before


def test_lines_while_nothing_finishes():
    """``ticking``: a first line after ``first`` seconds, then one whenever ``every`` seconds pass
    without one, labelled with what runs; none after the block."""
    lines = []
    bar = Progress(2, "demo", "tasks", sink=lines.append)
    with bar.ticking(0.05, first=0.05):
        bar.start("x", 1.0, "the long one")
        time.sleep(0.4)
    n = len(lines)
    time.sleep(0.15)
    assert len(lines) == n >= 3
    assert all(LINE.match(ln) for ln in lines), lines
    assert lines[-1].endswith(": running the long one") and lines[-1].split(" tasks")[0] == "demo: 0/2"


def test_the_work_after_the_last_item_runs_alone(clock):
    """What is left once every item of the pool finished (the report) runs in one process: its
    ETA is that work at one worker's rate, counted down from the last item's end."""
    bar = Progress(2, "demo", "tasks", work=30.0, workers=2, sink=lambda s: None)
    bar.start("a", 10.0)
    bar.start("b", 10.0)
    clock.t += 10.0
    bar.update(work=10.0, key="a")
    bar.update(work=10.0, key="b")               # 1 unit per worker-second
    assert bar.eta() == pytest.approx(10.0)      # not 5 s (two workers)
    clock.t += 4.0
    assert bar.eta() == pytest.approx(6.0)
    clock.t += 60.0
    assert bar.eta() == pytest.approx(1.0)       # overdue: a tenth of the estimate, never "0 s"
