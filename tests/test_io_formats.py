"""trajectory.mat and trajectory.parquet (issue 9 point 4): ``write_mat``, ``write_parquet``
and ``quasivel run --format``.

The files are read back with readers independent of the writers (``scipy.io.loadmat``; pyarrow's
Parquet and CSV readers, no pandas) and compared exactly with the Result's arrays and the CSV's columns.
"""

import json

import numpy as np
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest
import scipy.io as sio
from click.testing import CliRunner

import quasivel as qv
from quasivel.cli import main
from quasivel.io.mat import write_mat
from quasivel.io.parquet import write_parquet
from quasivel.io.formats import FORMATS, parse_formats
from quasivel.io.parquet import METADATA_KEY

ARRAYS = ("eta", "nu", "nu_d", "tau", "tau_cmd", "z")


@pytest.fixture(scope="module")
def result():
    """A short 6-DOF run with a saturating controller (tau differs from tau_cmd)."""
    return qv.simulate("case3", t_final=0.5, dt=0.01)


@pytest.fixture(scope="module")
def result3():
    """A 3-DOF run (other labels and units)."""
    ship = qv.load_vehicle("cybership2")
    gvc = qv.GVCController(ship, k_D=[5.0, 5.0, 5.0], k_I=[1.0, 1.0, 1.0], Lambda=[1.0, 1.0, 1.0])
    return qv.simulate(ship, gvc, qv.constant([0.2, 0.0, 0.05]), t_final=0.3, dt=0.01,
                       metadata={"scenario": "ship"})


def test_mat_round_trip_equals_the_result_exactly(result, tmp_path):
    path = write_mat(result, tmp_path / "r.mat")
    m = sio.loadmat(path)  # the raw MATLAB view: every variable 2-D
    K, n = result.nu.shape
    assert m["t"].shape == (K, 1) and m["lyapunov"].shape == (K, 1)
    np.testing.assert_array_equal(m["t"][:, 0], result.t)
    np.testing.assert_array_equal(m["lyapunov"][:, 0], result.lyapunov)
    for k in ARRAYS:
        assert m[k].shape == (K, n), k
        np.testing.assert_array_equal(m[k], getattr(result, k), err_msg=k)
    np.testing.assert_array_equal(m["quasi_velocity_energy"], result.quasi_velocity_energy)
    assert m["__header__"].startswith(b"MATLAB 5.0 MAT-file")


def test_mat_metadata_struct(result, result3, tmp_path):
    for r in (result, result3):
        md = sio.loadmat(write_mat(r, tmp_path / "r.mat"), simplify_cells=True)["metadata"]
        assert md["scenario"] == r.metadata["scenario"]
        assert md["vehicle"] == r.metadata["vehicle"] and md["controller"] == r.metadata["controller"]
        assert md["dt"] == r.metadata["dt"] and md["dof"] == r.dof and md["samples"] == len(r.t)
        assert md["quasivel_version"] == qv.__version__
        assert list(md["labels"]["nu"]) == list(r.labels)
        assert list(md["labels"]["tau"]) == list(r.columns())[1 + 3 * r.dof: 1 + 4 * r.dof]
        assert list(md["labels"]["eta"]) == list(r.columns())[1: 1 + r.dof]
        assert len(md["units"]["eta"]) == r.dof and md["units"]["t"] == "s" and md["units"]["lyapunov"] == "J"
        assert md["units"]["nu"][0] == "m/s" and md["units"]["nu"][-1] == "rad/s"
        assert md["units"]["tau"][0] == "N" and md["units"]["tau"][-1] == "N m"
        for k, v in r.metadata["gains"].items():
            np.testing.assert_array_equal(md["gains"][k], v)
        np.testing.assert_array_equal(md["plant_Upsilon"], r.metadata["plant_Upsilon"])


def test_parquet_has_exactly_the_csv_columns(result, tmp_path):
    table = pq.read_table(write_parquet(result, tmp_path / "r.parquet"))
    csv = pacsv.read_csv(result.to_csv(tmp_path / "r.csv"))
    cols = result.columns()
    assert table.column_names == list(cols) == csv.column_names
    for k, v in cols.items():
        np.testing.assert_array_equal(table.column(k).to_numpy(), v, err_msg=k)
        np.testing.assert_array_equal(table.column(k).to_numpy(), csv.column(k).to_numpy(), err_msg=k)
    meta = json.loads(table.schema.metadata[METADATA_KEY])
    assert meta["scenario"] == result.metadata["scenario"] and meta["quasivel_version"] == qv.__version__


def test_parse_formats():
    assert parse_formats("csv") == ("csv",)
    assert parse_formats(" Parquet,csv,mat") == FORMATS
    for bad, what in (("csv,xls", "unknown format 'xls'"), ("", "empty"), ("csv,", "empty"),
                      ("csv,mat,csv", "'csv' is given more than once")):  # as --controllers refuses a repeat
        with pytest.raises(qv.ArgumentError, match="--format") as exc:
            parse_formats(bad)
        assert what in str(exc.value) and "\n" not in str(exc.value)


def test_cli_writes_the_chosen_formats(tmp_path):
    out = tmp_path / "out"
    r = CliRunner().invoke(main, ["run", "case3", "--out", str(out), "--dt", "0.01", "--t-final", "0.3",
                                  "--no-plots", "--format", "parquet,mat"])
    assert r.exit_code == 0, r.output
    assert {p.name for p in out.glob("trajectory.*")} == {"trajectory.mat", "trajectory.parquet"}
    m = sio.loadmat(out / "trajectory.mat")
    table = pq.read_table(out / "trajectory.parquet")
    np.testing.assert_array_equal(m["t"][:, 0], table.column("t").to_numpy())
    np.testing.assert_array_equal(m["nu"][:, 0], table.column("u").to_numpy())
    np.testing.assert_array_equal(m["tau"][:, -1], table.column("N").to_numpy())

    default = tmp_path / "default"
    r = CliRunner().invoke(main, ["run", "case3", "--out", str(default), "--dt", "0.01", "--t-final", "0.3",
                                  "--no-plots"])
    assert r.exit_code == 0, r.output
    assert [p.name for p in default.glob("trajectory.*")] == ["trajectory.csv"]
    csv = pacsv.read_csv(default / "trajectory.csv")
    assert csv.column_names == table.column_names
    for k in csv.column_names:
        np.testing.assert_array_equal(csv.column(k).to_numpy(), table.column(k).to_numpy(), err_msg=k)


def test_cli_unknown_format_is_one_line(tmp_path):
    r = CliRunner().invoke(main, ["run", "case3", "--out", str(tmp_path / "o"), "--format", "csv,xlsx"])
    assert r.exit_code == 2
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and "--format" in lines[0] and "xlsx" in lines[0], r.output
    assert not (tmp_path / "o").exists()  # refused before any work


def test_a_diverged_run_keeps_its_samples_in_every_format(tmp_path):
    """As for the CSV, the samples logged before the failure are written in each chosen format."""
    from helpers import diverging_scenario

    out = tmp_path / "out"
    r = CliRunner().invoke(main, ["run", str(diverging_scenario(tmp_path)), "--out", str(out), "--no-plots",
                                  "--format", "csv,mat,parquet"])
    assert r.exit_code == 3, r.output
    csv = pacsv.read_csv(out / "trajectory.csv")
    m = sio.loadmat(out / "trajectory.mat")
    table = pq.read_table(out / "trajectory.parquet")
    assert 0 < csv.num_rows == table.num_rows == m["t"].shape[0]
    np.testing.assert_array_equal(m["t"][:, 0], csv.column("t").to_numpy())
    np.testing.assert_array_equal(table.column("u").to_numpy(), csv.column("u").to_numpy())
