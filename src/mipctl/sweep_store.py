"""The output directory of a sweep: chunk files (checksummed, written atomically), the
manifest, the lock; verification on resume and reading back (layout in ``docs/sweeps.md``)."""

from __future__ import annotations

import errno
import hashlib
import json
import os
from pathlib import Path
from typing import Any, Callable

import numpy as np
from .errors import SweepError

__all__ = ["MANIFEST", "LOCK", "FORMAT", "SweepError", "table_checksum", "chunk_path", "write_chunk",
           "chunk_problem", "write_manifest", "DirLock", "check_out", "prepare_out", "read_sweep"]

MANIFEST = "_manifest.json"
LOCK = ".lock"
FORMAT = "mipctl-sweep/2"


def chunk_path(out: Path, chunk: int) -> Path:
    return out / f"chunk-{chunk:06d}.parquet"


def _values_bytes(col) -> bytes:
    v = col.to_numpy(zero_copy_only=False)
    if v.dtype.kind in "biufc":
        return np.ascontiguousarray(v).tobytes()
    return json.dumps([None if x is None else str(x) for x in v.tolist()]).encode()


def table_checksum(table) -> str:
    """SHA-256 of a table's contents: for each column in order its name, Arrow type and values
    (numbers as their raw bytes, strings as JSON), independent of how Parquet chunked or encoded
    them — so a chunk file read back hashes as the table that was written."""
    h = hashlib.sha256()
    for name, col in zip(table.column_names, table.columns):
        h.update(f"{name}\0{col.type}\0{len(col)}\0".encode())
        h.update(_values_bytes(col))
    return h.hexdigest()


def _os_error(path: Path, exc: OSError) -> SweepError:
    return SweepError(f"{path}: cannot write ({exc.strerror or exc})")


def write_chunk(out: Path, chunk: int, cols: dict[str, np.ndarray], chash: str) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.table({k: pa.array(v) for k, v in cols.items()})
    table = table.replace_schema_metadata({"mipctl_config_hash": chash, "mipctl_chunk": str(chunk),
                                           "mipctl_sha256": table_checksum(table)})
    final = chunk_path(out, chunk)
    tmp = final.with_name(f".{final.name}.tmp-{os.getpid()}")
    try:
        pq.write_table(table, tmp)
        with open(tmp, "rb") as fh:  # make the bytes durable before the rename publishes them
            os.fsync(fh.fileno())
        os.replace(tmp, final)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise _os_error(final, exc) from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return final


def chunk_problem(path: Path, chash: str, chunk: int, n_expected: int) -> str | None:
    """Why a chunk file cannot be kept (None if it is good): it must be readable, of this config
    and this chunk, with the expected number of rows and the contents its checksum says."""
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except Exception as exc:  # noqa: BLE001 - pyarrow raises several types for damaged files
        return f"unreadable ({type(exc).__name__})"
    kv = table.schema.metadata or {}
    if kv.get(b"mipctl_config_hash", b"").decode() != chash:
        return "of a different config"
    if kv.get(b"mipctl_chunk", b"").decode() != str(chunk):
        return f"holds chunk {kv.get(b'mipctl_chunk', b'?').decode()}, not chunk {chunk}"
    if table.num_rows != n_expected:
        return f"holds {table.num_rows} runs, expected {n_expected}"
    if kv.get(b"mipctl_sha256", b"").decode() != table_checksum(table.replace_schema_metadata(None)):
        return "contents do not match its checksum (altered or corrupted)"
    return None


def write_manifest(out: Path, manifest: dict[str, Any]) -> None:
    mpath = out / MANIFEST
    tmp = out / f".{MANIFEST}.tmp-{os.getpid()}"
    try:
        tmp.write_text(json.dumps(manifest, indent=1))
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, mpath)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise _os_error(mpath, exc) from None


class DirLock:
    """An exclusive ``flock`` on ``DIR/.lock`` for the whole sweep: a second writer is refused."""

    def __init__(self, out: Path) -> None:
        self.path = out / LOCK
        self.fh = None

    def __enter__(self) -> "DirLock":
        import fcntl

        try:
            self.fh = open(self.path, "a+")
        except OSError as exc:
            raise SweepError(f"--out {str(self.path.parent)!r}: cannot create the lock file ({exc.strerror})") from None
        try:
            fcntl.flock(self.fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise
            self.fh.seek(0)
            pid = self.fh.read().strip() or "?"
            self.fh.close()
            raise SweepError(f"--out {str(self.path.parent)!r}: another sweep (pid {pid}) is writing to it; "
                             "wait for it to finish or use another --out") from None
        self.fh.seek(0)
        self.fh.truncate()
        self.fh.write(str(os.getpid()))
        self.fh.flush()
        return self

    def __exit__(self, *exc) -> None:
        import fcntl

        fcntl.flock(self.fh, fcntl.LOCK_UN)
        self.fh.close()


def check_out(out: str | Path, option: str = "--out") -> Path:
    """An output directory before anything is written to it (for a sweep: before the lock): it
    exists (created, with its parents, if missing) and is a directory.  A :class:`SweepError`
    names ``option`` and the path as given.  The one rule for output directories: the CLI's
    :func:`mipctl.commands.common.check_out_dir` calls it too."""
    p = Path(out)
    if p.exists() and not p.is_dir():
        raise SweepError(f"{option} {str(out)!r}: exists and is not a directory")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SweepError(f"{option} {str(out)!r}: cannot create directory ({exc.strerror})") from None
    return p


def prepare_out(out: Path, cfg, chunk_size: int, n: int, n_chunks: int,
                 on_warning: Callable[[str], None]) -> list[int]:
    """Check (or start) the output directory, under the lock; return the chunks still to run.
    A chunk file that fails its check is removed, named in a warning, and run again."""
    chash = cfg.hash
    manifest = {"format": FORMAT, "config_hash": chash, "chunk_size": chunk_size, "n_runs": n,
                "n_chunks": n_chunks, "config": cfg.data}
    mpath = out / MANIFEST
    if mpath.exists():
        try:
            old = json.loads(mpath.read_text())
        except (OSError, ValueError):
            raise SweepError(f"{mpath}: unreadable manifest; delete the output directory to start again") from None
        if old.get("format") != FORMAT:
            raise SweepError(f"--out {str(out)!r}: a sweep of format {old.get('format')!r}, not {FORMAT!r}; "
                             "use another --out")
        if old.get("config_hash") != chash:
            raise SweepError(f"--out {str(out)!r}: holds a sweep of a different config (hash "
                             f"{str(old.get('config_hash'))[:12]} != {chash[:12]}); use another --out")
        if old.get("chunk_size") != chunk_size:
            raise SweepError(f"--out {str(out)!r}: was run with --chunk-size {old.get('chunk_size')}, "
                             f"not {chunk_size}; use the same chunk size to resume")
    elif any(p for p in out.iterdir() if not p.name.startswith(".")):
        raise SweepError(f"--out {str(out)!r}: not empty and has no {MANIFEST}; use an empty or new directory")
    else:
        write_manifest(out, manifest)
    for p in out.glob(".*.tmp-*"):  # leftovers of an interrupted write (we hold the lock)
        p.unlink(missing_ok=True)
    known = {chunk_path(out, c).name for c in range(n_chunks)}
    for p in out.glob("chunk-*.parquet"):
        if p.name not in known:
            raise SweepError(f"{p}: not a chunk of this sweep ({n_chunks} chunks); delete it")
    todo = []
    for c in range(n_chunks):
        p = chunk_path(out, c)
        if p.exists():
            why = chunk_problem(p, chash, c, min(chunk_size, n - c * chunk_size))
            if why is None:
                continue
            on_warning(f"{p}: {why}; recomputing chunk {c}")
            p.unlink()
        todo.append(c)
    return todo


def read_sweep(out: str | os.PathLike, verify: bool = True) -> dict[str, np.ndarray]:
    """All finished runs of a sweep directory as numpy columns, sorted by ``run``.

    ``verify``: check each chunk's checksum (and chunk index) first; a bad file raises
    :class:`SweepError` naming it (rerun the sweep to recompute it)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    out = Path(out)
    files = sorted(out.glob("chunk-*.parquet"))
    if not files:
        raise SweepError(f"{out}: no chunk files")
    tables = []
    for f in files:
        try:
            t = pq.read_table(f)
        except Exception as exc:  # noqa: BLE001 - pyarrow raises several types for damaged files
            raise SweepError(f"{f}: unreadable chunk file ({type(exc).__name__}); "
                             "rerun the sweep to recompute it") from None
        if verify:
            kv = t.schema.metadata or {}
            chunk = f.stem.split("-")[-1].lstrip("0") or "0"
            if (kv.get(b"mipctl_chunk", b"").decode() != chunk
                    or kv.get(b"mipctl_sha256", b"").decode() != table_checksum(t.replace_schema_metadata(None))):
                raise SweepError(f"{f}: contents do not match its chunk index or checksum; rerun the sweep to "
                                 "recompute it")
        tables.append(t.replace_schema_metadata(None))
    table = pa.concat_tables(tables)
    cols = {name: table.column(name).to_numpy(zero_copy_only=False) for name in table.column_names}
    order = np.argsort(cols["run"], kind="stable")
    return {k: v[order] for k, v in cols.items()}
