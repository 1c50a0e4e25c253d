"""Monte Carlo sweeps: the SPEC, reproducibility across backends, resume after a kill, refusals, the report.

Faults, concurrency, the Dask backend (a real cluster) and resume identity: tests/test_sweep_faults.py.
"""

import hashlib
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import quasivel as qv
from quasivel.studies import sweep as sw
from quasivel.studies import sweep_results as swr
from quasivel.cli import _Group
from quasivel.studies.sweep_cli import sweep as sweep_cmd
from quasivel.studies.sweep_cli import sweep_report as sweep_report_cmd
from quasivel.model.uncertainty import DEFAULT_SPEC, Range, UncertaintySpec, load_spec, parse_spec

# Small and fast: 36 samples x 2 laws, 5 s at dt = 0.05 s.
SCENARIO, N, SEED, DT, T_FINAL = "case2", 36, 7, 0.05, 5.0
LAWS = "gvc,slotine_li"
SPEC = "mass=0.2,inertia=0.2,added_mass=0.3:normal,damping=0.5,r_g=0.05,buoyancy=0.05"


def _sweep(path, **kw):
    args = {"dt": DT, "t_final": T_FINAL, "chunk_size": 8, "progress": False, "controllers": LAWS}
    args.update(kw)
    return sw.run_sweep(args.pop("scenario", SCENARIO), args.pop("samples", N), args.pop("seed", SEED),
                        args.pop("spec", SPEC), path, **args)


def _assert_same(a, b):
    ta, tb = swr.read_sweep(a), swr.read_sweep(b)
    assert len(ta) == len(tb)
    np.testing.assert_array_equal(ta.sample, tb.sample)
    np.testing.assert_array_equal(ta.controller, tb.controller)
    np.testing.assert_array_equal(ta.status, tb.status)
    np.testing.assert_array_equal(ta.steps, tb.steps)
    assert ta.params == tb.params
    for k in ta.metrics:
        np.testing.assert_array_equal(ta.metrics[k], tb.metrics[k], err_msg=k)  # bit for bit, nan == nan


def _rows(path) -> int:
    con = sqlite3.connect(path)
    try:
        return con.execute("SELECT count(*) FROM runs").fetchone()[0]
    finally:
        con.close()


def _digest(path) -> str:
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


@pytest.fixture
def fresh_code_identity():
    """The code identity as the files are now (see tests/test_sweep_faults.py)."""
    from quasivel.studies import sweep_store

    sweep_store.code_identity.cache_clear()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted sweep in this process: the baseline every other path must reproduce."""
    path = tmp_path_factory.mktemp("ref") / "ref.sqlite"
    s = _sweep(path)
    assert s.new_runs == 2 * N and s.samples_in_file == N
    return path


@pytest.fixture
def cli():
    """The sweep commands on the main group's class, as cli.py registers them."""
    group = _Group()
    group.add_command(sweep_cmd)
    group.add_command(sweep_report_cmd, name="sweep-report")
    return lambda *args: CliRunner().invoke(group, [str(a) for a in args])


# ----------------------------------------------------------------------------- the SPEC
def test_spec_canonical_form_reads_back():
    s = parse_spec("mass=0.2, added_mass=0.3:normal ,damping=50%,r_g=0.05")
    assert s.mass == Range(0.2) and s.added_mass == Range(0.3, "normal") and s.r_g == Range(0.05)
    assert s.linear_damping == s.quadratic_damping == Range(0.5)
    assert parse_spec(s.canonical()) == s
    assert parse_spec("none") == UncertaintySpec() and UncertaintySpec().canonical() == "none"
    assert parse_spec("default") == DEFAULT_SPEC == load_spec(None)


@pytest.mark.parametrize("text, key, words", [
    ("mas=0.2", "mas", "unknown uncertain parameter"),
    ("mass=-0.1", "mass", ">= 0"),
    ("mass=0.2:gauss", "mass", "unknown distribution"),
    ("mass=abc", "mass", "must be a number"),
    ("mass=0.1,mass=0.2", "mass", "given twice"),
    ("damping=0.1,linear_damping=0.2", "linear_damping", "also set by 'damping'"),
    ("mass", None, "key=range"),
])
def test_malformed_spec_names_the_key(text, key, words):
    with pytest.raises(qv.ConfigError) as e:
        parse_spec(text)
    assert e.value.key == key and words in str(e.value)


def test_spec_from_toml(tmp_path):
    p = tmp_path / "u.toml"
    p.write_text('[uncertainty]\nmass = 0.2\nadded_mass = { normal = 0.3 }\ndamping = "0.5:uniform"\n')
    assert load_spec(p) == parse_spec("mass=0.2,added_mass=0.3:normal,damping=0.5")
    p.write_text("[uncertainty]\nmass = { gauss = 0.2 }\n")
    with pytest.raises(qv.ConfigError, match="uniform = a"):
        load_spec(p)
    p.write_text("mass = 0.2\n")
    with pytest.raises(qv.ConfigError, match=r"no \[uncertainty\] table"):
        load_spec(p)


def test_sample_keeps_weight_with_mass_and_uses_common_random_numbers():
    plant = qv.load_scenario(SCENARIO).plant
    v, p, status = parse_spec("mass=0.2,buoyancy=0.1").sample(plant, np.random.default_rng([1, 2]))
    assert status == "ok"
    assert v.mass == pytest.approx(plant.mass * p["mass"]) and v.weight == pytest.approx(plant.weight * p["mass"])
    assert v.buoyancy == pytest.approx(plant.buoyancy * p["buoyancy"])
    # a key's draws do not depend on the other keys; a width only rescales them
    _, p2, _ = parse_spec("mass=0.4,added_mass=0.3").sample(plant, np.random.default_rng([1, 2]))
    assert p2["mass"] - 1 == pytest.approx(2 * (p["mass"] - 1), rel=1e-12)
    # the same rng seed gives the same vehicle
    v3, _, _ = parse_spec("mass=0.2,buoyancy=0.1").sample(plant, np.random.default_rng([1, 2]))
    np.testing.assert_array_equal(v.M, v3.M)


def test_indefinite_draws_are_invalid_rows(tmp_path):
    plant = qv.load_scenario(SCENARIO).plant
    spec = parse_spec("added_mass=2")  # factors down to -1: M_A can outweigh M_RB
    draws = [spec.sample(plant, np.random.default_rng([0, i])) for i in range(40)]
    bad = [d for d in draws if d[2] == "invalid"]
    assert bad and all(v is None and "not positive definite" in p["reason"] for v, p, _ in bad)
    path = tmp_path / "s.sqlite"
    s = _sweep(path, spec="added_mass=2", samples=24, controllers=None)
    assert s.status_counts.get("invalid", 0) > 0
    t = swr.read_sweep(path)
    inv = t.status == "invalid"
    assert np.all(t.steps[inv] == 0) and np.all(np.isnan(t.metrics["rms_last_10s"][inv]))
    assert all("added_mass" in t.params[r] and t.reason[r] for r in np.flatnonzero(inv))
    assert np.all(np.isfinite(t.metrics["rms_last_10s"][t.status == "ok"]))


# ----------------------------------------------------------------------------- reproducibility
def test_two_local_workers_give_identical_rows(reference, tmp_path):
    path = tmp_path / "w2.sqlite"
    _sweep(path, workers=2, chunk_size=5)
    _assert_same(reference, path)


def test_growing_samples_adds_runs(reference, tmp_path):
    path = tmp_path / "grow.sqlite"
    assert _sweep(path, samples=N // 3).new_runs == 2 * (N // 3)
    assert _sweep(path).new_runs == 2 * (N - N // 3)
    assert _sweep(path).new_runs == 0
    _assert_same(reference, path)


# ----------------------------------------------------------------------------- interruption
def test_interrupt_after_k_chunks_then_resume(reference, tmp_path, monkeypatch):
    path = tmp_path / "int.sqlite"
    real, calls = sw._run_chunk, []

    def flaky(ctx, samples):
        calls.append(samples)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(ctx, samples)

    monkeypatch.setattr(sw, "_run_chunk", flaky)
    with pytest.raises(KeyboardInterrupt):
        _sweep(path)
    assert _rows(path) == 2 * 2 * 8  # two chunks of 8 samples x 2 laws committed
    monkeypatch.setattr(sw, "_run_chunk", real)
    assert _sweep(path).new_runs == 2 * (N - 16)
    _assert_same(reference, path)


def test_sigkill_mid_sweep_then_resume(reference, tmp_path, fresh_code_identity):
    path = tmp_path / "killed.sqlite"
    code = textwrap.dedent(f"""
        import time
        import quasivel.studies.sweep as sw
        real = sw._run_chunk
        def slow(ctx, samples):
            rows = real(ctx, samples)
            time.sleep(0.3)  # a chunk in flight when the kill comes
            return rows
        sw._run_chunk = slow
        sw.run_sweep({SCENARIO!r}, {N}, {SEED}, {SPEC!r}, {str(path)!r}, dt={DT}, t_final={T_FINAL},
                     chunk_size=4, progress=False, controllers={LAWS!r})
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 300  # a guard against a hang, not a timing assertion
        while True:
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "the sweep never committed two chunks"
            if path.exists():
                try:
                    if _rows(path) >= 2 * 4 * 2:
                        break
                except sqlite3.OperationalError:  # the file is being created
                    pass
            time.sleep(0.02)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait()
    n_rows = _rows(path)
    assert 0 < n_rows < 2 * N and n_rows % (2 * 4) == 0  # whole chunks only
    con = sqlite3.connect(path)
    assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    con.close()
    assert _sweep(path).new_runs == 2 * N - n_rows
    _assert_same(reference, path)


# ----------------------------------------------------------------------------- refusals
@pytest.mark.parametrize("change, field", [
    ({"seed": SEED + 1}, "seed"),
    ({"spec": "mass=0.3"}, "spec"),
    ({"scenario": "case1"}, "scenario"),
    ({"dt": 0.1}, "dt"),
    ({"t_final": 10.0}, "t_final"),
    ({"controllers": "gvc"}, "controllers"),
])
def test_a_file_from_another_sweep_is_refused(reference, tmp_path, change, field):
    path = tmp_path / "other.sqlite"
    path.write_bytes(reference.read_bytes())
    before = _digest(path)
    with pytest.raises(qv.ConfigError) as e:
        _sweep(path, **change)
    assert e.value.key == field and "another sweep" in str(e.value)
    assert _digest(path) == before


def test_foreign_files_are_refused_and_left_untouched(tmp_path):
    text = tmp_path / "notes.sqlite"
    text.write_text("x")  # SQLite alone would take a short file for an empty database
    other = tmp_path / "other.sqlite"
    con = sqlite3.connect(other)
    con.execute("CREATE TABLE t (x)")
    con.commit()
    con.close()
    for path, words in ((text, "not a SQLite file"), (other, "not a quasivel sweep")):
        before = _digest(path)
        with pytest.raises(qv.ConfigError, match=words):
            _sweep(path)
        with pytest.raises(qv.ConfigError, match=words):
            swr.read_sweep(path)
        assert _digest(path) == before


def test_cli_errors_are_one_line(cli, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for args, words in (
        (["--uncertainty", "mass=0.2:gauss", "--out", tmp_path / "a.sqlite"], "unknown distribution"),
        (["--out", blocker / "a.sqlite"], str(blocker)),
        (["--controllers", "gvc,lqr", "--out", tmp_path / "b.sqlite"], "unknown controller 'lqr'"),
    ):
        r = cli("sweep", SCENARIO, "--samples", 4, "--seed", 1, "--dt", DT, "--t-final", T_FINAL, *args)
        assert r.exit_code == 2, r.output
        assert r.output.startswith("quasivel: error:") and words in r.output and r.output.count("\n") == 1
    assert not (tmp_path / "a.sqlite").exists() and not (tmp_path / "b.sqlite").exists()
    r = cli("sweep-report", blocker, "--out", tmp_path / "rep")
    assert r.exit_code == 2 and "not a SQLite file" in r.output


# ----------------------------------------------------------------------------- SPEC sources
def test_spec_table_in_the_scenario_file_and_the_default(tmp_path):
    sc = tmp_path / "mine.toml"
    text = Path(qv.load_scenario(SCENARIO).source).read_text()
    sc.write_text(text + "\n[uncertainty]\nmass = 0.05\nr_g = { normal = 0.01 }\n")
    s = _sweep(tmp_path / "a.sqlite", scenario=sc, spec=None, samples=4, controllers=None)
    assert swr.read_sweep(s.path).meta["spec"] == parse_spec("mass=0.05,r_g=0.01:normal").canonical()
    s = _sweep(tmp_path / "b.sqlite", spec=None, samples=4, controllers=None)
    assert swr.read_sweep(s.path).meta["spec"] == DEFAULT_SPEC.canonical()


# ----------------------------------------------------------------------------- the report
def test_cli_sweep_resumes_and_report_writes_its_files(cli, reference, tmp_path):
    path = tmp_path / "cli.sqlite"
    common = ["--seed", SEED, "--uncertainty", SPEC, "--dt", DT, "--t-final", T_FINAL, "--controllers", LAWS,
              "--chunk-size", 8, "--out", path]
    r = cli("sweep", SCENARIO, "--samples", N // 2, *common)
    assert r.exit_code == 0, r.output
    r = cli("sweep", SCENARIO, "--samples", N, *common)
    assert r.exit_code == 0 and f"{2 * (N - N // 2)} new runs" in r.output, r.output
    _assert_same(reference, path)
    out = tmp_path / "report"
    r = cli("sweep-report", path, "--out", out, "--max-runs", 20)
    assert r.exit_code == 0, r.output
    for name in ("report.md", "error_envelopes.png", "hist_rms_last_10s.png", "hist_final_error.png",
                 "hist_lyapunov.png"):
        assert (out / name).stat().st_size > 0, name
    md = (out / "report.md").read_text()
    assert "| ok |" in md and "gvc median" in md and "slotine_li median" in md
    assert "## Worst runs" in md and md.count("equal to the stored ones") == 2


def test_rerun_reproduces_the_stored_metrics(reference):
    t = swr.read_sweep(reference)
    r = int(np.flatnonzero(t.mask("slotine_li", "ok"))[0])
    res = swr.rerun(reference, int(t.sample[r]), "slotine_li")
    # the sweep's batch engine against a single run: bit for bit on the scalar engine, within 1e-10 of the
    # scale on the vectorized one (a 1-ulp change of a mass moves the result by ~5e-12 of it)
    np.testing.assert_allclose(res.error[-1], t.metrics["final_error"][r], rtol=1e-10,
                               atol=1e-10 * np.max(np.abs(t.metrics["final_error"][r])))
    env = swr.error_envelopes(t, max_runs=10)
    assert set(env) == {"gvc", "slotine_li"}
    assert all(e.runs == 10 and e.mismatches == 0 and e.values.shape == (3, len(e.t), 6) for e in env.values())


def test_a_laws_rows_do_not_depend_on_the_other_controllers_and_name_their_engine(tmp_path, monkeypatch):
    """Issue 17: on the default engine (auto), `--controllers gvc,pid` runs the GVC rows on the
    vectorized kernel as `gvc` alone does (the PID, which it does not carry, on the scalar one): the
    GVC rows of both sweeps are equal to the bit, and each row names the engine that ran it."""
    monkeypatch.setenv("QUASIVEL_BATCH_ENGINE", "auto")
    sc = qv.load_scenario("case3")
    args = dict(dt=0.01, t_final=2.0, progress=False)
    sw.run_sweep(sc, 6, 3, DEFAULT_SPEC, tmp_path / "gvc.sqlite", controllers=["gvc"], **args)
    sw.run_sweep(sc, 6, 3, DEFAULT_SPEC, tmp_path / "both.sqlite", controllers=["gvc", "pid"], **args)
    alone, both = swr.read_sweep(tmp_path / "gvc.sqlite"), swr.read_sweep(tmp_path / "both.sqlite")
    g = both.controller == "gvc"
    assert set(alone.engine) == {"vectorized"} and set(both.engine[g]) == {"vectorized"}
    assert set(both.engine[~g]) == {"scalar"}
    for m in ("iae", "ise", "rms_last_10s", "final_error"):
        np.testing.assert_array_equal(alone.metrics[m], both.metrics[m][g])
