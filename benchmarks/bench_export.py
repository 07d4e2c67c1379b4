"""Speed and size of the exported on-board pipeline.

Per configuration (law posture / paper, estimator ekf / cf, precision double / float):

* host time per ``mip_step`` call in C (a timing loop compiled with gcc -O2 around the
  exported module, over 2000 recorded samples of the paper's x(0) run, repeated);
* host time per call through ctypes (``mipctl.export.load_c``) and of the Python/NumPy
  pipeline (``mipctl.export.Pipeline``, with the C library's elementary functions), the
  reference the simulator's NumPy path runs;
* Cortex-M4F sizes (``arm-none-eabi-gcc -Os``): code of the module, flash and static RAM of a
  minimal firmware with newlib-nano's libm, the frame of ``mip_step`` (when the cross compiler is
  installed), and the stack that firmware really takes on QEMU's Cortex-M4 (its high-water mark;
  when ``qemu-system-arm`` is installed too);
* the position fix (``"fix"``): the firmware's pipeline (EKF + posture, ``arm="hold"``, as
  ``mipctl export c`` writes it) alone and with ``mip_fix`` of each preset, its pose history as
  short as the preset's latency allows and the Python filter's 32 samples, float and double:
  sizes, RAM with the stack, whether within 32 KB / 4 KB; and the float build of pipeline + fix
  on the emulator against the Python (double) filter over 200 recorded samples with fixes.

Run: ``python benchmarks/bench_export.py`` -> ``benchmarks/results/bench_export.json``.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write  # noqa: E402

import mipctl  # noqa: E402
from mipctl._kernels import fix as KF  # noqa: E402
from mipctl.export import FixFilter, Pipeline, export_c, export_fix_c, load_c  # noqa: E402
from mipctl.export import cortexm  # noqa: E402
from mipctl.safety import Safety  # noqa: E402
from mipctl.sensors import FIX_PRESETS, PositionFix, Sensors  # noqa: E402

N_SAMPLES = 2000
REPEAT = 20


def readings() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p = mipctl.Params.paper()
    res = mipctl.simulate(mipctl.PAPER_X0, model="full", controller="paper", duration=N_SAMPLES * 0.005,
                          dt=1e-3, realism=mipctl.Realism.ideal().replace(sampling=0.005, saturation=1.4))
    idx, R, _, _ = Sensors().along(res.states, res.torques, 1e-3, p, seed=1)
    return res.states[0], R[0, 6:], R[1:N_SAMPLES + 1]


def c_loop(d: Path, R: np.ndarray, x0, c0) -> float:
    """ns per mip_step of a C timing loop (gcc -O2) over the samples, REPEAT times."""
    lit = repr
    rows = ",\n".join("{" + ", ".join(lit(float(v)) for v in r[:6]) + "}" for r in R)
    cnts = ",\n".join("{" + ", ".join(str(int(v)) + "L" for v in r[6:8]) + "}" for r in R)
    main = f"""#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include "mip_pipeline.h"
static const double R[][6] = {{{rows}}};
static const long C[][2] = {{{cnts}}};
int main(void) {{
    mip_state s; mip_output o; mip_readings r; struct timespec a, b; double acc = 0;
    const mip_real x0[7] = {{{", ".join(repr(float(v)) for v in x0)}}};
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (int rep = 0; rep < {REPEAT}; ++rep) {{
        mip_init(&s, x0, {int(c0[0])}L, {int(c0[1])}L);
        for (unsigned k = 0; k < sizeof R / sizeof R[0]; ++k) {{
            for (int i = 0; i < 3; ++i) {{ r.gyro[i] = (mip_real)R[k][i]; r.accel[i] = (mip_real)R[k][3 + i]; }}
            r.counts[0] = C[k][0]; r.counts[1] = C[k][1]; r.vbat = (mip_real)14.8;
            mip_step(&s, &r, &o);
            acc += o.duty[0];
        }}
    }}
    clock_gettime(CLOCK_MONOTONIC, &b);
    printf("%.3f %g\\n", ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / ({REPEAT}.0 * {len(R)}), acc);
    return 0;
}}
"""
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "bench.c").write_text(main)
        exe = Path(tmp) / "bench"
        subprocess.run(["gcc", "-std=c99", "-O2", f"-I{d}", str(Path(tmp) / "bench.c"), str(d / "mip_pipeline.c"),
                        "-lm", "-o", str(exe)], check=True)
        best = min(float(subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()[0])
                   for _ in range(3))
    return best


def per_call(fn, n: int) -> float:
    t = time.perf_counter()
    fn(n)
    return (time.perf_counter() - t) / n * 1e9


def fix_sizes() -> dict:
    """Sizes of the firmware's pipeline alone and with each preset's fix (two ring lengths)."""
    out = {}
    emulate = cortexm.have_qemu()
    for prec in ("float", "double"):
        pipe = Pipeline("posture", "ekf", safety=Safety(arm="hold"))
        with tempfile.TemporaryDirectory() as tmp:
            d = export_c(pipe, tmp, precision=prec)
            rows = {"pipeline": {**cortexm.object_sizes(d), **cortexm.firmware_sizes(d, stack=emulate)}}
            for name in FIX_PRESETS:
                flt = FixFilter(pipe, PositionFix.preset(name))
                for ring in sorted({flt.fix.history(pipe.period), KF.NR}):
                    export_fix_c(flt, d, precision=prec, ring=ring)
                    row = {"ring": ring, "latency": flt.fix.latency, **cortexm.object_sizes(d, part="fix"),
                           **cortexm.firmware_sizes(d, fix=True, stack=emulate)}
                    rows[f"{name}_ring{ring}"] = row
            for row in rows.values():
                if emulate:
                    row["within_32k_4k"] = row["flash"] <= 32 * 1024 and row["ram_with_stack"] <= 4 * 1024
        out[f"ekf_posture_{prec}"] = rows
        print(prec, rows, file=sys.stderr)
    return out


def fix_emulated() -> dict:
    """The float pipeline + fix (ring 5) on QEMU against the Python filter (= the double C, bit
    for bit: tests/test_fix.py) over the recorded run of the tests, with its fixes."""
    if not cortexm.have_qemu():
        return {"skipped": "qemu-system-arm not installed"}
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from test_fix import emulated_fix
    with tempfile.TemporaryDirectory() as tmp:
        target, ref, stack, fix = emulated_fix(tmp)
    err = np.abs(target[:, 13:16] - ref[:, :3]).max(axis=0)
    return {"samples": len(ref), "fix": fix.to_dict(), "ring": 5, "pose_max_abs_diff_x_y_theta": err.tolist(),
            "accepted_equal_every_sample": bool(np.array_equal(target[:, 16], ref[:, 3])),
            "accepted": int(ref[-1, 3]), "x_range_m": float(np.ptp(ref[:, 0])), "stack_O2": stack}


def main() -> None:
    x0, c0, R = readings()
    rows = []
    for law, est in (("posture", "ekf"), ("posture", "cf"), ("paper", "ekf"), ("paper", "cf")):
        for prec in ("double", "float"):
            pipe = Pipeline(law, est)
            with tempfile.TemporaryDirectory() as tmp:
                d = export_c(pipe, tmp, precision=prec)
                row = {"estimator": est, "precision": prec, "law": law, "c_ns_per_step": c_loop(d, R, x0, c0),
                       "c_source_lines": len((d / "mip_pipeline.c").read_text().splitlines())}
                c = load_c(d)
                c.reset(x0, c0)

                def run_c(n):
                    for k in range(n):
                        c.step(R[k % len(R)])
                row["ctypes_ns_per_step"] = min(per_call(run_c, len(R)) for _ in range(3))
                if prec == "double":
                    pipe.reset(x0, c0)

                    def run_py(n):
                        for k in range(n):
                            pipe.step(R[k % len(R)])
                    row["python_ns_per_step"] = per_call(run_py, 200 if est == "ekf" else 1000)
                if cortexm.have_cross_compiler():
                    row["cortex_m4_object_Os"] = cortexm.object_sizes(d, "-Os")
                    row["cortex_m4_firmware_Os"] = cortexm.firmware_sizes(d, "-Os", stack=cortexm.have_qemu())
                    row["cortex_m4_firmware_O2"] = cortexm.firmware_sizes(d, "-O2")
            rows.append(row)
            print(row, file=sys.stderr)
    fix = {}
    if cortexm.have_cross_compiler():
        fix = {"sizes": fix_sizes(), "emulated": fix_emulated()}
        print("fix", fix["emulated"], file=sys.stderr)
    write("bench_export", {"samples": len(R), "repeat": REPEAT, "x0": list(mipctl.PAPER_X0),
                           "host_compiler": "gcc -std=c99 -O2", "m4_flags": list(cortexm.M4_FLAGS),
                           "results": rows, "fix": fix})


if __name__ == "__main__":
    main()
