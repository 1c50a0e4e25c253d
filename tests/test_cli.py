"""The ``quasivel`` command line: outputs of good runs, and one-line errors for bad input.

Most cases go through ``click.testing.CliRunner`` against ``quasivel.cli.main``;
a few run the real program in a subprocess (``python -m quasivel.cli``) to see
exactly what a user sees: a non-zero exit code and a single stderr line
``quasivel: error: <file>: key '<key>': <problem>``, never a traceback.
"""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import quasivel
from helpers import builtin_dict, diverging_scenario, write
from quasivel.cli import main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
HEADER_6DOF = "t,x,y,z,phi,theta,psi,u,v,w,p,q,r,u_d,v_d,w_d,p_d,q_d,r_d,X,Y,Z,K,M,N,L,K1,K2,K3,K4,K5,K6"
HEADER_3DOF = "t,x,y,psi,u,v,r,u_d,v_d,r_d,X,Y,N,L,K1,K2,K3"
AXIS_KEYS = ("iae", "rms_last_10s", "max_abs_error_after_5s", "max_abs_error_after_10s",
             "max_abs_error_after_20s", "max_abs_error_after_30s", "max_abs_tau", "saturated_fraction")
FIGURES = ("desired_velocities.png", "velocity_errors.png", "control.png", "quasi_velocity_energy.png")


# --------------------------------------------------------------------------- helpers






def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def assert_one_line_error(exit_code, stdout, stderr, *must_contain, code=None):
    """Non-zero exit, a single stderr line 'quasivel: error: ...' containing the given strings, no traceback."""
    assert exit_code != 0, f"exit code 0; stdout={stdout!r}"
    if code is not None:
        assert exit_code == code, f"exit code {exit_code}, expected {code}; stderr={stderr!r}"
    assert "Traceback" not in stderr and "Traceback" not in stdout
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, f"stderr is not one line: {stderr!r}"
    assert lines[0].startswith("quasivel: error: "), lines[0]
    for s in must_contain:
        assert str(s) in lines[0], f"{s!r} not in {lines[0]!r}"


def run_program(*args, cwd=None):
    """The real command line in a fresh interpreter."""
    env = {**os.environ, "MPLBACKEND": "Agg"}
    return subprocess.run([sys.executable, "-m", "quasivel.cli", *map(str, args)], capture_output=True,
                          text=True, env=env, cwd=cwd, timeout=120)


def read_csv(path: Path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


# --------------------------------------------------------------------------- malformed vehicles
def _vehicle(**changes):
    d = builtin_dict("vehicles", "underwater_250")
    for k, v in changes.items():
        if v is None:
            del d[k]
        else:
            d[k] = v
    return d


def _am(i, j, value):
    d = _vehicle()
    d["added_mass"][i][j] = value
    return d


BAD_VEHICLES = {
    # id: (vehicle-file contents, key, word of the problem)
    "unknown-key": (_vehicle(mas=1), "mas", "unknown key"),
    "missing-mass": (_vehicle(mass=None), "mass", "missing"),
    "mass-zero": (_vehicle(mass=0.0), "mass", "> 0"),
    "mass-nan": (_vehicle(mass=math.nan), "mass", "finite"),
    "mass-word": (_vehicle(mass="heavy"), "mass", "number"),
    "added-mass-5x5": (_vehicle(added_mass=np.eye(5).tolist()), "added_mass", "6x6"),
    "r_g-2-entries": (_vehicle(r_g=[0.0, 0.0]), "r_g", "3 entries"),
    "not-symmetric": (_am(0, 1, 50.0), "added_mass", "not symmetric"),
    "indefinite": (_am(2, 2, -5000.0), "added_mass", "not positive definite"),
    "damping-not-psd": (_vehicle(linear_damping=[14.0, 13.0, -1.0, 13.0, 15.0, 5.0]), "linear_damping",
                        "positive semi-definite"),
    "tau_max-zero": (_vehicle(tau_max=[0.0] * 6), "tau_max", "> 0"),
    "dof-4": (_vehicle(dof=4), "dof", "3 or 6"),
}


def _scenario_with_vehicle(tmp_path: Path, vehicle_contents) -> tuple[Path, Path]:
    vpath = write(tmp_path / "myboat.toml", vehicle_contents)
    s = builtin_dict("scenarios", "case3")
    s["vehicle"] = "myboat.toml"
    return write(tmp_path / "scenario.toml", s), vpath


@pytest.mark.parametrize("case", list(BAD_VEHICLES), ids=list(BAD_VEHICLES))
def test_run_with_malformed_vehicle(tmp_path, case):
    contents, key, word = BAD_VEHICLES[case]
    scen, vpath = _scenario_with_vehicle(tmp_path, contents)
    out = tmp_path / "out"
    r = invoke("run", scen, "--out", out, "--dt", "0.05", "--t-final", "1")
    assert_one_line_error(r.exit_code, r.stdout, r.stderr, vpath, f"'{key}'", word, code=2)
    assert isinstance(r.exception, SystemExit)
    assert r.stdout == ""
    assert not (out / "trajectory.csv").exists()


def test_run_with_vehicle_file_syntax_error(tmp_path):
    scen, vpath = _scenario_with_vehicle(tmp_path, "dof = 6\nmass = = 250\n")
    r = invoke("run", scen, "--out", tmp_path / "out")
    assert_one_line_error(r.exit_code, r.stdout, r.stderr, vpath, "not valid TOML", "line 2", code=2)


BAD_SCENARIOS = {
    "unknown-key": (lambda d: d.__setitem__("t_finale", 3.0), "t_finale", "unknown key"),
    "gain-zero": (lambda d: d["controller"].__setitem__("k_D", [10, 10, 10, 0, 10, 10]), "controller.k_D", "> 0"),
    "controller-type": (lambda d: d["controller"].__setitem__("type", "lqr"), "controller.type", "gvc"),
    "saturate": (lambda d: d["controller"].__setitem__("saturate", True), "controller.saturate", "tau_max"),
    "vehicle-name": (lambda d: d.__setitem__("vehicle", "submarine"), "vehicle", "submarine"),
    "eta0-length": (lambda d: d.__setitem__("eta0", [0.0, 0.0]), "eta0", "6"),
    "t_final": (lambda d: d.__setitem__("t_final", 1.0005), "t_final", "whole number"),
}


@pytest.mark.parametrize("case", list(BAD_SCENARIOS), ids=list(BAD_SCENARIOS))
def test_run_with_malformed_scenario(tmp_path, case):
    edit, key, word = BAD_SCENARIOS[case]
    d = builtin_dict("scenarios", "case3")
    edit(d)
    scen = write(tmp_path / "scenario.toml", d)
    r = invoke("run", scen, "--out", tmp_path / "out")
    assert_one_line_error(r.exit_code, r.stdout, r.stderr, scen, f"'{key}'", word, code=2)


def test_run_missing_scenario_file(tmp_path):
    path = tmp_path / "nope.toml"
    r = invoke("run", path, "--out", tmp_path / "out")
    assert_one_line_error(r.exit_code, r.stdout, r.stderr, path, "not found", code=2)


@pytest.mark.parametrize("case", ["not-symmetric", "indefinite", "unknown-key", "mass-zero"])
def test_show_malformed_vehicle(tmp_path, case):
    contents, key, word = BAD_VEHICLES[case]
    vpath = write(tmp_path / "boat.toml", contents)
    r = invoke("show", vpath)
    assert_one_line_error(r.exit_code, r.stdout, r.stderr, vpath, f"'{key}'", word, code=2)
    assert r.stdout == ""


def test_show_unknown_vehicle_name():
    r = invoke("show", "submarine")
    assert_one_line_error(r.exit_code, r.stdout, r.stderr, "submarine", "underwater_250", code=2)


# --------------------------------------------------------------------------- real subprocesses
def test_program_run_malformed_vehicle_subprocess(tmp_path):
    contents, key, word = BAD_VEHICLES["not-symmetric"]
    scen, vpath = _scenario_with_vehicle(tmp_path, contents)
    p = run_program("run", scen, "--out", tmp_path / "out", "--dt", "0.05", "--t-final", "1")
    assert_one_line_error(p.returncode, p.stdout, p.stderr, vpath, "'added_mass'", "not symmetric",
                          "Remark 1", code=2)
    assert p.stdout == ""


def test_program_show_malformed_vehicle_subprocess(tmp_path):
    vpath = write(tmp_path / "boat.toml", BAD_VEHICLES["mass-zero"][0])
    p = run_program("show", vpath)
    assert_one_line_error(p.returncode, p.stdout, p.stderr, vpath, "'mass'", "> 0", code=2)


def test_program_gain_error_subprocess(tmp_path):
    d = builtin_dict("scenarios", "case3")
    d["controller"]["k_I"] = [10, 10, 10, 10, 10, -1]
    scen = write(tmp_path / "scenario.toml", d)
    p = run_program("run", scen, "--out", tmp_path / "out")
    assert_one_line_error(p.returncode, p.stdout, p.stderr, scen, "'controller.k_I'", "> 0", code=2)


def test_program_show_builtin_subprocess():
    p = run_program("show", "cybership2")
    assert p.returncode == 0, p.stderr
    assert "M = M_RB + M_A" in p.stdout and p.stderr == ""


# --------------------------------------------------------------------------- listings
def test_show_builtin_vehicle_prints_M_Upsilon_N():
    r = invoke("show", "underwater_250")
    assert r.exit_code == 0, r.output
    out = r.stdout
    v = quasivel.load_vehicle("underwater_250")
    for s in ("underwater_250", "6 DOF", "M = M_RB + M_A", "Upsilon", "N = ", "positive definite"):
        assert s in out
    assert f"{v.M[0, 0]:g}" in out  # 354.649 = 250 + 104.649
    assert f"{v.M[2, 2]:g}" in out  # 741.164
    assert f"{v.N[0]:g}" in out


def test_vehicles_lists_the_three_builtins():
    r = invoke("vehicles")
    assert r.exit_code == 0, r.output
    lines = r.stdout.strip().splitlines()
    assert [line.split()[0] for line in lines] == ["airship_as500", "bluerov2_heavy", "cybership2",
                                                   "cybership2_published", "hovercraft", "rexrov", "underwater_250"]
    assert [line.split()[1:3] for line in lines] == [["6", "DOF"], ["6", "DOF"], ["3", "DOF"], ["3", "DOF"],
                                                     ["3", "DOF"], ["6", "DOF"], ["6", "DOF"]]


def test_scenarios_lists_case1_to_3():
    r = invoke("scenarios")
    assert r.exit_code == 0, r.output
    lines = r.stdout.strip().splitlines()
    names = [line.split()[0] for line in lines]
    assert names == sorted(names) and {"case1", "case2", "case3", "case3_vertical"} <= set(names)
    assert all(len(line.split()) > 3 for line in lines)  # each with its description


# --------------------------------------------------------------------------- good runs
def test_run_case3_end_to_end(tmp_path):
    out = tmp_path / "case3"
    r = invoke("run", "case3", "--out", out, "--dt", "0.01")
    assert r.exit_code == 0, r.output
    assert "case3" in r.stdout
    text = (out / "trajectory.csv").read_text()
    assert text.splitlines()[0] == HEADER_6DOF
    header, data = read_csv(out / "trajectory.csv")
    assert data.shape == (round(60 / 0.01) + 1, len(header))
    np.testing.assert_allclose(data[:, 0], 0.01 * np.arange(6001), atol=1e-9)
    assert np.all(np.isfinite(data))
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "ok"
    assert list(s["axes"]) == ["u", "v", "w", "p", "q", "r"]
    for axis in s["axes"].values():
        for k in AXIS_KEYS:
            assert isinstance(axis[k], float), k
    assert isinstance(s["final_lyapunov"], float) and s["final_lyapunov"] >= 0.0
    assert s["final_lyapunov"] == pytest.approx(data[-1, header.index("L")], rel=1e-12)
    assert s["axes"]["u"]["max_abs_tau"] == pytest.approx(np.max(np.abs(data[:, header.index("X")])), rel=1e-12)
    for name in FIGURES:
        blob = (out / name).read_bytes()
        assert blob[:8] == PNG_MAGIC and len(blob) > 1000, name


def _three_dof(tmp_path: Path) -> Path:
    return write(tmp_path / "planar.toml", {
        "name": "planar", "vehicle": "cybership2", "t_final": 2.0, "dt": 0.01,
        "controller": {"type": "gvc", "k_D": [5.0, 5.0, 5.0], "k_I": [2.0, 2.0, 2.0], "Lambda": [1.0, 1.0, 1.0]},
        "reference": {"type": "paper39"},
    })


def test_run_three_dof_scenario(tmp_path):
    out = tmp_path / "out"
    r = invoke("run", _three_dof(tmp_path), "--out", out, "--no-plots")
    assert r.exit_code == 0, r.output
    assert (out / "trajectory.csv").read_text().splitlines()[0] == HEADER_3DOF
    header, data = read_csv(out / "trajectory.csv")
    assert data.shape == (201, 17)
    s = json.loads((out / "summary.json").read_text())
    assert list(s["axes"]) == ["u", "v", "r"]
    assert not any((out / f).exists() for f in FIGURES)  # --no-plots


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper") / "paper"
    r = invoke("paper", "--out", out, "--dt", "0.01", "--no-plots")
    return r, out


def test_paper_writes_three_cases_and_report(paper_run):
    r, out = paper_run
    assert r.exit_code == 0, r.output
    for case in ("case1", "case2", "case3"):
        assert (out / case / "trajectory.csv").read_text().splitlines()[0] == HEADER_6DOF
        assert json.loads((out / case / "summary.json").read_text())["status"] == "ok"
        _, data = read_csv(out / case / "trajectory.csv")
        assert data.shape[0] == 6001
    report = (out / "report.md").read_text()
    rows = [line for line in report.splitlines() if line.startswith("|")]
    assert rows[0].startswith("| case |") and set(rows[1]) <= set("|-")
    for n in ("1", "2", "3"):
        assert any(line.startswith(f"| {n} |") for line in rows[2:]), f"no table row for case {n}"
    assert "claims hold" in r.stdout


def _cells(row: str) -> list[str]:
    """Cells of a markdown table row, splitting on pipes that are not escaped as ``\\|``."""
    cells, cur, i = [], "", 0
    body = row.strip()[1:-1]
    while i < len(body):
        if body[i] == "\\" and i + 1 < len(body) and body[i + 1] == "|":
            cur += "\\|"
            i += 2
            continue
        if body[i] == "|":
            cells.append(cur)
            cur = ""
        else:
            cur += body[i]
        i += 1
    return cells + [cur]


def test_paper_report_table_is_well_formed(paper_run):
    """Every row of the claims table has as many cells as its header (a '|' inside a cell must be escaped)."""
    _, out = paper_run
    rows = [line for line in (out / "report.md").read_text().splitlines() if line.startswith("|")]
    width = len(_cells(rows[0]))
    assert width >= 4 and len(_cells(rows[1])) == width
    bad = [row for row in rows[2:] if len(_cells(row)) != width]
    assert not bad, f"{len(bad)} rows do not have the header's {width} cells, e.g. {bad[0]!r}"


# --------------------------------------------------------------------------- failing runs


def test_diverging_run_exit_3_and_keeps_partial_results(tmp_path):
    out = tmp_path / "out"
    r = invoke("run", diverging_scenario(tmp_path), "--out", out)
    assert_one_line_error(r.exit_code, r.stdout, r.stderr, "diverged", "t = ", "nu[", code=3)
    header, data = read_csv(out / "trajectory.csv")
    assert ",".join(header) == HEADER_6DOF
    assert data.shape[0] >= 1 and np.all(np.isfinite(data))
    np.testing.assert_allclose(data[:, 0], 0.5 * np.arange(data.shape[0]))
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "diverged"
    assert s["time"] > data[-1, 0]
    assert f"t = {s['time']:.6g} s" in s["message"] and f"t = {s['time']:.6g} s" in r.stderr


def test_program_diverging_run_subprocess(tmp_path):
    out = tmp_path / "out"
    p = run_program("run", diverging_scenario(tmp_path), "--out", out)
    assert_one_line_error(p.returncode, p.stdout, p.stderr, "diverged", code=3)
    assert json.loads((out / "summary.json").read_text())["status"] == "diverged"


def test_diverging_run_message_names_the_scenario_file(tmp_path):
    """The rule asks for the file in every message, a diverged run included."""
    scen = diverging_scenario(tmp_path)
    r = invoke("run", scen, "--out", tmp_path / "out")
    assert_one_line_error(r.exit_code, r.stdout, r.stderr, scen, "diverged", code=3)


def test_unwritable_out(tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("not a directory")
    out = afile / "sub"
    r = invoke("run", "case3", "--out", out, "--dt", "0.05", "--t-final", "1", "--no-plots")
    assert_one_line_error(r.exit_code, r.stdout, r.stderr, out, code=2)
    assert isinstance(r.exception, SystemExit)
    assert afile.read_text() == "not a directory"


def test_program_unwritable_out_subprocess(tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("x")
    p = run_program("paper", "--out", afile / "sub", "--dt", "0.05", "--t-final", "1", "--no-plots")
    assert_one_line_error(p.returncode, p.stdout, p.stderr, afile / "sub", code=2)


@pytest.mark.parametrize("opt, value", [("--dt", "-1"), ("--dt", "0"), ("--t-final", "-5"), ("--dt", "abc")])
def test_non_positive_step_is_a_usage_error(tmp_path, opt, value):
    out = tmp_path / "out"
    r = invoke("run", "case3", "--out", out, opt, value)
    assert r.exit_code == 2
    assert r.stderr.startswith("quasivel: error: ") and f"Invalid value for '{opt}'" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "--help" in r.stderr
    assert "Traceback" not in r.output
    assert not out.exists()


def test_override_not_multiple_is_reported(tmp_path):
    r = invoke("run", "case3", "--out", tmp_path / "out", "--dt", "0.007", "--t-final", "1")
    assert_one_line_error(r.exit_code, r.stdout, r.stderr, "'t_final'", "whole number", code=2)


# --------------------------------------------------------------------------- compare --controllers
@pytest.mark.parametrize("value, words", [
    ("", ["no controller given", "gvc, slotine_li"]),
    (" , ", ["empty name"]),
    ("gvc,,pid", ["empty name", "entry 2"]),
    ("gvc,", ["empty name"]),
    ("gvc,lqg", ["unknown controller 'lqg'", "known: gvc"]),
    ("pid,gvc,pid", ["'pid' is given twice"]),
])
def test_compare_bad_controller_list_is_one_line(tmp_path, value, words):
    out = tmp_path / "cmp"
    r = invoke("compare", "case3", "--out", out, "--controllers", value, "--dt", "0.05", "--t-final", "1")
    assert_one_line_error(r.exit_code, r.stdout, r.stderr, "--controllers", *words, code=2)
    assert r.stdout == "" and not out.exists()  # nothing run, no empty metrics.csv


def test_compare_controllers_with_spaces_are_accepted(tmp_path):
    r = invoke("compare", "case3", "--out", tmp_path / "cmp", "--controllers", " gvc , pid ", "--dt", "0.05",
               "--t-final", "1", "--no-plots")
    assert r.exit_code == 0, r.output
    lines = (tmp_path / "cmp" / "metrics.csv").read_text().splitlines()
    assert [line.split(",")[0] for line in lines[1:]] == ["gvc", "pid"]


# --------------------------------------------------------------------------- compare: settle max inf explained
def _still_scenario(tmp_path: Path) -> Path:
    """Case 3 with a zero reference from rest: the errors (from buoyancy only) stay small and settle."""
    d = builtin_dict("scenarios", "case3")
    d["name"] = "still"
    d["reference"] = {"type": "constant", "values": [0.0] * 6}
    return write(tmp_path / "still.toml", d)


def _settle_max(out: Path) -> list[float]:
    with open(out / "metrics.csv", newline="") as f:
        return [float(row["settling_time_max"]) for row in csv.DictReader(f) if row["status"] == "ok"]


@pytest.mark.parametrize("scenario", ["case3", "still"])
def test_compare_explains_settle_max_inf_where_it_prints_it(tmp_path, scenario):
    scen = "case3" if scenario == "case3" else _still_scenario(tmp_path)
    out = tmp_path / "cmp"
    r = invoke("compare", scen, "--out", out, "--controllers", "gvc,pid", "--dt", "0.05", "--t-final", "3",
               "--no-plots")
    assert r.exit_code == 0, r.output
    settle = _settle_max(out)
    printed_inf = any(line.split()[1] == "ok" and line.split()[4] == "inf"
                      for line in r.stdout.splitlines()[1:] if len(line.split()) > 4)
    footnote = [line for line in r.stdout.splitlines() if line.startswith("settle max inf:")]
    assert printed_inf == any(math.isinf(s) for s in settle)
    if scenario == "case3":  # 3 s is too short to settle from case 3's initial error
        assert printed_inf and len(footnote) == 1
        assert "settling band" in footnote[0] and "0.02 m/s" in footnote[0] and "metrics.csv" in footnote[0]
    else:
        assert len(settle) == 2 and all(math.isfinite(s) for s in settle) and not footnote


# --------------------------------------------------------------------------- --log-every
def test_run_log_every_decimates_the_log(tmp_path):
    out = tmp_path / "run"
    r = invoke("run", "case3", "--out", out, "--dt", "0.01", "--t-final", "2.05", "--log-every", "10", "--no-plots")
    assert r.exit_code == 0, r.output
    _, data = read_csv(out / "trajectory.csv")
    np.testing.assert_allclose(data[:, 0], np.append(0.1 * np.arange(21), 2.05), atol=1e-9)  # last always logged


@pytest.mark.parametrize("value", ["0", "-3", "2.5", "x"])
def test_log_every_must_be_a_positive_int(tmp_path, value):
    for cmd in (["run", "case3"], ["compare", "case3"], ["paper"]):
        r = invoke(*cmd, "--out", tmp_path / "o", "--log-every", value)
        assert r.exit_code == 2 and "'--log-every'" in r.stderr and "Traceback" not in r.output, (cmd, r.output)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("cmd", [["run", "case3"], ["compare", "case3", "--controllers", "gvc"], ["paper"]])
def test_log_too_big_suggests_log_every_and_log_every_fixes_it(tmp_path, monkeypatch, cmd):
    """A log over the memory limit is refused before any work, naming --log-every; that option then works."""
    monkeypatch.setenv("QUASIVEL_MAX_LOG_BYTES", str(2 * 10**6))  # 2 MB: 10 s at 1 ms (3 MB) does not fit
    out = tmp_path / "o"
    r = invoke(*cmd, "--out", out, "--t-final", "10", "--no-plots")
    err = "\n".join(line for line in r.stderr.splitlines() if not line.startswith("running case"))  # paper's progress
    assert_one_line_error(r.exit_code, r.stdout, err, "--log-every", code=2)
    k = int(r.stderr.split("--log-every")[-1].split()[0].strip(")"))
    assert k >= 2
    r = invoke(*cmd, "--out", out, "--t-final", "10", "--log-every", str(k), "--no-plots")
    if cmd[0] == "paper":  # 10 s: some claims are about t >= 30 s, still exit 0
        assert r.exit_code == 0, r.output
        csv_path = out / "case3" / "trajectory.csv"
    elif cmd[0] == "run":
        assert r.exit_code == 0, r.output
        csv_path = out / "trajectory.csv"
    else:
        assert r.exit_code == 0, r.output
        assert (out / "metrics.csv").exists()
        return
    _, data = read_csv(csv_path)
    steps = [i for i in range(10001) if i % k == 0 or i == 10000]  # every k-th step and the last
    np.testing.assert_allclose(data[:, 0], 0.001 * np.array(steps), atol=1e-9)


# --------------------------------------------------------------------------- paper: decimated CSVs, diverged cases
def test_paper_help_documents_the_csv_rate():
    r = invoke("paper", "--help")
    assert r.exit_code == 0
    text = " ".join(r.stdout.split())
    assert "--log-every" in text and "10 ms" in text and "--log-every 1" in text


def test_paper_writes_decimated_csvs_by_default(tmp_path):
    out = tmp_path / "p"
    r = invoke("paper", "--out", out, "--dt", "0.001", "--t-final", "1", "--no-plots")
    assert r.exit_code == 0, r.output
    for case in ("case1", "case2", "case3"):
        _, data = read_csv(out / case / "trajectory.csv")
        np.testing.assert_allclose(data[:, 0], 0.01 * np.arange(101), atol=1e-9)  # one sample per 10 ms
    full = tmp_path / "full"
    r = invoke("paper", "--out", full, "--dt", "0.001", "--t-final", "1", "--no-plots", "--log-every", "1")
    assert r.exit_code == 0, r.output
    _, data = read_csv(full / "case3" / "trajectory.csv")
    assert data.shape[0] == 1001
    # the claims are the same: both are checked on every step
    claims = lambda p: [line for line in p.read_text().splitlines() if line.startswith("| ")]  # noqa: E731
    assert claims(out / "report.md") == claims(full / "report.md")


@pytest.fixture(scope="module")
def paper_diverged(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper_dt05") / "p"
    return invoke("paper", "--out", out, "--dt", "0.5", "--t-final", "10", "--no-plots"), out


def test_paper_with_diverged_case_writes_report_and_exits_3(paper_diverged):
    r, out = paper_diverged
    assert r.exit_code == 3, r.output
    err = [line for line in r.stderr.strip().splitlines() if not line.startswith("running ")]
    assert_one_line_error(r.exit_code, r.stdout, "\n".join(err), "paper: case3 diverged at t = ",
                          "not checked", str(out / "report.md"), code=3)
    text = (out / "report.md").read_text()
    assert "**case3 diverged**" in text
    c3 = [line for line in text.splitlines() if line.startswith("| 3 |")]
    assert len(c3) == 4 and all(_cells(row)[3].strip() == "not checked" for row in c3)
    c3_out = [line for line in r.stdout.splitlines() if line.startswith("  Case 3:")]
    assert len(c3_out) == 4 and all("not checked" in line for line in c3_out)
    assert json.loads((out / "case1" / "summary.json").read_text())["status"] == "ok"
    assert json.loads((out / "case3" / "summary.json").read_text())["status"] == "diverged"


def test_program_paper_diverged_subprocess(tmp_path):
    out = tmp_path / "p"
    p = run_program("paper", "--out", out, "--dt", "0.5", "--t-final", "5", "--no-plots")
    assert p.returncode == 3 and "Traceback" not in p.stderr
    assert p.stderr.strip().splitlines()[-1].startswith("quasivel: error: paper: case3 diverged")
    assert (out / "report.md").exists()
