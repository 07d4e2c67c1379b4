"""The sweep output directory under attack: tampered and corrupted chunks, two writers, a full
disk, OS errors, config errors caught before anything is written, pyarrow's dataset reader."""

import errno
import fcntl
import os
import subprocess
import tomllib
import uuid

import numpy as np
import pytest

from mipctl.cli import main
from mipctl.sweep import LOCK, MANIFEST, SweepError, parse_config, read_sweep, run_sweep

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")

CONFIG = """
[run]
duration = 0.05
tolerances = [0.5]
[sample]
chunk_size = 2
[initial]
x = [-1.0, 0.0, 1.0]
y = [0.0, 0.5]
"""


@pytest.fixture
def cfg():
    return parse_config(tomllib.loads(CONFIG))


@pytest.fixture
def done(cfg, tmp_path):
    out = tmp_path / "out"
    run_sweep(cfg, out, progress=False)
    return out, read_sweep(out)


def _same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])


def test_another_chunks_file_is_recomputed(cfg, done):
    """A valid chunk file holding another chunk's runs (copied over) is caught by its chunk index."""
    out, ref = done
    (out / "chunk-000002.parquet").write_bytes((out / "chunk-000000.parquet").read_bytes())
    warned = []
    rep = run_sweep(cfg, out, progress=False, on_warning=warned.append)
    assert rep.computed == [2] and len(warned) == 1
    assert "chunk-000002.parquet" in warned[0] and "holds chunk 0, not chunk 2" in warned[0]
    _same(read_sweep(out), ref)
    assert len(np.unique(read_sweep(out)["run"])) == 6


def test_altered_values_are_caught_by_the_checksum(cfg, done):
    """Garbage values that still parse (the old check read only the footer) fail the checksum,
    on resume and in read_sweep."""
    out, ref = done
    p = out / "chunk-000001.parquet"
    t = pq.read_table(p)
    meta = t.schema.metadata
    fx = t.column("final_x").to_numpy().copy()
    fx[0] = 3.25e13
    t = t.set_column(t.column_names.index("final_x"), "final_x", pa.array(fx)).replace_schema_metadata(meta)
    pq.write_table(t, p)
    with pytest.raises(SweepError, match="chunk-000001.parquet: contents do not match"):
        read_sweep(out)
    warned = []
    assert run_sweep(cfg, out, progress=False, on_warning=warned.append).computed == [1]
    assert "checksum" in warned[0]
    _same(read_sweep(out), ref)


@pytest.mark.parametrize("where", [0.3, 0.5, 0.7])
def test_flipped_bytes_are_recomputed(cfg, done, where):
    out, ref = done
    p = out / "chunk-000000.parquet"
    b = bytearray(p.read_bytes())
    i = int(where * len(b))
    b[i:i + 8] = bytes(x ^ 0xFF for x in b[i:i + 8])
    p.write_bytes(bytes(b))
    warned = []
    assert run_sweep(cfg, out, progress=False, on_warning=warned.append).computed == [0]
    assert len(warned) == 1 and "chunk-000000.parquet" in warned[0]
    _same(read_sweep(out), ref)


def test_a_second_writer_is_refused(cfg, tmp_path):
    out = tmp_path / "locked"
    out.mkdir()
    with open(out / LOCK, "w") as fh:  # another open file description: flock conflicts as between processes
        fcntl.flock(fh, fcntl.LOCK_EX)
        fh.write("12345")
        fh.flush()
        with pytest.raises(SweepError, match=r"another sweep \(pid 12345\) is writing to it"):
            run_sweep(cfg, out, progress=False)
        assert not (out / MANIFEST).exists()
    run_sweep(cfg, out, progress=False)  # released: runs
    assert len(read_sweep(out)["run"]) == 6


def test_two_processes_one_refused(cfg, tmp_path):
    """A real second process while the first holds the lock: one clear line, exit 2."""
    cfg_file = tmp_path / "c.toml"
    cfg_file.write_text(CONFIG)
    out = tmp_path / "two"
    out.mkdir()
    with open(out / LOCK, "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        p = subprocess.run(["mipctl", "sweep", str(cfg_file), "--out", str(out), "--no-progress"],
                           capture_output=True, text=True)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1
    assert "another sweep" in p.stderr and "Traceback" not in p.stderr


def test_pyarrow_dataset_reads_the_directory(done):
    import pyarrow.dataset as ds

    out, ref = done
    assert (out / MANIFEST).exists() and (out / LOCK).exists()
    table = ds.dataset(out, format="parquet").to_table()
    assert table.num_rows == 6
    np.testing.assert_array_equal(np.sort(table.column("run").to_numpy()), ref["run"])


# ------------------------------------------------------------------------------------ full disk
@pytest.fixture
def tiny_disk(tmp_path, monkeypatch):
    """A 64 kB tmpfs when this machine allows mounting one, else the writes of mipctl.fileio
    patched to fail as a full disk does once they add up to more than 64 kB."""
    from mipctl import fileio

    d = tmp_path / f"tiny-{uuid.uuid4().hex[:6]}"
    d.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(d)],
                             capture_output=True).returncode == 0
    if not mounted:
        real, used = fileio.OPS.write, [0]

        def write(fd, data):
            used[0] += len(data)
            if used[0] > 64_000:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            return real(fd, data)
        monkeypatch.setattr(fileio.OPS, "write", write)
    yield d
    if mounted:
        subprocess.run(["umount", "-l", str(d)], check=False)


BIG = CONFIG.replace("chunk_size = 2", "chunk_size = 1").replace("x = [-1.0, 0.0, 1.0]",
                                                                 "x = {min = -1.0, max = 1.0, num = 40}")


def test_full_disk_is_one_line_and_leaves_no_temp_files(tiny_disk, tmp_path, capsys):
    cfg_file = tmp_path / "big.toml"
    cfg_file.write_text(BIG)
    out = tiny_disk / "s"
    assert main(["sweep", str(cfg_file), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "No space left on device" in err[0] and ".parquet" in err[0]
    assert not [p for p in out.iterdir() if ".tmp" in p.name]
    # the chunks written before the disk filled are complete and read back
    cols = read_sweep(out)
    assert 0 < len(cols["run"]) < 80


def test_full_disk_at_the_manifest(tiny_disk, tmp_path, capsys, monkeypatch):
    from mipctl import fileio

    cfg_file = tmp_path / "c.toml"
    cfg_file.write_text(CONFIG)
    out = tiny_disk / "m"
    out.mkdir()
    real_create, real_write, manifest_fds = fileio.OPS.create, fileio.OPS.write, set()

    def create(path):
        fd = real_create(path)
        if MANIFEST in path:
            manifest_fds.add(fd)
        return fd

    def write(fd, data):   # a manifest larger than what is left on the disk
        if fd in manifest_fds:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write(fd, data)
    monkeypatch.setattr(fileio.OPS, "create", create)
    monkeypatch.setattr(fileio.OPS, "write", write)
    assert main(["sweep", str(cfg_file), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and MANIFEST in err[0] and "No space left" in err[0]
    assert [p.name for p in out.iterdir()] == [LOCK]  # no temporary manifest left behind


def test_unwritable_directory_is_one_line(cfg, tmp_path, capsys):
    cfg_file = tmp_path / "c.toml"
    cfg_file.write_text(CONFIG)
    assert main(["sweep", str(cfg_file), "--out", "/proc/nope", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "/proc/nope" in err[0]



def test_out_that_is_a_file_one_rule_for_the_api_and_every_command(tmp_path, capsys):
    """One check of output directories (mipctl.fileio.check_out_dir, which the commands use):
    one OutputError from the API, a one-line error (exit code 2) from ``mipctl sweep``."""
    from mipctl import OutputError
    from mipctl.commands import common
    from mipctl.fileio import check_out_dir

    assert common.check_out_dir is check_out_dir
    f = tmp_path / "a_file"
    f.write_text("x")
    with pytest.raises(OutputError, match=r"^--dir '.*a_file': exists and is not a directory$"):
        check_out_dir(f, "--dir")
    with pytest.raises(OutputError, match=r"^--out '.*a_file': exists and is not a directory$"):
        run_sweep(parse_config(tomllib.loads(CONFIG)), f, progress=False)
    assert check_out_dir(tmp_path / "new" / "d") == tmp_path / "new" / "d" and (tmp_path / "new" / "d").is_dir()
    cfg_file = tmp_path / "c.toml"
    cfg_file.write_text(CONFIG)
    assert main(["sweep", str(cfg_file), "--out", str(f), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"--out {str(f)!r}: exists and is not a directory" in err[0]


# ------------------------------------------------------------------------------------ config
@pytest.mark.parametrize("text, needle", [
    ("[run]\ncontrol_period = 0.0015\n[initial]\nx = [0.0, 1.0]", "sampling.period = 0.0015"),
    ("[run]\ncontroller = 'bogus'\n[initial]\nx = [0.0, 1.0]", "controller = 'bogus'"),
    ("[run]\ncontroller = 'posture'\nstage = 'homing'\n[initial]\nx = [0.0, 1.0]", "[run] stage: only for"),
    ("[run]\ncontroller = 'lqr'\n[initial]\nx = [0.0, 1.0]\n[gains]\nk5 = 0.1", "[gains] k5"),
    ("", "nothing to sweep"),
    ("[run]\nduration = 2.0\n[initial]\nx = 1.0", "nothing to sweep"),
    ("[run]\nnoise_seed = 3\n[initial]\nx = [0.0, 1.0]", "noise_seed: only with noise_std"),
])
def test_config_errors_before_anything_is_written(tmp_path, capsys, text, needle):
    with pytest.raises(SweepError) as info:
        parse_config(tomllib.loads(text))
    assert needle in str(info.value) and "\n" not in str(info.value)
    f = tmp_path / "bad.toml"
    f.write_text(text)
    out = tmp_path / "never"
    assert main(["sweep", str(f), "--out", str(out), "--no-progress"]) == 2
    assert needle in capsys.readouterr().err
    assert not out.exists()  # the manifest was never written: the corrected config is not "a different config"
