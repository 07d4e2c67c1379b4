"""The exported C pipeline: warning-clean C99, equal to the Python pipeline bit for bit in double
precision (open loop over thousands of samples, every law; closed loop through the engine),
only the chosen law translated, the translator's refusals, numba agreement of the pipeline
kernels, Cortex-M4F sizes and the emulated target (when the cross tools are installed), CLI."""

import re

import numpy as np
import pytest

import mipctl
from mipctl.cli import main
from mipctl import PostureController
from mipctl.export import ExportError, KernelSyntaxError, Pipeline, Translator, export_c, load_c
from mipctl.export import cortexm
from mipctl.safety import Safety

from _kernel_check import as_float_tuple, compiled_kernels
from _robot_data import record


@pytest.fixture(scope="module")
def rec():
    return record(duration=10.0, seed=7)      # 2001 samples at 200 Hz


def _outputs(pipe, x0, c0, readings):
    pipe.reset(x0, c0)
    rows, states = [], []
    for r in readings:
        o = pipe.step(r)
        rows.append(np.r_[o.duty, o.torque, o.estimate])
        states.append(pipe.Z.copy())
    return np.array(rows), np.array(states)


def _close(a, b, rel):
    """|a − b| ≤ rel · max(1, |b|), elementwise."""
    return np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b)))


@pytest.mark.parametrize("estimator", ["ekf", "cf"])
def test_double_c_equals_the_python_pipeline(tmp_path, rec, estimator):
    """Bit for bit: the translator keeps every operation and its grouping, and the Python
    pipeline evaluates the kernels with the C library's elementary functions."""
    pipe = Pipeline(PostureController(goal=(0.2, -0.1, 0.3)), estimator)
    c = load_c(export_c(pipe, tmp_path, precision="double"))   # compiles with -Wall -Wextra -Werror -pedantic
    x0, c0, R = rec.states[0], rec.readings[0, 6:], rec.readings[1:]
    py, zpy = _outputs(pipe, x0, c0, R)
    cc, zc = _outputs(c, x0, c0, R)
    assert len(R) >= 2000
    # open loop over the whole sequence, and every pipeline state on the way
    np.testing.assert_array_equal(cc, py)
    np.testing.assert_array_equal(zc, zpy)
    assert np.ptp(py[:, 0]) > 0.01 and np.ptp(py[:, 7]) > 0.1   # the pipeline did something


@pytest.mark.parametrize("law", ["paper", "lqr", "pathak"])
def test_double_c_equals_the_python_pipeline_for_every_law(tmp_path, rec, law):
    pipe = Pipeline(law, "ekf", goal=(0.5, -0.2, 1.0))
    c = load_c(export_c(pipe, tmp_path, precision="double"))
    py, zpy = _outputs(pipe, rec.states[0], rec.readings[0, 6:], rec.readings[1:301])
    cc, zc = _outputs(c, rec.states[0], rec.readings[0, 6:], rec.readings[1:301])
    np.testing.assert_array_equal(cc, py)
    np.testing.assert_array_equal(zc, zpy)


def test_double_c_equals_the_python_pipeline_with_unequal_wheels(tmp_path, rec):
    """A calibrated belief (wheel-diameter ratio E_d ≠ 1, another track) reaches the C: bit for
    bit with the Python pipeline, and the odometry differs from the equal wheels'."""
    base = mipctl.DCMotor().reflected_params(mipctl.Params.paper())
    pipe = Pipeline("posture", "ekf", params=base.replace(E_d=1.004, b=0.1605), goal=(0.2, -0.1, 0.3))
    c = load_c(export_c(pipe, tmp_path, precision="double"))
    py, zpy = _outputs(pipe, rec.states[0], rec.readings[0, 6:], rec.readings[1:301])
    cc, zc = _outputs(c, rec.states[0], rec.readings[0, 6:], rec.readings[1:301])
    np.testing.assert_array_equal(cc, py)
    np.testing.assert_array_equal(zc, zpy)
    eq, _ = _outputs(Pipeline("posture", "ekf", params=base.replace(b=0.1605), goal=(0.2, -0.1, 0.3)),
                     rec.states[0], rec.readings[0, 6:], rec.readings[1:301])
    assert np.max(np.abs(eq[:, 4:7] - py[:, 4:7])) > 1e-5      # x, y, θ of the estimate


def test_closed_loop_through_load_c_equals_the_python_pipeline(tmp_path):
    """The same robot (seed, sensors, motors, plant draw) with the exported C as its on-board
    software and with the Python pipeline: the same readings, the same run, bit for bit."""
    c = load_c(export_c(Pipeline("posture", "ekf"), tmp_path, precision="double"))
    rc = mipctl.simulate(mipctl.PAPER_X0, controller=c, realism="robot", duration=3.0, record_every=5)
    rp = mipctl.simulate(mipctl.PAPER_X0, controller="posture", realism="robot", duration=3.0, record_every=5,
                         compiled=False)
    assert rc.meta["engine"] == rp.meta["engine"] == "numpy" and rc.status == "ok"
    np.testing.assert_array_equal(rc.states, rp.states)
    np.testing.assert_array_equal(rc.estimates, rp.estimates)
    np.testing.assert_array_equal(rc.torques, rp.torques)
    assert rc.meta["controller"]["implementation"] == "c-double"
    # the C pipeline is what ran: another goal gives another run
    c2 = load_c(export_c(Pipeline("posture", "ekf", goal=(0.1, 0.0, 0.0)), tmp_path / "b", precision="double"))
    r2 = mipctl.simulate(mipctl.PAPER_X0, controller=c2, realism="robot", duration=1.0)
    assert np.abs(r2.states[-1] - rc.states[200]).max() > 1e-3


def test_an_exported_pipeline_needs_the_robot_and_its_own_settings(tmp_path):
    c = load_c(export_c(Pipeline("posture", "cf"), tmp_path, precision="double"))
    for kw, msg in [(dict(), "on-board pipeline reads the robot's sensors"),
                    (dict(realism="robot"), "realism.estimator = 'ekf': the on-board pipeline runs 'cf'"),
                    (dict(realism=mipctl.Realism.robot("cf"), goal=(1, 0, 0)), "goal: the pipeline's goal"),
                    (dict(realism=mipctl.Realism.robot("cf"), compiled=True), "compiled = True: not possible")]:
        with pytest.raises(mipctl.SimulationError, match=msg):
            mipctl.simulate(mipctl.PAPER_X0, controller=c, duration=0.1, **kw)
    with pytest.raises(mipctl.SimulationError, match="one row at a time"):
        mipctl.simulate_batch(np.zeros((2, 7)), controller=c, realism=mipctl.Realism.robot("cf"), duration=0.1)


def test_float_c_stays_close_to_the_python_pipeline(tmp_path, rec):
    # the paper's law: the one that made the recorded run (the EKF's model is driven by the
    # pipeline's own duty; another law would drive it away from the recorded motion)
    pipe = Pipeline("paper", "ekf")
    c = load_c(export_c(pipe, tmp_path, precision="float"))
    x0, c0, R = rec.states[0], rec.readings[0, 6:], rec.readings[1:1001]
    py, _ = _outputs(pipe, x0, c0, R)
    cc, _ = _outputs(c, x0, c0, R)
    assert np.max(np.abs(cc[:, :2] - py[:, :2])) < 1e-3          # duty
    assert np.max(np.abs(cc[:, 7] - py[:, 7])) < 1e-4             # tilt [rad]
    assert np.max(np.abs(cc - py)) > 1e-9                         # it is single precision


def test_generated_source_is_self_contained(tmp_path):
    d = export_c(Pipeline("posture", "ekf"), tmp_path, precision="float")
    src = (d / "mip_pipeline.c").read_text()
    hdr = (d / "mip_pipeline.h").read_text()
    assert re.findall(r"#include\s*(\S+)", src) == ["<math.h>", '"mip_pipeline.h"']
    assert not re.findall(r"#include", hdr)
    for banned in ("malloc", "free(", "printf", "static double", "double ", "sin(", "cos(", "sqrt("):
        assert banned not in src, banned        # float mode: float functions and literals only
    assert "sinf(" in src and "0.5f" in src
    # every translated function names the kernel it comes from
    assert "/* estimators.ekf_step */" in src and "/* dynamics.accelerations */" in src
    # only the chosen law: the law selector is fixed at translation time
    assert "/* laws.posture_controller */" in src
    for other in ("paper_controller", "lqr_controller", "pathak_controller", "law =="):
        assert other not in src, other


BAD_KERNELS = {
    "method": ("def f(x):\n    return x.sum()\n", "only np.<function> and kernel functions may be called"),
    "and": ("def f(x, y):\n    return np.where((x > 0) and (y > 0), x, y)\n", "BoolOp is not in the subset"),
    "unknown": ("def f(x):\n    return g(x)\n", "call of 'g': not a kernel function"),
    "while": ("def f(x):\n    while x > 0:\n        x = x - 1\n    return x\n", "While statement is not in the subset"),
    "npfunc": ("def f(x):\n    return np.random.normal(x)\n", "only np.<function> and kernel functions"),
    "scalar_index": ("def f(x):\n    return x[0]\n", "parameter 'x' is subscripted"),
    "early": ("def f(x):\n    if x > 0:\n        return x\n    return -x\n", "only one return, as the last statement"),
    "vector_arg": ("def g(x):\n    return x\n\ndef f(P):\n    return g(P)\n", "vector 'P' passed as the scalar 'x'"),
    "npnotin": ("def f(x):\n    return np.clip(x, 0.0, 1.0)\n", "np.clip is not in the subset"),
    "intdiv": ("def f(x):\n    A = [0.0] * 4\n    for i in range(4):\n        A[i] = i / i\n    return A\n",
               "division of two integers"),
}


@pytest.mark.parametrize("name", sorted(BAD_KERNELS))
def test_translator_refuses_code_outside_the_subset(tmp_path, name):
    code, msg = BAD_KERNELS[name]
    (tmp_path / "bad.py").write_text("import numpy as np\n\n\n" + code)
    tr = Translator("double", kernel_dir=tmp_path)
    with pytest.raises(KernelSyntaxError) as exc:
        tr.translate(["bad.f"])
    assert msg in str(exc.value) and str(exc.value).startswith("bad.")
    assert "line" in str(exc.value)


FEATURES = """
import numpy as np

(A_GAIN, A_OFF, A_N) = (0, 2, 4)
TABLE = {"not": "a constant"}


def helper(x, y):
    o0 = x * y
    return o0, x - y


def f(t, x, C, Z):
    k = A_OFF
    K = (C[A_GAIN], C[A_GAIN + 1])
    big = np.where(Z[0] > 0.5, x < C[k], (x < C[k + 1]) & (t > 0.0))
    a, b = helper(x, K[1])
    V = [0.0] * 3
    for i in range(3):
        V[i] += K[0] * i
    return np.where(big, a, b) + V[2], K[0] * x ** 2
"""


def test_translator_features_used_by_the_law_kernels(tmp_path):
    """Tuple displays, tuple-unpacked constants, tables beside the kernels, np.where of
    comparisons, integer constants as indices, locals named like output pointers."""
    import ctypes
    import subprocess
    import sys
    import types

    kdir = tmp_path / "k"
    kdir.mkdir()
    (kdir / "feat.py").write_text(FEATURES)
    src = Translator("double", kernel_dir=kdir).translate(["feat.f"])
    wrapper = ("void wrap(double t, double x, const double *C, const double *Z, double *out) "
               "{ mip_feat_f(t, x, C, Z, &out[0], &out[1]); }\n")
    (tmp_path / "feat.c").write_text("#include <math.h>\n" + src + wrapper)
    lib = tmp_path / "feat.so"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic",
                    "-fPIC", "-shared", "-o", str(lib), str(tmp_path / "feat.c"), "-lm"], check=True)
    pkg = types.ModuleType("_feat_pkg")
    pkg.__path__ = [str(kdir)]
    sys.modules["_feat_pkg"] = pkg
    import importlib

    mod = importlib.import_module("_feat_pkg.feat")
    D = ctypes.POINTER(ctypes.c_double)
    wrap = ctypes.CDLL(str(lib)).wrap
    wrap.argtypes = [ctypes.c_double, ctypes.c_double, D, D, D]
    rng = np.random.default_rng(0)
    for _ in range(50):
        t, x = rng.uniform(-1, 1, 2)
        C, Z = rng.uniform(-1, 1, 4), rng.uniform(0, 1, 1)
        out = np.zeros(2)
        wrap(t, x, C.ctypes.data_as(D), Z.ctypes.data_as(D), out.ctypes.data_as(D))
        assert out.tolist() == pytest.approx([float(v) for v in mod.f(t, x, C, Z)], rel=1e-15, abs=1e-15)


def test_pipeline_kernels_agree_under_numba(rec):
    K = compiled_kernels()["onboard"]
    for est in ("ekf", "cf"):
        pipe = Pipeline("posture", est, goal=(0.3, 0.1, 0.2), imperfections=mipctl.realism.BUILDER)
        pipe.reset(rec.states[0], rec.readings[0, 6:], gyro0=(0.01, -0.02, 0.005))
        V = pipe.vectors
        Z = pipe.Z
        for j in (1, 2, 3, 50):
            args = (Z, *rec.readings[j], 14.8, 0.0, V["P"], V["M"], V["S"], V["E"], V["SF"], V["C"], V["W"],
                    pipe.scalars["law"])
            from mipctl._kernels import onboard as KO

            want = getattr(KO, pipe.step_kernel)(*args)
            got = getattr(K, pipe.step_kernel)(*args)
            np.testing.assert_allclose(as_float_tuple(got), as_float_tuple(want), rtol=1e-12, atol=1e-13)
            Z = np.array(want[0])


needs_cross = pytest.mark.skipif(not cortexm.have_cross_compiler(), reason="arm-none-eabi-gcc not installed")
needs_qemu = pytest.mark.skipif(not (cortexm.have_cross_compiler() and cortexm.have_qemu()),
                                reason="arm-none-eabi-gcc or qemu-system-arm not installed")


@needs_cross
@pytest.mark.parametrize("estimator", ["ekf", "cf"])
def test_cortex_m4_build_fits_the_targets(tmp_path, estimator):
    """With the safety machine (armed by holding: what a builder flashes)."""
    d = export_c(Pipeline("posture", estimator, safety=Safety(arm="hold")), tmp_path, precision="float")
    assert "/* safety.safety_step */" in (d / "mip_pipeline.c").read_text()
    obj = cortexm.object_sizes(d)
    fw = cortexm.firmware_sizes(d)
    assert fw["flash"] <= 32 * 1024 and obj["code"] < fw["flash"]
    assert fw["ram_static"] + obj["stack_step"] <= 4 * 1024
    assert obj["data"] == 0 and obj["bss"] == 0            # nothing static but constants


@needs_qemu
@pytest.mark.parametrize("precision, tol", [("double", 1e-10), ("float", 1e-4)])
def test_emulated_cortex_m4_matches_the_host_build(tmp_path, rec, precision, tol):
    pipe = Pipeline("paper", "ekf")   # the law of the recorded run (see the float test)
    d = export_c(pipe, tmp_path, precision=precision)
    x0, c0, R = rec.states[0], rec.readings[0, 6:], rec.readings[1:201]
    target = cortexm.run_qemu(d, x0, c0, R)
    host, _ = _outputs(load_c(d), x0, c0, R)
    assert target.shape == (200, 13) and host.shape == (200, 11)
    assert _close(target[:, :11], host, 1) <= tol
    assert np.all(target[:, 11] == 2.0) and np.all(target[:, 12] == 0.0)   # the safety machine: armed


def test_cli_export(tmp_path, capsys):
    out = tmp_path / "fw"
    assert main(["export", "c", "--controller", "posture", "--estimator", "cf", "--out", str(out),
                 "--precision", "double", "--goal", "1,2,0.5", "--check"]) == 0
    assert (out / "mip_pipeline.c").exists() and (out / "mip_pipeline.h").exists()
    src = (out / "mip_pipeline.c").read_text()
    assert ", 1.0, 2.0, 0.5, " in src and "/* laws.posture_controller */" in src   # the goal in C
    assert "hold the robot upright until" in src + (out / "mip_pipeline.h").read_text()    # --arm hold: to flash
    capsys.readouterr()
    assert main(["export", "c", "--arm", "start", "--out", str(tmp_path / "s")]) == 0
    assert "when its x0 is within" in "".join(f.read_text() for f in (tmp_path / "s").glob("mip_pipeline.*"))
    capsys.readouterr()
    assert main(["export", "c", "--controller", "paper", "--stage", "homing", "--out", str(tmp_path / "p")]) == 0
    assert "/* dynamics.paper_law_z */" in (tmp_path / "p" / "mip_pipeline.c").read_text()
    capsys.readouterr()
    for argv, msg in [
        (["export", "c", "--controller", "nmpc", "--out", str(out)], "--controller: 'nmpc' is not one of"),
        (["export", "c", "--controller", "posture", "--stage", "homing", "--out", str(out)],
         "--stage: only for --controller paper"),
        (["export", "c", "--goal", "1,2", "--out", str(out)], "--goal: expected 3 comma-separated numbers, got 2"),
        (["export", "c", "--precision", "half", "--out", str(out)], "invalid choice: 'half'"),
        (["export", "c", "--prefix", "9x", "--out", str(out)], "prefix '9x': must be a C identifier ending in '_'"),
    ]:
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert msg in err and len(err.strip().splitlines()) == 1


def test_cli_export_with_the_position_fix(tmp_path, capsys):
    """--fix writes mip_fix.h/.c beside the EKF pipeline (the pose history as short as the preset's
    latency allows: UWB's 50 ms at 200 Hz, 13 samples), --check compiles both; misuse: one line, exit 2."""
    import json

    out = tmp_path / "fw"
    assert main(["export", "c", "--fix", "uwb", "--out", str(out), "--check"]) == 0
    said = capsys.readouterr().out
    assert "compiled libmip_pipeline.so" in said and "compiled libmip_fix.so" in said and "13 samples" in said
    assert "#define MIP_NFZ 84" in (out / "mip_fix.h").read_text()      # 45 + 3 x 13
    assert "/* fix.fix_update */" in (out / "mip_fix.c").read_text()
    meta = json.loads((out / "mip_fix.json").read_text())
    assert meta["ring"] == 13 and meta["fix"]["rate"] == 10.0 and meta["fix"]["latency"] == 0.05
    for argv, msg in [
        (["--fix", "uwb", "--estimator", "cf"], "--fix uwb: only with --estimator ekf"),
        (["--fix-ring", "16"], "--fix-ring 16: only with --fix"),
        (["--fix", "uwb", "--fix-ring", "12"], "--fix-ring = 12: must be a whole number of samples within [13, 32]"),
        (["--fix", "mocap", "--fix-ring", "33"], "--fix-ring = 33: must be a whole number of samples within [4, 32]"),
        (["--fix", "gps"], "invalid choice: 'gps'"),
    ]:
        assert main(["export", "c", *argv, "--out", str(tmp_path / "bad")]) == 2
        err = capsys.readouterr().err
        assert msg in err and len(err.strip().splitlines()) == 1
        assert not (tmp_path / "bad").exists()     # nothing written


def test_translator_replaces_a_kernel_constant_and_refuses_an_unknown_one():
    tr = Translator("double", constants={"fix": {"NR": 7}})
    assert tr.mods["fix"].constants["NFZ"] == 45 + 3 * 7 and Translator("double").mods["fix"].constants["NR"] == 32
    with pytest.raises(KernelSyntaxError, match="constants: fix.NQ is not a constant of the kernel modules"):
        Translator("double", constants={"fix": {"NQ": 7}})


def test_load_c_refuses_a_directory_without_an_export(tmp_path):
    with pytest.raises(ExportError, match="no manifest.json"):
        load_c(tmp_path)
