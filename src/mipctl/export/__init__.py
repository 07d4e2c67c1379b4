"""The on-board software of the robot, in Python and exported as C99.

* :class:`Pipeline` — estimator → controller law → torque-to-duty, one call per sample, from
  the kernels of :mod:`mipctl._kernels.onboard` (the reference the simulator runs);
* :func:`export_c` — the same pipeline as a self-contained C99 source and header, translated
  from the same kernels by :mod:`mipctl.export.ctrans`, constants baked in;
* :func:`load_c` — compile an exported directory with the system C compiler and load it
  through ctypes, with the interface of :class:`Pipeline`;
* :class:`FixFilter`, :func:`export_fix_c`, :func:`load_fix_c` — the position fix's pose filter
  after each sample of the EKF pipeline, in Python and as C (``mip_fix``, :mod:`.cfix`).

CLI: ``mipctl export c --controller paper --estimator ekf --out DIR [--precision float|double]
[--fix mocap|uwb|camera [--fix-ring N]]``.
"""

from .cexport import WARNING_FLAGS, CPipeline, ExportError, compile_shared, export_c, load_c
from .cfix import CFix, FixFilter, export_fix_c, fix_ring, load_fix_c
from .ctrans import Translator, translate
from .ctrans.source import KernelSyntaxError
from .pipeline import LAWS, OUTPUTS, READINGS, Pipeline, PipelineOutput

__all__ = ["Pipeline", "PipelineOutput", "export_c", "load_c", "CPipeline", "ExportError", "compile_shared",
           "WARNING_FLAGS", "KernelSyntaxError", "Translator", "translate", "LAWS", "READINGS", "OUTPUTS",
           "FixFilter", "CFix", "export_fix_c", "load_fix_c", "fix_ring"]
