"""Machine-code statistics of the compiled closed loop (what docs/performance.md quotes).

    python benchmarks/asm_stats.py             # posture's block kernel, paper's fused row
    python benchmarks/asm_stats.py --block-law lqr --row-law posture
    python benchmarks/asm_stats.py --auto-width     # the loops at LLVM's own vector width

Compiles the loops into a fresh cache (``MIPCTL_CACHE_DIR``: numba shows no assembly for
cached code) and
reads their assembly (``inspect_asm``):

* the block kernel (SIMD over rows): the innermost loop with the most packed-double
  operations, i.e. the fused law-and-model stage pass, one iteration for one vector of rows;
* the fused single-run kernel: its largest loop, the time step (the branches of the sampled
  and continuous-time loops together: a static count, not the instructions one step runs).

For each: instructions, divisions, square roots, and instructions that read or write the stack
(register spills and reloads). Takes about a minute (the compiles).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile

_CHILD = r"""
import sys
from mipctl.engine import compiled
law, which, auto = sys.argv[1], sys.argv[2], sys.argv[3] == "1"
if auto:   # LLVM's own choice of width (4 lanes on AVX2) instead of the forced 8 (bind_loop reads it)
    compiled.NOMINAL_VECTORISER = None
loop = compiled.prepare(law, kernels=(("rows",) if which == "row" else ("serial",)), quiet=True)
disp = loop.row if which == "row" else loop.block
sys.stdout.write(disp.inspect_asm(disp.signatures[0]))
"""


def loops(asm: str) -> list[tuple[int, int]]:
    """(first line, last line) of every loop: a jump back to a label above it."""
    lines = asm.splitlines()
    labels = {}
    for i, line in enumerate(lines):
        m = re.match(r"^(\.?[\w$.]+):", line)
        if m:
            labels[m.group(1)] = i
    out = []
    for i, line in enumerate(lines):
        m = re.match(r"^\s+j\w+\s+(\.?[\w$.]+)", line)
        if m and m.group(1) in labels and labels[m.group(1)] < i:
            out.append((labels[m.group(1)], i))
    return out


def stats(asm: str, first: int, last: int) -> dict:
    ins = [x.split(None, 1) for x in asm.splitlines()[first + 1:last + 1]
           if x.startswith("\t") and not x.strip().startswith(".")]
    ops = [x[0] for x in ins]
    return {"instructions": len(ins),
            "divisions": sum(op.startswith(("vdiv", "div")) for op in ops),
            "square_roots": sum(op.startswith(("vsqrt", "sqrt")) for op in ops),
            "stack_accesses": sum(1 for x in ins if len(x) > 1 and ("(%rsp)" in x[1] or "(%rbp)" in x[1])),
            "vector_ops": sum(op.endswith("pd") for op in ops)}


def kernel_asm(law: str, which: str, auto: bool = False) -> str:
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "MIPCTL_CACHE_DIR": cache}
        env.pop("NUMBA_CACHE_DIR", None)
        return subprocess.run([sys.executable, "-c", _CHILD, law, which, str(int(auto))], env=env, check=True,
                              capture_output=True, text=True).stdout


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--block-law", default="posture", help="law of the block kernel (default posture)")
    ap.add_argument("--row-law", default="paper", help="law of the fused row kernel (default paper)")
    ap.add_argument("--auto-width", action="store_true",
                    help="the nominal loops at LLVM's own vector width (4 lanes on AVX2), not the forced 8")
    a = ap.parse_args(argv)
    asm = kernel_asm(a.block_law, "block", a.auto_width)
    spans = loops(asm)
    inner = [(f, la) for f, la in spans if not any((f <= g and h <= la) and (g, h) != (f, la) for g, h in spans)]
    # the SIMD stage pass: the inner loop with the most packed-double operations (not its
    # scalar remainder loop, of about the same length)
    f, la = max(inner, key=lambda s: stats(asm, *s)["vector_ops"])
    out = {"block_kernel": {"law": a.block_law, "auto_width": a.auto_width,
                            "stage_pass_loop": stats(asm, f, la)}}
    asm = kernel_asm(a.row_law, "row", a.auto_width)
    f, la = max(loops(asm), key=lambda s: s[1] - s[0])
    out["fused_row"] = {"law": a.row_law, "largest_loop": stats(asm, f, la)}
    for k, v in out.items():
        print(k, v)
    return out


if __name__ == "__main__":
    main()
