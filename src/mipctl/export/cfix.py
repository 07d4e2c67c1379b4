"""The absolute position fix on board: the pose filter after each sample of the EKF pipeline, in
Python (:class:`FixFilter`) and exported as C99 (:func:`export_fix_c`, ``<prefix>fix.c``), both
from the kernels :func:`mipctl._kernels.fix.fix_init` / :func:`~mipctl._kernels.fix.fix_update`.

The C API, next to the pipeline's (``<prefix>pipeline.h``)::

    typedef struct { mip_real f[MIP_NFZ]; } mip_fix_state;
    typedef struct { mip_real x, y, th, t_capture, count; } mip_fix_reading;  /* the latest fix delivered */
    void mip_fix_init(mip_fix_state *f, const mip_state *s);             /* after mip_init */
    void mip_fix(mip_fix_state *f, mip_state *s, const mip_fix_reading *r); /* after each mip_step */

``count`` is the number of fixes delivered so far (a new fix when it grows), ``t_capture`` its
capture time [s] since ``mip_init`` (the pipeline's clock: sample k at k T); ``mip_fix`` sets the
pipeline's pose (odometry x, y, heading offset, gyro-aided heading) to the filter's.
"""

from __future__ import annotations

import ctypes
import json
from pathlib import Path

import numpy as np

from .._kernels import estimators as KE
from .._kernels import fix as KF
from ..engine import libm
from ..sensors import PositionFix
from .cexport import CPipeline, ExportError, c_array, compile_shared, read_manifest, write_sources
from .ctrans import Translator
from .pipeline import Pipeline

__all__ = ["FixFilter", "CFix", "export_fix_c", "load_fix_c", "fix_ring", "read_fix_manifest"]

#: the pipeline state's entries the filter sets: odometry x, y, the heading offset, the gyro-aided heading
POSE_ENTRIES = (KE.Z_PX, KE.Z_PY, KE.Z_TH0, KE.Z_TH)


class FixFilter:
    """The pose filter of the position fix ``fix`` after each sample of the EKF ``pipeline``
    (the closed loop's, :mod:`mipctl._kernels.fix`): :meth:`reset` after the pipeline's reset,
    :meth:`update` with the latest fix (x, y, θ [m, rad], its capture time [s], the number of
    fixes delivered so far) after each of its steps."""

    def __init__(self, pipeline: Pipeline, fix: PositionFix) -> None:
        if not isinstance(pipeline, Pipeline) or pipeline.estimator.name != "ekf":
            raise ExportError(f"pipeline {pipeline!r:.60}: the position fix needs an EKF Pipeline")
        if not isinstance(fix, PositionFix):
            raise ExportError(f"fix {fix!r:.60}: must be a mipctl.sensors.PositionFix")
        self.pipeline, self.fix = pipeline, fix
        self.vectors = {"P": pipeline.vectors["P"], "E": pipeline.vectors["E"],
                        "FV": fix.vector(pipeline.period, pipeline.params.b)}
        self._k = libm.kernels().fix
        self.F: np.ndarray | None = None

    def reset(self) -> None:
        V = self.vectors
        x, y, th = self._k.pipeline_pose(self.pipeline.Z, V["P"], V["E"])
        self.F = np.asarray(self._k.fix_init(x, y, th, V["FV"]), dtype=float)

    def update(self, reading) -> None:
        if self.F is None:
            self.reset()
        r = [float(v) for v in reading]
        if len(r) != 5:
            raise ExportError(f"fix reading: must be 5 numbers (x, y, θ, t_capture, count), got {len(r)}")
        V = self.vectors
        out = self._k.fix_update(self.pipeline.Z, self.F, *r, V["P"], V["E"], V["FV"])
        for i, v in zip(POSE_ENTRIES, out[:4]):
            self.pipeline.Z[i] = v
        self.F = np.asarray(out[4], dtype=float)


def fix_ring(flt: FixFilter, ring: int | None = None, name: str = "ring") -> int:
    """The length [samples] of the C's pose history for ``flt``: ``ring``, checked against what
    the fix's latency needs (:meth:`~mipctl.sensors.PositionFix.history`), or the Python
    filter's own (:data:`mipctl._kernels.fix.NR`, also the longest) when None; ``name`` names it
    in the error."""
    if ring is None:
        return KF.NR
    need = flt.fix.history(flt.pipeline.period)
    if isinstance(ring, bool) or not isinstance(ring, (int, np.integer)) or not need <= ring <= KF.NR:
        raise ExportError(f"{name} = {ring!r}: must be a whole number of samples within [{need}, {KF.NR}] (at least "
                          f"the pose history a fix {flt.fix.latency:g} s old needs at the pipeline's period "
                          f"{flt.pipeline.period:g} s, at most the Python filter's)")
    return int(ring)


def export_fix_c(flt: FixFilter, out_dir: str | Path, precision: str = "float", prefix: str = "mip_",
                 ring: int | None = None) -> Path:
    """Write ``<prefix>fix.h`` and ``<prefix>fix.c`` of the filter ``flt`` into ``out_dir``, the
    directory of its pipeline's export (:func:`~mipctl.export.export_c`, same precision and
    prefix); returns the directory.

    ``ring``: the pose history's length [samples] in the C (:func:`fix_ring`; default: the
    Python filter's 32, the same state as :attr:`FixFilter.F`).  A shorter ring that still holds
    the fix's latency gives the same poses bit for bit (the interpolation reads the same two
    samples) in ``45 + 3 ring`` numbers of state instead of 141."""
    d = Path(out_dir)
    man = read_manifest(d)
    if man["prefix"] != prefix or man["precision"] != precision or man["estimator"] != "ekf":
        raise ExportError(f"{str(d)!r}: holds a {man['precision']} {man['estimator']} pipeline with prefix "
                          f"{man['prefix']!r}; the fix needs the EKF pipeline's export in {precision} with {prefix!r}")
    nr = fix_ring(flt, ring)
    tr = Translator(precision, prefix, constants={"fix": {"NR": nr}})
    nfz = tr.mods["fix"].constants["NFZ"]   # the kernel's state length with that ring
    body = tr.translate(["fix.pipeline_pose", "fix.fix_init", "fix.fix_update"])
    pose, init, upd = (tr.info("fix", n).cname for n in ("pipeline_pose", "fix_init", "fix_update"))
    P, R = prefix.upper(), f"{prefix}real"
    consts = "\n".join(c_array(tr, f"{prefix}fixcfg_{k}", v) for k, v in flt.vectors.items())
    args = ", ".join(f"{prefix}fixcfg_{k}" for k in ("P", "E", "FV"))
    sets = "\n".join(f"    s->z[{i}] = {v};" for i, v in zip(POSE_ENTRIES, ("px", "py", "t0", "tg")))
    header = f"""/* {prefix}fix.h: generated by mipctl (mipctl.export.cfix); do not edit. */
#ifndef {P}FIX_H
#define {P}FIX_H
#include "{prefix}pipeline.h"
#define {P}NFZ {nfz}
typedef struct {{ {R} f[{P}NFZ]; }} {prefix}fix_state;
typedef struct {{ {R} x, y, th, t_capture, count; }} {prefix}fix_reading;
void {prefix}fix_init({prefix}fix_state *f, const {prefix}state *s);
void {prefix}fix({prefix}fix_state *f, {prefix}state *s, const {prefix}fix_reading *r);
#endif
"""
    src = f"""/* {prefix}fix.c: generated by mipctl (mipctl.export.cfix); do not edit.
 * The pose filter of the position fix, translated from mipctl/_kernels/fix.py. */
#include <math.h>
#include "{prefix}fix.h"

{consts}

{body}
void {prefix}fix_init({prefix}fix_state *f, const {prefix}state *s) {{
    {R} x, y, th;
    {pose}(s->z, {prefix}fixcfg_P, {prefix}fixcfg_E, &x, &y, &th);
    {init}(x, y, th, {prefix}fixcfg_FV, f->f);
}}

void {prefix}fix({prefix}fix_state *f, {prefix}state *s, const {prefix}fix_reading *r) {{
    {R} px, py, t0, tg;
    {R} fn[{P}NFZ];
    {upd}(s->z, f->f, r->x, r->y, r->th, r->t_capture, r->count, {args}, &px, &py, &t0, &tg, fn);
{sets}
    for (int k = 0; k < {P}NFZ; ++k) f->f[k] = fn[k];
}}
"""
    write_sources(d, {f"{prefix}fix.h": header, f"{prefix}fix.c": src,
                      f"{prefix}fix.json": json.dumps({"fix": flt.fix.to_dict(), "nfz": nfz, "ring": nr}, indent=1)})
    return d


def read_fix_manifest(d: Path, prefix: str) -> dict:
    """The ``<prefix>fix.json`` of an export directory (the fix baked in, its state's length, its ring)."""
    p = Path(d) / f"{prefix}fix.json"
    if not p.exists():
        raise ExportError(f"{str(d)!r}: no {p.name} (not written by mipctl export c --fix, export_fix_c)")
    return json.loads(p.read_text())


class CFix:
    """The exported pose filter loaded through ctypes, next to its :class:`CPipeline` (whose
    state it reads and sets through ``CPipeline.Z``)."""

    def __init__(self, lib: Path, cpipe: CPipeline) -> None:
        real = ctypes.c_float if cpipe.manifest["precision"] == "float" else ctypes.c_double
        nz = cpipe.nz
        self.nfz = read_fix_manifest(cpipe.directory, cpipe.manifest["prefix"])["nfz"]

        class State(ctypes.Structure):
            _fields_ = [("z", real * nz)]

        class FixState(ctypes.Structure):
            _fields_ = [("f", real * self.nfz)]

        class Reading(ctypes.Structure):
            _fields_ = [(n, real) for n in ("x", "y", "th", "t_capture", "count")]

        self.cpipe, self._S, self._R = cpipe, State, Reading
        self._lib = ctypes.CDLL(str(lib))
        pre = cpipe.manifest["prefix"]
        self._init = getattr(self._lib, f"{pre}fix_init")
        self._init.argtypes = [ctypes.POINTER(FixState), ctypes.POINTER(State)]
        self._upd = getattr(self._lib, f"{pre}fix")
        self._upd.argtypes = [ctypes.POINTER(FixState), ctypes.POINTER(State), ctypes.POINTER(Reading)]
        self._f = FixState()

    @property
    def F(self) -> np.ndarray:
        return np.array(self._f.f[:], dtype=float)

    def _state(self):
        return self._S(self._S._fields_[0][1](*self.cpipe.Z))

    def reset(self) -> None:
        self._init(ctypes.byref(self._f), ctypes.byref(self._state()))

    def update(self, reading) -> None:
        s = self._state()
        self._upd(ctypes.byref(self._f), ctypes.byref(s), ctypes.byref(self._R(*[float(v) for v in reading])))
        self.cpipe.Z = np.array(s.z[:], dtype=float)


def load_fix_c(cpipe: CPipeline, cc: str = "gcc", flags: tuple[str, ...] = ("-O2",)) -> CFix:
    """Compile ``<prefix>fix.c`` of ``cpipe``'s export directory (warnings are errors) and load it."""
    return CFix(compile_shared(cpipe.directory, cc=cc, flags=flags, part="fix"), cpipe)
