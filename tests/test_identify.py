"""System identification (mipctl.identify): the log format and its checks, the bench experiments
against hand-solved cases, the fit's identifiability and standard errors, the CLI."""

import math
import warnings

import numpy as np
import pandas as pd
import pytest

from mipctl import DCMotor, IdentifyError, MipctlWarning, Params, WheelFriction
from mipctl.identify import EXPERIMENTS, check_log, experiment, fit, read_log, robot_values, write_log
from mipctl.identify.report import motor_toml, read_compensation, report_markdown
from mipctl.sensors import IMU, Encoders, Sensors

#: sensors with no noise and resolutions far below the signals: what "noise off" means here
FINE = Sensors(imu=IMU(gyro_lsb=1e-8, accel_lsb=1e-7, adc_bits=32, gyro_noise_density=0.0, gyro_bias_walk=0.0,
                       gyro_bias_std=0.0, accel_noise_density=0.0, accel_bias_walk=0.0, accel_bias_std=0.0),
               encoders=Encoders(cpr=3.6e8))


def _resting(n=40):
    """A hand-made log of a robot at rest, level (what a bad log is made from)."""
    t = np.arange(n) * 0.005
    df = pd.DataFrame({"t": t, "gyro_x": 0.0, "gyro_y": 0.001, "gyro_z": 0.0, "accel_x": 0.0, "accel_y": 0.0,
                       "accel_z": 9.81, "counts_r": 0, "counts_l": 0, "duty_r": 0.0, "duty_l": 0.0, "vbat": 14.8})
    df.attrs["experiment"] = "wheels-free"
    return df


def _set(df, col, row, value):
    df = df.copy()
    df[col] = df[col].astype(float)
    df.loc[row, col] = value
    return df


BAD = {
    "missing": (lambda d: d.drop(columns="gyro_z"), ["'gyro_z'", "missing"]),
    "misnamed": (lambda d: d.rename(columns={"accel_y": "acc_y"}), ["'acc_y'", "accel_y"]),
    "backwards": (lambda d: _set(d, "t", 7, d.t[5]), ["'t'", "row 7", "increase"]),
    "gap": (lambda d: d.drop(index=[12, 13]).reset_index(drop=True), ["'t'", "row 12", "gap"]),
    "nan": (lambda d: _set(d, "accel_x", 9, float("nan")), ["'accel_x'", "row 9", "finite"]),
    "jump": (lambda d: _set(d, "counts_l", 20, 500), ["'counts_l'", "row 20", "jump"]),
    "fraction": (lambda d: _set(d, "counts_r", 3, 1.5), ["'counts_r'", "row 3", "whole"]),
    "degrees": (lambda d: _set(d, "gyro_y", 11, 250.0), ["'gyro_y'", "row 11", "looks like °/s"]),
    "g": (lambda d: d.assign(accel_z=1.0), ["accel_z", "looks like g"]),
    "percent": (lambda d: _set(d, "duty_r", 4, 35.0), ["'duty_r'", "row 4", "percent"]),
    "millivolts": (lambda d: _set(d, "vbat", 6, 14800.0), ["'vbat'", "row 6", "mV"]),
    "armed": (lambda d: d.assign(armed=[0] * 30 + [2] * 10), ["'armed'", "row 30", "0 or 1"]),
    "kinds": (lambda d: d.assign(experiment=["wheels-free"] * 17 + ["spin"] * 23),
              ["'experiment'", "row 17", "'spin'", "one experiment"]),
    "kind": (lambda d: d.assign(experiment="pendulum"), ["'experiment'", "'pendulum'", "'wheels-free'"]),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_log_is_refused_naming_the_column_and_row(case, tmp_path):
    make, needles = BAD[case]
    check_log(_resting())                         # the good log passes
    bad = make(_resting())
    with pytest.raises(IdentifyError) as exc:
        check_log(bad, "robot.csv")
    msg = str(exc.value)
    assert "\n" not in msg and "robot.csv" in msg
    for needle in needles:
        assert needle in msg, (needle, msg)


def test_a_log_names_its_kind_in_a_column(tmp_path):
    """A logger that writes no metadata names the experiment in a column: read as the metadata."""
    log = _resting()
    log.attrs = {}
    write_log(tmp_path / "log.csv", log.assign(experiment="spin"))
    back = read_log(tmp_path / "log.csv")
    assert back.attrs["experiment"] == "spin" and "experiment" not in back.columns


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_a_log_round_trips_with_its_metadata(tmp_path, suffix):
    log = experiment("pendulum", duration=0.5, added=(0.5, 0.25))
    path = tmp_path / f"log{suffix}"
    write_log(path, log)
    back = read_log(path)
    assert back.attrs == {"experiment": "pendulum", "added_mass": 0.5, "added_height": 0.25, "added_inertia": 0.0}
    assert list(back.columns) == list(log.columns)
    assert np.array_equal(back["counts_r"].to_numpy(), log["counts_r"].to_numpy())
    assert np.allclose(back.to_numpy(float), log.to_numpy(float), rtol=1e-8, atol=0)
    with pytest.raises(IdentifyError, match="must end in .csv or .parquet"):
        read_log(tmp_path / "log.txt")


def test_a_simulated_log_looks_like_the_robots():
    log = experiment("wheels-free", duration=1.0, seed=3)
    assert log.attrs["experiment"] == "wheels-free"
    check_log(log)
    gyro = log["gyro_y"].to_numpy()
    lsb = Sensors().imu.gyro_lsb
    assert np.allclose(gyro / lsb, np.round(gyro / lsb), atol=1e-6)       # quantised
    assert gyro.std() > 0.5 * Sensors().imu.noise_std()[0]                # noisy
    assert log["counts_r"].dtype.kind == "i" and log["counts_r"].abs().max() > 100


def test_pendulum_small_angle_period():
    """The hanging body's period 2π √(J / (M_b g c_z)), J = I_y + M_b c_z² + 2 (N−1)² J_rotor,
    with the numbers of Table 2 and the default motor written out by hand."""
    log = experiment("pendulum", friction=WheelFriction(0.0, 0.0), release=0.02, duration=4.0, noise=False,
                     sensors=FINE)
    J = 0.015 + 3.9 * 0.1 ** 2 + 2 * 29 ** 2 * 1.5e-6
    period = 2 * math.pi * math.sqrt(J / (3.9 * 9.8 * 0.1))
    t, w = log["t"].to_numpy(), log["gyro_y"].to_numpy()
    k = np.flatnonzero((w[:-1] < 0) & (w[1:] >= 0))         # upward zero crossings of α̇
    tz = t[k] - w[k] * (t[k + 1] - t[k]) / (w[k + 1] - w[k])
    measured = (tz[-1] - tz[0]) / (len(tz) - 1)
    assert abs(measured / period - 1) < 1e-4, (measured, period)   # amplitude 0.02 rad: 2.5e-5


def _rel(idf, truth):
    return {k: abs(v / truth[k] - 1) for k, v in idf.estimates.items()}


def test_fit_pendulum_noise_off_returns_the_true_values():
    p = Params.paper().replace(c_z=0.115, I_y=0.013)
    fr = (WheelFriction(0.012, 0.02), WheelFriction(0.012, 0.02))
    sub = EXPERIMENTS["pendulum"].substeps
    logs = [experiment("pendulum", p, friction=fr, duration=3.0, noise=False, sensors=FINE, substeps=sub),
            experiment("pendulum", p, friction=fr, duration=3.0, noise=False, sensors=FINE, substeps=sub,
                       added=(0.5, 0.25), release=0.4)]
    idf = fit(logs, known={"M_b": p.M_b, "viscous_l": 0.012, "coulomb_l": 0.02}, sensors=FINE)
    truth = robot_values(p, friction=fr)
    assert set(idf.estimates) == {"c_z", "I_y", "viscous_r", "coulomb_r"}
    assert max(_rel(idf, truth).values()) < 1e-6, _rel(idf, truth)


def test_fit_wheels_noise_off_returns_the_true_values():
    motors = (DCMotor(torque_constant=0.0105, emf_constant=0.0105, resistance=2.3),
              DCMotor(torque_constant=0.0118, emf_constant=0.0118, resistance=2.05))
    fr = (WheelFriction(0.012, 0.025), WheelFriction(0.008, 0.035))
    sub = EXPERIMENTS["wheels-free"].substeps
    kw = dict(friction=fr, duration=9.0, noise=False, sensors=FINE, substeps=sub)
    logs = [experiment("wheels-free", None, motors, **kw), experiment("wheels-free", None, motors, added=1.5e-3, **kw)]
    idf = fit(logs, sensors=FINE)
    truth = robot_values(None, motors, fr)
    wheel = {f"{q}_{s}" for s in "rl" for q in ("torque_constant", "emf_constant", "resistance", "I_wa", "viscous",
                                                 "coulomb")}
    assert set(idf.estimates) == wheel | {"deadband_r", "deadband_l"}
    rel = {k: abs(idf.estimates[k] / truth[k] - 1) for k in wheel}
    assert max(rel.values()) < 1e-6, rel
    assert max(abs(idf.estimates[f"deadband_{s}"]) for s in "rl") < 1e-7   # the truth: no deadband


def test_what_a_log_cannot_determine_is_said():
    one = experiment("pendulum", duration=3.0, seed=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MipctlWarning)
        idf = fit([one], known={"M_b": 3.9})
    assert "no log involves it" in idf.undetermined["torque_constant_r"]
    assert "no log involves it" in idf.undetermined["resistance_l"]
    # one swing gives (I_y + M_b c_z²)/(M_b c_z), not c_z and I_y apart
    assert "combination" in idf.undetermined["I_y"] and "c_z" in idf.undetermined["I_y"]
    assert "I_y" not in idf.estimates and "pendulum_length" in idf.combinations
    L = (0.015 + 3.9 * 0.01 + 2 * 29 ** 2 * 1.5e-6) / 0.39
    value, err = idf.combinations["pendulum_length"]
    assert abs(value - L) < max(3 * err, 1e-4 * L)
    with pytest.warns(MipctlWarning, match="I_y"):
        assert idf.to_params().I_y == Params.paper().I_y
    # a wheels-free log in which the wheels never turn: no friction, no motor constant
    still = experiment("wheels-free", duration=1.0).assign(duty_r=0.0, duty_l=0.0, counts_r=0, counts_l=0)
    idf = fit([still])
    for name in ("viscous_r", "coulomb_l", "torque_constant_r", "I_wa_l"):
        assert "do not excite" in idf.undetermined[name], idf.undetermined
    assert not idf.estimates


def test_the_standard_errors_are_honest():
    """Over a few seeds the true error of every estimate lies within its 3σ interval (the wheels'
    encoder quantisation makes the residuals coloured: plain s² (JᵀJ)⁻¹ gives errors of 9σ)."""
    motors = (DCMotor(torque_constant=0.0105, emf_constant=0.0105, resistance=2.3),
              DCMotor(torque_constant=0.0118, emf_constant=0.0118, resistance=2.05))
    fr = (WheelFriction(0.012, 0.025), WheelFriction(0.008, 0.035))
    truth = robot_values(None, motors, fr)
    worst = {}
    for seed in (1, 2):
        logs = [experiment("wheels-free", None, motors, seed=seed, friction=fr, duration=9.0),
                experiment("wheels-free", None, motors, seed=seed + 10, friction=fr, duration=9.0, added=1.5e-3)]
        idf = fit(logs)
        for k, v in idf.estimates.items():
            worst[k] = max(worst.get(k, 0.0), abs(v - truth[k]) / idf.stderr[k])
    assert max(worst.values()) < 3.0, worst


#: two hand-chosen motors and frictions of the wheels-free tests
MOTORS = (DCMotor(torque_constant=0.0105, emf_constant=0.0105, resistance=2.3),
          DCMotor(torque_constant=0.0118, emf_constant=0.0118, resistance=2.05))
FRICTION = (WheelFriction(0.012, 0.025), WheelFriction(0.008, 0.035))


@pytest.mark.parametrize("deadband", [0.05, 0.0])
def test_the_wheels_free_fit_gives_the_deadband(deadband, tmp_path):
    """A robot whose bridges have a 5 % duty deadband (the plant's, Realism.robot's imperfections):
    the wheels-free fit gives it within 3σ and 20 %, with every other estimate within 3σ of the
    truth; the default robot (no deadband) gives ≈ 0 and no bias elsewhere."""
    from mipctl import Realism
    from mipctl.realism import Imperfections

    rl = Realism.robot(imperfections=Imperfections(deadband=deadband)) if deadband else "robot"
    logs = [experiment("wheels-free", None, MOTORS, seed=3, friction=FRICTION, duration=9.0, realism=rl),
            experiment("wheels-free", None, MOTORS, seed=13, friction=FRICTION, duration=9.0, added=1.5e-3,
                       realism=rl)]
    idf = fit(logs)
    truth = {**robot_values(None, MOTORS, FRICTION), "deadband_r": deadband, "deadband_l": deadband}
    for s in "rl":
        est, err = idf.estimates[f"deadband_{s}"], idf.stderr[f"deadband_{s}"]
        assert abs(est - deadband) < 3.0 * err and abs(est - deadband) < 0.2 * 0.05, (s, est, err)
    worst = {k: abs(v - truth[k]) / idf.stderr[k] for k, v in idf.estimates.items()}
    assert max(worst.values()) < 3.0, worst
    (tmp_path / "motor.toml").write_text(motor_toml(idf))   # what the firmware is given
    comp = read_compensation(tmp_path / "motor.toml").deadband_comp
    assert (abs(comp - 0.05) < 0.01) if deadband else comp == 0.0
    assert "| deadband_r |" in report_markdown(idf, [])


def test_experiment_realism_and_its_refusals():
    """``realism=``: "robot" is the default's log; a Realism's imperfections act on the plant (the
    builder's 16.0 V pack sags under the motors and is read at 5 Hz to 5 mV); sensors and
    realism together, a realism without the robot's sensors, or not a realism: one clear error."""
    from mipctl import Realism
    from mipctl.errors import MipctlError

    base = experiment("wheels-free", duration=1.0, seed=4)
    pd.testing.assert_frame_equal(experiment("wheels-free", duration=1.0, seed=4, realism="robot"), base)
    v = experiment("wheels-free", duration=1.0, seed=4, realism=Realism.robot(imperfect=True))["vbat"].to_numpy()
    assert v[0] == 16.0 and 15.0 < v.min() < 15.99                      # at rest, then sagging (0.3 duty from 0.5 s)
    assert np.allclose(np.round(v / 0.005) * 0.005, v, atol=1e-9)      # the ADC's 5 mV
    steps = np.flatnonzero(np.diff(v))
    assert steps.size >= 2 and np.all(np.diff(steps) % 40 == 0)          # one reading per 40 samples (5 Hz)
    spin = experiment("spin", duration=0.5, seed=4, realism=Realism.robot(imperfect=True))   # the closed loop's
    assert 15.5 < spin["vbat"].min() <= spin["vbat"].max() <= 16.0   # the builder's 16.0 V pack (not 14.8 V)
    assert np.allclose(np.round(spin["vbat"] / 0.005) * 0.005, spin["vbat"])
    with pytest.raises(IdentifyError, match="realism and sensors: give one"):
        experiment("wheels-free", duration=1.0, realism="robot", sensors=FINE)
    with pytest.raises(IdentifyError, match="robot's sensors"):
        experiment("wheels-free", duration=1.0, realism="ideal")
    with pytest.raises(IdentifyError, match="must be a mipctl.Realism"):
        experiment("wheels-free", duration=1.0, realism=3)
    with pytest.raises(MipctlError, match="'robott'"):
        experiment("wheels-free", duration=1.0, realism="robott")


def test_compiled_prediction_equals_the_numpy_reference():
    sens = Sensors()
    for kind in EXPERIMENTS:
        log = experiment(kind, duration=1.0, seed=2)
        values = {k: np.array([v, 1.1 * v]) for k, v in robot_values().items()}
        values.update({k: np.array([v, v + 0.01]) for k, v in EXPERIMENTS[kind].nuisance_guess(log).items()})
        a = EXPERIMENTS[kind].predict(log, values, sens, compiled=True)
        b = EXPERIMENTS[kind].predict(log, values, sens, compiled=False)
        for c in EXPERIMENTS[kind].channels:
            assert np.allclose(a[c], b[c], rtol=1e-12, atol=1e-9), (kind, c)


def test_fit_refuses_bad_input():
    log = experiment("pendulum", duration=0.5)
    with pytest.raises(IdentifyError, match="known 'c_zz'"):
        fit([log], known={"c_zz": 0.1})
    with pytest.raises(IdentifyError, match="known 'M_b' = -1"):
        fit([log], known={"M_b": -1})
    bare = log.copy()
    bare.attrs["experiment"] = "tumble"
    with pytest.raises(IdentifyError, match="experiment 'tumble'"):
        fit([bare])
    with pytest.raises(IdentifyError, match="experiment 'swing'"):
        experiment("swing")


def _cli(argv, capsys):
    from mipctl.cli import main

    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def test_cli_identify_writes_the_files(tmp_path, capsys):
    a, b = tmp_path / "bare.csv", tmp_path / "mass.parquet"
    write_log(a, experiment("pendulum", duration=2.0, seed=1))
    write_log(b, experiment("pendulum", duration=2.0, seed=2, added=(0.5, 0.25)))
    rc, out, err = _cli(["identify", str(a), str(b), "--known", "M_b=3.9", "--out", str(tmp_path / "id")], capsys)
    assert rc == 0, err
    names = {p.name for p in (tmp_path / "id").iterdir()}
    assert names == {"params.toml", "motor.toml", "identification.json", "report.md", "fit_0.png", "fit_1.png"}
    p = Params.from_toml(tmp_path / "id" / "params.toml")
    assert abs(p.c_z / 0.1 - 1) < 0.01 and abs(p.I_y / 0.015 - 1) < 0.03 and p.M_b == 3.9
    report = (tmp_path / "id" / "report.md").read_text()
    assert "| c_z |" in report and "torque_constant_r" in report and "no log involves it" in report
    assert "c_z" in out and "not determined" in out


CLI_BAD = ["missing", "syntax", "value", "name", "degrees", "jump", "backwards", "out", "kind", "kinds", "conflict",
           "nokind", "balance-kt"]


@pytest.mark.parametrize("case", CLI_BAD)
def test_cli_identify_bad_input_is_one_line_and_exit_2(tmp_path, capsys, case):
    log = tmp_path / "log.csv"
    df = experiment("pendulum", duration=0.5)
    if case == "degrees":
        df = df.assign(gyro_y=np.degrees(df["gyro_y"]) * 100)
    if case == "jump":
        df = _set(df, "counts_r", 40, df["counts_r"].iloc[39] + 900)
    if case == "backwards":
        df = _set(df, "t", 50, df["t"].iloc[48])
    if case in ("nokind", "balance-kt"):
        df.attrs["experiment"] = ""
    write_log(log, df)
    (tmp_path / "file").write_text("")
    argv = {"missing": [str(tmp_path / "none.csv"), "--out", str(tmp_path / "o")],
            "syntax": [str(log), "--known", "M_b", "--out", str(tmp_path / "o")],
            "value": [str(log), "--known", "M_b=heavy", "--out", str(tmp_path / "o")],
            "name": [str(log), "--known", "mass=1.2", "--out", str(tmp_path / "o")],
            "degrees": [str(log), "--out", str(tmp_path / "o")],
            "jump": [str(log), "--out", str(tmp_path / "o")],
            "backwards": [str(log), "--out", str(tmp_path / "o")],
            "out": [str(log), "--out", str(tmp_path / "file")],
            "kind": [str(log), "--kind", "swing", "--out", str(tmp_path / "o")],
            "kinds": [str(log), "--kind", "pendulum,spin", "--out", str(tmp_path / "o")],
            "conflict": [str(log), "--kind", "spin", "--out", str(tmp_path / "o")],
            "nokind": [str(log), "--out", str(tmp_path / "o")],
            "balance-kt": [str(log), "--kind", "balance", "--separate-kt-ke", "--out", str(tmp_path / "o")]}[case]
    needle = {"missing": "none.csv", "syntax": "--known 'M_b'", "value": "not a number", "name": "known 'mass'",
              "degrees": "looks like °/s", "jump": "'counts_r' row 40: a jump", "backwards": "'t' row 50",
              "out": "--out", "kind": "--kind 'swing'", "kinds": "2 kinds for 1 logs",
              "conflict": "--kind says experiment 'spin', its metadata 'pendulum'", "nokind": "experiment ''",
              "balance-kt": "--separate-kt-ke"}[case]
    rc, out, err = _cli(["identify", *argv], capsys)
    assert rc == 2 and len(err.strip().splitlines()) == 1 and needle in err, err
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())
