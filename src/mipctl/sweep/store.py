"""The output directory of a sweep: chunk files (checksummed, written atomically), the
manifest (itself checksummed), the lock; verification on resume and reading back (layout in
``docs/sweeps.md``)."""

from __future__ import annotations

import errno
import hashlib
import json
import os
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..errors import SweepError
from ..fileio import Writer, remove_temps, write_file

__all__ = ["MANIFEST", "LOCK", "FORMAT", "SweepError", "config_hash", "table_checksum", "chunk_path", "write_chunk",
           "read_chunk", "chunk_problem", "write_manifest", "read_manifest", "DirLock", "prepare_out", "read_sweep"]

MANIFEST = "_manifest.json"
LOCK = ".lock"
#: the layout of a sweep directory (3: the manifest carries the SHA-256 of its own content)
FORMAT = "mipctl-sweep/3"
_SELF = "manifest_sha256"


def _canonical_sha256(data: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(data, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def config_hash(data: dict[str, Any]) -> str:
    """SHA-256 of the canonical JSON of a normalised config (key order and number spelling
    in the TOML file do not matter; the chunk size is checked on its own)."""
    return _canonical_sha256({**data, "sample": {k: v for k, v in data.get("sample", {}).items()
                                                 if k != "chunk_size"}})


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


def write_chunk(out: Path, chunk: int, cols: dict[str, np.ndarray], chash: str) -> Path:
    """One chunk's table, written atomically (:func:`mipctl.fileio.write_file`); its schema
    metadata names the config, the chunk and the SHA-256 of its contents."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.table({k: pa.array(v) for k, v in cols.items()})
    table = table.replace_schema_metadata({"mipctl_config_hash": chash, "mipctl_chunk": str(chunk),
                                           "mipctl_sha256": table_checksum(table)})
    final = chunk_path(out, chunk)
    write_file(final, Writer(lambda fh: pq.write_table(table, fh)))
    return final


def read_chunk(path: Path, chash: str, chunk: int, n_expected: int):
    """(the chunk's table without its metadata, None) if the file can be kept, else (None, why
    not): it must be readable, its metadata text, of this config and this chunk, with the
    expected number of rows and the contents its checksum says."""
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except Exception as exc:  # noqa: BLE001 - pyarrow raises several types for damaged files
        return None, f"unreadable ({type(exc).__name__})"
    try:
        kv = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}
    except UnicodeDecodeError:
        return None, "its schema metadata does not decode (damaged)"
    if kv.get("mipctl_config_hash") != chash:
        return None, "of a different config"
    if kv.get("mipctl_chunk") != str(chunk):
        return None, f"holds chunk {kv.get('mipctl_chunk', '?')}, not chunk {chunk}"
    if table.num_rows != n_expected:
        return None, f"holds {table.num_rows} runs, expected {n_expected}"
    table = table.replace_schema_metadata(None)
    if kv.get("mipctl_sha256") != table_checksum(table):
        return None, "contents do not match its checksum (altered or corrupted)"
    return table, None


def chunk_problem(path: Path, chash: str, chunk: int, n_expected: int) -> str | None:
    """Why a chunk file cannot be kept (None if it is good): :func:`read_chunk`'s reason."""
    return read_chunk(path, chash, chunk, n_expected)[1]


def write_manifest(out: Path, manifest: dict[str, Any]) -> None:
    """``_manifest.json`` with the SHA-256 of its own content (written atomically)."""
    body = {k: v for k, v in manifest.items() if k != _SELF}
    write_file(out / MANIFEST, json.dumps({**body, _SELF: _canonical_sha256(body)}, indent=1))


def read_manifest(out: Path) -> dict[str, Any]:
    """The manifest of a sweep directory, checked: a JSON object of this format whose own
    checksum and config hash match its content (else a :class:`SweepError` naming it)."""
    mpath = out / MANIFEST
    try:
        m = json.loads(mpath.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SweepError(f"{out}: no {MANIFEST} (not a sweep directory, or its manifest was removed)") from None
    except (OSError, ValueError):
        raise SweepError(f"{mpath}: unreadable manifest (not JSON); delete the output directory to start again") \
            from None
    if not isinstance(m, dict):
        raise SweepError(f"{mpath}: not a sweep manifest (a JSON {type(m).__name__}, not an object); "
                         "delete the output directory to start again")
    if m.get("format") != FORMAT:
        raise SweepError(f"--out {str(out)!r}: a sweep of format {m.get('format')!r}, not {FORMAT!r}; "
                         "use another --out")
    body = {k: v for k, v in m.items() if k != _SELF}
    if (m.get(_SELF) != _canonical_sha256(body) or not isinstance(m.get("config"), dict)
            or m.get("config_hash") != config_hash(m["config"])):
        raise SweepError(f"{mpath}: its content does not match its checksum (edited or damaged); restore it, or "
                         "run the sweep into another --out")
    return m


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


def _n_in(chunk: int, chunk_size: int, n: int) -> int:
    return min(chunk_size, n - chunk * chunk_size)


def _chunks_on_disk(out: Path, n_chunks: int) -> dict[int, Path]:
    """The chunk files of the directory by index; a ``chunk-*.parquet`` that is not one of the
    ``n_chunks`` is an error naming it."""
    known = {chunk_path(out, c).name: c for c in range(n_chunks)}
    found = {}
    for p in sorted(out.glob("chunk-*.parquet")):
        if p.name not in known:
            raise SweepError(f"{p}: not a chunk of this sweep ({n_chunks} chunks); delete it")
        found[known[p.name]] = p
    return found


def prepare_out(out: Path, cfg, chunk_size: int, n: int, n_chunks: int,
                on_warning: Callable[[str], None]) -> list[int]:
    """Check (or start) the output directory, under the lock; return the chunks still to run.
    A chunk file that fails its check is removed, named in a warning, and run again."""
    chash = cfg.hash
    if (out / MANIFEST).exists():
        old = read_manifest(out)
        if old.get("config_hash") != chash:
            raise SweepError(f"--out {str(out)!r}: holds a sweep of a different config (hash "
                             f"{str(old.get('config_hash'))[:12]} != {chash[:12]}); use another --out")
        if old.get("chunk_size") != chunk_size:
            raise SweepError(f"--out {str(out)!r}: was run with --chunk-size {old.get('chunk_size')}, "
                             f"not {chunk_size}; use the same chunk size to resume")
    elif any(p for p in out.iterdir() if not p.name.startswith(".")):
        raise SweepError(f"--out {str(out)!r}: not empty and has no {MANIFEST}; use an empty or new directory")
    else:
        write_manifest(out, {"format": FORMAT, "config_hash": chash, "chunk_size": chunk_size, "n_runs": n,
                             "n_chunks": n_chunks, "config": cfg.data})
    remove_temps(out)   # leftovers of an interrupted write (we hold the lock)
    found = _chunks_on_disk(out, n_chunks)
    todo = []
    for c in range(n_chunks):
        p = found.get(c)
        if p is not None:
            why = chunk_problem(p, chash, c, _n_in(c, chunk_size, n))
            if why is None:
                continue
            on_warning(f"{p}: {why}; recomputing chunk {c}")
            p.unlink()
        todo.append(c)
    return todo


def read_sweep(out: str | os.PathLike, verify: bool = True) -> dict[str, np.ndarray]:
    """All finished runs of a sweep directory as numpy columns, sorted by ``run``.

    ``verify``: check the manifest (:func:`read_manifest`) and every chunk against it first
    (:func:`read_chunk`: of this config, of its chunk index, its rows, its checksum); a bad
    file raises :class:`SweepError` naming it (rerun the sweep to recompute it)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    out = Path(out)
    files = sorted(out.glob("chunk-*.parquet"))
    if not files:
        raise SweepError(f"{out}: no chunk files")
    tables = []
    if verify:
        m = read_manifest(out)
        n, size = int(m["n_runs"]), int(m["chunk_size"])
        for c, f in _chunks_on_disk(out, int(m["n_chunks"])).items():
            table, why = read_chunk(f, m["config_hash"], c, _n_in(c, size, n))
            if why:
                raise SweepError(f"{f}: {why}; rerun the sweep to recompute it")
            tables.append(table)
    else:
        for f in files:
            try:
                tables.append(pq.read_table(f).replace_schema_metadata(None))
            except Exception as exc:  # noqa: BLE001 - pyarrow raises several types for damaged files
                raise SweepError(f"{f}: unreadable chunk file ({type(exc).__name__}); "
                                 "rerun the sweep to recompute it") from None
    table = pa.concat_tables(tables)
    cols = {name: table.column(name).to_numpy(zero_copy_only=False) for name in table.column_names}
    order = np.argsort(cols["run"], kind="stable")
    return {k: v[order] for k, v in cols.items()}
