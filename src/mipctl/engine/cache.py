"""mipctl's compile cache: numba's machine code of mipctl's functions, every entry checked
before it is used.

Where (the first that applies, per source directory):

1. ``MIPCTL_CACHE_DIR`` when set (mipctl's functions only; numba's own configuration and the
   host process's other numba functions are left alone);
2. numba's ``NUMBA_CACHE_DIR`` when the process set it;
3. ``__pycache__`` next to the sources, when writable;
4. the user's cache directory, ``$XDG_CACHE_HOME/mipctl`` or ``~/.cache/mipctl``.

A location that exists but cannot be written is used read-only (its entries load, new builds
stay in memory); with none at all mipctl compiles in memory.  Either way the process runs,
with one notice on stderr.

An entry is numba's index file (``.nbi``) and one data file per signature (``.nbc``).  mipctl
writes a data file as a format line (``mipctl-nbc-1``: a new format is a new line, never read
as the old), a digest (SHA-256) of its contents, and the contents: the
function's cache name (qualified name with build and :data:`~mipctl.engine.compiled.SOURCE_TAG`,
source line, Python version), numba's key of the signature, and numba's payload.  Before an
entry is used its digest, name and key are checked, so a truncated or garbage file (a crash
mid-write, a full disk) or one that belongs to another function (another law, another build:
a swapped or copied file) is never run: it is dropped with one notice on stderr, and the
function is compiled again and saved afresh.
"""

from __future__ import annotations

import hashlib
import inspect
import itertools
import os
import pickle
import sys
import tempfile
from pathlib import Path

from numba.core import config as _config
from numba.core.caching import (
    CompileResultCacheImpl, FunctionCache, IndexDataCacheFile, NullCache, _CacheLocator,
    _SourceFileBackedLocatorMixin)
from numba.core.serialize import dumps

__all__ = ["ENV", "function_cache", "location"]

#: the environment variable that selects mipctl's cache directory
ENV = "MIPCTL_CACHE_DIR"
_MAGIC = b"mipctl-nbc-1\n"
_writable_dirs: dict[str, bool] = {}
_told: set[str] = set()


def function_cache(py_func):
    """The numba cache of one mipctl function (a :class:`CheckedCache`, or an in-memory one
    when there is no location at all)."""
    directory, writable = location(inspect.getfile(py_func))
    if directory is None:
        return MemoryCache()
    return CheckedCache(py_func, directory, writable)


def location(py_file: str) -> tuple[Path | None, bool]:
    """(directory, writable) of the cache entries of the functions of ``py_file``; (None,
    False): none (compile in memory)."""
    sub = _CacheLocator.get_suitable_cache_subpath(py_file)
    explicit = os.environ.get(ENV)
    if explicit:
        places = [Path(explicit) / sub]
    elif _config.CACHE_DIR:
        places = [Path(_config.CACHE_DIR) / sub]
    else:
        places = [Path(py_file).parent / "__pycache__"]
        user = _user_cache_dir()
        if user is not None:
            places.append(user / sub)
    for p in places:
        if _is_writable(p):
            return p, True
    for p in places:
        if p.is_dir() and os.access(p, os.R_OK | os.X_OK):
            return p, False
    return None, False


def _user_cache_dir() -> Path | None:
    base = os.environ.get("XDG_CACHE_HOME")
    if not base:
        home = os.path.expanduser("~")
        if home == "~":
            return None
        base = os.path.join(home, ".cache")
    return Path(base) / "mipctl"


def _is_writable(path: Path) -> bool:
    key = str(path)
    if key not in _writable_dirs:
        try:
            path.mkdir(parents=True, exist_ok=True)
            tempfile.TemporaryFile(dir=path).close()
            _writable_dirs[key] = True
        except OSError:
            _writable_dirs[key] = False
    return _writable_dirs[key]


def notice(line: str, once: str | None = None) -> None:
    """One line on stderr (``once``: at most once per process for that key)."""
    if once is not None:
        if once in _told:
            return
        _told.add(once)
    try:
        print(f"mipctl: {line}", file=sys.stderr, flush=True)
    except (OSError, ValueError, AttributeError):   # pragma: no cover - no stderr
        pass


def _no_cache_notice(where: str) -> None:
    notice(f"no writable compile cache ({where}): compiled code stays in memory for this process; set {ENV} "
           "to a writable directory to keep it", once="unwritable")


class _Locator(_SourceFileBackedLocatorMixin, _CacheLocator):
    """numba's locator of a source file, at the directory :func:`location` chose."""

    def __init__(self, py_func, py_file: str, directory: Path) -> None:
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self._cache_path = str(directory)

    def get_cache_path(self):
        return self._cache_path


class _Impl(CompileResultCacheImpl):
    """numba's serialisation of compile results, with :class:`_Locator` (numba's own search
    of locators, which ends in an error when none is writable, is not used)."""

    def __init__(self, py_func, directory: Path) -> None:
        py_file = inspect.getfile(py_func)
        self._lineno = py_func.__code__.co_firstlineno
        self._locator = _Locator(py_func, py_file, directory)
        modname = os.path.splitext(os.path.basename(py_file))[0]
        self._filename_base = self.get_filename_base(f"{modname}.{py_func.__qualname__}",
                                                     getattr(sys, "abiflags", ""))


class CheckedFiles(IndexDataCacheFile):
    """numba's index and data files of one function, the data files checked (digest, name,
    key) before they are unpickled."""

    def save(self, key, data):
        try:
            overloads = self._load_index()
        except Exception:  # noqa: BLE001 - an unreadable index is replaced
            overloads = {}
        name = overloads.get(key)
        if name is None:
            taken = set(overloads.values())
            name = next(n for n in map(self._data_name, itertools.count(1)) if n not in taken)
        body = dumps((self._index_name, key, data))
        with self._open_for_write(self._data_path(name)) as f:
            f.write(_MAGIC + hashlib.sha256(body).digest() + body)
        if overloads.get(key) != name:   # the data first: an index never names a missing file
            overloads[key] = name
            self._save_index(overloads)

    def load(self, key):
        """The payload of ``key``; None if there is none; raises if the entry is bad."""
        overloads = self._load_index()
        name = overloads.get(key)
        if name is None:
            return None
        try:
            raw = Path(self._data_path(name)).read_bytes()
        except FileNotFoundError:
            return None
        n = len(_MAGIC)
        if raw[:n] != _MAGIC or hashlib.sha256(raw[n + 32:]).digest() != raw[n:n + 32]:
            raise ValueError(f"{name}: not a complete mipctl entry (truncated or overwritten)")
        index_name, stored_key, data = pickle.loads(raw[n + 32:])
        if index_name != self._index_name or stored_key != key:
            raise ValueError(f"{name}: the entry of another function or build ({index_name})")
        return data

    def files(self) -> list[Path]:
        """The index and data files of this function that exist."""
        d = Path(self._cache_path)
        return [p for p in (d / self._index_name, *d.glob(f"{self._index_name[:-4]}.*.nbc")) if p.exists()]

    def drop(self) -> None:
        """Remove the index and data files of this function."""
        for p in self.files():
            p.unlink(missing_ok=True)


class CheckedCache(FunctionCache):
    """numba's function cache at :func:`location`, with :class:`CheckedFiles`: a bad entry is
    dropped and compiled again; a read-only location is only read; a failed write costs a
    notice, not the run."""

    def __init__(self, py_func, directory: Path, writable: bool) -> None:
        self._name = repr(py_func)
        self._py_func = py_func
        self._impl = _Impl(py_func, directory)
        self._cache_path = str(directory)
        self._cache_file = CheckedFiles(cache_path=self._cache_path, filename_base=self._impl.filename_base,
                                        source_stamp=self._impl.locator.get_source_stamp())
        self._writable = writable
        self.enable()

    def files(self) -> list[Path]:
        """The files of this function's entries (index and data)."""
        return self._cache_file.files()

    def load_overload(self, sig, target_context):
        target_context.refresh()
        try:
            return self._load_overload(sig, target_context)
        except Exception as exc:  # noqa: BLE001 - whatever is wrong with an entry, compile instead
            what = f"{type(exc).__name__}: {exc}".splitlines()[0][:160]
            path = os.path.join(self._cache_path, self._cache_file._index_name[:-4])
            if self._writable:
                self._cache_file.drop()
                notice(f"compile cache entry {path}.* was unusable ({what}): dropped, compiling it again")
            else:
                notice(f"compile cache entry {path}.* is unusable ({what}) in a read-only cache: compiling it "
                       "in memory")
            return None

    def save_overload(self, sig, data):
        if not self._writable:
            _no_cache_notice(f"{self._cache_path} is read-only")
            return
        try:
            self._save_overload(sig, data)
        except OSError as exc:
            notice(f"cannot write the compile cache at {self._cache_path} ({exc}): compiled code stays in memory",
                   once=f"write:{self._cache_path}")


class MemoryCache(NullCache):
    """No location: nothing loads, nothing is saved (one notice when something compiles)."""

    def save_overload(self, sig, data):
        explicit = os.environ.get(ENV)
        _no_cache_notice(f"{ENV}={explicit} cannot be created" if explicit else
                         f"{ENV} unset, neither __pycache__ next to the sources nor a user cache directory usable")

    @property
    def cache_path(self):
        return "<in memory>"
