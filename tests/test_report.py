"""One definition of each metric (metrics.py), used by the paper report, compare and the kernel.

Settling time and overshoot are defined once, in :mod:`quasivel.sim.metrics`; the
claims of ``report.md`` and the columns of ``metrics.csv`` use them, and the
compiled kernel's metrics (``simulate_batch``, sweeps, tuning) agree with them on
a run whose clock does not start at 0. ``paper`` with a diverged case still
writes ``report.md``.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from quasivel.sim import metrics
from quasivel.io import report
from quasivel.engine._kernel import AXIS_METRICS, SCALAR_METRICS, metrics_size
from quasivel.errors import ConfigError
from quasivel.sim.scenarios import load_scenario
from quasivel.sim.simulate import Result

simulate_mod = importlib.import_module("quasivel.sim.simulate")  # the module (quasivel.sim.simulate is also a function)


def synthetic(t, error, tau=None):
    """A Result whose velocity error is ``error`` (nu = 0, nu_d = error); 6 DOF."""
    t = np.asarray(t, dtype=float)
    error = np.asarray(error, dtype=float)
    K, n = error.shape
    tau = np.zeros((K, n)) if tau is None else np.asarray(tau, dtype=float)
    z = np.zeros((K, n))
    return Result(t=t, eta=z.copy(), nu=z.copy(), nu_d=error, tau=tau, tau_cmd=tau.copy(), z=z.copy(),
                  lyapunov=np.zeros(K), metadata={"dt": float(t[1] - t[0]) if K > 1 else None})


# --------------------------------------------------------------------------- settling time
def test_settling_time_cases_on_a_hand_made_signal():
    t = 0.1 * np.arange(11)
    e = np.array([
        [0.5, 0.3, 0.1, 0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],  # settles: last outside at index 2
        [0.01] * 11,  # never leaves the band
        [0.0] * 10 + [0.05],  # outside at the last sample: not settled
    ]).T
    ts = metrics.settling_time_of(t, e, 0.02)
    assert ts[0] == pytest.approx(t[3]) and ts[1] == 0.0 and ts[2] == np.inf
    assert metrics.settling_time_of(t, e[:, 0], 0.02) == pytest.approx(0.3)  # 1-D form


@pytest.mark.parametrize("t0", [0.0, 7.5, -3.0])
def test_settling_time_is_a_duration_from_the_first_sample(t0):
    """t0 != 0: the settling time does not move with the clock, and is 0 when the error stays in the band."""
    t = t0 + 0.01 * np.arange(501)
    e = np.zeros((501, 6))
    e[:, 0] = 0.5 * np.exp(-t + t0)  # leaves the 0.02 band for good at ln(25) s after the start
    e[:, 3] = 0.001  # inside the 0.002 rad/s band throughout
    e[:, 4] = np.where(t - t0 > 4.999, 0.01, 0.0)  # outside at the end: not settled
    s = metrics.settling_time(synthetic(t, e))
    assert s[0] == pytest.approx(np.log(25.0), abs=0.011)
    assert s[3] == 0.0 and s[1] == 0.0
    assert s[4] == np.inf


def test_report_claims_use_the_metrics_settling_time():
    """Claim 'Δu tends to zero after about 7 s' quotes metrics.settling_time_of on case 3's Δu."""
    t = 1.0 + 0.01 * np.arange(1501)  # clock from 1 s
    e = np.zeros((1501, 6))
    e[:, 0] = 0.8 * np.exp(-(t - 1.0) / 2.0)
    e[:, 3:] = 0.004 * np.exp(-(t - 1.0))[:, None]
    r3 = synthetic(t, e, tau=np.tile([5.0, 1.0, 1.0, 1.0, 3.0, 1.0], (1501, 1)))
    claims = {c.claim: c for c in report.evaluate_claims(None, None, r3)}
    expected = float(metrics.settling_time_of(r3.t, r3.error[:, 0], report.THRESHOLDS["linear_near_zero"]))
    c = claims["Δu tends to zero after about 7 s"]
    assert f"from t = {expected:.3g} s on" in c.measured
    assert c.holds == (expected <= 7.0 * report.THRESHOLDS["slack"])
    # the angular errors start inside the 0.005 rad/s band: settling time 0, the claim holds
    a = claims["all angular velocity errors reduced to zero after about 5 s"]
    assert "from t = 0 s on" in a.measured and a.holds is True


def test_overshoot_one_definition_in_report_and_metrics():
    """An error that decays without crossing zero has overshoot 0 in both places (the report said -x %)."""
    t = 0.01 * np.arange(1001)
    e = np.zeros((1001, 6))
    e[:, 0] = 0.8 * np.exp(-t) + 0.1  # never crosses zero
    e[:, 1] = 0.5 * np.exp(-t) * np.cos(2 * t)  # crosses zero
    r3 = synthetic(t, e)
    over = metrics.overshoot(r3)
    assert over[0] == 0.0 and over[1] > 0.0 and np.all(over[2:] == 0.0)
    c = next(c for c in report.evaluate_claims(None, None, r3) if c.claim == "velocity tracking without overshoot")
    assert c.measured.startswith(f"Δu undershoots by {100 * over[0]:.2g} % ")
    assert f"largest over the axes {100 * over.max():.2g} %" in c.measured
    assert c.holds == (over.max() <= report.THRESHOLDS["overshoot"])


# --------------------------------------------------------------------------- kernel metrics, t0 != 0
def test_kernel_metrics_agree_with_metrics_py_when_the_clock_starts_at_5s(monkeypatch):
    """The compiled metrics (what simulate_batch, sweeps and tune read) equal metrics.py on the same log.

    simulate_closed_loop always starts at t = 0; the kernel is called here through it with t0 = 5 s
    and its metrics switched on, so the logged Result and the metrics come from the same steps.
    """
    real = simulate_mod.kernel_for(6)
    n = 6
    mt = np.zeros(metrics_size(n))

    def shifted(*args):
        args = list(args)
        args[1] = 5.0  # t0
        j = next(i for i, a in enumerate(args) if a is False)  # use_metrics, after the metrics array
        args[j - 1], args[j] = mt, True
        return real(*args)

    monkeypatch.setattr(simulate_mod, "kernel_for", lambda *a: shifted)
    sc = load_scenario("case3")
    r = sc.simulate(dt=0.01, t_final=20.0)
    assert r.t[0] == 5.0 and r.t[-1] == pytest.approx(25.0)
    got = {name: mt[j * n : (j + 1) * n] for j, name in enumerate(AXIS_METRICS)}
    base = len(AXIS_METRICS) * n
    scalars = {name: mt[base + j] for j, name in enumerate(SCALAR_METRICS)}
    np.testing.assert_allclose(got["iae"], metrics.iae(r), rtol=1e-10)
    np.testing.assert_allclose(got["ise"], metrics.ise(r), rtol=1e-10)
    np.testing.assert_allclose(got["itae"], metrics.itae(r), rtol=1e-10)
    np.testing.assert_allclose(got["rms_last_10s"], metrics.rms_after(r, 15.0), rtol=1e-10)
    for a in metrics.AFTER_TIMES:
        np.testing.assert_allclose(got[f"max_abs_error_after_{int(a)}s"], metrics.max_abs_after(r, a), rtol=1e-12)
    np.testing.assert_allclose(got["saturated_fraction"], metrics.saturation_fraction(r))
    np.testing.assert_array_equal(got["final_error"], r.error[-1])
    assert scalars["final_lyapunov"] == pytest.approx(r.lyapunov[-1], rel=1e-12)
    # metrics.summary on the same run reports the same RMS over the last 10 s
    s = metrics.summary(r)
    assert [s["axes"][k]["rms_last_10s"] for k in r.labels] == pytest.approx(list(got["rms_last_10s"]), rel=1e-10)


# --------------------------------------------------------------------------- paper
@pytest.fixture(scope="module")
def diverged_paper(tmp_path_factory):
    """paper at dt = 0.5 s: case3 diverges (the two airship cases do not)."""
    out = tmp_path_factory.mktemp("paper_dt05")
    return report.paper(out, dt=0.5, t_final=10.0, plots=False), out


def test_paper_with_a_diverged_case_still_writes_report(diverged_paper):
    rep, out = diverged_paper
    assert rep.path == out / "report.md" and rep.path.exists()
    assert not rep.ok and list(rep.diverged) == ["case3"]
    f = rep.diverged["case3"]
    assert 0.0 < f.time <= 10.0 and f.quantity
    text = rep.path.read_text()
    assert f"**case3 diverged** at t = {f.time:.6g} s ({f.quantity})" in text
    rows = [line for line in text.splitlines() if line.startswith("| 3 |")]
    assert len(rows) == 4 and all("not checked" in row and "case3 diverged" in row for row in rows)
    c3 = [c for c in rep.claims if c.case == "3"]
    assert c3 and all(c.holds is None and not c.checked for c in c3)
    # the cases that finished are reported as usual: their partial-free outputs and checked claims
    import json

    for name in ("case1", "case2"):
        assert json.loads((out / name / "summary.json").read_text())["status"] == "ok"
    assert json.loads((out / "case3" / "summary.json").read_text())["status"] == "diverged"
    assert any(c.case == "1" and c.checked for c in rep.claims)
    assert "- **case3**" in text and "**Diverged**" in text


def test_a_diverged_case1_leaves_the_case2_comparisons_unchecked():
    """Case 2's claims compare with Case 1: without Case 1 they are not checked; Case 3's are."""
    t = 0.01 * np.arange(4001)
    e = np.zeros((4001, 6))
    e[:, 0] = 0.5 * np.exp(-t)
    r = synthetic(t, e, tau=np.tile([5.0, 1.0, 1.0, 1.0, 3.0, 1.0], (4001, 1)))
    fail = report.CaseFailure(time=3.25, quantity="nu[2] (w)", message="diverged")
    claims = report.evaluate_claims(None, r, r, failures={"case1": fail})
    by_case = {k: [c for c in claims if c.case == k] for k in "123"}
    assert all(c.holds is None and "case1 diverged at t = 3.25 s (nu[2] (w))" in c.measured
               for k in "12" for c in by_case[k])
    assert len(by_case["2"]) == 3 and all(c.checked for c in by_case["3"])


def test_claims_past_the_horizon_are_not_checked():
    """A 10 s run cannot say anything about t >= 30 s: those claims are 'not checked', not a crash."""
    t = 0.01 * np.arange(1001)
    r = synthetic(t, np.zeros((1001, 6)))
    claims = report.evaluate_claims(r, r, r)
    c = next(c for c in claims if c.claim == "linear velocity errors close to zero after about 30 s")
    assert c.holds is None and "horizon 10 s ends before t = 30 s" in c.measured


def test_paper_csv_is_decimated_by_default_and_claims_use_every_step(tmp_path):
    """Default: trajectory.csv keeps one sample per 10 ms, exactly the rows of a log_every = 10 run;
    summary.json (and the claims) come from every step."""
    import csv
    import json

    rep = report.paper(tmp_path / "p", dt=0.001, t_final=2.0, plots=False)
    assert rep.ok
    with open(tmp_path / "p" / "case3" / "trajectory.csv") as fh:
        rows = np.array(list(csv.reader(fh))[1:], dtype=float)
    sc = load_scenario("case3")
    full = sc.simulate(dt=0.001, t_final=2.0)
    tenth = sc.simulate(dt=0.001, t_final=2.0, log_every=10)
    assert rows.shape[0] == len(tenth.t) == 201
    np.testing.assert_array_equal(rows[:, 0], tenth.t)
    np.testing.assert_array_equal(rows[:, 7:13], tenth.nu)
    s = json.loads((tmp_path / "p" / "case3" / "summary.json").read_text())
    assert s["axes"]["u"]["iae"] == pytest.approx(float(metrics.iae(full)[0]), rel=1e-12)
    assert "every 10 ms" in rep.path.read_text()
    # --log-every 1: every step in the CSV
    rep1 = report.paper(tmp_path / "p1", dt=0.001, t_final=2.0, log_every=1, plots=False)
    with open(tmp_path / "p1" / "case3" / "trajectory.csv") as fh:
        assert len(list(csv.reader(fh))) - 1 == len(full.t) == 2001
    assert rep1.ok


def test_every_kth_sample_matches_the_kernel_log():
    sc = load_scenario("case2")
    full = sc.simulate(dt=0.01, t_final=1.23)  # 123 steps: the last sample is not a multiple of 10
    dec = report.every_kth_sample(full, 10)
    ref = sc.simulate(dt=0.01, t_final=1.23, log_every=10)
    np.testing.assert_array_equal(dec.t, ref.t)
    np.testing.assert_array_equal(dec.tau, ref.tau)
    assert dec.metadata["log_every"] == 10


# --------------------------------------------------------------------------- compare names (API)
@pytest.mark.parametrize("names, word", [([], "no controller"), (["gvc", "gvc"], "twice"),
                                         (["gvc", "lqg"], "unknown controller 'lqg'"), ("gvc", "list")])
def test_compare_refuses_bad_controller_lists(names, word):
    from quasivel.studies.compare import compare

    with pytest.raises(ConfigError, match=word):
        compare(load_scenario("case3"), names, dt=0.05, t_final=1.0)
