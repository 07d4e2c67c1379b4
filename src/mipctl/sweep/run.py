"""Running a sweep: its chunks simulated here (each on all cores) or as tasks on a Dask
cluster, each finished chunk written to the output directory as it arrives."""

from __future__ import annotations

import os
import threading
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..errors import SweepError, SweepWarning
from ..fileio import check_out_dir
from .config import SweepConfig
from .rows import batch_inputs, expand, n_runs
from .store import DirLock, prepare_out, write_chunk

__all__ = ["run_chunk", "run_sweep", "SweepReport", "COMPILE_NOTE_AFTER"]

#: seconds after which a first chunk still running is said to be compiling
COMPILE_NOTE_AFTER = 3.0


def run_chunk(cfg_data: dict[str, Any], chunk: int, chunk_size: int,
              threads: int | None = None) -> dict[str, np.ndarray]:
    """Simulate chunk ``chunk`` of a sweep: its input columns + the result columns.

    A plain function of plain data, so that it can run on a Dask worker."""
    from ..batch import simulate_batch

    cfg = SweepConfig(cfg_data)
    cols = expand(cfg, chunk * chunk_size, (chunk + 1) * chunk_size)
    args = batch_inputs(cfg, cols)
    X0 = args.pop("X0")
    res = simulate_batch(X0, threads=threads, progress=False, **args)   # (the sweep reports its chunks)
    out = dict(cols)
    out.update(res.columns())
    return out


def _warn(msg: str) -> None:
    warnings.warn(msg, SweepWarning, stacklevel=3)


@dataclass
class SweepReport:
    out: Path
    n_runs: int
    n_chunks: int
    computed: list[int]
    skipped: int
    seconds: float


def run_sweep(cfg: SweepConfig, out: str | os.PathLike, *, chunk_size: int | None = None,
              dask: "str | Any | None" = None, threads: int | None = None, progress: bool = True,
              on_chunk: Callable[[int], None] | None = None,
              on_warning: Callable[[str], None] | None = None) -> SweepReport:
    """Run (or resume) a sweep into the directory ``out``.

    ``dask``: None (run the chunks here, each on all cores), a scheduler address
    ``"tcp://HOST:PORT"``, or a ``dask.distributed.Client``; chunks then run as tasks on
    the cluster (one core each unless ``threads``) and are written here as they finish.
    ``on_warning(message)`` hears of each chunk file that failed its check and is recomputed
    (default: a :class:`SweepWarning`).  Raises :class:`SweepError` for a directory that
    cannot be resumed or a second writer, :class:`~mipctl.errors.OutputError` for an output
    directory or a file that cannot be written (disk full, permissions: the chunk being written
    is not left behind, the chunks written before stay valid).
    """
    out = Path(out)
    chunk_size = int(chunk_size or cfg.data["sample"]["chunk_size"])
    if chunk_size < 1:
        raise SweepError(f"--chunk-size {chunk_size}: must be >= 1")
    n = n_runs(cfg)
    n_chunks = -(-n // chunk_size)
    check_out_dir(out, "--out")
    with DirLock(out):
        todo = prepare_out(out, cfg, chunk_size, n, n_chunks, on_warning or _warn)
        return _run_todo(cfg, out, todo, chunk_size, n, n_chunks, dask, threads, progress, on_chunk)


def _run_todo(cfg, out, todo, chunk_size, n, n_chunks, dask, threads, progress, on_chunk) -> SweepReport:
    from ..progress import Progress

    chash = cfg.hash
    bar = Progress(n, "mipctl sweep", "runs", every=2.0, enabled=progress)
    bar.done = n - sum(min(chunk_size, n - c * chunk_size) for c in todo)
    t0 = time.perf_counter()
    done: list[int] = []
    # the first chunk of a session may compile the batch loop (numba, cached afterwards): say so
    slow = threading.Timer(COMPILE_NOTE_AFTER, bar.say,
                           ("mipctl sweep: the first chunk is slow: numba compiles the batch loop "
                            "on first use (cached afterwards) ...",))
    slow.daemon = True
    if progress and todo:
        bar.say(bar.line(f"{len(todo)} of {n_chunks} chunks to run"))
        slow.start()

    def finish(c: int, cols: dict[str, np.ndarray]) -> None:
        slow.cancel()
        write_chunk(out, c, cols, chash)
        done.append(c)
        if on_chunk:
            on_chunk(c)
        bar.update(len(cols["run"]), label=f"chunk {c} written ({n_chunks - len(todo) + len(done)}/{n_chunks} chunks)")

    try:
        if dask is None:
            for c in todo:
                finish(c, run_chunk(cfg.data, c, chunk_size, threads))
        else:
            _run_on_dask(dask, cfg, todo, chunk_size, threads, finish)
    finally:
        slow.cancel()
    return SweepReport(out, n, n_chunks, done, n_chunks - len(todo), time.perf_counter() - t0)


def _run_on_dask(dask, cfg, todo, chunk_size, threads, finish) -> None:
    try:
        from dask.distributed import Client, as_completed
    except ImportError:  # pragma: no cover - optional dependency
        raise SweepError("--dask: needs dask[distributed] (pip install 'mipctl[sweep]')") from None
    own = False
    if isinstance(dask, str):
        try:
            client = Client(dask, timeout=10)
        except (OSError, TimeoutError) as exc:
            raise SweepError(f"--dask {dask}: cannot connect ({exc})") from None
        own = True
    else:
        client = dask
    try:
        # scatter the config as one object (scattering the dict itself makes one future per
        # top-level key, named after it), under a random key: a content-hashed key is shared
        # by every client that scatters the same sweep, and one client's release of it can
        # drop the data another client's chunks wait for ("lost dependencies")
        [data] = client.scatter([cfg.data], broadcast=True, hash=False)
        futures = {client.submit(run_chunk, data, c, chunk_size, threads if threads else 1, pure=False): c
                   for c in todo}
        for fut in as_completed(futures):
            finish(futures[fut], fut.result())
    finally:
        if own:
            client.close()
