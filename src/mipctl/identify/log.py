"""The robot's log: one row per sample of the on-board loop, read and written checked.

Columns (units; ``docs/identification.md`` describes each):

========================  ========  ==========================================================
``t``                     s         sample time, strictly increasing, no gaps
``gyro_x/_y/_z``          rad/s     gyroscope, chassis axes (x forward, y left, z up the body)
``accel_x/_y/_z``         m/s²      accelerometer (specific force), chassis axes
``counts_r``, ``counts_l`` counts   encoder counters (integers, zero at the start)
``duty_r``, ``duty_l``    1         duty cycle commanded at ``t`` and held to the next row, [−1, 1]
``vbat``                  V         battery voltage
``armed`` (optional)      0/1       the motor driver enabled (0: outputs off, the motors coast)
``est_*`` (optional)      state     the on-board estimate (``est_alpha``, ``est_alpha_dot``,
                                    ``est_v``, ``est_theta_dot``)
``experiment`` (optional) text      the experiment's kind, the same in every row
========================  ========  ==========================================================

The experiment and its known loads travel with the data: in a CSV file as leading comment
lines ``# key = value``, in Parquet as the schema's metadata, in a DataFrame as ``df.attrs``;
a logger that cannot write metadata names the kind in an ``experiment`` column instead
(:func:`check_log` moves it into ``df.attrs``), and ``mipctl identify --kind`` names it on the
command line (:func:`with_kind`).
"""

from __future__ import annotations

import difflib
import io
import json
import math
from pathlib import Path

import numpy as np

from ..errors import IdentifyError
from ..fileio import Writer, write_file
from ..sensors import G0, Sensors

__all__ = ["COLUMNS", "OPTIONAL", "UNITS", "META", "GAP", "MAX_WHEEL_SPEED", "KIND_COLUMN", "read_log", "write_log",
           "check_log", "with_kind"]

COLUMNS = ("t", "gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z", "counts_r", "counts_l",
           "duty_r", "duty_l", "vbat")
OPTIONAL = ("armed", "est_alpha", "est_alpha_dot", "est_v", "est_theta_dot")
UNITS = {"t": "s", "gyro_x": "rad/s", "gyro_y": "rad/s", "gyro_z": "rad/s", "accel_x": "m/s²",
         "accel_y": "m/s²", "accel_z": "m/s²", "counts_r": "counts", "counts_l": "counts", "duty_r": "1",
         "duty_l": "1", "vbat": "V", "armed": "0/1", "est_alpha": "rad", "est_alpha_dot": "rad/s",
         "est_v": "m/s", "est_theta_dot": "rad/s"}
#: the optional text column that names the experiment (moved into ``df.attrs["experiment"]``)
KIND_COLUMN = "experiment"
#: metadata keys (``df.attrs``) and their defaults: the experiment and the known loads added for it
META = {"experiment": "", "added_mass": 0.0, "added_height": 0.0, "added_inertia": 0.0}
#: a step of time longer than GAP × the median step is a gap (a lost sample)
GAP = 1.5
#: the fastest a wheel can turn relative to the chassis [rad/s]: twice the default motor's free
#: speed at a full 4S battery (16.8 V: 50 rad/s); encoder counts that jump faster are a glitch
MAX_WHEEL_SPEED = 100.0


def _where(source: str) -> str:
    return f"log {source!r}"


def _meta(attrs) -> dict:
    out = dict(META)
    for key, value in dict(attrs).items():
        if key not in META:
            continue
        out[key] = str(value) if key == "experiment" else float(value)
    return out


def read_log(path, sensors: Sensors | None = None):
    """Read and check a log (CSV, or Parquet where pyarrow is installed).

    Parameters
    ----------
    path : str or Path
        A ``.csv`` or ``.parquet`` file in the log format (module docstring).
    sensors : Sensors, optional
        The robot's sensors (full scales, encoder resolution; default the robot preset's).

    Returns
    -------
    pandas.DataFrame
        The columns of the format (float; counts and ``armed`` as integers), its metadata
        in ``df.attrs``.

    Raises
    ------
    IdentifyError
        One line naming the file, the column and the row, and the rule (:func:`check_log`).
    """
    import pandas as pd

    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".csv", ".parquet"):
        raise IdentifyError(f"{_where(str(path))}: must end in .csv or .parquet")
    try:
        if suffix == ".csv":
            text = p.read_text(encoding="utf-8")
            lines = text.splitlines(keepends=True)
            head = [ln for ln in lines if ln.startswith("#")]
            body = "".join(ln for ln in lines if not ln.startswith("#"))
            attrs = {}
            for ln in head:
                key, sep, value = ln[1:].partition("=")
                if sep:
                    attrs[key.strip()] = value.strip()
            df = pd.read_csv(io.StringIO(body)) if body.strip() else pd.DataFrame()
        else:
            import pyarrow.parquet as pq

            table = pq.read_table(p)
            raw = (table.schema.metadata or {}).get(b"mipctl", b"{}")
            attrs = json.loads(raw.decode())
            df = table.to_pandas()
    except OSError as exc:
        raise IdentifyError(f"{_where(str(path))}: {exc.strerror or exc}") from None
    except (ValueError, UnicodeDecodeError) as exc:   # pandas' ParserError, pyarrow's ArrowInvalid
        raise IdentifyError(f"{_where(str(path))}: not a CSV/Parquet table ({str(exc).splitlines()[0]})") from None
    try:
        df.attrs.update(_meta(attrs))
    except ValueError:
        raise IdentifyError(f"{_where(str(path))}: metadata {attrs!r}: the added loads must be numbers") from None
    return check_log(df, str(path), sensors)


def write_log(path, df) -> str:
    """Write a log atomically (:mod:`mipctl.fileio`): ``.csv`` (metadata as ``# key = value``
    lines) or ``.parquet`` (metadata in the schema); returns the SHA-256 of the file."""
    p = Path(path)
    meta = _meta(df.attrs)
    if p.suffix.lower() == ".parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pandas(df, preserve_index=False)
        table = table.replace_schema_metadata({**(table.schema.metadata or {}), b"mipctl": json.dumps(meta).encode()})
        return write_file(p, Writer(lambda fh: pq.write_table(table, fh)))
    if p.suffix.lower() != ".csv":
        raise IdentifyError(f"{_where(str(path))}: must end in .csv or .parquet")

    def fn(fh):
        for key, value in meta.items():
            fh.write(f"# {key} = {value}\n")
        df.to_csv(fh, index=False, float_format="%.9g", lineterminator="\n")
    return write_file(p, Writer(fn, "text"))


def _columns(df, where: str) -> None:
    names = [str(c) for c in df.columns]
    for name in names:
        if name not in COLUMNS and name not in OPTIONAL and name != KIND_COLUMN:
            close = difflib.get_close_matches(name, COLUMNS + OPTIONAL, n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise IdentifyError(f"{where}: column {name!r} is not a column of the log format{hint}; "
                                f"expected {', '.join(COLUMNS)}")
    for name in COLUMNS:
        if name not in names:
            raise IdentifyError(f"{where}: column {name!r} missing (the log format has {', '.join(COLUMNS)})")
    if len(df) < 3:
        raise IdentifyError(f"{where}: {len(df)} rows: a log needs at least 3 samples")


def _numbers(df, where: str) -> dict[str, np.ndarray]:
    out = {}
    for name in [c for c in df.columns]:
        try:
            col = np.asarray(df[name], dtype=float)
        except (TypeError, ValueError):
            raise IdentifyError(f"{where}: column {name!r}: not numbers") from None
        bad = np.flatnonzero(~np.isfinite(col))
        if bad.size:
            raise IdentifyError(f"{where}: column {name!r} row {bad[0]}: {col[bad[0]]} (every value must be finite)")
        out[str(name)] = col
    return out


def _time(t: np.ndarray, where: str) -> None:
    step = np.diff(t)
    back = np.flatnonzero(step <= 0.0)
    if back.size:
        k = back[0] + 1
        raise IdentifyError(f"{where}: column 't' row {k}: {t[k]!r} s after {t[k - 1]!r} s (time must increase "
                            "from row to row)")
    med = float(np.median(step))
    gap = np.flatnonzero(step > GAP * med)
    if gap.size:
        k = gap[0] + 1
        raise IdentifyError(f"{where}: column 't' row {k}: a gap of {step[k - 1]:.6g} s (the median step is "
                            f"{med:.6g} s; a step may be at most {GAP:g} × the median)")


def check_log(df, source: str = "<DataFrame>", sensors: Sensors | None = None):
    """Check a log (a DataFrame in the log format) and return it with its dtypes set.

    Rules, each refused with one :class:`IdentifyError` line naming the column and the row
    (rows counted from 0, the first sample): every column of :data:`COLUMNS` present and no
    other than :data:`OPTIONAL`; every value finite; ``t`` increasing with no step longer
    than :data:`GAP` × the median step; counts whole numbers that change by at most
    :data:`MAX_WHEEL_SPEED` × Δt × cpr/2π + 1 per row; gyro values within the gyroscope's full
    scale (beyond it a log in °/s); a median |accelerometer| from 0.5 g to 2 g (about 1: a log
    in g); |duty| ≤ 1 (up to 100: percent); 0 < vbat ≤ 60 V (above 1000: mV); ``armed`` 0 or 1;
    an ``experiment`` column one name in every row and not another than the metadata's (it is
    moved into ``attrs["experiment"]``).
    """
    sensors = Sensors() if sensors is None else sensors
    where = _where(source)
    _columns(df, where)
    kind = _kind_column(df, where)
    if kind is not None:
        df = with_kind(df.drop(columns=KIND_COLUMN), kind, source, what=f"its column {KIND_COLUMN!r}")
    col = _numbers(df, where)
    _time(col["t"], where)
    dt = np.diff(col["t"])
    limit = MAX_WHEEL_SPEED * sensors.encoders.cpr / (2.0 * math.pi) * dt + 1.0
    for name in ("counts_r", "counts_l") + (("armed",) if "armed" in col else ()):
        frac = np.flatnonzero(col[name] != np.round(col[name]))
        if frac.size:
            raise IdentifyError(f"{where}: column {name!r} row {frac[0]}: {col[name][frac[0]]!r} is not a whole "
                                "number")
    for name in ("counts_r", "counts_l"):
        jump = np.flatnonzero(np.abs(np.diff(col[name])) > limit)
        if jump.size:
            k = jump[0] + 1
            raise IdentifyError(f"{where}: column {name!r} row {k}: a jump of {col[name][k] - col[name][k - 1]:g} "
                                f"counts in {dt[k - 1]:.6g} s (faster than {MAX_WHEEL_SPEED:g} rad/s at "
                                f"{sensors.encoders.cpr:g} counts per turn)")
    _units(col, where, sensors)
    out = df.copy()
    out.attrs = _meta(df.attrs)
    for name in col:
        out[name] = col[name].astype(np.int64) if name in ("counts_r", "counts_l", "armed") else col[name]
    return out


def _units(col: dict, where: str, sensors: Sensors) -> None:
    full = sensors.imu.gyro_range
    for name in ("gyro_x", "gyro_y", "gyro_z"):
        big = np.flatnonzero(np.abs(col[name]) > 1.001 * full)
        if big.size:
            k = big[0]
            raise IdentifyError(f"{where}: column {name!r} row {k}: |{col[name][k]:g}| rad/s is beyond the gyro's "
                                f"full scale {full:.3g} rad/s: looks like °/s (the log is in rad/s)")
    norm = float(np.median(np.sqrt(col["accel_x"] ** 2 + col["accel_y"] ** 2 + col["accel_z"] ** 2)))
    if not 0.5 * G0 <= norm <= 2.0 * G0:
        unit = "looks like g (the log is in m/s²)" if 0.5 <= norm <= 2.0 else "must be m/s²"
        raise IdentifyError(f"{where}: columns 'accel_x', 'accel_y', 'accel_z': the median |f| is {norm:.4g} "
                            f"(an IMU on a robot that is held or swings reads about {G0:.4g} m/s²): {unit}")
    for name in ("duty_r", "duty_l"):
        big = np.flatnonzero(np.abs(col[name]) > 1.0)
        if big.size:
            k = big[0]
            unit = ": looks like percent" if abs(col[name][k]) <= 100.0 else ""
            raise IdentifyError(f"{where}: column {name!r} row {k}: {col[name][k]:g} is outside [-1, 1]{unit}")
    bad = np.flatnonzero((col["vbat"] <= 0.0) | (col["vbat"] > 60.0))
    if bad.size:
        k = bad[0]
        unit = ": looks like mV" if col["vbat"][k] > 1000.0 else ""
        raise IdentifyError(f"{where}: column 'vbat' row {k}: {col['vbat'][k]:g} V is outside (0, 60] V{unit}")
    if "armed" in col:
        bad = np.flatnonzero((col["armed"] != 0.0) & (col["armed"] != 1.0))
        if bad.size:
            raise IdentifyError(f"{where}: column 'armed' row {bad[0]}: {col['armed'][bad[0]]:g} must be 0 or 1")


def _kind_column(df, where: str):
    """The kind named by the ``experiment`` column (None without one): one name in every row."""
    if KIND_COLUMN not in df.columns:
        return None
    values = [str(v).strip() for v in df[KIND_COLUMN]]
    other = [k for k, v in enumerate(values) if v != values[0]]
    if other:
        k = other[0]
        raise IdentifyError(f"{where}: column {KIND_COLUMN!r} row {k}: {values[k]!r} after {values[0]!r} in row 0 "
                            "(one experiment per log)")
    return values[0]


def with_kind(df, kind: str, source: str = "<DataFrame>", what: str = "--kind"):
    """The log ``df`` with its experiment set to ``kind`` (a copy), refused with one line naming
    the log where its metadata names another (``what``: where ``kind`` comes from)."""
    kind = str(kind).strip()
    have = str(df.attrs.get("experiment", "") or "")
    if have and kind != have:
        raise IdentifyError(f"{_where(source)}: {what} says experiment {kind!r}, its metadata {have!r}")
    out = df.copy()
    out.attrs = {**dict(df.attrs), "experiment": kind}
    return out
