"""The compiled kernel's cache never runs stale code (issue 17, section 2).

Numba's own cache checks only the file that defines an entry point; quasivel keys its cache
directory on every source file that goes into the kernel (:func:`quasivel._cache.kernel_key`).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import quasivel
from quasivel import _cache
from quasivel.engine import compiling
from quasivel.engine.compiling import NOTICE_ENV

PKG = Path(quasivel.__file__).resolve().parent

_RUN = """
import json, quasivel as qv, numba.core.config as c
r = qv.load_scenario("case3").simulate(t_final=0.5)
print(json.dumps({"eta": r.eta[-1].tolist(), "cache": c.CACHE_DIR}))
"""


def _run(root: Path, cache_home: Path, engine: str = "numba") -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "PYTHONPATH", NOTICE_ENV)}
    env.update(PYTHONPATH=str(root), XDG_CACHE_HOME=str(cache_home), MPLBACKEND="Agg", QUASIVEL_RUN_ENGINE=engine)
    proc = subprocess.run([sys.executable, "-c", _RUN], cwd=root, env=env, capture_output=True, text=True,
                          timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return {**json.loads(proc.stdout.strip().splitlines()[-1]), "stderr": proc.stderr}


def _says_compiling(stderr: str, entry: str) -> bool:
    return (f"quasivel: compiling the engine's {entry} for this machine" in stderr
            and re.search(rf"quasivel: compiled {entry} in [0-9.]+ s", stderr) is not None)


def test_edited_inlined_block_recompiles(tmp_path):
    """Edit a constant in a block file only (not the entry's file): a new process sees the change."""
    root = tmp_path / "src"
    shutil.copytree(PKG, root / "quasivel", ignore=shutil.ignore_patterns("__pycache__"))
    cache = tmp_path / "cache"
    first = _run(root, cache)
    block = root / "quasivel" / "engine" / "_kernel_plant.py"
    text = block.read_text()
    old = "dx[do + 4] = cphi * q - sphi * r"
    assert text.count(old) == 1, "the E6 pitch kinematics line moved: update this test"
    block.write_text(text.replace(old, "dx[do + 4] = 2.0 * (cphi * q - sphi * r)"))
    second = _run(root, cache)
    assert second["cache"] != first["cache"], "the cache key did not change with a block's source"
    assert second["eta"] != first["eta"], "the old machine code ran after a block changed"
    assert second["eta"][4] != first["eta"][4]
    # the unchanged code's directory is still there (no overwrite), and both are under the base
    base = cache / "quasivel" / "numba"
    assert {Path(first["cache"]).parent, Path(second["cache"]).parent} == {base}
    assert Path(first["cache"]).is_dir() and Path(second["cache"]).is_dir()
    # a first call says on stderr that it compiles, and for how long; a cached one says nothing
    assert _says_compiling(first["stderr"], "runE6_plain"), first["stderr"][-2000:]
    assert _says_compiling(second["stderr"], "runE6_plain"), second["stderr"][-2000:]
    third = _run(root, cache)
    assert third["eta"] == second["eta"] and "compil" not in third["stderr"], third["stderr"][-2000:]


def test_edited_c_run_rebuilds(tmp_path):
    """The single run in C (the default engine): an edited qv_run.c is built afresh, the old build is not loaded."""
    root = tmp_path / "src"
    shutil.copytree(PKG, root / "quasivel", ignore=shutil.ignore_patterns("__pycache__"))
    cache = tmp_path / "cache"
    first = _run(root, cache, "c")
    src = root / "quasivel" / "engine" / "qv_run.c"
    text = src.read_text()
    old = "dx[4] = cphi * q - sphi * r;"
    assert text.count(old) == 1, "the E6 pitch kinematics line moved: update this test"
    src.write_text(text.replace(old, "dx[4] = 2.0 * (cphi * q - sphi * r);"))
    second = _run(root, cache, "c")
    assert second["eta"][4] != first["eta"][4], "the old build ran after qv_run.c changed"
    assert len(list(Path(second["cache"]).glob("qv_run-*.so"))) == 2
    for run in (first, second):  # a build says so; no numba compile is on the C engine's path
        assert "quasivel: building the single-run engine for this machine" in run["stderr"], run["stderr"][-2000:]
        assert re.search(r"quasivel: built the single-run engine in [0-9.]+ s", run["stderr"])
        assert "compiling the engine's" not in run["stderr"], run["stderr"][-2000:]
    third = _run(root, cache, "c")
    assert third["eta"] == second["eta"] and "quasivel:" not in third["stderr"]


def test_compile_notice_and_gc_around_a_compile(monkeypatch, capsys):
    """The listener of quasivel.engine.compiling: a line after NOTICE_AFTER s; the GC off inside, on after."""
    import gc
    import time
    import types

    monkeypatch.setattr(compiling, "NOTICE_AFTER", 0.01)
    monkeypatch.delenv(NOTICE_ENV, raising=False)
    ours = types.SimpleNamespace(data={"dispatcher": types.SimpleNamespace(
        py_func=types.SimpleNamespace(__module__="quasivel.engine._kernel", __qualname__="runE6"))})
    theirs = types.SimpleNamespace(data={"dispatcher": types.SimpleNamespace(
        py_func=types.SimpleNamespace(__module__="user_code", __qualname__="f"))})
    assert gc.isenabled()
    listener = compiling._Listener()
    listener.on_start(theirs)  # another package's compile: not ours to announce or to tune
    assert gc.isenabled() and listener.depth == 0
    listener.on_end(theirs)
    listener.on_start(ours)
    listener.on_start(ours)  # nested: a called block
    assert not gc.isenabled()
    time.sleep(0.3)
    listener.on_end(ours)
    assert not gc.isenabled()  # still inside the outer compile
    listener.on_end(ours)
    assert gc.isenabled()
    err = capsys.readouterr().err
    assert "compiling the engine's runE6 for this machine" in err and "compiled runE6 in" in err
    monkeypatch.setenv(NOTICE_ENV, "0")
    listener.on_start(ours)
    time.sleep(0.1)
    listener.on_end(ours)
    assert capsys.readouterr().err == ""


def test_key_covers_every_kernel_module():
    """Every module that defines compiled functions is hashed, and so is what it imports."""
    files = {p.relative_to(PKG).as_posix() for p in _cache.kernel_sources()}
    compiled = re.compile(r"^\s*(@(nb\.|numba\.)?n?jit\b|\w+\s*=\s*(nb|numba)\.n?jit\()", re.M)
    for p in PKG.rglob("*.py"):
        if compiled.search(p.read_text()):
            rel = p.relative_to(PKG).as_posix()
            assert rel in files, f"{rel} defines compiled code but is not in the cache key"
    for needed in ("engine/_kernel_plant.py", "engine/_kernel_law.py", "engine/_kernel_blocks.py", "model/kinematics.py",
                   "model/allocation.py"):
        assert needed in files


def test_old_key_directories_are_pruned(tmp_path):
    base = tmp_path / "quasivel" / "numba"
    old, recent = base / "0.0.1-aaaa", base / "0.0.2-bbbb"
    for d in (old, recent):
        d.mkdir(parents=True)
        (d / "x.nbi").write_bytes(b"0" * 10)
    os.utime(old, (0, 0))
    keep = base / "new"
    keep.mkdir()
    _cache._prune(base, keep)
    assert not old.exists() and recent.exists() and keep.exists()
    assert [e[0].name for e in _cache.cache_entries(base)] == ["0.0.2-bbbb", "new"]
    assert _cache.clear_cache(base) == 2 and not any(base.iterdir())


def _cli(*args, env=None):
    exe = Path(sys.executable).parent / "quasivel"
    return subprocess.run([str(exe), *args], capture_output=True, text=True, env=env, timeout=900)


def test_warmup_reports_each_entry(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = str(tmp_path / "cache")
    proc = _cli("warmup", "--only", "real-time law", "--workers", "1", env=env)
    assert proc.returncode == 0, proc.stderr
    assert "compiling 1 entries" in proc.stderr and " s  real-time law" in proc.stderr
    assert "compiling the engine's" not in proc.stderr  # the workers leave the report to warmup
    key_dir = tmp_path / "cache" / "quasivel" / "numba" / _cache.kernel_key()
    assert any(key_dir.rglob("*.nbi")), "warmup left nothing in the cache"
    info = _cli("cache", "info", env=env)
    assert info.returncode == 0 and _cache.kernel_key() in info.stdout and "(in use)" in info.stdout
    bad = _cli("warmup", "--only", "no such entry", env=env)
    assert bad.returncode != 0 and "Traceback" not in bad.stderr
    assert bad.stderr.strip().count("\n") == 0 and "--only" in bad.stderr
    cleared = _cli("cache", "clear", env=env)
    assert cleared.returncode == 0 and not key_dir.exists()


def test_warmup_table_names_every_entry_kind():
    from quasivel.sim.warmup import ENTRIES

    for v in ("E6", "Q6", "H3", "V3"):
        assert f"run {v} plain (numba)" in ENTRIES and f"run {v} features (numba)" in ENTRIES
        assert f"batch {v} plain (scalar)" in ENTRIES and f"batch {v} features (scalar)" in ENTRIES
    assert sum("vectorized" in n for n in ENTRIES) == 4
    assert "run (C, every variant and feature)" in ENTRIES
