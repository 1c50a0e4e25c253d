"""Outputs of issue 8's features: thrust and quaternion columns, vertical-plane names, the thruster
summary of ``summary.json``, the thrust figure, and ``quasivel compare`` with RMS over the last 10 s.

Until the kernel logs thrust, the Results are made by hand (thrust arrays built here) and the
functions are called directly; the numbers they must produce are computed here from the
construction, independently of the code under test.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from quasivel.io import html as qhtml
from quasivel.io import plots
from quasivel.io.mat import write_mat
from quasivel.io.parquet import write_parquet
from quasivel.io.report import every_kth_sample, write_run
from quasivel.sim.result import SATURATION_TOLERANCE, Result
from quasivel.sim.scenarios import Scenario, load_scenario
from quasivel.studies import compare as qcompare

F_MIN, F_MAX = -40.0, 50.0


def _result(K=11, dof=3, k=2, dt=0.1, plane=None, thrust=True, quaternion=False, seed=0):
    rng = np.random.default_rng(seed)
    t = dt * np.arange(K)
    arr = lambda: rng.standard_normal((K, dof))  # noqa: E731
    meta = {"scenario": "handmade", "vehicle": "v", "controller": "gvc", "dt": dt}
    if plane:
        meta["plane"] = plane
    extra = {}
    if thrust:
        meta["thrusters"] = [{"name": f"T{i + 1}", "f_min": F_MIN, "f_max": F_MAX} for i in range(k)]
        extra["thrust"] = rng.uniform(-30.0, 30.0, (K, k))
        extra["thrust_cmd"] = rng.uniform(-60.0, 60.0, (K, k))
    if quaternion:
        q = rng.standard_normal((K, 4))
        extra["quaternion"] = q / np.linalg.norm(q, axis=1, keepdims=True)
    return Result(t=t, eta=arr(), nu=arr(), nu_d=arr(), tau=arr(), tau_cmd=arr(), z=arr(),
                  lyapunov=rng.random(K), metadata=meta, **extra)


# ----------------------------------------------------------------------------- columns and files
def test_thrust_and_quaternion_columns_follow_the_existing_ones():
    r = _result(k=3, quaternion=True)
    plain = dataclasses.replace(r, thrust=None, thrust_cmd=None, quaternion=None)
    base = list(plain.columns())
    cols = r.columns()
    assert list(cols)[: len(base)] == base
    assert list(cols)[len(base):] == ["f1", "f2", "f3", "qw", "qx", "qy", "qz"]
    np.testing.assert_array_equal(cols["f2"], r.thrust[:, 1])
    np.testing.assert_array_equal(cols["qz"], r.quaternion[:, 3])
    for name in base:  # the existing columns are untouched by the new fields
        np.testing.assert_array_equal(cols[name], plain.columns()[name])


def test_vertical_plane_names():
    r = _result(plane="vertical", thrust=False)
    assert r.eta_labels == ("x", "z", "theta") and r.labels == ("u", "w", "q") and r.tau_labels == ("X", "Z", "M")
    assert list(r.columns()) == ["t", "x", "z", "theta", "u", "w", "q", "u_d", "w_d", "q_d", "X", "Z", "M", "L"]
    h = _result(thrust=False)
    assert list(h.columns())[1:7] == ["x", "y", "psi", "u", "v", "r"]
    assert plots._tau_names(r) == ("f_x", "f_z", "T_y") and plots._tau_names(h) == ("f_x", "f_y", "T_z")


def test_csv_json_mat_parquet_carry_the_new_fields(tmp_path):
    from scipy.io import loadmat
    import pyarrow.parquet as pq

    r = _result(k=4, quaternion=True, plane="vertical")
    r.to_csv(tmp_path / "t.csv")
    header = (tmp_path / "t.csv").read_text().splitlines()[0].split(",")
    assert header[-8:] == ["f1", "f2", "f3", "f4", "qw", "qx", "qy", "qz"] and header[1:4] == ["x", "z", "theta"]
    data = np.loadtxt(tmp_path / "t.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(data[:, header.index("f3")], r.thrust[:, 2])

    doc = json.loads(r.to_json(tmp_path / "t.json").read_text())
    np.testing.assert_array_equal(doc["thrust_cmd"], r.thrust_cmd)
    np.testing.assert_array_equal(doc["quaternion"], r.quaternion)
    plain = dataclasses.replace(r, thrust=None, thrust_cmd=None, quaternion=None)
    assert not {"thrust", "thrust_cmd", "quaternion"} & set(json.loads(plain.to_json(tmp_path / "p.json").read_text()))

    m = loadmat(write_mat(r, tmp_path / "t.mat"))
    assert m["thrust"].shape == (11, 4) and m["thrust_cmd"].shape == (11, 4) and m["quaternion"].shape == (11, 4)
    np.testing.assert_array_equal(m["thrust"], r.thrust)
    labels = m["metadata"]["labels"][0, 0]
    assert [str(x[0]) for x in labels["eta"][0, 0][0]] == ["x", "z", "theta"]
    assert [str(x[0]) for x in labels["thrust"][0, 0][0]] == ["T1", "T2", "T3", "T4"]
    m_plain = loadmat(write_mat(plain, tmp_path / "p.mat"))
    assert "thrust" not in m_plain and "quaternion" not in m_plain

    tab = pq.read_table(write_parquet(r, tmp_path / "t.parquet"))
    assert tab.column_names[: len(r.columns())] == list(r.columns())
    assert tab.column_names[len(r.columns()):] == ["f1_cmd", "f2_cmd", "f3_cmd", "f4_cmd"]
    np.testing.assert_array_equal(tab.column("f4_cmd").to_numpy(), r.thrust_cmd[:, 3])


def test_truncated_and_decimated_keep_the_new_fields():
    r = _result(K=23, k=2, quaternion=True)
    tr = r.truncated(7)
    np.testing.assert_array_equal(tr.thrust, r.thrust[:7])
    np.testing.assert_array_equal(tr.thrust_cmd, r.thrust_cmd[:7])
    np.testing.assert_array_equal(tr.quaternion, r.quaternion[:7])
    assert tr.metadata["truncated_at_sample"] == 7
    dec = every_kth_sample(r, 5)
    idx = [0, 5, 10, 15, 20, 22]
    np.testing.assert_array_equal(dec.t, r.t[idx])
    np.testing.assert_array_equal(dec.thrust, r.thrust[idx])
    np.testing.assert_array_equal(dec.quaternion, r.quaternion[idx])
    assert dec.metadata["log_every"] == 5
    assert every_kth_sample(dataclasses.replace(r, thrust=None, thrust_cmd=None, quaternion=None), 5).thrust is None


# ----------------------------------------------------------------------------- thruster summary
def test_thruster_summary_counts_held_thrust_at_the_bounds():
    K, dt = 11, 0.1
    r = _result(K=K, k=3, dt=dt)
    f = np.empty((K, 3))
    f[:, 0] = [F_MAX] * 4 + [10.0] * 7  # at f_max over the steps from samples 0..3: 0.4 s
    f[:, 1] = [-20.0] * 3 + [F_MIN * (1 - 0.1 * SATURATION_TOLERANCE)] * 2 + [F_MIN * (1 - 1e-6)] * 6  # 2 steps
    f[:, 2] = 5.0 * np.ones(K)
    f[-1, 2] = F_MAX  # the last sample starts no step: no time
    r = dataclasses.replace(r, thrust=f)
    s = r.thruster_summary()
    rows = s["thrusters"]
    assert [d["name"] for d in rows] == ["T1", "T2", "T3"]
    assert rows[0]["time_saturated"] == pytest.approx(4 * dt) and rows[0]["saturated_fraction"] == pytest.approx(0.4)
    assert rows[1]["time_saturated"] == pytest.approx(2 * dt)
    assert rows[2]["time_saturated"] == 0.0
    assert [d["peak_abs_thrust"] for d in rows] == [F_MAX, abs(F_MIN) * (1 - 0.1 * SATURATION_TOLERANCE), F_MAX]
    held = f[:-1]
    np.testing.assert_allclose([d["impulse"] for d in rows], np.abs(held).sum(axis=0) * dt)
    np.testing.assert_allclose([d["integral_f_squared"] for d in rows], (held ** 2).sum(axis=0) * dt)
    # any thruster at a bound: steps 0..3 (T1) and 3..4 (T2): steps 0..4
    assert s["thruster_saturated_fraction"] == pytest.approx(5 * dt / (K * dt - dt))
    assert _result(thrust=False).thruster_summary() == {}


def test_tracking_row_rms_over_the_last_10_s():
    K, dt = 301, 0.1  # 30 s
    r = _result(K=K, dof=6, k=8, dt=dt)
    row = qcompare.tracking_row(r)
    e = r.nu_d - r.nu
    last = r.t >= r.t[-1] - 10.0 - 1e-12
    expect = np.sqrt((e[last] ** 2).mean(axis=0))
    np.testing.assert_allclose([row[f"rms_last_10s_{a}"] for a in ("u", "v", "w", "p", "q", "r")], expect)
    assert row["rms_last_10s_linear"] == pytest.approx(np.sqrt((e[last][:, :3] ** 2).sum(axis=1).mean()))
    assert row["rms_last_10s_angular"] == pytest.approx(np.sqrt((e[last][:, 3:] ** 2).sum(axis=1).mean()))
    assert row["thruster_saturated_fraction"] == r.thruster_summary()["thruster_saturated_fraction"]
    assert "thruster_saturated_fraction" not in qcompare.tracking_row(dataclasses.replace(r, thrust=None))


# ----------------------------------------------------------------------------- figures and pages
def test_thrust_figure_and_html(tmp_path):
    r = _result(K=50, k=8)
    fig = plots.plot_thrust(r, "hand-made")
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert len(visible) == 8
    ax = visible[0]
    assert {tuple(ln.get_ydata()) for ln in ax.lines[1:]} == {(F_MIN, F_MIN), (F_MAX, F_MAX)}  # the bounds dashed
    assert all(ln.get_linestyle() == "--" for ln in ax.lines[1:])
    page = qhtml.write_run_page(tmp_path / "report.html", r, summary={"axes": {}, **r.thruster_summary()})
    text = page.read_text()
    assert 'id="fig-run-thrust"' in text and "Per-thruster metrics" in text and "impulse" in text
    plain = qhtml.write_run_page(tmp_path / "plain.html", dataclasses.replace(r, thrust=None)).read_text()
    assert "fig-run-thrust" not in plain


def test_save_figures_adds_thrust_with_thrusters_only(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    written = []
    monkeypatch.setattr(Figure, "savefig", lambda self, path, **kw: written.append(path.name))
    r = _result(K=20, k=2)
    assert [p.name for p in plots.save_figures(r, tmp_path)][-1] == "thrust.png"
    assert {"thrust.png", "thrust.pdf"} <= set(written)
    written.clear()
    assert "thrust.png" not in {p.name for p in plots.save_figures(dataclasses.replace(r, thrust=None), tmp_path)}
    assert "control.png" in written and not any(w.startswith("thrust") for w in written)


class _HandMade:
    """A scenario whose simulate() returns a hand-made 6-DOF run with thrust (no kernel involved)."""

    def __init__(self, scenario, k):
        self._sc, self._k = scenario, k

    def __getattr__(self, name):
        return getattr(self._sc, name)

    def simulate(self, **overrides):
        r = _result(K=201, dof=6, k=self._k, dt=0.01)
        f = np.clip(np.outer(np.sin(r.t), np.linspace(30.0, 90.0, self._k)), F_MIN, F_MAX)
        return dataclasses.replace(r, thrust=f, thrust_cmd=f, metadata={**r.metadata, "scenario": self._sc.name})


def test_write_run_summary_and_thrust_figure(tmp_path, monkeypatch):
    monkeypatch.setattr(plots, "DPI", 40)  # the figures' content, not their resolution, is tested
    sc = _HandMade(load_scenario("case3"), 8)
    result, summary = write_run(sc, tmp_path, html=True)
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk == json.loads(json.dumps(summary))
    assert set(on_disk["axes"]) == {"u", "v", "w", "p", "q", "r"}  # the existing summary is kept
    assert len(on_disk["thrusters"]) == 8
    f = result.thrust
    for i, d in enumerate(on_disk["thrusters"]):
        assert (d["name"], d["f_min"], d["f_max"]) == (f"T{i + 1}", F_MIN, F_MAX)
        assert d["peak_abs_thrust"] == pytest.approx(np.max(np.abs(f[:, i])))
        held = f[:-1, i]
        at = (np.abs(held - F_MAX) <= 1e-9 * F_MAX) | (np.abs(held - F_MIN) <= 1e-9 * F_MAX)
        assert d["time_saturated"] == pytest.approx(0.01 * at.sum())
        assert d["saturated_fraction"] == pytest.approx(0.01 * at.sum() / 2.0)
    assert on_disk["thrusters"][-1]["time_saturated"] > 0 and on_disk["thrusters"][0]["time_saturated"] == 0
    any_at = (np.abs(f[:-1] - F_MAX) <= 1e-9 * F_MAX) | (np.abs(f[:-1] - F_MIN) <= 1e-9 * F_MAX)
    assert on_disk["thruster_saturated_fraction"] == pytest.approx(0.01 * any_at.any(axis=1).sum() / 2.0)
    assert (tmp_path / "thrust.png").is_file() and (tmp_path / "thrust.pdf").is_file()
    assert "fig-run-thrust" in (tmp_path / "report.html").read_text()
    header = (tmp_path / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[-8:] == [f"f{i}" for i in range(1, 9)]


# ----------------------------------------------------------------------------- compare
def test_compare_runs_each_controller_through_scenario_simulate(tmp_path, monkeypatch):
    """compare() runs Scenario.simulate with each controller and the scenario's options, whatever they hold."""
    sc = load_scenario("case3")
    marker = object()  # stands for an option of issue 8 (environment, actuators, ...)
    sc = dataclasses.replace(sc, options={**sc.options, "environment": marker})
    seen = []

    def fake(self, **overrides):
        seen.append((self.controller.name, overrides, self.options.get("environment"), self.plant))
        r = _result(K=301, dof=6, k=8, dt=0.1, seed=len(seen))
        return dataclasses.replace(r, metadata={**r.metadata, "controller": self.controller.name})

    monkeypatch.setattr(Scenario, "simulate", fake)
    monkeypatch.setattr(plots, "DPI", 40)
    results, rows = qcompare.write_comparison(sc, tmp_path, ["gvc", "pid", "smc"], plots=True, t_final=30.0,
                                              dt=None)
    assert [n for n, *_ in seen] == ["gvc", "pid", "smc"]
    assert all(o == {"t_final": 30.0} and env is marker and plant is sc.plant for _, o, env, plant in seen)
    for name, r in results.items():
        e = r.error[r.t >= r.t[-1] - 10.0 - 1e-12]
        np.testing.assert_allclose([rows[name][f"rms_last_10s_{a}"] for a in r.labels],
                                   np.sqrt((e ** 2).mean(axis=0)))
        assert rows[name]["thruster_saturated_fraction"] == r.thruster_summary()["thruster_saturated_fraction"]
    assert rows["gvc"]["rms_last_10s_linear"] != rows["pid"]["rms_last_10s_linear"]
    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert list(doc["controllers"]) == ["gvc", "pid", "smc"] and doc["rms_window"] == 10.0
    assert doc["controllers"]["pid"]["rms_last_10s_u"] == pytest.approx(rows["pid"]["rms_last_10s_u"])
    head = (tmp_path / "metrics.csv").read_text().splitlines()[0].split(",")
    assert {"rms_last_10s_linear", "rms_last_10s_angular", "thruster_saturated_fraction"} <= set(head)
    page = (tmp_path / "report.html").read_text()
    assert "rms_last_10s_linear" in page and "thruster_saturated_fraction" in page


def test_compare_cli_prints_rms_and_thruster_saturation(tmp_path, monkeypatch):
    import csv

    from click.testing import CliRunner

    from quasivel.cli import main

    def fake(self, **overrides):
        r = _result(K=301, dof=6, k=8, dt=0.1, seed=len(self.controller.name))
        f = np.clip(np.outer(np.sin(r.t), np.linspace(30.0, 90.0, 8)), F_MIN, F_MAX)
        return dataclasses.replace(r, thrust=f, metadata={**r.metadata, "controller": self.controller.name})

    monkeypatch.setattr(Scenario, "simulate", fake)
    res = CliRunner().invoke(main, ["compare", "case3", "--out", str(tmp_path), "--controllers", "gvc,pid",
                                    "--no-plots"])
    assert res.exit_code == 0, res.output
    with open(tmp_path / "metrics.csv", newline="") as fh:
        rows = {row["controller"]: row for row in csv.DictReader(fh)}
    lines = res.output.splitlines()
    assert "RMS10 lin [m/s]" in lines[0] and "thr sat [%]" in lines[0]
    for name in ("gvc", "pid"):
        cells = next(ln for ln in lines if ln.startswith(name)).split()
        assert float(cells[6]) == pytest.approx(float(rows[name]["rms_last_10s_linear"]), rel=1e-3)
        assert float(cells[7]) == pytest.approx(float(rows[name]["rms_last_10s_angular"]), rel=1e-3)
        assert float(cells[8]) == pytest.approx(100 * float(rows[name]["thruster_saturated_fraction"]), rel=1e-2)


# ----------------------------------------------------------------------------- end to end (the kernel)
def _builtin(name):
    from quasivel.sim.scenarios import builtin_scenarios

    assert name in builtin_scenarios(), f"the built-in scenario {name} is missing"
    return name


def test_vertical_plane_run_writes_its_names(tmp_path):
    import csv

    _builtin("case3_vertical")
    result, summary = write_run(load_scenario("case3_vertical"), tmp_path, plots=False, html=False, t_final=1.0,
                                dt=0.01)
    header = (tmp_path / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[:13] == ["t", "x", "z", "theta", "u", "w", "q", "u_d", "w_d", "q_d", "X", "Z", "M"]
    assert list(summary["axes"]) == ["u", "w", "q"]
    with open(tmp_path / "trajectory.csv", newline="") as fh:
        last = list(csv.DictReader(fh))[-1]
    assert float(last["w"]) == result.nu[-1, 1] and float(last["theta"]) == result.eta[-1, 2]


def test_bluerov2_current_end_to_end(tmp_path):
    """quasivel run and compare on the scenario with allocation: thrust columns, summary, figure, table."""
    import csv

    from click.testing import CliRunner

    from quasivel.cli import main

    _builtin("bluerov2_current")
    out = tmp_path / "run"
    res = CliRunner().invoke(main, ["run", "bluerov2_current", "--out", str(out), "--t-final", "2"])
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    sc = load_scenario("bluerov2_current")
    k = len(sc.plant.thrusters)
    assert k == 8 and len(summary["thrusters"]) == k
    with open(out / "trajectory.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    f = np.array([[float(r[f"f{i + 1}"]) for i in range(k)] for r in rows])
    for i, (th, d) in enumerate(zip(sc.plant.thrusters, summary["thrusters"])):
        assert (d["f_min"], d["f_max"]) == (th.f_min, th.f_max)
        assert np.all((f[:, i] >= th.f_min) & (f[:, i] <= th.f_max))
        assert d["peak_abs_thrust"] == pytest.approx(np.max(np.abs(f[:, i])))
    assert 0.0 <= summary["thruster_saturated_fraction"] <= 1.0
    assert (out / "thrust.png").is_file() and "fig-run-thrust" in (out / "report.html").read_text()

    cmp = tmp_path / "cmp"
    res = CliRunner().invoke(main, ["compare", "bluerov2_current", "--out", str(cmp), "--controllers", "gvc,pid",
                                    "--t-final", "2", "--no-plots"])
    assert res.exit_code == 0, res.output
    doc = json.loads((cmp / "metrics.json").read_text())["controllers"]
    assert all(r["status"] != "ok" or "thruster_saturated_fraction" in r for r in doc.values())
    assert "thr sat [%]" in res.output.splitlines()[0]


# ----------------------------------------------------------------------------- outputs written for their scenario
def _params_table(page: str) -> dict:
    """``parameter -> value`` of report.html's parameter table (plain text)."""
    import html
    import re

    table = re.search(r'<table class="params">(.*?)</table>', page, re.S).group(1)
    return {html.unescape(a): html.unescape(b) for a, b in re.findall(r"<tr><td>(.*?)</td><td>(.*?)</td></tr>", table)}


def _body(page: str) -> str:
    """The page without its <head> (where plotly.js is inlined)."""
    return page.split("</head>", 1)[1]


@pytest.fixture(scope="module")
def real_runs(tmp_path_factory):
    """report.html and the figures of short runs of three shipped scenarios (real kernel runs)."""
    out = tmp_path_factory.mktemp("real")
    runs = {}
    for name, kw in (("bluerov2_current", dict(t_final=2.0)), ("case3", dict(dt=0.02, t_final=2.0)),
                     ("hovercraft", dict(t_final=2.0))):
        sc = load_scenario(name)
        result, summary = write_run(sc, out / name, plots=False, html=True, **kw)
        runs[name] = (sc, result, (out / name / "report.html").read_text(encoding="utf-8"))
    return runs


def test_parameter_table_names_every_feature_of_bluerov2_current(real_runs):
    """The table says what ran: current, sensors, allocation, integrator, attitude, feed-forward, and that the
    thrusters bound tau (per axis: the vehicle file's tau_max, which docs/vehicles.md derives from them)."""
    from helpers import builtin_dict

    from quasivel.io.describe import number_text

    spec = builtin_dict("scenarios", "bluerov2_current")
    vehicle = builtin_dict("vehicles", spec["vehicle"])
    sc, result, page = real_runs["bluerov2_current"]
    rows = _params_table(page)
    v_c = spec["environment"]["current"]
    assert rows["current"].startswith("constant") and f"{number_text([float(x) for x in v_c])} m/s" in rows["current"]
    assert rows["current feed-forward"].startswith("off")
    sensors = rows["sensors"]
    assert number_text([float(x) for x in spec["sensors"]["noise_nu"]]) in sensors
    assert number_text([float(x) for x in spec["sensors"]["noise_eta"]]) in sensors
    assert f"seed {spec['sensors']['seed']}" in sensors and "delay none" in sensors
    k = len(vehicle["thrusters"])
    assert f"{k} thrusters" in rows["allocation"] and f"method {spec['actuators']['method']}" in rows["allocation"]
    assert "T_c 0.05 s each" in rows["allocation"]  # the thruster lag of the vehicle file
    law = rows["integrator (law)"]
    assert law.startswith("discrete") and f"{spec['control_period']:g} s" in law
    assert rows["control period"] == f"{spec['control_period']} s"
    assert rows["attitude"].startswith("euler")
    limits = rows["limits on τ"]
    assert "unsaturated" not in limits and f"the {k} thrusters bound" in limits
    f_min, f_max = vehicle["thrusters"][0]["f_min"], vehicle["thrusters"][0]["f_max"]
    assert f"[{f_min:g}, {f_max:g}] N" in limits
    for i, (axis, cap) in enumerate(zip("uvwpqr", vehicle["tau_max"])):
        assert f"{axis} {cap:.4g} {'N' if i < 3 else 'N m'}" in limits, (axis, cap, limits)


def test_parameter_table_of_a_plain_run_says_the_features_are_off(real_runs):
    rows = _params_table(real_runs["case3"][2])
    assert rows["limits on τ"] == "none (unsaturated)"
    assert rows["current"] == "none (still water)" and rows["sensors"].startswith("none")
    assert rows["allocation"].startswith("none") and rows["integrator (law)"].startswith("continuous")
    hover = _params_table(real_runs["hovercraft"][2])
    assert "the 3 thrusters bound" in hover["limits on τ"] and "plane" in hover
    assert "(not in both directions)" in hover["limits on τ"]  # fans that only push forwards


def _texts(fig) -> str:
    return " | ".join([fig._suptitle.get_text()] + [ax.get_title(loc="left") for ax in fig.axes])


def _claim_lines(fig) -> list:
    return [ln for ax in fig.axes for ln in ax.lines if list(ln.get_xdata()) == [30.0, 30.0]]


def test_paper_markers_only_on_the_paper_cases(real_runs, tmp_path):
    """Fig. numbers and the t = 30 s claim marker on case3, on no other scenario (nor a copy of case3's file)."""
    import shutil

    from quasivel.io.style import paper_case

    sc, r, page = real_runs["case3"]
    assert paper_case(r.metadata) == "case3"
    assert "Fig. 3 of the paper" in plots.plot_desired(r)._suptitle.get_text()
    errors = plots.plot_errors(r)
    assert "Fig. 8 of the paper" in errors._suptitle.get_text() and "t = 30 s of the claims" in _texts(errors)
    assert len(_claim_lines(errors)) == 1
    assert "Fig. 9 of the paper" in plots.plot_control(r)._suptitle.get_text()
    body = _body(page)
    for words in ("Fig. 3 of the paper", "Fig. 8 of the paper", "Fig. 9 of the paper", "t = 30 s of the claims"):
        assert words in body, words

    copy = shutil.copy(qhtml.__file__.replace("io/html.py", "data/scenarios/case3.toml"), tmp_path / "case3.toml")
    mine = load_scenario(copy).simulate(dt=0.05, t_final=0.5)
    assert mine.metadata["scenario"] == "case3" and paper_case(mine.metadata) is None
    others = [real_runs["bluerov2_current"][1], real_runs["hovercraft"][1], mine]
    for res in others:
        for fn in (plots.plot_desired, plots.plot_errors, plots.plot_control):
            fig = fn(res)
            assert "Fig." not in _texts(fig) and "claims" not in _texts(fig), (res.metadata["scenario"], _texts(fig))
            assert not _claim_lines(fig)
    for name in ("bluerov2_current", "hovercraft"):
        body = _body(real_runs[name][2])
        assert "Fig. " not in body and "claims" not in body, name
    assert paper_case({**r.metadata, "controller": "pid"}) is None  # the paper's figures are of its law


def test_one_palette_for_the_png_figures(real_runs):
    from matplotlib.colors import to_hex

    from quasivel.io.style import PALETTE

    r = real_runs["bluerov2_current"][1]
    fig = plots.plot_errors(r)
    assert [to_hex(ln.get_color()) for ln in fig.axes[0].lines] == list(PALETTE[:3])
    assert [to_hex(ln.get_color()) for ln in fig.axes[1].lines] == list(PALETTE[3:6])
    lines = {ax.lines[0].get_label(): ax.lines[0] for ax in plots.plot_thrust(r).axes if ax.get_visible()}
    assert [to_hex(lines[f"f{i + 1}"].get_color()) for i in range(8)] == list(PALETTE[:8])


def _overlaps(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


@pytest.fixture(scope="module")
def bluerov2_compare(tmp_path_factory):
    out = tmp_path_factory.mktemp("cmp")
    results, rows = qcompare.write_comparison(load_scenario("bluerov2_current"), out, ["gvc", "slotine_li", "pid"],
                                              plots=False, t_final=2.0)
    return out, results


def test_compare_says_when_two_laws_coincide(bluerov2_compare, tmp_path):
    """slotine_li and gvc give the same traces on the BlueROV2 (M diagonal, Upsilon = I): the legend says so."""
    from quasivel import load_vehicle
    from quasivel.io.html import write_compare_page
    from quasivel.io.style import overlay_labels

    _, results = bluerov2_compare
    M = load_vehicle("bluerov2_heavy").M
    assert np.count_nonzero(M - np.diag(np.diag(M))) == 0  # so Upsilon = I
    a, b = results["gvc"], results["slotine_li"]
    for x, y in ((a.error, b.error), (a.tau, b.tau)):
        assert np.max(np.abs(x - y)) <= 1e-9 * np.max(np.abs(x))
    assert np.max(np.abs(results["pid"].tau - a.tau)) > 1e-3 * np.max(np.abs(a.tau))
    labels = overlay_labels(results)
    assert labels == {"gvc": ("gvc", None), "slotine_li": ("slotine_li = gvc here: Upsilon = I", "gvc"),
                      "pid": ("pid", None)}
    fig = plots.plot_comparison(results, "error")
    legend = next(ax.get_legend() for ax in fig.axes if ax.get_legend())
    assert [t.get_text() for t in legend.get_texts()] == ["gvc", "slotine_li = gvc here: Upsilon = I", "pid"]
    dashed = [ln for ln in fig.axes[0].lines if ln.get_label().startswith("slotine_li")]
    assert dashed and dashed[0].get_linestyle() == "--"  # drawn over gvc's, both visible
    page = write_compare_page(tmp_path / "report.html", load_scenario("bluerov2_current"), results,
                              {n: {"controller": n, "status": "ok"} for n in results}).read_text(encoding="utf-8")
    assert _body(page).count("slotine_li = gvc here: Upsilon = I") >= 3  # the note and each figure's legend


def test_compare_figures_legend_off_the_data_and_titles_apart(bluerov2_compare):
    _, results = bluerov2_compare
    for quantity in ("error", "tau"):
        fig = plots.plot_comparison(results, quantity)
        renderer = fig.canvas.get_renderer()
        legend = next(ax.get_legend() for ax in fig.axes if ax.get_legend()).get_window_extent(renderer)
        panels = [ax.get_window_extent(renderer) for ax in fig.axes]
        assert not any(_overlaps(legend, p) for p in panels), quantity  # beside the panels, over no data
        assert legend.x1 <= fig.bbox.x1 and legend.y1 <= fig.bbox.y1  # and inside the figure
        title = fig._suptitle.get_window_extent(renderer)
        tops = [ax.title.get_window_extent(renderer) for ax in fig.axes] + [
            ax._left_title.get_window_extent(renderer) for ax in fig.axes]
        gap = min(title.y0 - t.y1 for t in tops if t.width > 0)
        assert gap >= 0.1 * fig.dpi, f"{quantity}: the figure title is {gap:.1f} px above a panel title"


def test_overlay_labels_detect_coinciding_traces_numerically():
    from quasivel.io.style import overlay_labels

    a = _result(K=50, dof=6, thrust=False, seed=3)
    near = dataclasses.replace(a, nu=a.nu * (1 + 1e-12), tau=a.tau * (1 + 1e-12))
    far = dataclasses.replace(a, nu=a.nu * (1 + 1e-6))
    labels = overlay_labels({"gvc": a, "slotine_li": near, "pid": far})
    assert labels["slotine_li"] == ("slotine_li = gvc here", "gvc")  # no decomposition in the metadata: no reason
    assert labels["pid"] == ("pid", None)
    case3 = load_scenario("case3")
    results, _ = qcompare.compare(case3, ["gvc", "slotine_li"], dt=0.02, t_final=1.0)
    assert overlay_labels(results) == {"gvc": ("gvc", None), "slotine_li": ("slotine_li", None)}  # Upsilon != I


def test_parameter_rows_of_the_other_feature_values():
    """The Gauss–Markov current with its parameters and seed, feed-forward, biases, a delay, quaternion attitude,
    and a command clipped by tau_max, from the metadata the simulator writes."""
    from quasivel.io.describe import parameter_rows

    r = _result(K=5, dof=6, thrust=False)
    md = {**r.metadata, "tau_max": [100.0] * 6, "control_period": 0.05, "controller_integrator": "discrete",
          "attitude": "quaternion", "current_feedforward": True,
          "environment": {"velocity": [0.0, 0.5, 0.1], "mu": 0.01, "sigma": 0.02, "mu_direction": 0.03,
                          "sigma_direction": 0.04, "period": 2.0, "seed": 7, "speed_min": 0.1, "speed_max": 1.0},
          "sensors": {"noise_eta": [0.0] * 6, "noise_nu": [0.0] * 6, "bias_eta": [0.0] * 6,
                      "bias_nu": [0.01, 0, 0, 0, 0, 0], "delay": 0.2, "seed": 4}}
    rows = dict(parameter_rows(dataclasses.replace(r, metadata=md)))
    cur = rows["current"]
    assert cur.startswith("Gauss–Markov") and "towards 90 deg" in cur and "0.1 m/s down" in cur
    for words in ("mu = 0.01 1/s", "sigma = 0.02 m/s/√s", "within [0.1, 1] m/s", "mu = 0.03 1/s",
                  "sigma = 0.04 rad/√s", "every 2 s", "seed 7"):
        assert words in cur, words
    assert rows["current feed-forward"].startswith("on")
    assert rows["sensors"] == "bias ν = [0.01, 0, 0, 0, 0, 0] (m/s, rad/s); delay 0.2 s; read every 0.05 s; seed 4"
    assert rows["attitude"].startswith("quaternion")
    assert rows["limits on τ"] == "the command is clipped to ±tau_max = [100, 100, 100, 100, 100, 100] (N, N m)"
    assert rows["allocation"].startswith("none")
