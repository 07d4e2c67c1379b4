"""System identification in the closed loop: the log of a run of the robot as built
(``mipctl simulate --log``, :mod:`mipctl.identify.record`), the exported C's logging hook, the
``spin`` experiment (:mod:`mipctl.identify.spin`)."""

import warnings

import numpy as np
import pytest

import mipctl
from mipctl.identify import (LOG_COLUMNS, check_log, experiment, fit, pipeline_of, read_log, robot_values,
                             simulate_logged)
from mipctl.sensors import Sensors

X0 = [0.0, 0.0, 0.0, 0.05, 0.0, 0.0, 0.0]
GOAL = (0.2, 0.1, 0.6)


def _controller():
    """The posture controller as the robot believes it (Table 2, the rotor on the wheel axle)."""
    return mipctl.get_controller("posture", params=mipctl.DCMotor().reflected_params(mipctl.Params.paper()), goal=GOAL)


@pytest.fixture(scope="module")
def logged():
    """0.3 s of the robot starting toward a goal ahead and to the left, with its log (60 samples)."""
    return simulate_logged(X0, "posture", goal=GOAL, duration=0.3, dt=1e-3)


def test_the_log_of_a_run_is_what_its_sensors_read(logged):
    res, log = logged
    log = check_log(log)
    assert len(log) == 60 and np.allclose(log["t"], 0.005 * np.arange(1, 61))
    # the logged pipeline is the robot chain's own: the same run as the kernel's (NumPy path)
    ref = mipctl.simulate(X0, controller=_controller(), realism="robot", duration=0.3, dt=1e-3, compiled=False)
    np.testing.assert_array_equal(res.states, ref.states)
    # the duty logged at sample k is the duty the run applied from t = 5k ms
    np.testing.assert_array_equal(log[["duty_r", "duty_l"]].to_numpy(), res.duty[5::5])
    assert np.ptp(log["duty_r"]) > 0.05 and set(log["armed"]) == {1}
    # the counts are the wheels' turn relative to the chassis, from the run's own motion (rolling:
    # R φ̇ = v ± b θ̇ / 2), to the counter's rounding and the wheels' calibrated mismatch
    p, S = mipctl.Params.paper(), Sensors()
    t = res.t
    s = np.concatenate([[0.0], np.cumsum(0.5 * (res.states[1:, 5] + res.states[:-1, 5]) * np.diff(t))])
    k = S.encoders.cpr / (2 * np.pi)
    for col, sign, pol in (("counts_r", 1.0, S.encoders.polarity[0]), ("counts_l", -1.0, S.encoders.polarity[1])):
        turn = (s + sign * p.b * res.states[:, 2]) / p.R - (res.states[:, 3] - X0[3])
        want = pol * turn[5::5] * k
        assert np.max(np.abs(log[col] - want)) <= 1.5, col
    assert log["counts_r"].iloc[-1] - log["counts_l"].iloc[-1] > 10   # it turns: the wheels differ
    # the IMU: the gyro's pitch rate is α̇ (with bias and noise), the estimate close to the truth
    assert np.max(np.abs(log["gyro_y"] - res.states[5::5, 4])) < 0.1
    assert np.max(np.abs(log["est_alpha"] - res.states[5::5, 3])) < 0.02


class _Hook:
    """The exported C as the on-board pipeline, its logging hook's row kept after each step."""

    def __init__(self, c):
        self.c, self.rows = c, []

    def onboard_info(self):
        return self.c.onboard_info()

    def reset(self, x0, counts):
        self.c.reset(x0, counts)

    def step(self, readings, vbat=None, overrun=0.0):
        out = self.c.step(readings, vbat, overrun)
        g = self.c.log
        self.rows.append([g.t, *g.gyro, *g.accel, *g.counts, *g.duty, g.vbat, g.armed, *g.est, g.sample])
        return out


def test_the_exported_c_fills_the_log_row_the_python_pipeline_logs(tmp_path, logged):
    """The C's mip_log_t, filled by mip_log at each sample of the same closed loop, is the Python
    log row for row, bit for bit (double precision: the C equals the Python pipeline)."""
    from mipctl.export import export_c, load_c

    res, log = logged
    d = export_c(pipeline_of(_controller(), "robot"), tmp_path, precision="double")
    assert "mip_log_t" in (d / "mip_pipeline.h").read_text()
    hook = _Hook(load_c(d))
    rc = mipctl.simulate(X0, controller=hook, realism="robot", duration=0.3, dt=1e-3)
    np.testing.assert_array_equal(rc.states, res.states)
    rows = np.array(hook.rows)
    np.testing.assert_array_equal(rows[:, -1], np.arange(1, 61))
    np.testing.assert_array_equal(rows[:, :-1], log[list(LOG_COLUMNS)].to_numpy(dtype=float))


def _cli(argv, capsys):
    from mipctl.cli import main

    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def test_cli_simulate_log(tmp_path, capsys):
    path = tmp_path / "run.parquet"
    rc, out, err = _cli(["simulate", "--realism", "robot", "--x0", "0,0,0,0.05,0,0,0", "--duration", "0.2",
                         "--log", str(path)], capsys)
    assert rc == 0, err
    log = read_log(path)
    assert len(log) == 40 and list(log.columns) == list(mipctl.identify.LOG_COLUMNS)
    for argv, needle in ((["--log", str(tmp_path / "a.csv")], "needs --realism robot"),
                         (["--realism", "robot", "--log", str(tmp_path / "a.txt")], "--log"),
                         (["--realism", "robot", "--controller", "nmpc", "--log", str(tmp_path / "a.csv")], "nmpc")):
        rc, out, err = _cli(["simulate", "--duration", "0.1", *argv], capsys)
        assert rc == 2 and len(err.strip().splitlines()) == 1 and needle in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.parquet"]


@pytest.fixture(scope="module")
def spin():
    """A spin log (2.5 s: a heading step of 0.8 rad, then of −1.6 rad) of a robot whose I_z is 20 %
    above Table 2's."""
    p = mipctl.Params.paper().replace(I_z=0.012)
    return p, experiment("spin", p, seed=3, duration=2.5)


def test_spin_gives_the_yaw_inertia(spin):
    p, log = spin
    assert log.attrs["experiment"] == "spin" and np.ptp(log["gyro_z"]) > 2.0
    truth = robot_values(p)
    known = {k: truth[f"{k}_r"] for k in ("torque_constant", "resistance", "I_wa", "viscous", "coulomb")}
    idf = fit([log], known={**known, "M_b": p.M_b})
    assert list(idf.estimates) == ["I_z"]
    est, err = idf.estimates["I_z"], idf.stderr["I_z"]
    assert abs(est / 0.012 - 1.0) < 0.05 and abs(est - 0.012) < 3 * err, (est, err)
    # what the turn measures is the whole yaw inertia b4 (eq. 3, the rotors on the wheel axle)
    value, verr = idf.combinations["yaw_inertia"]
    assert abs(value / mipctl.DCMotor().reflected_params(p).b4 - 1.0) < 0.02


def test_what_a_spin_log_cannot_determine_is_said(spin):
    p, log = spin
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mipctl.MipctlWarning)
        # alone, the turn gives the motors' torque relative to the yaw inertia, not I_z itself
        idf = fit([log], known={"M_b": p.M_b})
        assert "I_z" not in idf.estimates
        assert "combination" in idf.undetermined["I_z"] and "torque_constant" in idf.undetermined["I_z"]
        assert "no log involves it" in idf.undetermined["c_z"]
        # a robot balancing without turning (equal duties, no yaw rate): nothing to see of I_z
        still = log.assign(duty_l=log["duty_r"], gyro_z=0.0)
        still.attrs = dict(log.attrs)
        idf = fit([still])
        assert "do not excite" in idf.undetermined["I_z"], idf.undetermined
    # the closed loop drives both wheels with one motor: a pair of two is refused, naming it
    m2 = mipctl.DCMotor(resistance=2.4)
    with pytest.raises(mipctl.IdentifyError, match="motor = .*one DCMotor"):
        experiment("spin", motor=(mipctl.DCMotor(), m2))


def test_export_c_believes_identified_params_as_the_simulator_does(tmp_path, capsys):
    """``mipctl identify``'s params.toml holds the wheel's own I_wa (as every --params option reads
    it); the exported firmware believes it with the motors' rotor inertia on the wheel axle, as
    ``simulate --realism robot --params`` does, not without it."""
    import json

    p = mipctl.Params.paper().replace(c_z=0.11, I_y=0.017, I_z=0.011, I_wa=0.0012)
    f = tmp_path / "params.toml"
    f.write_text(p.to_toml())
    rc, out, err = _cli(["export", "c", "--params", str(f), "--out", str(tmp_path / "fw")], capsys)
    assert rc == 0, err
    believed = json.loads((tmp_path / "fw" / "manifest.json").read_text())["pipeline"]["params"]
    m = mipctl.DCMotor()
    assert believed["I_wa"] == pytest.approx(0.0012 + m.gear_ratio ** 2 * m.rotor_inertia, rel=1e-12)
    assert believed == pytest.approx(m.reflected_params(p).to_dict(), rel=1e-12)


@pytest.fixture(scope="module")
def balance():
    """2 s of a robot (c_z, I_y, I_z off Table 2's) balancing while its goal steps forward and turns."""
    p = mipctl.Params.paper().replace(c_z=0.108, I_y=0.0165, I_z=0.0115)
    return p, experiment("balance", p, seed=4, duration=2.0)


def test_balance_refines_every_parameter_from_the_bench_estimates(balance):
    """The refinement of a balance log starts 2σ off the truth (a prior of 1 % on the inertias and
    the motor, 5 % on the friction, as a bench fit gives) and moves the estimates toward it, within 3σ."""
    import types

    from mipctl.identify import refine
    from mipctl.identify.fit import channel_sigma

    p, log = balance
    assert log.attrs["experiment"] == "balance"
    truth = robot_values(p)
    rel = {"c_z": 0.01, "I_y": 0.01, "I_z": 0.02, "I_wa": 0.01, "torque_constant": 0.01, "resistance": 0.01,
           "viscous": 0.05, "coulomb": 0.05}
    stem = {k: k[:-2] if k[-2:] in ("_r", "_l") else k for k in truth}
    est = {k: v * (1 + 2 * rel[stem[k]]) for k, v in truth.items() if stem[k] in rel}
    err = {k: v * rel[stem[k]] for k, v in truth.items() if stem[k] in rel}
    start = types.SimpleNamespace(estimates=est, stderr=err, value=lambda k: est.get(k, truth[k]))
    idf = refine([log], start)
    assert idf.converged and idf.variance < 1.3
    # every compared column's residual is its sensor's noise (accel_z against the IMU's z reading, the
    # counts against the wheel's angle at the segment's start, not its rounded count): about 1 each
    sigma = channel_sigma(Sensors())
    weighted = {c: (idf.residual_rms[f"<log 0>:{c}"] / sigma[c]) ** 2 for c in sigma}
    assert all(0.7 < w < 1.3 for w in weighted.values()), weighted
    for k in ("c_z", "I_y", "I_z"):
        assert abs(idf.estimates[k] - truth[k]) < 0.5 * abs(est[k] - truth[k]), k
        assert abs(idf.estimates[k] - truth[k]) < 3 * idf.stderr[k], k
    with pytest.raises(mipctl.IdentifyError, match="'est_v' missing"):
        refine([log.drop(columns="est_v")], start)
    with pytest.raises(mipctl.IdentifyError, match="known 'mass'"):
        refine([log], start, known={"mass": 0.1})
    other = log.copy()
    other.attrs = {**log.attrs, "experiment": "pendulum"}
    with pytest.raises(mipctl.IdentifyError, match="experiment 'pendulum'"):
        refine([other], start)
    # a known refined parameter is held, not refined (both wheels': the refinement's one motor)
    held = refine([log], start, known={"resistance": truth["resistance_r"], "M_b": p.M_b}, max_nfev=2)
    assert "resistance" not in held.names and "resistance_r" not in held.estimates and "c_z" in held.names
    assert held.to_motor().resistance == truth["resistance_r"] and held.to_params().M_b == p.M_b


def _c_array(source: str, name: str) -> np.ndarray:
    """The values of the C array ``name`` in the exported source (double literals)."""
    body = source.split(f"{name}[", 1)[1].split("{", 1)[1].split("}", 1)[0]
    return np.array([float(v) for v in body.split(",")])


def test_cli_identify_refines_on_a_balance_log_and_export_c_believes_its_motor(tmp_path, capsys, balance):
    """``mipctl identify`` with two pendulum logs and a balance log (its kind in a column): the bench
    fit, then the refinement from it, in the report (both, the balance log's figure and residuals) and
    in params.toml / motor.toml; ``export c --params --motor`` bakes the identified motor and friction
    into the C, which, compiled and run, answers as the Python pipeline on that motor."""
    import json

    from mipctl.estimators import EKFTuning
    from mipctl.export import Pipeline, load_c
    from mipctl.identify import write_log
    from mipctl.safety import Safety

    p, log = balance
    a, b, c = tmp_path / "bare.csv", tmp_path / "mass.parquet", tmp_path / "balance.csv"
    write_log(a, experiment("pendulum", p, duration=2.0, seed=1))
    write_log(b, experiment("pendulum", p, duration=2.0, seed=2, added=(0.5, 0.25)))
    untagged = log.assign(experiment="balance")
    untagged.attrs = {}
    write_log(c, untagged)
    out = tmp_path / "id"
    rc, text, err = _cli(["identify", str(a), str(b), str(c), "--known", "M_b=3.9", "--out", str(out)], capsys)
    assert rc == 0, err
    assert "bench fit of 2 log(s)" in text and "refined on 1 balance log(s)" in text
    data = json.loads((out / "identification.json").read_text())
    refined, bench = data["estimates"], data["bench"]["estimates"]
    assert set(refined) > {"c_z", "I_y", "I_z", "I_wa_r", "torque_constant_r"} and "I_z" not in bench
    for k in ("c_z", "I_y", "I_z"):   # the refined values, within 3σ of the truth, are what params.toml holds
        assert abs(refined[k] - getattr(p, k)) < 3 * data["stderr"][k], k
        assert getattr(mipctl.Params.from_toml(out / "params.toml"), k) == refined[k]
    # no wheels-free log: the balance log gives the motor's torque per volt, not k_t and R_a apart, and says so
    for k in ("torque_constant", "resistance"):
        assert "no log involves it" in data["bench"]["undetermined"][f"{k}_r"], k
        assert "determine it poorly" in data["undetermined"][k], k
    report = (out / "report.md").read_text()
    assert "# Identification: the balance refinement" in report and "## The bench fit" in report
    assert "`torque_constant` (estimated, poorly)" in report
    assert f"| {c}:accel_z |" in report and "![fit_0.png](fit_0.png)" in report
    assert {q.name for q in out.iterdir()} >= {"fit_0.png", "fit_1.png", "fit_2.png", "motor.toml"}
    # the firmware on the identified parameters and motor
    rc, text, err = _cli(["export", "c", "--params", str(out / "params.toml"), "--motor", str(out / "motor.toml"),
                          "--out", str(tmp_path / "fw"), "--precision", "double", "--arm", "start"], capsys)
    assert rc == 0, err
    src = (tmp_path / "fw" / "mip_pipeline.c").read_text()
    motor = mipctl.DCMotor(**{**mipctl.DCMotor().to_dict(), "torque_constant": refined["torque_constant_r"],
                              "emf_constant": refined["torque_constant_r"], "resistance": refined["resistance_r"]})
    np.testing.assert_array_equal(_c_array(src, "mip_cfg_M"), motor.as_array())
    E = _c_array(src, "mip_cfg_E")
    np.testing.assert_array_equal(E[15:17], [refined["viscous_r"], refined["coulomb_r"]])   # the EKF's friction
    ident = mipctl.Params.from_toml(out / "params.toml")
    np.testing.assert_array_equal(_c_array(src, "mip_cfg_P")[:10], motor.reflected_params(ident).as_array())
    ctrl = mipctl.get_controller("posture", params=motor.reflected_params(ident))
    py = Pipeline(ctrl, "ekf", params=motor.reflected_params(ident), motor=motor, safety=Safety(arm="start"),
                  tuning=EKFTuning(friction_viscous=refined["viscous_r"], friction_coulomb=refined["coulomb_r"]))
    fw, table2 = load_c(tmp_path / "fw"), Pipeline("posture", "ekf", safety=Safety(arm="start"))
    duty = []
    for pipe in (fw, py, table2):
        pipe.reset([0, 0, 0, 0.05, 0, 0, 0])
        for _ in range(20):   # 0.1 s leaning forward, the wheels turning
            last = pipe.step([0, 0.1, 0, -0.49, 0, 9.79, 3, -3], vbat=14.8)
        duty.append(np.asarray(last.duty, dtype=float))
    np.testing.assert_array_equal(duty[0], duty[1])
    assert np.abs(duty[0] - duty[2]).max() > 1e-6 and np.abs(duty[0]).max() > 1e-3


def test_export_c_compensates_the_deadband_of_the_motor_file(tmp_path, capsys):
    """motor.toml's [compensation] deadband_comp (the identified deadband) is the duty the exported
    firmware adds in the duty's direction (its W vector's first entry); without it, none."""
    f = tmp_path / "motor.toml"
    for text, expected in (("[compensation]\ndeadband_comp = 0.04\n", 0.04), ("", 0.0)):
        f.write_text("[motor]\nresistance = 2.0\n[friction]\nviscous = 0.01\n" + text)
        rc, out, err = _cli(["export", "c", "--motor", str(f), "--out", str(tmp_path / "fw"), "--precision", "double"],
                            capsys)
        assert rc == 0, err
        assert _c_array((tmp_path / "fw" / "mip_pipeline.c").read_text(), "mip_cfg_W")[0] == expected


@pytest.mark.parametrize("case", ["missing", "table", "field", "value", "compensation"])
def test_export_c_refuses_a_bad_motor_file_in_one_line(tmp_path, capsys, case):
    f = tmp_path / "motor.toml"
    text = {"missing": None, "table": "[params]\nM_b = 1.0\n",
            "field": "[motor]\nresistance = 2.0\nohms = 2.0\n[friction]\nviscous = 0.01\n",
            "value": "[motor]\nresistance = -2.0\n[friction]\nviscous = 0.01\n",
            "compensation": "[motor]\nresistance = 2.0\n[friction]\nviscous = 0.01\n[compensation]\n"
                            "deadband_comp = 0.7\n"}[case]
    if text is not None:
        f.write_text(text)
    needle = {"missing": "motor file", "table": "no [motor] table", "field": "[motor] 'ohms' is not a field",
              "value": "resistance = -2.0", "compensation": "deadband_comp = 0.7"}[case]
    rc, out, err = _cli(["export", "c", "--motor", str(f), "--out", str(tmp_path / "fw")], capsys)
    assert rc == 2 and len(err.strip().splitlines()) == 1 and needle in err and str(f) in err, err
    assert not (tmp_path / "fw").exists()
