"""Cross-compiling an exported pipeline for a Cortex-M4F, its sizes, and running it under QEMU.

* :func:`object_sizes` — the pipeline alone (or the position fix's ``mip_fix.c``), compiled
  with ``arm-none-eabi-gcc`` for a Cortex-M4F (:data:`M4_FLAGS`) and the export's warning
  flags: code, data and bss bytes of the object file, and the stack frame of each entry point
  (``-fstack-usage``: its own frame, not its callees');
* :func:`firmware_sizes` — a minimal firmware around it (vector table, start-up, a loop
  calling ``mip_step``, and ``mip_fix`` with ``fix=True``) linked with newlib-nano's libm: what
  the flash and the static RAM really hold;
* :func:`run_qemu` — a test firmware with a reading sequence built in (and fix readings), run
  on QEMU's ``mps2-an386`` board (Cortex-M4) with semihosting: ``mip_init`` then one
  ``mip_step`` (and ``mip_fix``) per sample, printing every output's bit pattern in
  hexadecimal, parsed back here; with ``stack=True`` also the stack's high-water mark of the
  whole run (painted before ``main``, scanned after): the stack it really takes, callees and
  libm included.

Start-up (written here, not from a vendor): the vector table holds the initial stack pointer
and the reset handler, which enables the FPU (CPACR, CP10/CP11 full access) before any
floating-point instruction, copies ``.data``, zeroes ``.bss``, calls ``main`` and ends the
QEMU run with the semihosting call ``SYS_EXIT``.  Memory map of the AN386 image: code at
0x00000000 (ZBT SSRAM1, 4 MB), data at 0x20000000 (4 MB).
"""

from __future__ import annotations

import math
import re
import shutil
import struct
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from .._kernels import fix as KF
from .cexport import WARNING_FLAGS, ExportError, read_manifest, write_sources
from .cfix import read_fix_manifest

__all__ = ["M4_FLAGS", "CROSS_CC", "QEMU", "ENTRIES", "have_cross_compiler", "have_qemu", "object_sizes",
           "firmware_sizes", "run_qemu"]

M4_FLAGS = ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16")
CROSS_CC = "arm-none-eabi-gcc"
QEMU = "qemu-system-arm"

_LINKER_SCRIPT = """
MEMORY { FLASH (rx) : ORIGIN = 0x00000000, LENGTH = 4M
         RAM (rwx)  : ORIGIN = 0x20000000, LENGTH = 4M }
ENTRY(Reset_Handler)
SECTIONS {
  .text : { KEEP(*(.isr_vector)) *(.text*) *(.rodata*) . = ALIGN(4); } > FLASH
  .ARM.exidx : { *(.ARM.exidx*) } > FLASH
  _sidata = LOADADDR(.data);
  .data : { _sdata = .; *(.data*) . = ALIGN(4); _edata = .; } > RAM AT > FLASH
  .bss (NOLOAD) : { _sbss = .; *(.bss*) *(COMMON) . = ALIGN(4); _ebss = .; } > RAM
  _estack = ORIGIN(RAM) + LENGTH(RAM);
  end = _ebss;
}
"""

_STARTUP_S = """
    .syntax unified
    .cpu cortex-m4
    .thumb
    .section .isr_vector, "a"
    .word _estack
    .word Reset_Handler
    .rept 14
    .word Fault_Handler
    .endr
    .text
    .thumb_func
    .global Reset_Handler
Reset_Handler:
    ldr r0, =0xE000ED88      @ CPACR: full access to CP10 and CP11 (the FPU)
    ldr r1, [r0]
    orr r1, r1, #(0xF << 20)
    str r1, [r0]
    dsb
    isb
    bl c_start
    b .
    .thumb_func
    .global Fault_Handler
Fault_Handler:
    movs r0, #0x18           @ SYS_EXIT with a failure code
    ldr r1, =0x20024         @ ADP_Stopped_InternalError
    bkpt 0xAB
    b .
"""

_RUNTIME_C = """
extern unsigned long _sidata, _sdata, _edata, _sbss, _ebss, _estack;
int main(void);
void c_start(void);
static void semihost(int op, const void *arg) {
    register int r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile ("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
}
void put_str(const char *s) { semihost(0x04, s); }
RUN_MAIN
void c_start(void) {
    unsigned long *src = &_sidata, *dst = &_sdata;
    while (dst < &_edata) *dst++ = *src++;
    for (dst = &_sbss; dst < &_ebss; ) *dst++ = 0;
    run_main();
    semihost(0x18, (const void *)0x20026);  /* SYS_EXIT, ADP_Stopped_ApplicationExit */
    for (;;) { }
}
"""

#: ``main`` as it is, or measuring the stack's high-water mark: the PAINTED bytes below the top
#: of RAM painted up to 256 bytes under this frame, ``main`` run, the deepest word written found
#: and printed (``stack <bytes>``: everything the run pushed, start-up included)
_RUN_MAIN = "static void run_main(void) { main(); }"
_RUN_MAIN_STACK = """#define PAINTED 16384
#define PAINT 0x5AA5C33Cu
static void run_main(void) {
    volatile unsigned long *lo = (volatile unsigned long *)((char *)&_estack - PAINTED), *p;
    for (p = lo; (char *)p < (char *)__builtin_frame_address(0) - 256; ++p) *p = PAINT;
    main();
    for (p = lo; *p == PAINT; ++p) { }
    unsigned long used = (unsigned long)((char *)&_estack - (char *)p);
    char line[24] = "stack ", *q = line + 6, d[12];
    int n = 0;
    do { d[n++] = (char)('0' + used % 10u); used /= 10u; } while (used);
    while (n) *q++ = d[--n];
    *q++ = '\\n';
    *q = 0;
    put_str(line);
}"""


def have_cross_compiler() -> bool:
    return shutil.which(CROSS_CC) is not None


def have_qemu() -> bool:
    return shutil.which(QEMU) is not None


def _run(cmd: list[str], cwd: Path | None = None, timeout: float = 300.0) -> str:
    res = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, timeout=timeout)
    if res.returncode != 0:
        first = (res.stderr.strip().splitlines() or res.stdout.strip().splitlines() or ["(no message)"])[0]
        raise ExportError(f"{Path(cmd[0]).name} failed: {first}")
    return res.stdout


def _need_cross() -> None:
    if not have_cross_compiler():
        raise ExportError(f"{CROSS_CC}: not on PATH "
                          "(Debian: apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi)")


def _need_qemu() -> None:
    if not have_qemu():
        raise ExportError(f"{QEMU}: not on PATH (Debian: apt-get install qemu-system-arm)")


def _emulate(elf: Path, timeout: float = 300.0) -> str:
    """What the firmware ``elf`` writes through semihosting, run on QEMU's ``mps2-an386``."""
    log = elf.parent / "semihosting.txt"
    _run([QEMU, "-M", "mps2-an386", "-cpu", "cortex-m4", "-nographic", "-monitor", "none", "-serial", "none",
          "-chardev", f"file,id=sh,path={log}", "-semihosting-config", "enable=on,target=native,chardev=sh",
          "-kernel", str(elf)], timeout=timeout)
    return log.read_text()


def _stack_lines(out: str) -> list[int]:
    return [int(line.split()[1]) for line in out.splitlines() if line.startswith("stack ")]


def _size(path: Path) -> dict[str, int]:
    out = _run(["arm-none-eabi-size", "-A", str(path)])
    sizes: dict[str, int] = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[1].isdigit():
            sizes[parts[0]] = int(parts[1])
    return sizes


#: the entry points of each exported part (their stack frames are reported)
ENTRIES = {"pipeline": ("step", "init"), "fix": ("fix", "fix_init")}


def object_sizes(directory: str | Path, opt: str = "-Os", part: str = "pipeline") -> dict[str, int]:
    """Bytes of code (.text + .rodata), initialised data, bss of the object file of the export's
    ``part`` (``"pipeline"``, or ``"fix"``: ``<prefix>fix.c``) for a Cortex-M4F, and the stack
    frames of its entry points (:data:`ENTRIES`: ``stack_step``, ``stack_init``; ``stack_fix``,
    ``stack_fix_init``) — their own frames, without the callees GCC did not inline (the stack a
    run really takes: :func:`run_qemu` with ``stack=True``)."""
    _need_cross()
    d = Path(directory)
    man = read_manifest(d)
    if part not in ENTRIES:
        raise ExportError(f"part {part!r}: must be one of {', '.join(ENTRIES)}")
    with tempfile.TemporaryDirectory() as tmp:
        obj = Path(tmp) / f"{part}.o"
        _run([CROSS_CC, *WARNING_FLAGS, *M4_FLAGS, opt, "-fstack-usage", "-ffunction-sections", "-c",
              str(d / f"{man['prefix']}{part}.c"), "-o", str(obj)])
        s = _size(obj)
        su = (Path(tmp) / f"{part}.su").read_text()
    stack = {}
    for line in su.splitlines():
        m = re.match(r".*:(\w+)\s+(\d+)\s+(\w+)", line)
        if m:
            stack[m.group(1)] = int(m.group(2))
    code = sum(v for k, v in s.items() if k.startswith((".text", ".rodata")))
    data = sum(v for k, v in s.items() if k.startswith(".data"))
    bss = sum(v for k, v in s.items() if k.startswith(".bss"))
    pre = man["prefix"]
    return {"code": code, "data": data, "bss": bss, **{f"stack_{e}": stack.get(f"{pre}{e}", -1) for e in ENTRIES[part]}}


def _has_fix(d: Path, man: dict) -> bool:
    return (d / f"{man['prefix']}fix.c").exists()


def _firmware(d: Path, build: Path, main_c: str, opt: str, fix: bool = False, stack: bool = False) -> Path:
    man = read_manifest(d)
    if fix and not _has_fix(d, man):
        raise ExportError(f"{str(d)!r}: no {man['prefix']}fix.c (mipctl export c --fix, export_fix_c)")
    parts = [str(d / man["source"])] + ([str(d / f"{man['prefix']}fix.c")] if fix else [])
    runtime = _RUNTIME_C.replace("RUN_MAIN", _RUN_MAIN_STACK if stack else _RUN_MAIN)
    write_sources(build, {"link.ld": _LINKER_SCRIPT, "startup.s": _STARTUP_S, "runtime.c": runtime,
                         "main.c": main_c})
    elf = build / "firmware.elf"
    _run([CROSS_CC, *M4_FLAGS, opt, "-std=c99", "-Wall", "-Wextra", "-Werror", "-ffunction-sections",
          "-fdata-sections", "-nostartfiles", "--specs=nano.specs", "--specs=nosys.specs", "-T", "link.ld",
          "-Wl,--gc-sections", f"-I{d}", "startup.s", "runtime.c", "main.c", *parts,
          "-lm", "-o", str(elf)], cwd=build)
    return elf


def firmware_sizes(directory: str | Path, opt: str = "-Os", fix: bool = False, stack: bool = False) -> dict[str, int]:
    """Flash (code + constants + initialised data) and static RAM (data + bss) of a minimal
    firmware: start-up, one state, a loop of ``<prefix>step`` on volatile readings, libm;
    ``fix``: with the export's position fix too (``<prefix>fix_init``, and ``<prefix>fix`` after
    each step on a volatile fix reading; ``fix_state`` its state's bytes).  ``stack``: run it
    on QEMU (the readings zero) for the stack's high-water mark [B], ``stack`` and
    ``ram_with_stack`` (static RAM + stack: the 4 KB target's measure)."""
    _need_cross()
    if stack:
        _need_qemu()
    d = Path(directory)
    man = read_manifest(d)
    pre = man["prefix"]
    inc, decl, init, call = "", "", "", ""
    if fix:
        inc = f'#include "{pre}fix.h"'
        decl = f"static {pre}fix_state fstate;\nstatic volatile {pre}fix_reading fin;"
        init = f"{pre}fix_init(&fstate, &state);"
        call = f"{pre}fix_reading fr = fin;\n        {pre}fix(&fstate, &state, &fr);"
    main_c = f"""#include "{man['header']}"
{inc}
static {pre}state state;
static volatile {pre}readings in;
static volatile {pre}real sink;
{decl}
int main(void) {{
    {pre}real x0[7] = {{0}};
    {pre}output out;
    {pre}init(&state, x0, 0, 0);
    {init}
    for (int k = 0; k < 10; ++k) {{
        {pre}readings r = in;
        {pre}step(&state, &r, &out);
        {call}
        sink = out.duty[0] + out.duty[1];
    }}
    return 0;
}}
"""
    with tempfile.TemporaryDirectory() as tmp:
        s = _size(_firmware(d, Path(tmp), main_c, opt, fix=fix))
        used = _stack_lines(_emulate(_firmware(d, Path(tmp), main_c, opt, fix=fix, stack=True))) if stack else []
    flash = s.get(".text", 0) + s.get(".ARM.exidx", 0) + s.get(".data", 0)
    ram = s.get(".data", 0) + s.get(".bss", 0)
    real = 4 * (1 if man["precision"] == "float" else 2)
    out = {"flash": flash, "ram_static": ram, "state": real * man["nz"]}
    if fix:
        out["fix_state"] = real * read_fix_manifest(d, pre)["nfz"]
    if stack:
        if len(used) != 1:
            raise ExportError("qemu: the firmware did not report its stack")
        out.update(stack=used[0], ram_with_stack=ram + used[0])
    return out


def _c_array(ctype: str, name: str, values, fmt) -> str:
    body = ",\n".join("{" + ", ".join(fmt(v) for v in row) + "}" for row in values)
    return f"static const {ctype} {name}[][{len(values[0])}] = {{\n{body}\n}};"


#: columns of :func:`run_qemu`'s result: the pipeline's outputs, then (with a fix) the fix's
QEMU_COLUMNS = 13
QEMU_FIX_COLUMNS = 4


def _qemu_main(man: dict, x0, counts0, R: np.ndarray, vbat: float, F: np.ndarray | None) -> str:
    """The test firmware's ``main``: the readings (and fix readings ``F``) built in, every output's
    bit pattern printed in hexadecimal, one line per sample."""
    pre, prec = man["prefix"], man["precision"]
    fin = (lambda v: repr(float(np.float32(v))) + "f") if prec == "float" else (lambda v: repr(float(v)))

    def lit(v):   # (non-finite readings: the safety machine's tests)
        return fin(v) if math.isfinite(v) else ("NAN" if math.isnan(v) else ("-INFINITY" if v < 0 else "INFINITY"))
    words = 1 if prec == "float" else 2
    n = QEMU_COLUMNS + (QEMU_FIX_COLUMNS if F is not None else 0)
    fix_decl = fix_init = fix_step = ""
    if F is not None:   # after each step: the fix's pose (x, y, theta) and the fixes it accepted
        fix_decl = f'#include "{pre}fix.h"\n{_c_array(f"{pre}real", "F", F, lit)}\nstatic {pre}fix_state fstate;'
        fix_init = f"{pre}fix_init(&fstate, &state);"
        fix_step = (f"{pre}fix_reading fr = {{F[k][0], F[k][1], F[k][2], F[k][3], F[k][4]}};\n"
                    f"        {pre}fix(&fstate, &state, &fr);\n"
                    f"        for (int i = 0; i < 3; ++i) v[13 + i] = fstate.f[i];\n"
                    f"        v[16] = fstate.f[{KF.FZ_ACC}];")
    return f"""#include <math.h>
#include "{man['header']}"
void put_str(const char *s);
{_c_array(f"{pre}real", "R", R[:, :6], lit)}
{_c_array("long", "C", R[:, 6:8], lambda v: str(int(v)) + "L")}
{_c_array("int", "OV", R[:, 8:9] if R.shape[1] > 8 else np.zeros((len(R), 1)), lambda v: str(int(v != 0)))}
static {pre}state state;
{fix_decl}
static char line[16 * 9 + 2];
static void hex(unsigned long w, char *p) {{
    for (int i = 7; i >= 0; --i) {{ p[i] = "0123456789abcdef"[w & 15u]; w >>= 4; }}
}}
int main(void) {{
    const {pre}real x0[7] = {{{", ".join(lit(v) for v in x0)}}};
    {pre}output out;
    {pre}init(&state, x0, {int(counts0[0])}L, {int(counts0[1])}L);
    {fix_init}
    for (unsigned k = 0; k < sizeof R / sizeof R[0]; ++k) {{
        {pre}readings r;
        for (int i = 0; i < 3; ++i) {{ r.gyro[i] = R[k][i]; r.accel[i] = R[k][3 + i]; }}
        r.counts[0] = C[k][0]; r.counts[1] = C[k][1];
        r.vbat = {lit(vbat)};
        r.overrun = OV[k][0];
        {pre}step(&state, &r, &out);
        {pre}real v[{n}];
        for (int i = 0; i < 2; ++i) {{ v[i] = out.duty[i]; v[2 + i] = out.torque[i]; }}
        for (int i = 0; i < 7; ++i) v[4 + i] = out.estimate[i];
        v[11] = ({pre}real)out.state;
        v[12] = ({pre}real)out.reason;
        {fix_step}
        for (int i = 0; i < {n}; ++i) {{
            union {{ {pre}real x; unsigned long w[{words}]; }} u;
            u.x = v[i];
            char *p = line;
            for (int j = {words} - 1; j >= 0; --j) {{ hex(u.w[j], p); p += 8; }}
            *p++ = i == {n - 1} ? '\\n' : ' ';
            *p = 0;
            put_str(line);
        }}
    }}
    return 0;
}}
"""


def run_qemu(directory: str | Path, x0, counts0, readings, vbat: float = 14.8, opt: str = "-O2",
             timeout: float = 300.0, fix=None, stack: bool = False):
    """Run the exported pipeline on an emulated Cortex-M4 (QEMU ``mps2-an386``): ``mip_init``
    with ``x0`` and ``counts0``, then one ``mip_step`` per row of ``readings`` (n, 8), or
    (n, 9) with the overrun flag last.  Returns (n, 13): duty (2), torque (2), estimate (7),
    the safety machine's state and reason, exactly as the target computed them.

    ``fix`` (n, 5): the latest fix delivered at each sample (x, y, θ [m, rad], capture time [s],
    the number delivered so far), run through the export's ``<prefix>fix`` after each step
    (``<prefix>fix_init`` after ``<prefix>init``); then (n, 17): and the fix's pose x, y, θ
    and the fixes it accepted.  ``stack``: return (result, bytes) with the stack's high-water
    mark of the whole run [B] (the stack painted below the top of RAM, scanned after ``main``)."""
    _need_cross()
    _need_qemu()
    d = Path(directory)
    man = read_manifest(d)
    R = np.asarray(readings, dtype=float)
    F = None if fix is None else np.asarray(fix, dtype=float)
    if F is not None and F.shape != (len(R), 5):
        raise ExportError(f"fix: must be ({len(R)}, 5), one fix reading per sample, got {F.shape}")
    n = QEMU_COLUMNS + (QEMU_FIX_COLUMNS if F is not None else 0)
    with tempfile.TemporaryDirectory() as tmp:
        elf = _firmware(d, Path(tmp), _qemu_main(man, x0, counts0, R, vbat, F), opt, fix=F is not None, stack=stack)
        out = _emulate(elf, timeout)
    rows = [line.split() for line in out.splitlines() if line.strip() and not line.startswith("stack ")]
    used = _stack_lines(out) + [0]
    code = "<f" if man["precision"] == "float" else "<d"
    vals = [[struct.unpack(code, bytes.fromhex(h)[::-1])[0] for h in row] for row in rows]
    res = np.array(vals, dtype=float)
    if res.shape != (len(R), n) or len(used) != 1 + stack:
        raise ExportError(f"qemu: expected {len(R)} lines of {n} values (and the stack's with stack=True), got "
                          f"{res.shape}")
    return (res, used[0]) if stack else res
