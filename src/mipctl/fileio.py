"""Files written whole or not at all, read back checked, and the one check of output paths.

Every file the package writes goes through :func:`write_file` or :func:`write_group`: the
content goes to a hidden temporary file beside the target (same directory, so the rename
cannot cross file systems), is flushed and fsync'ed, then renamed over the target
(``os.replace``) and the directory is fsync'ed.  On any failure — an ``OSError`` (disk
full, permissions, an immutable file), a writer that raises, Ctrl-C or SIGTERM — the
temporary files are removed and every target is left as it was; an ``OSError`` becomes
one :class:`~mipctl.errors.OutputError` naming the file (``PATH: cannot write (No space
left on device)``).

A group (a result and its sidecar) is published together: all temporaries are written
first, each existing target is kept as a hard link, then the renames are made; a failing
rename puts the earlier targets back.  A reader tells a pair that was not written together
(a crash between two renames, a sidecar copied from another run) by the SHA-256 of the data
file that the sidecar carries (:meth:`Group.write` returns it).

What a file holds is ``str`` (UTF-8), ``bytes`` or a :class:`Writer`: a function that
writes to a binary file object (``np.savez_compressed``, ``pq.write_table``), to a text
file object (``csv.writer``), or to a path (Matplotlib's ``savefig``, ffmpeg, a compiler).

The operations a write is made of are the functions of :data:`OPS` (create, write, fsync,
link, replace, fsync of a directory): the fault-injection tests make each of them fail.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import io
import json
import os
import re
import secrets
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Any, Callable, Iterator, Sequence

from .errors import OutputError

__all__ = ["OutputError", "Writer", "Group", "write_file", "write_group", "write_figure", "write_npz",
           "write_with_sidecar", "read_with_sidecar", "sidecar_of", "DATA_SHA256", "replace_all", "remove_temps",
           "is_temp", "sha256_file", "read_toml", "check_out_file", "check_out_dir", "OPS"]

_TEMP = re.compile(r"^\..+\.\d+-[0-9a-f]{8}\.tmp(\.[^.]*)?$")
#: errors of ``link`` that mean "no hard links on this file system" (a single file is then
#: replaced without a kept copy: ``os.replace`` alone is atomic)
_NO_LINKS = {errno.EPERM, errno.EOPNOTSUPP, errno.EMLINK, errno.ENOSYS}


def _create(path: str) -> int:
    return os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o666)


def _fsync_dir(path: str) -> None:
    fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


#: the system calls of a write, one name each (the tests replace them to inject failures)
OPS = SimpleNamespace(create=_create, write=os.write, fsync=os.fsync, link=os.link, replace=os.replace,
                      fsync_dir=_fsync_dir)


@dataclass(frozen=True)
class Writer:
    """File content made by a function: ``fn(file)`` with ``mode`` "binary" (a binary file
    object), "text" (a UTF-8 text file object, ``newline=""``) or ``fn(path)`` with "path"
    (the temporary file's path, which ends in the target's suffix; ``fn`` overwrites it)."""

    fn: Callable[[Any], None]
    mode: str = "binary"

    def __post_init__(self) -> None:
        if self.mode not in ("binary", "text", "path"):
            raise OutputError(f"Writer mode {self.mode!r}: must be 'binary', 'text' or 'path'")


def is_temp(name: str) -> bool:
    """Whether a file name is one of this module's temporary files."""
    return bool(_TEMP.match(name))


def _temp_for(target: Path) -> Path:
    return target.with_name(f".{target.name}.{os.getpid()}-{secrets.token_hex(4)}.tmp{target.suffix}")


def _failed(path: Path, exc: OSError) -> OutputError:
    return OutputError(f"{path}: cannot write ({exc.strerror or exc})")


def _unlink(path: Path) -> None:
    with contextlib.suppress(OSError):
        os.unlink(path)


class _Raw(io.RawIOBase):
    """A file descriptor whose writes go through :data:`OPS` and are hashed as they go (a seek
    makes the hash of the file be read back instead)."""

    def __init__(self, fd: int) -> None:
        super().__init__()
        self.fd = fd
        self.sha = hashlib.sha256()
        self.sequential = True
        self.discard = False   # after a failure: a buffer flushed on clean-up goes nowhere

    def writable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def write(self, b) -> int:
        if self.discard:
            return len(b)
        n = OPS.write(self.fd, b)
        self.sha.update(memoryview(b)[:n])
        return n

    def seek(self, offset: int, whence: int = 0) -> int:
        pos = os.lseek(self.fd, offset, whence)
        if pos != os.fstat(self.fd).st_size:
            self.sequential = False
        return pos

    def tell(self) -> int:
        return os.lseek(self.fd, 0, os.SEEK_CUR)

    def write_all(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            view = view[self.write(view):]


def sha256_file(path: str | os.PathLike) -> str:
    """SHA-256 (hex) of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def read_toml(path: str | os.PathLike, what: str, error: type[Exception]) -> dict[str, Any]:
    """The table of the TOML file ``path``; a file that cannot be read or is not TOML is one
    ``error`` line naming it as ``what`` (e.g. "params file")."""
    import tomllib

    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except OSError as exc:
        raise error(f"{what} {str(path)!r}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{what} {str(path)!r}: invalid TOML ({exc})") from None


def _stream(raw: _Raw, content: Writer) -> None:
    """``content.fn`` on a buffered (binary or text) file object over ``raw``; after a failure
    whatever is still buffered is dropped, not written."""
    buf = io.BufferedWriter(raw, 1 << 20)
    fh = io.TextIOWrapper(buf, encoding="utf-8", newline="") if content.mode == "text" else buf
    done = False
    try:
        content.fn(fh)
        if not fh.closed:
            fh.flush()
        done = True
    finally:
        raw.discard = raw.discard or not done
        if not fh.closed:
            fh.detach()
        if fh is not buf and not buf.closed:
            buf.detach()


def _fill(tmp: Path, content) -> str:
    """Write ``content`` into the (new, empty) temporary file ``tmp`` and make it durable;
    return the SHA-256 of its bytes."""
    if isinstance(content, Writer) and content.mode == "path":
        content.fn(tmp)
        fd = os.open(tmp, os.O_RDONLY | os.O_CLOEXEC)
        try:
            OPS.fsync(fd)
        finally:
            os.close(fd)
        return sha256_file(tmp)
    fd = OPS.create(str(tmp))
    raw = _Raw(fd)
    try:
        if isinstance(content, str):
            raw.write_all(content.encode("utf-8"))
        elif isinstance(content, (bytes, bytearray, memoryview)):
            raw.write_all(bytes(content))
        elif isinstance(content, Writer):
            _stream(raw, content)
        else:
            raise OutputError(f"file content: must be str, bytes or a Writer, not {type(content).__name__}")
        OPS.fsync(fd)
    except BaseException:
        raw.discard = True
        raise
    finally:
        os.close(fd)
    return raw.sha.hexdigest() if raw.sequential else sha256_file(tmp)


class Group:
    """Files published together by :func:`write_group` (write them with :meth:`write`)."""

    def __init__(self) -> None:
        self.items: list[tuple[Path, Path]] = []   # (temporary file, target)

    def write(self, path: str | os.PathLike, content) -> str:
        """Write ``content`` (str, bytes or a :class:`Writer`) for ``path`` now, to a temporary
        file published with the group; returns the SHA-256 (hex) of its bytes."""
        target = Path(path)
        if any(t == target for _, t in self.items):
            raise OutputError(f"{target}: twice in one group of files")
        tmp = _temp_for(target)
        if isinstance(content, Writer) and content.mode == "path":
            try:   # reserve the name (the writer overwrites it)
                os.close(OPS.create(str(tmp)))
            except OSError as exc:
                raise _failed(target, exc) from None
        self.items.append((tmp, target))
        try:
            return _fill(tmp, content)
        except OSError as exc:
            raise _failed(target, exc) from None


@contextlib.contextmanager
def write_group() -> Iterator[Group]:
    """``with write_group() as g: g.write(a, ...); g.write(b, ...)``: the files appear together
    when the block ends, or none of them (and the old targets stay) if anything fails."""
    g = Group()
    try:
        yield g
        replace_all(g.items)
    finally:
        for tmp, _ in g.items:   # published ones were renamed: only failed ones remain
            _unlink(tmp)


def write_file(path: str | os.PathLike, content) -> str:
    """Write one file atomically (see the module docstring); returns the SHA-256 of its bytes."""
    with write_group() as g:
        return g.write(path, content)


def write_figure(path: str | os.PathLike, fig, **savefig) -> str:
    """``fig.savefig`` atomically (the format from the suffix, PNG without one)."""
    savefig.setdefault("format", Path(path).suffix.lstrip(".").lower() or "png")
    return write_file(path, Writer(lambda tmp: fig.savefig(tmp, **savefig), "path"))


def write_npz(path: str | os.PathLike, **arrays) -> str:
    """``np.savez_compressed`` atomically."""
    import numpy as np

    return write_file(path, Writer(lambda fh: np.savez_compressed(fh, **arrays)))


#: the key of a sidecar that holds the SHA-256 of its data file
DATA_SHA256 = "data_sha256"


def sidecar_of(path: str | os.PathLike) -> Path:
    """The sidecar of a data file: ``<path>.meta.json``."""
    return Path(f"{os.fspath(path)}.meta.json")


def write_with_sidecar(path: str | os.PathLike, content, meta: dict[str, Any]) -> str:
    """A data file and its JSON sidecar (``meta`` and the data file's SHA-256 under
    :data:`DATA_SHA256`), published together; returns the data file's SHA-256."""
    with write_group() as g:
        digest = g.write(path, content)
        g.write(sidecar_of(path), json.dumps({**meta, DATA_SHA256: digest}, indent=1))
    return digest


def read_with_sidecar(path: str | os.PathLike, error: type[Exception]) -> tuple[bytes, dict[str, Any]]:
    """(the bytes of a data file, its sidecar's JSON object), checked: the sidecar exists, is
    a JSON object and carries the SHA-256 of these bytes (else it belongs to another file or
    one of the two was changed).  Raises ``error`` with one line naming the file."""
    path = Path(path)
    side = sidecar_of(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise error(f"{path}: cannot read ({exc.strerror or exc})") from None
    try:
        text = side.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error(f"{path}: its sidecar {side.name} is missing (the run's status, metadata and checksum); "
                    "the file cannot be trusted without it") from None
    except (OSError, ValueError) as exc:
        raise error(f"{side}: cannot read ({getattr(exc, 'strerror', None) or type(exc).__name__})") from None
    try:
        meta = json.loads(text)
    except ValueError:
        raise error(f"{side}: not JSON (damaged)") from None
    if not isinstance(meta, dict) or not isinstance(meta.get(DATA_SHA256), str):
        raise error(f"{side}: not a sidecar of mipctl (no {DATA_SHA256} of {path.name})")
    if meta[DATA_SHA256] != hashlib.sha256(data).hexdigest():
        raise error(f"{path}: does not match its sidecar {side.name} (SHA-256 differs: a sidecar of another "
                    "file, or one of the two was changed)")
    return data, meta


def replace_all(pairs: Sequence[tuple[str | os.PathLike, str | os.PathLike]]) -> None:
    """Rename each existing ``source`` onto its ``target``, all or none: existing targets are
    kept as hard links until every rename and the fsync of the directories are done, and put
    back if one fails (an :class:`OutputError` naming the file)."""
    pairs = [(Path(s), Path(t)) for s, t in pairs]
    kept: list[tuple[Path, Path | None, bool]] = []   # renamed: (target, its old file kept as, existed)
    backups: list[Path | None] = []
    existed = [os.path.lexists(t) for _, t in pairs]
    where = None
    try:
        for (_, target), there in zip(pairs, existed):
            where = target
            bak = None
            if there:
                bak = _temp_for(target)
                try:
                    OPS.link(target, bak)
                except OSError as exc:
                    if len(pairs) > 1 or exc.errno not in _NO_LINKS:
                        raise
                    bak = None
            backups.append(bak)
        for (src, target), bak, there in zip(pairs, backups, existed):
            where = target
            OPS.replace(src, target)
            kept.append((target, bak, there))
        for d in dict.fromkeys(t.parent for _, t in pairs):
            where = d
            OPS.fsync_dir(str(d))
    except BaseException as exc:
        for target, bak, there in reversed(kept):
            with contextlib.suppress(OSError):
                if bak is not None:
                    os.replace(bak, target)
                elif not there:
                    os.unlink(target)
        for bak in backups:
            if bak is not None:
                _unlink(bak)
        if isinstance(exc, OSError):
            raise _failed(where, exc) from None
        raise
    for bak in backups:
        if bak is not None:
            _unlink(bak)


def remove_temps(directory: str | os.PathLike) -> list[Path]:
    """Remove the temporary files left in ``directory`` by writes that were killed (call it
    only while no other process writes there: a sweep holds its lock); returns them."""
    gone = [p for p in Path(directory).iterdir() if is_temp(p.name)]
    for p in gone:
        _unlink(p)
    return gone


# ----------------------------------------------------------------------------- output paths
def _probe(directory: Path, option: str, shown: str) -> None:
    tmp = _temp_for(directory / "probe")
    try:
        os.close(OPS.create(str(tmp)))
    except OSError as exc:
        raise OutputError(f"{option} {shown!r}: cannot write in {str(directory)!r} ({exc.strerror})") from None
    _unlink(tmp)


def check_out_file(path: str | os.PathLike, option: str, suffixes: tuple[str, ...] | None = None) -> Path:
    """An output file before the work: its suffix is one of ``suffixes`` (any if None), its
    directory exists and is writable, it is not a directory nor a read-only file.  An
    :class:`OutputError` names ``option`` and the path as given."""
    p = Path(path)
    shown = str(path)
    if suffixes is not None and p.suffix.lower() not in suffixes:
        raise OutputError(f"{option} {shown!r}: must end in {' or '.join(suffixes)}")
    parent = p.parent
    if not parent.is_dir():
        raise OutputError(f"{option} {shown!r}: directory {str(parent)!r} does not exist")
    if p.is_dir():
        raise OutputError(f"{option} {shown!r}: is a directory")
    if p.exists() and not os.access(p, os.W_OK):
        raise OutputError(f"{option} {shown!r}: exists and is not writable")
    _probe(parent, option, shown)
    return p


def check_out_dir(path: str | os.PathLike, option: str = "--out") -> Path:
    """An output directory before the work: created if missing (with its parents), a
    directory, writable.  An :class:`OutputError` names ``option`` and the path as given."""
    p = Path(path)
    shown = str(path)
    if p.exists() and not p.is_dir():
        raise OutputError(f"{option} {shown!r}: exists and is not a directory")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{option} {shown!r}: cannot create directory ({exc.strerror})") from None
    _probe(p, option, shown)
    return p
