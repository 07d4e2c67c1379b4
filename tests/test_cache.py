"""mipctl's compile cache heals (mipctl.engine.cache): an entry that is truncated, garbage or
another law's is dropped and compiled again with one notice, and the numbers are right; with
no writable location at all the package still runs.  Each case runs in a fresh process on a
copy of warm entries in its own ``MIPCTL_CACHE_DIR`` (2-step runs of the cheapest law, the
held torque of the environment's Stepper: what is corrupted is what gets compiled again)."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mipctl.engine import cache as KC
from mipctl.engine import compiled as CP

#: a fresh process: the environment's Stepper (2 rows, 2 steps, compiled: the held law's fused
#: loop) against its NumPy path
_RUN = r"""
import json
import numpy as np
from mipctl.engine.stepper import Stepper
X = np.array([[0.0, 0.0, 0.0, 0.05, 0.0, 0.1, 0.0], [1.0, -0.5, 0.3, -0.02, 0.1, 0.0, 0.2]])
tau = np.array([[0.01, -0.02], [0.0, 0.03]])
c, cc = Stepper(2, 1e-3, 2).advance(X, tau)
n, nc = Stepper(2, 1e-3, 2, compiled=False).advance(X, tau)
from mipctl.engine import compiled as CP
loop = CP.law_loop("held")
compiled = [k for k in ("trig", "row", "rows") if sum(getattr(loop, k)._cache_misses.values())]
print("RESULT " + json.dumps({"c": c.tolist(), "n": n.tolist(), "cc": cc.tolist(), "nc": nc.tolist(),
                              "compiled": compiled}))
"""


def _dispatchers(law):
    loop = CP.prepare(law, "fast", ("rows",), quiet=True)
    return {"trig": loop.trig, "row": loop.row, "rows": loop.rows}


@pytest.fixture(scope="module")
def warm(tmp_path_factory):
    """A cache directory with the entries a fresh process loads for the held law's fused loop
    (and the paper law's driver), copied from this process's cache (compiled now if missing)."""
    root = tmp_path_factory.mktemp("warm")
    held, paper = _dispatchers("held"), _dispatchers("paper")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(KC.ENV, str(root))
        for disp in (*held.values(), paper["rows"]):
            dst, writable = KC.location(disp.py_func.__code__.co_filename)
            assert writable
            for f in disp._cache.files():
                shutil.copy2(f, dst / f.name)
    return {"root": root, "held": held, "paper": paper}


def _copy(warm, tmp_path) -> Path:
    root = tmp_path / "cache"
    shutil.copytree(warm["root"], root)
    return root


def _in(root: Path, disp, suffix: str) -> Path:
    """The file of ``disp``'s entries under ``root`` ending with ``suffix`` (".nbi", ".nbc")."""
    return next(p for p in root.rglob(f"*{disp.py_func.__qualname__}*") if p.name.endswith(suffix))


def _run(root: Path):
    env = {**os.environ, KC.ENV: str(root)}
    env.pop("NUMBA_CACHE_DIR", None)
    p = subprocess.run([sys.executable, "-c", _RUN], env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    out = json.loads(next(x for x in p.stdout.splitlines() if x.startswith("RESULT "))[7:])
    np.testing.assert_allclose(out["c"], out["n"], rtol=0, atol=1e-9)   # the right numbers
    assert out["cc"] == out["nc"] == [0, 0]
    return p.stderr, out["compiled"]


def _notices(err: str) -> list[str]:
    return [x for x in err.splitlines() if "compile cache" in x]


def test_a_warm_cache_directory_is_used_as_it_is(warm, tmp_path):
    err, compiled = _run(_copy(warm, tmp_path))
    assert not _notices(err) and compiled == [], err


def test_a_truncated_entry_is_dropped_and_compiled_again(warm, tmp_path):
    root = _copy(warm, tmp_path)
    f = _in(root, warm["held"]["rows"], ".nbc")
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])        # a crash mid-write, a full disk
    err, compiled = _run(root)
    (line,) = _notices(err)
    assert "run_rows__held" in line and "dropped, compiling it again" in line and "Traceback" not in err
    assert compiled == ["rows"]
    err, compiled = _run(root)
    assert not _notices(err) and compiled == [], "healed: the next process loads the new entry"


def test_a_garbage_index_is_dropped_and_compiled_again(warm, tmp_path):
    root = _copy(warm, tmp_path)
    _in(root, warm["held"]["trig"], ".nbi").write_bytes(os.urandom(300))
    err, compiled = _run(root)
    (line,) = _notices(err)
    assert "goal_trig_pass__fast" in line and compiled == ["trig"]


def test_another_laws_entry_is_never_run(warm, tmp_path):
    """The held law's driver swapped with the paper law's (same source line, same signature,
    same bytecode: only the entry's own name tells them apart)."""
    root = _copy(warm, tmp_path)
    a, b = _in(root, warm["held"]["rows"], ".nbc"), _in(root, warm["paper"]["rows"], ".nbc")
    ta, tb = a.read_bytes(), b.read_bytes()
    a.write_bytes(tb)
    b.write_bytes(ta)
    err, compiled = _run(root)
    (line,) = _notices(err)
    assert "run_rows__held" in line and "another function" in line and compiled == ["rows"]


_NOBODY = r"""
import os, sys
import numpy as np
import numba
import mipctl
from mipctl.engine import compiled as CP
from mipctl.engine.stepper import Stepper
numba.njit(lambda x: x + 1)(1)          # (numba's own lazy imports, while the interpreter is readable)
os.setgid(65534)
os.setuid(65534)
os.environ.pop("HOME", None)
X = np.array([[0.0, 0.0, 0.0, 0.05, 0.0, 0.1, 0.0], [1.0, -0.5, 0.3, -0.02, 0.1, 0.0, 0.2]])
tau = np.array([[0.01, -0.02], [0.0, 0.03]])
c, _ = Stepper(2, 1e-3, 2).advance(X, tau)                      # loads the read-only cache
n, _ = Stepper(2, 1e-3, 2, compiled=False).advance(X, tau)
assert np.allclose(c, n, rtol=0, atol=1e-9)
S = np.linspace(-1.0, 1.0, 14).reshape(2, 7)
G = np.zeros((2, 3))
obs = np.empty((2, 8), dtype=np.float32)
CP.shared_pass("observation_pass", "exact")(S, G, 4, obs)       # not in any cache: compiled in memory
from mipctl._kernels import task as KT
assert np.allclose(obs, np.stack(KT.observation(*S.T, *G.T, 4.0), axis=-1), atol=1e-6)
print("RAN")
"""


def test_no_writable_cache_location_still_runs(warm):
    """A user (``nobody``) without a home and with a read-only install (this ``__pycache__``):
    the entries there load, what is not there compiles in memory, with one notice."""
    if os.geteuid() != 0:
        pytest.skip("needs root, to run a process as the user nobody")
    src = Path(CP.__file__).parents[2]
    if not all(os.access(p, os.R_OK | os.X_OK) for p in (src, *src.parents)):
        pytest.skip(f"{src} is not readable by other users")
    for disp in warm["held"].values():   # the default location of this process must hold them
        assert disp._cache.files(), disp
    env = {k: v for k, v in os.environ.items() if k not in (KC.ENV, "NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    p = subprocess.run([sys.executable, "-c", _NOBODY], env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0 and "RAN" in p.stdout, p.stderr[-3000:]
    (line,) = _notices(p.stderr)
    assert "no writable compile cache" in line and KC.ENV in line


_IN_MEMORY = r"""
import numpy as np
from mipctl.engine import compiled as CP
from mipctl._kernels import task as KT
S = np.linspace(-1.0, 1.0, 14).reshape(2, 7)
G = np.zeros((2, 3))
obs = np.empty((2, 8), dtype=np.float32)
CP.shared_pass("observation_pass", "exact")(S, G, 4, obs)
assert np.allclose(obs, np.stack(KT.observation(*S.T, *G.T, 4.0), axis=-1), atol=1e-6)
print("RAN")
"""


def test_a_cache_dir_that_cannot_be_made_compiles_in_memory(tmp_path):
    """``MIPCTL_CACHE_DIR`` under a regular file (unwritable for every user, root included):
    mipctl compiles in memory, with one notice naming the directory."""
    (tmp_path / "a-file").write_text("")
    env = {**os.environ, KC.ENV: str(tmp_path / "a-file" / "cache")}
    p = subprocess.run([sys.executable, "-c", _IN_MEMORY], env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0 and "RAN" in p.stdout, p.stderr[-3000:]
    (line,) = _notices(p.stderr)
    assert f"{KC.ENV}={tmp_path / 'a-file' / 'cache'} cannot be created" in line
