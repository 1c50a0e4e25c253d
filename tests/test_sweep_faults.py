"""Sweeps under faults and against each other: killed workers (local and Dask), two sweeps on one file,
bounded planning memory, the WAL, resume identity (model, code, CPU), rows counted as inserted.

Each fault test compares the file, bit for bit, with an undisturbed sweep in this process.
"""

import atexit
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import tempfile
import textwrap
import time
import tracemalloc
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import quasivel as qv
from quasivel.studies import sweep as sw
from quasivel.studies import sweep_store as store
from quasivel.studies import sweep_results as swr

SCENARIO, N, SEED, DT, T_FINAL, CHUNK = "case2", 24, 11, 0.05, 4.0, 4
LAWS = "gvc,slotine_li"
SPEC = "mass=0.2,added_mass=0.3:normal,damping=0.5,r_g=0.05"
#: Where a planted fault leaves its marker; set before any worker starts, so workers inherit it.
if "QUASIVEL_TEST_KILL_DIR" not in os.environ:  # the test process (workers inherit the variable)
    os.environ["QUASIVEL_TEST_KILL_DIR"] = tempfile.mkdtemp(prefix="qv-kill-")
    atexit.register(shutil.rmtree, os.environ["QUASIVEL_TEST_KILL_DIR"], ignore_errors=True)
KILL_DIR = Path(os.environ["QUASIVEL_TEST_KILL_DIR"])
KILL_AT = 12  # the chunk starting at this sample kills its worker once
_REAL_CHUNK = sw._run_chunk


def _sweep(path, **kw):
    args = {"dt": DT, "t_final": T_FINAL, "chunk_size": CHUNK, "progress": False, "controllers": LAWS}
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
        np.testing.assert_array_equal(ta.metrics[k], tb.metrics[k], err_msg=k)


def _rows(path) -> int:
    con = sqlite3.connect(path)
    try:
        return con.execute("SELECT count(*) FROM runs").fetchone()[0]
    finally:
        con.close()


def _each_run_once(path):
    con = sqlite3.connect(path)
    try:
        dup = con.execute("SELECT count(*) FROM (SELECT sample, controller FROM runs GROUP BY 1, 2 "
                          "HAVING count(*) > 1)").fetchone()[0]
        return dup == 0 and _rows(path) == 2 * N
    finally:
        con.close()


def _kill_once(marker: str):
    """SIGKILL this process the first time any process gets here (an O_EXCL marker file decides)."""
    try:
        fd = os.open(KILL_DIR / marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        return
    os.write(fd, str(os.getpid()).encode())
    os.close(fd)
    os.kill(os.getpid(), signal.SIGKILL)


def local_chunk_killing_its_worker(ctx, samples):
    """Runs in a spawned local worker (pickled by reference): the chunk at KILL_AT dies once."""
    if samples[0] == KILL_AT:
        _kill_once("local")
    return _REAL_CHUNK(ctx, samples)


def local_chunk_always_killing(ctx, samples):
    if samples[0] == KILL_AT:
        os.kill(os.getpid(), signal.SIGKILL)
    return _REAL_CHUNK(ctx, samples)


def dask_chunk_killing_its_worker(run_chunk, ctx, samples):
    """Runs on a Dask worker process: the chunk at KILL_AT kills the worker once (its nanny restarts it)."""
    if samples[0] == KILL_AT:
        _kill_once("dask")
    return _REAL_DASK(run_chunk, ctx, samples)


def dask_chunk_always_killing(run_chunk, ctx, samples):
    if samples[0] == KILL_AT:
        os.kill(os.getpid(), signal.SIGKILL)
    return _REAL_DASK(run_chunk, ctx, samples)


def numba_threads_in_a_chunk_thread():
    """What a chunk on this worker runs with: the cap applied as _run_chunk applies it."""
    import numba

    cap = sw.worker_threads()
    if cap is not None:
        numba.set_num_threads(cap)
    return cap, numba.get_num_threads(), numba.config.NUMBA_NUM_THREADS


try:
    from quasivel.studies import sweep_dask

    _REAL_DASK = sweep_dask._chunk_on_worker
except ImportError:  # pragma: no cover
    sweep_dask = None


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    path = tmp_path_factory.mktemp("ref") / "ref.sqlite"
    s = _sweep(path)
    assert s.new_runs == 2 * N
    return path


@pytest.fixture
def fresh_code_identity():
    """For a test that resumes, in this process, a file another process wrote: the code identity as the
    files are now, not when this process first asked.

    It is cached per process (the code a process loaded); in a tree edited while the tests
    run, a subprocess started minutes later would otherwise see other code and be refused.
    """
    store.code_identity.cache_clear()


@pytest.fixture(scope="module")
def cluster_client():
    """One real LocalCluster for the module: worker processes (nannies), 2 workers x 1 thread."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  worker_dashboard_address=None) as cluster, \
            distributed.Client(cluster, set_as_default=False) as c:
        yield c


@pytest.fixture
def client(cluster_client, fresh_code_identity):
    cluster_client.run(store.code_identity.cache_clear)  # and on the workers
    return cluster_client


# ----------------------------------------------------------------------------- memory of the plan
def _peak_before_first_chunk(tmp_path, samples, monkeypatch) -> int:
    def stop(ctx, chunk):
        raise KeyboardInterrupt

    monkeypatch.setattr(sw, "_run_chunk", stop)
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        base = tracemalloc.get_traced_memory()[0]
        with pytest.raises(KeyboardInterrupt):
            _sweep(tmp_path / f"plan{samples}.sqlite", samples=samples, controllers=None)
        return tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()


def test_planning_memory_does_not_grow_with_samples(tmp_path, monkeypatch):
    small = _peak_before_first_chunk(tmp_path, 10**3, monkeypatch)
    large = _peak_before_first_chunk(tmp_path, 10**6, monkeypatch)
    assert large - small < 512 * 1024, (small, large)  # a list of 10**6 samples alone is 8 MB


def test_1e8_samples_start_and_commit_quickly_with_bounded_memory(tmp_path):
    path = tmp_path / "huge.sqlite"
    code = textwrap.dedent(f"""
        import quasivel.studies.sweep as sw
        sw.run_sweep({SCENARIO!r}, 10**8, 1, "mass=0.1", {str(path)!r}, dt=0.05, t_final=1.0, chunk_size=8,
                     progress=False)
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 240  # a guard against a hang (compilation on a busy machine)
        while True:
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no chunk committed"
            try:
                if path.exists() and _rows(path) > 0:
                    break
            except sqlite3.OperationalError:
                pass
            time.sleep(0.05)
        status = Path(f"/proc/{proc.pid}/status")
        if status.exists():
            peak_kb = int(next(ln for ln in status.read_text().splitlines() if ln.startswith("VmHWM")).split()[1])
            assert peak_kb < 800_000, f"peak resident {peak_kb / 1e6:.2f} GB"  # 0.25 GB here; the old plan took 4.4
    finally:
        proc.kill()
        proc.wait()


def test_cli_samples_in_scientific_notation():
    import click

    from quasivel.studies.sweep_cli import _Count

    assert _Count().convert("1e8", None, None) == 10**8 and _Count().convert("2000", None, None) == 2000
    for bad in ("1.5", "0", "-3", "abc", "inf", "nan"):
        with pytest.raises(click.BadParameter, match="whole number >= 1"):
            _Count().convert(bad, None, None)


# ----------------------------------------------------------------------------- killed workers
def test_local_worker_killed_mid_sweep_chunk_is_rerun(reference, tmp_path, monkeypatch):
    (KILL_DIR / "local").unlink(missing_ok=True)
    monkeypatch.setattr(sw, "_run_chunk", local_chunk_killing_its_worker)
    path = tmp_path / "killed-worker.sqlite"
    s = _sweep(path, workers=2)
    assert (KILL_DIR / "local").exists()  # a worker did die
    assert s.new_runs == 2 * N and _each_run_once(path)
    _assert_same(reference, path)


def test_a_chunk_that_kills_every_worker_ends_the_sweep_with_one_line(tmp_path, monkeypatch):
    monkeypatch.setattr(sw, "_run_chunk", local_chunk_always_killing)
    path = tmp_path / "doomed.sqlite"
    with pytest.raises(qv.QuasivelError) as e:
        _sweep(path, workers=2)
    msg = str(e.value)
    assert "died 3 times" in msg and f"samples {KILL_AT}..{KILL_AT + CHUNK - 1}" in msg and "\n" not in msg
    assert 0 < _rows(path) < 2 * N and _rows(path) % (2 * CHUNK) == 0  # the other chunks were saved


def test_dask_rows_identical_and_numba_threads_capped_on_the_workers(reference, tmp_path, client):
    path = tmp_path / "dask.sqlite"
    _sweep(path, cluster=client, chunk_size=6)
    _assert_same(reference, path)
    hosts = {}
    for addr, t in client.nthreads().items():
        hosts[addr.rsplit(":", 1)[0]] = hosts.get(addr.rsplit(":", 1)[0], 0) + t
    for addr, (cap, in_chunk, cores) in client.run(numba_threads_in_a_chunk_thread).items():
        expected = max(1, cores // hosts[addr.rsplit(":", 1)[0]])
        assert cap == expected and in_chunk == expected, (addr, cap, in_chunk, cores)
    # and in a task thread (where chunks run), not only on the worker's event loop
    cap, in_task, cores = client.submit(numba_threads_in_a_chunk_thread, pure=False).result()
    assert in_task == cap == max(1, cores // 2)


def test_dask_worker_killed_mid_sweep_chunk_is_rerun(reference, tmp_path, client, monkeypatch):
    (KILL_DIR / "dask").unlink(missing_ok=True)
    monkeypatch.setattr(sweep_dask, "_chunk_on_worker", dask_chunk_killing_its_worker)
    path = tmp_path / "dask-killed.sqlite"
    s = _sweep(path, cluster=client)
    assert (KILL_DIR / "dask").exists()  # a worker did die
    assert s.new_runs == 2 * N and _each_run_once(path)
    _assert_same(reference, path)
    client.wait_for_workers(2, timeout=120)  # the nanny restarted it, with the thread cap
    assert all(cap is not None for cap, _, _ in client.run(numba_threads_in_a_chunk_thread).values())


def test_a_chunk_that_kills_every_dask_worker_ends_the_sweep_with_one_line(tmp_path, client, monkeypatch):
    monkeypatch.setattr(sweep_dask, "_chunk_on_worker", dask_chunk_always_killing)
    path = tmp_path / "dask-doomed.sqlite"
    with pytest.raises(qv.QuasivelError) as e:
        _sweep(path, cluster=client)
    msg = str(e.value)
    assert f"samples {KILL_AT}..{KILL_AT + CHUNK - 1} killed its Dask worker" in msg and "\n" not in msg
    assert 0 < _rows(path) < 2 * N and _rows(path) % (2 * CHUNK) == 0
    client.wait_for_workers(2, timeout=300)  # the nannies restart the killed workers (slowly on a loaded host)


def test_dask_workers_with_other_code_are_refused(tmp_path, client, monkeypatch):
    monkeypatch.setattr(store, "code_identity", lambda: "numpy 0, numba 0, source other")
    with pytest.raises(qv.QuasivelError, match="runs other code"):
        _sweep(tmp_path / "x.sqlite", cluster=client)
    assert not (tmp_path / "x.sqlite").exists()


# ----------------------------------------------------------------------------- two sweeps, one file
def test_a_second_sweep_on_a_file_in_use_is_refused_at_once(reference, tmp_path):
    path = tmp_path / "busy.sqlite"
    shutil.copy(reference, path)
    with store.SweepLock(path):
        t0 = time.monotonic()
        with pytest.raises(qv.ConfigError, match="in use by another quasivel sweep") as e:
            _sweep(path, samples=2 * N)
        assert time.monotonic() - t0 < 20  # not SQLite's 30 s busy wait
    assert str(os.getpid()) in str(e.value) and _rows(path) == 2 * N
    assert not path.with_name(path.name + ".lock").exists()  # released and removed
    assert _sweep(path, samples=N).new_runs == 0  # the lock is free again


def test_two_cli_sweeps_started_at_once(reference, tmp_path):
    path = tmp_path / "both.sqlite"
    go = tmp_path / "go"
    code = textwrap.dedent(f"""
        import sys, time
        from pathlib import Path
        import quasivel.studies.sweep as sw
        from quasivel.cli import main
        real = sw._run_chunk
        def slow(ctx, samples):
            time.sleep(0.3)
            return real(ctx, samples)
        sw._run_chunk = slow
        Path(sys.argv[1] + ".ready").touch()
        while not Path({str(go)!r}).exists():
            time.sleep(0.01)
        main(["sweep", {SCENARIO!r}, "--samples", "{N}", "--seed", "{SEED}", "--uncertainty", {SPEC!r},
              "--dt", "{DT}", "--t-final", "{T_FINAL}", "--controllers", {LAWS!r}, "--chunk-size", "{CHUNK}",
              "--out", {str(path)!r}])
    """)
    procs = [subprocess.Popen([sys.executable, "-c", code, str(tmp_path / f"p{k}")], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for k in range(2)]
    try:
        deadline = time.monotonic() + 120
        while not all((tmp_path / f"p{k}.ready").exists() for k in range(2)):
            assert time.monotonic() < deadline and all(p.poll() is None for p in procs)
            time.sleep(0.02)
        go.touch()
        outs = [p.communicate(timeout=300) for p in procs]
    finally:
        for p in procs:
            p.kill()
            p.wait()
    codes = sorted(p.returncode for p in procs)
    assert codes == [0, 2], outs
    err = next(e for p, (_, e) in zip(procs, outs) if p.returncode == 2)
    assert err.count("\n") == 1 and "in use by another quasivel sweep" in err and "Traceback" not in err, err
    assert _each_run_once(path)
    _assert_same(reference, path)


def test_sigterm_stops_a_cli_sweep_cleanly(reference, tmp_path, fresh_code_identity):
    path = tmp_path / "term.sqlite"
    code = textwrap.dedent(f"""
        import time
        import quasivel.studies.sweep as sw
        from quasivel.cli import main
        real = sw._run_chunk
        def slow(ctx, samples):
            time.sleep(0.3)
            return real(ctx, samples)
        sw._run_chunk = slow
        main(["sweep", {SCENARIO!r}, "--samples", "{N}", "--seed", "{SEED}", "--uncertainty", {SPEC!r},
              "--dt", "{DT}", "--t-final", "{T_FINAL}", "--controllers", {LAWS!r}, "--chunk-size", "{CHUNK}",
              "--out", {str(path)!r}])
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 240
        while True:
            assert proc.poll() is None and time.monotonic() < deadline
            try:
                if path.exists() and _rows(path) > 0:
                    break
            except sqlite3.OperationalError:
                pass
            time.sleep(0.02)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode == 130 and "interrupted; finished chunks are saved" in err and "Traceback" not in err, err
    assert not path.with_name(path.name + ".lock").exists()
    wal = path.with_name(path.name + "-wal")
    assert not wal.exists() or wal.stat().st_size == 0  # checkpointed: the file alone holds the chunks
    assert 0 < _rows(path) < 2 * N
    _sweep(path)
    _assert_same(reference, path)


# ----------------------------------------------------------------------------- the WAL and new_runs
def test_the_file_alone_holds_every_run_at_the_end_even_with_a_reader_open(reference, tmp_path):
    path = tmp_path / "wal.sqlite"
    _sweep(path, samples=4)
    reader = sqlite3.connect(path)  # e.g. a monitoring session: SQLite's own checkpoint-on-close is then skipped
    try:
        reader.execute("SELECT count(*) FROM runs").fetchone()
        _sweep(path)
        alone = tmp_path / "copy" / "wal.sqlite"
        alone.parent.mkdir()
        shutil.copy(path, alone)  # without the -wal file
        assert _rows(alone) == 2 * N
        wal = path.with_name(path.name + "-wal")
        assert not wal.exists() or wal.stat().st_size == 0
    finally:
        reader.close()
    _assert_same(reference, alone)


def test_resume_checkpoints_the_chunks_of_a_killed_sweep(tmp_path):
    path = tmp_path / "k.sqlite"
    code = textwrap.dedent(f"""
        import os, signal
        import quasivel.studies.sweep as sw
        from quasivel.studies import sweep_store as store
        real, seen = store.commit, []
        def commit(con, rows):
            seen.append(real(con, rows))
            if len(seen) == 2:
                os.kill(os.getpid(), signal.SIGKILL)
            return seen[-1]
        store.commit = commit
        sw.run_sweep({SCENARIO!r}, {N}, {SEED}, {SPEC!r}, {str(path)!r}, dt={DT}, t_final={T_FINAL},
                     chunk_size={CHUNK}, progress=False, controllers={LAWS!r})
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == -signal.SIGKILL, r.stderr
    wal = path.with_name(path.name + "-wal")
    assert wal.stat().st_size > 0  # the two chunks sit in the WAL
    reader = sqlite3.connect(path)
    try:
        assert reader.execute("SELECT count(*) FROM runs").fetchone()[0] == 2 * 2 * CHUNK
        meta = dict(reader.execute("SELECT key, value FROM meta"))
        store.open_for_sweep(path, meta).close()  # what a resume does first
        alone = tmp_path / "copy.sqlite"
        shutil.copy(path, alone)
        assert _rows(alone) == 2 * 2 * CHUNK
    finally:
        reader.close()


def test_new_runs_counts_inserted_rows(reference, tmp_path):
    path = tmp_path / "partial.sqlite"
    shutil.copy(reference, path)
    con = sqlite3.connect(path)
    con.execute("DELETE FROM runs WHERE sample = 5 AND controller = 'slotine_li'")
    con.commit()
    con.close()
    s = _sweep(path)  # sample 5 runs again under both laws; only its missing row is new
    assert s.new_runs == 1
    _assert_same(reference, path)


# ----------------------------------------------------------------------------- resume identity
def _pid_scenario(anti_windup: bool):
    from quasivel.control.baselines import PIDController

    sc = qv.load_scenario(SCENARIO)
    pid = replace(PIDController.matched_to(sc.controller), anti_windup=anti_windup)
    return replace(sc, controller=pid, source=None, name="pid-in-memory")


def test_resume_refuses_another_pid_anti_windup(tmp_path):
    path = tmp_path / "pid.sqlite"
    _sweep(path, scenario=_pid_scenario(True), samples=4, controllers=None)
    with pytest.raises(qv.ConfigError, match="another sweep") as e:
        _sweep(path, scenario=_pid_scenario(False), samples=8, controllers=None)
    assert e.value.key == "scenario_sha256" and "scenario built in Python" in str(e.value) and _rows(path) == 4
    # the same laws in a scenario file: the model hash alone tells them apart
    sc_true, sc_false = _pid_scenario(True), _pid_scenario(False)
    assert store.model_sha256(sc_true, [sc_true.controller]) != store.model_sha256(sc_false, [sc_false.controller])
    assert _sweep(path, scenario=_pid_scenario(True), samples=8, controllers=None).new_runs == 4


def test_a_scenario_without_a_file_is_identified_by_its_content():
    a = qv.load_scenario(SCENARIO)
    b = replace(a, source=None)
    c = replace(b, options={**b.options, "nu0": [0.1] + [0.0] * 5})
    ha, hb, hc = (store.scenario_sha256(s) for s in (a, b, c))
    assert hb not in ("none", ha) and hb != hc
    assert hb == store.scenario_sha256(replace(a, source=None))  # and the hash is a function of the content


@pytest.mark.parametrize("key, value, words", [
    ("quasivel_version", "0.0.1", "another version of quasivel"),
    ("code", "numpy 1.0, numba 0.1, source 0123456789abcdef", "another version of quasivel"),
    ("cpu", "x86_64 haswell (features 0123456789)", "written on another CPU"),
    ("schema_version", "1", "another version of quasivel"),
])
def test_resume_refuses_another_code_version_or_cpu(reference, tmp_path, key, value, words):
    path = tmp_path / "other.sqlite"
    shutil.copy(reference, path)
    con = sqlite3.connect(path)
    con.execute("UPDATE meta SET value = ? WHERE key = ?", (value, key))
    con.commit()
    con.close()
    with pytest.raises(qv.ConfigError) as e:
        _sweep(path, samples=2 * N)
    assert e.value.key == key and words in str(e.value) and value in str(e.value) and "\n" not in str(e.value)
    assert _rows(path) == 2 * N


def test_resume_refuses_a_file_without_code_identity(reference, tmp_path):
    path = tmp_path / "old.sqlite"
    shutil.copy(reference, path)
    con = sqlite3.connect(path)
    con.execute("DELETE FROM meta WHERE key IN ('code', 'cpu')")
    con.commit()
    con.close()
    with pytest.raises(qv.ConfigError, match="not recorded there") as e:
        _sweep(path)
    assert e.value.key == "code"


# ----------------------------------------------------------------------------- diverged runs
def test_a_run_the_kernel_reports_diverged_is_stored_as_diverged(tmp_path):
    """case3 at dt = 0.5 s: the batch engine says which runs diverge; the sweep keeps its verdict per row."""
    path = tmp_path / "div.sqlite"
    laws = "gvc,computed_torque,smc"
    _sweep(path, scenario="case3", spec="none", samples=2, dt=0.5, t_final=20.0, controllers=laws)
    t = swr.read_sweep(path)
    sc = qv.load_scenario("case3")
    res = qv.simulate_batch(sc, controllers=[sw.sweep_controller(n, sc) for n in laws.split(",")], dt=0.5,
                            t_final=20.0)
    for k, name in enumerate(laws.split(",")):
        m = t.mask(name)
        assert list(t.status[m]) == [res.status[k]] * 2, name
        np.testing.assert_array_equal(t.steps[m], res.steps[k])
    assert "diverged" in set(t.status)
    div = t.status == "diverged"
    assert np.all(np.isnan(t.metrics["rms_last_10s"][div])) and np.all(t.steps[div] < 40)
    for r in np.flatnonzero(div):  # and what stopped it, as the engine says
        b = laws.split(",").index(t.controller[r])
        assert t.reason[r] == f"{res.quantity[b]} at t = {float(res.stopped_at[b]):g} s"
