"""mipctl leaves its host process alone: other numba code compiles to the same machine code
with and without mipctl (imported, and after a compiled run that compiled mipctl's loop), and
a compiled run leaves the process's file descriptors and signal handlers as they were."""

import json
import os
import subprocess
import sys

#: numba functions of the host, compiled from this source (a fresh copy each time): a loop
#: calling a function that LLVM inlines only at a raised threshold, a loop that vectorises,
#: and a use of numba's own overloads (np.zeros, min) that mipctl's loops use too
_HOST_SRC = """
import numpy as np
from numba import njit

def callee(x):
    s = x
""" + "".join(f"    s = s * {1.0 + i / 100} + {i}.0\n    if s > {i}.0:\n        s = s - 1.0\n" for i in range(60)) + """
    return s

callee = njit(callee)

@njit
def calls(a):
    t = 0.0
    for i in range(a.size):
        t += callee(a[i])
    return t

@njit
def axpy(a, b, c):
    for i in range(a.size):
        c[i] = 2.5 * a[i] + b[i]

@njit
def alloc(n):
    z = np.zeros(n)
    for i in range(n):
        z[i] = min(i, n - 3) * 0.5
    return z
"""

_CHILD = r"""
import json, os, re, signal, sys, threading
import numpy as np

def host_asm():
    ns = {}
    exec(compile(HOST_SRC, "host_module", "exec"), ns)
    a = np.linspace(0.0, 1.0, 37)
    ns["calls"](a); ns["axpy"](a, a, a.copy()); ns["alloc"](40)
    out = {}
    for k in ("calls", "axpy", "alloc"):
        f = ns[k]
        asm = f.inspect_asm(f.signatures[0])
        # the instructions and labels (mangled names carry a per-copy counter: one name for all)
        code = [x for x in asm.splitlines() if x.startswith("\t") and not x.startswith("\t.") or x.endswith(":")]
        out[k] = re.sub(r"_ZN[\w$.]+", "SYM", "\n".join(code))
    return out

def fds():
    return {fd: os.readlink(f"/proc/self/fd/{fd}") for fd in os.listdir("/proc/self/fd")
            if os.path.exists(f"/proc/self/fd/{fd}")}

def handlers():
    return {int(s): repr(signal.getsignal(s)) for s in signal.valid_signals() if signal.getsignal(s) is not None}

out = {}
if sys.argv[1] == "pristine":
    out["asm"] = host_asm()
else:
    import mipctl
    out["asm_imported"] = host_asm()
    fd0, sig0 = fds(), handlers()
    seen, done = set(), threading.Event()

    def watch():   # where file descriptor 2 points while mipctl compiles
        while not done.is_set():
            seen.add(os.readlink("/proc/self/fd/2"))
            done.wait(0.002)

    w = threading.Thread(target=watch)
    w.start()
    try:
        r = mipctl.simulate(np.array([0.0, 0.0, 0.0, 0.05, 0.0, 0.1, 0.0]), controller=mipctl.HeldTorque((0.01, -0.01)),
                            duration=0.002)
    finally:
        done.set()
        w.join()
    out["status"] = r.status
    out["fd2_during"] = sorted(seen)
    out["fds"] = [fd0, fds()]
    out["signals"] = [sig0, handlers()]
    out["asm_after_run"] = host_asm()
print("RESULT " + json.dumps(out))
"""


def _child(mode, env):
    code = f"HOST_SRC = {_HOST_SRC!r}\n" + _CHILD
    p = subprocess.run([sys.executable, "-c", code, mode], env=env, capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    line = [x for x in p.stdout.splitlines() if x.startswith("RESULT ")][-1]
    return json.loads(line[7:]), p.stderr


def test_other_numba_code_and_the_process_are_left_as_they_were(tmp_path):
    """In a fresh process: the host's functions compiled after ``import mipctl`` and again after a
    compiled run that compiled mipctl's loop cold (an empty ``MIPCTL_CACHE_DIR``) are the machine
    code of a process that never imported mipctl (LLVM's inlining threshold and vectoriser options
    are mipctl's only while its own functions are optimised); the run leaves the file
    descriptors and signal handlers as they were, and file descriptor 2 is never redirected."""
    env = {**os.environ, "MIPCTL_CACHE_DIR": str(tmp_path / "cache")}
    env.pop("NUMBA_CACHE_DIR", None)
    pristine, _ = _child("pristine", env)
    used, err = _child("mipctl", env)
    assert used["status"] == "ok"
    assert "compiling the held controller's closed loop" in err   # the run compiled mipctl's loop
    assert "remark" not in err, err
    for k, asm in pristine["asm"].items():
        assert used["asm_imported"][k] == asm, f"{k}: compiled differently once mipctl is imported"
        assert used["asm_after_run"][k] == asm, f"{k}: compiled differently after mipctl compiled its loop"
    before, after = used["fds"]
    assert before == after
    assert used["fd2_during"] == [before["2"]], "file descriptor 2 was redirected while mipctl compiled"
    assert used["signals"][0] == used["signals"][1]
