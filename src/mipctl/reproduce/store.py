"""The ``runs/`` directory: one trajectory file and one record per run, reused on a rerun.

``runs/<key>.npz`` holds the trajectory (``--keep-runs full``: every recorded sample in float64,
``Result.to_npz``; ``compact``: float32 values at the samples the figures draw, float64 times,
the paper's inputs u stored rather than recomputed from float32 states); ``runs/<key>.json``
holds the run's metrics (computed from the full-resolution result before anything is written),
its status, wall time and its *set-up hash*: SHA-256 of the run's specification, the mipctl
version, the sources of the modules that compute a run and its metrics, and the NumPy, numba and
Python versions.  A rerun reuses a run whose record has the same set-up hash and whose file is
of the kind asked for.
"""

from __future__ import annotations

import hashlib
import json
import platform
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from .. import metrics as M
from ..fileio import write_file, write_npz
from .plan import RULES, RunSpec, package_version

__all__ = ["KEEP", "engine_fingerprint", "setup_hash", "write_run", "load_run", "reusable", "write_json"]

KEEP = ("none", "compact", "full")
#: modules that present results and cannot change a run or its metrics (left out of the hash)
_PRESENTATION = ("reproduce", "commands", "cli.py", "plots.py", "animate", "roa.py", "sweep", "fileio.py",
                 "compare.py", "envs", "progress.py")


@lru_cache(maxsize=1)
def engine_fingerprint() -> str:
    """SHA-256 of the package sources that determine a run and its metrics (every module but
    the presentation layers) and of the versions of the libraries that compute them."""
    import numba

    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        rel = p.relative_to(root).as_posix()
        if rel.split("/")[0] in _PRESENTATION:
            continue
        h.update(rel.encode() + b"\0" + p.read_bytes() + b"\0")
    h.update(f"numpy {np.__version__} numba {numba.__version__} python {platform.python_version()}".encode())
    return h.hexdigest()


def setup_hash(spec: RunSpec) -> str:
    """The hash a finished run is reused by (see the module docstring)."""
    d = spec.to_dict()
    for k in ("key", "group", "label"):
        d.pop(k)
    blob = {"spec": d, "version": package_version(), "engine": engine_fingerprint(),
            "summarize": {"fraction": RULES["fraction"], "near": RULES["near"], "close": RULES["close"],
                          "defaults": M.DEFAULTS}}
    return hashlib.sha256(json.dumps(blob, sort_keys=True, default=str).encode()).hexdigest()


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Write JSON atomically (:func:`mipctl.fileio.write_file`)."""
    write_file(path, json.dumps(data, indent=1, allow_nan=False))


def write_run(res, spec: RunSpec, runs_dir: Path, keep: str, record: dict[str, Any]) -> dict[str, Any]:
    """Write the trajectory file for ``keep`` ("none" writes a compact one, removed once the
    figures are drawn), then the record; return the record."""
    from .thin import compact_indices

    path = runs_dir / f"{spec.key}.npz"
    meta = json.dumps({**res.meta, "status": res.status, "t_end": res.t_end})
    if keep == "full":
        res.to_npz(path)
    else:
        i = compact_indices(res, spec.group)
        write_npz(path, t=res.t[i], states=res.states[i].astype(np.float32),
                  torques=res.torques[i].astype(np.float32), u=res.u[i].astype(np.float32),
                  status=res.status, t_end=res.t_end, meta=meta, compact=np.int64(len(res.t)))
    record = {**record, "setup_hash": setup_hash(spec), "keep": keep, "file": f"runs/{path.name}"}
    write_json(runs_dir / f"{spec.key}.json", record)
    return record


def load_run(path: Path):
    """A run file as a :class:`mipctl.Result` (full or compact)."""
    from ..simulate import Result
    from ..transforms import to_z

    with np.load(path, allow_pickle=False) as d:
        if "compact" not in d:
            return Result.load(path)
        states = d["states"].astype(float)
        return Result(d["t"], states, d["torques"].astype(float), d["u"].astype(float), to_z(states),
                      str(d["status"]), float(d["t_end"]), json.loads(str(d["meta"])))


def reusable(spec: RunSpec, runs_dir: Path, keep: str) -> dict[str, Any] | None:
    """The record of a finished run that a rerun can use as it is, else None."""
    p = runs_dir / f"{spec.key}.json"
    try:
        rec = json.loads(p.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(rec, dict) or rec.get("setup_hash") != setup_hash(spec) or "metrics" not in rec:
        return None
    if rec.get("keep") != keep and not (keep == "none" and rec.get("keep") in KEEP):
        return None
    if not (runs_dir / f"{spec.key}.npz").is_file():
        return None
    return rec
