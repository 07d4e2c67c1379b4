"""Resumable parameter sweeps: many closed-loop runs in chunks, stored as Parquet.

A sweep is described by a TOML file (schema in ``docs/sweeps.md``); :func:`load_config`
reads and checks it — every key and value, and every set-up built once through the engine's
own checks, before anything is written (:mod:`.config`); :func:`expand` turns it into one row
per run (grid or seeded random sample over initial conditions, gains, physical parameters
and goals, :mod:`.rows`), and :func:`run_sweep` simulates the rows in chunks with
:func:`mipctl.batch.simulate_batch`, locally or on a Dask cluster (:mod:`.run`).

Output directory (:mod:`.store`, ``docs/sweeps.md``): one Parquet file per finished chunk,
written atomically (:mod:`mipctl.fileio`), whose schema metadata names its chunk, the config
hash and a SHA-256 of its contents; ``_manifest.json`` (the config, its hash and the
manifest's own SHA-256) and the lock file ``.lock`` start with ``_`` / ``.`` so that
``pyarrow.dataset.dataset(DIR)`` reads the chunks only.  Running the same command again
verifies every chunk and skips the good ones; a bad one (unreadable, of another chunk or
config, altered) is recomputed with a warning naming it.  :func:`read_sweep` checks the same
against the manifest.  One writer at a time: a second is refused while the first holds the
lock.
"""

from __future__ import annotations

from ..errors import SweepError, SweepWarning
from .config import CONTROLLERS, SweepConfig, load_config, parse_config
from .rows import column_name, expand, n_runs, varying_columns
from .run import COMPILE_NOTE_AFTER, SweepReport, run_chunk, run_sweep
from .store import FORMAT, LOCK, MANIFEST, config_hash, read_sweep, table_checksum

__all__ = ["SweepError", "SweepWarning", "SweepConfig", "SweepReport", "load_config", "parse_config", "expand",
           "n_runs", "column_name", "varying_columns", "run_sweep", "run_chunk", "read_sweep", "config_hash",
           "table_checksum", "MANIFEST", "LOCK", "FORMAT", "CONTROLLERS", "COMPILE_NOTE_AFTER"]
