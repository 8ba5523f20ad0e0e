"""Units on simulate's tables (one owner: the core's column lists), the compact unit-labelled files of
``Run.save`` / ``nanoauv simulate --out`` (``--log-every``), and ``nanoauv --version``."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import nanoauv
from nanoauv import _core
from nanoauv._api import RUN_TABLES
from nanoauv.tables import (
    TABLE_UNITS,
    check_every,
    check_output,
    read_table,
    split_header,
    unit_header,
    with_units,
)

ENV = dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(nanoauv.__file__).resolve().parent.parent),
                                                   *filter(None, [os.environ.get("PYTHONPATH")])]))


def cli(*args):
    return subprocess.run([sys.executable, "-m", "nanoauv.cli", *map(str, args)], capture_output=True, text=True,
                          env=ENV, timeout=120)


@pytest.fixture(scope="module")
def run():
    return nanoauv.simulate("zigzag", navigation="sins", seed=1, duration_s=30.0)


def test_every_table_carries_the_cores_units(run):
    core = _core.table_units()
    assert list(core) == ["truth", "reference", "imu", "mag", "depth", "usbl", "control", "estimate", "covariance",
                          "nis", "nees"]
    for name, units in core.items():
        df = getattr(run, name)
        assert df.attrs["units"] == units, name
        assert list(df.columns) == list(units), name  # a unit for every column, in column order
        assert dict(TABLE_UNITS[name]) == units
    assert run.truth.attrs["units"]["n"] == "m" and run.truth.attrs["units"]["psi"] == "rad"
    assert run.imu.attrs["units"]["fx"] == "m/s^2" and run.imu.attrs["units"]["wz"] == "rad/s"
    assert run.mag.attrs["units"]["mx"] == "T" and run.depth.attrs["units"]["pressure"] == "Pa"
    assert run.control.attrs["units"]["thrust_port"] == "N"
    assert run.covariance.attrs["units"]["std_u"] == "m/s"
    assert run.truth.iloc[::10].attrs["units"] == core["truth"]  # pandas carries attrs along


def test_headers_and_decimation(run, tmp_path):
    written = run.save(tmp_path / "full")
    assert [Path(w).name for w in written] == [f"{t}.csv" for t in TABLE_UNITS] + ["summary.json"]
    header = (tmp_path / "full" / "truth.csv").read_text().splitlines()[0]
    assert header.startswith("t [s],n [m],e [m],d [m],phi [rad],theta [rad],psi [rad],u [m/s]")
    every = 7
    run.save(tmp_path / "dec", every=every)
    for name in TABLE_UNITS:
        full, dec = getattr(run, name), read_table(tmp_path / "dec" / f"{name}.csv")
        assert len(dec) == math.ceil(len(full) / every), name
        assert dec.attrs["units"] == full.attrs["units"] and list(dec.columns) == list(full.columns)
        # rows 0, every, 2 every, ... to nine significant digits
        np.testing.assert_allclose(dec.to_numpy(), full.iloc[::every].to_numpy(), rtol=5e-9, atol=0)
    assert json.loads((tmp_path / "dec" / "summary.json").read_text())["log_every"] == every


def test_compact_files_keep_nine_significant_digits(run, tmp_path):
    run.save(tmp_path)
    back = read_table(tmp_path / "truth.csv")
    np.testing.assert_allclose(back.to_numpy(), run.truth.to_numpy(), rtol=5e-9, atol=0)
    assert back["t"].tolist()[:3] == [0.0, 0.01, 0.02]
    full_precision = len(run.truth.to_csv(index=False))
    compact = (tmp_path / "truth.csv").stat().st_size
    assert compact < 0.75 * full_precision, (compact, full_precision)


def test_unit_helpers():
    assert unit_header("n", "m") == "n [m]" and unit_header("crashed", None) == "crashed"
    assert split_header("fx [m/s^2]") == ("fx", "m/s^2") and split_header("crash_reason") == ("crash_reason", None)
    df = with_units(pd.DataFrame({"J": [1.0], "crashed": [False]}), {"J": "m", "other": "s"})
    assert df.attrs["units"] == {"J": "m", "crashed": "-"}  # given first, else by name ("-": flags, names)
    for bad in (0, -1, 1.5, True, "2", None):
        with pytest.raises(ValueError, match="every"):
            check_every(bad)
    assert check_every(3) == 3


def test_run_save_refuses_bad_arguments(run, tmp_path):
    with pytest.raises(ValueError, match="every"):
        run.save(tmp_path, every=0)
    with pytest.raises(ValueError, match="format"):
        run.save(tmp_path, format="xlsx")


def test_cli_simulate_out_with_log_every(tmp_path):
    r = cli("simulate", "lawnmower", "--duration", "20", "--navigation", "sins", "--out", tmp_path / "a" / "run",
            "--log-every", "10")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    names = [Path(w).name for w in out["written"]]
    assert names == [f"{t}.csv" for t in RUN_TABLES] + ["summary.json", "consistency.csv"]
    ref = nanoauv.simulate("lawnmower", navigation="sins", duration_s=20.0)
    truth = read_table(tmp_path / "a" / "run" / "truth.csv")
    assert len(truth) == math.ceil(len(ref.truth) / 10)
    np.testing.assert_allclose(truth.to_numpy(), ref.truth.iloc[::10].to_numpy(), rtol=5e-9)
    assert truth.attrs["units"] == ref.truth.attrs["units"]


def test_version_names_package_core_and_profiles():
    r = cli("--version")
    assert r.returncode == 0 and r.stderr == ""
    line = r.stdout.strip()
    assert "\n" not in line
    assert line.startswith(f"nanoauv {nanoauv.__version__} ")
    assert f"core nanoauv-core {_core.core_version()}" in line
    versions = _core.profile_versions()
    assert list(versions) == list(_core.profile_names())
    for name, v in versions.items():
        assert isinstance(v, int) and v >= 1
        digest = nanoauv.Config.profile(name).digest()[:12]
        assert f"{name} v{v} [config sha256 {digest}]" in line


def test_check_output(tmp_path):
    (tmp_path / "f").write_text("x")
    assert check_output(tmp_path / "new" / "deeper" / "e.csv", name="--out") == tmp_path / "new" / "deeper" / "e.csv"
    assert not (tmp_path / "new").exists()  # a check only: the writer creates the directories
    for path, directory, match in ((tmp_path / "f" / "e.csv", False, "not a directory"),
                                   (tmp_path, False, "is a directory"), (tmp_path / "f", True, "is a file"),
                                   ("", False, "empty")):
        with pytest.raises(ValueError, match=match):
            check_output(path, directory=directory, name="--out")


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root writes read-only directories")
def test_check_output_refuses_a_read_only_directory(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(ValueError, match="not writable"):
            check_output(ro / "sub" / "e.csv", name="--out")
    finally:
        ro.chmod(0o700)
