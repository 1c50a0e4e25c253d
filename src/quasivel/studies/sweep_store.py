"""The sweep file: its identity, its lock, its tables and the plan of the work left in it.

A sweep file (SQLite, WAL journal) is written by one process at a time:
:class:`SweepLock` holds an exclusive ``flock`` on ``<file>.lock`` for the
whole sweep, so a second ``quasivel sweep`` on the same file stops at once with
a one-line message. :func:`open_for_sweep` creates the file or checks that it
belongs to the same sweep: the same scenario, SPEC, seed, step, horizon and
laws (:func:`model_sha256`), and the same code (:func:`code_identity`) on the
same kind of CPU (:func:`cpu_identity`), since the compiled kernel may round
differently on another CPU. :func:`plan_chunks` yields the samples still to
run, chunk by chunk, reading the file a window at a time, so the memory of a
sweep does not grow with its number of samples. The layout is in
``docs/sweeps.md``.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import os
import platform
import sqlite3
from pathlib import Path

import numpy as np

from ..engine import layout
from ..errors import ConfigError

try:  # POSIX; elsewhere the file is not locked (docs/sweeps.md)
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None

__all__ = [
    "SCHEMA_VERSION", "AXIS_METRICS", "SCALAR_METRICS", "RUN_COLUMNS", "IDENTITY", "SweepLock",
    "scenario_sha256", "model_sha256", "code_identity", "cpu_identity", "process_identity", "connect",
    "check_sqlite", "tables", "read_meta", "open_for_sweep", "commit", "checkpoint", "done_count", "plan_chunks",
]

#: Version of the database layout, stored in ``meta`` (3: the metrics ``tau_variation``,
#: ``max_abs_s_xi_last_10s`` and ``max_abs_z`` of the robustness certificate).
SCHEMA_VERSION = 4
#: Per-axis metrics (JSON arrays of n numbers in ``runs``), as in :mod:`quasivel.sim.batch`.
AXIS_METRICS = tuple(layout.AXIS_METRICS)
#: Scalar metrics (REAL columns in ``runs``).
SCALAR_METRICS = tuple(layout.SCALAR_METRICS[:2])
#: Columns of ``runs``, in the order of the rows a chunk returns.
RUN_COLUMNS = ("sample", "controller", "seed", "status", "steps", "reason", "params", "engine", *SCALAR_METRICS,
               *AXIS_METRICS)
#: Meta fields that must agree for a file to be resumed, with their names in messages, checked in this
#: order: what the command line gives, then the code and CPU (the hashes below depend on the code), then
#: the scenario's text and numbers.
IDENTITY = {
    "scenario": "scenario",
    "spec": "uncertainty SPEC",
    "seed": "seed",
    "dt": "dt",
    "t_final": "t_final",
    "controllers": "controllers",
    "schema_version": "file layout",
    "quasivel_version": "quasivel version",
    "code": "code",
    "cpu": "CPU",
    "scenario_sha256": "scenario file (its text changed)",
    "model_sha256": "plant, controller model, gains, reference or initial state",
}
_SQLITE_MAGIC = b"SQLite format 3\x00"
#: Modules that do not change a run's numbers (left out of the code hash, so editing them keeps a sweep resumable).
_PRESENTATION = {"cli.py", "studies/compare.py", "io/plots.py", "io/report.py", "studies/sweep_cli.py",
                 "studies/sweep_results.py", "studies/tune.py", "studies/tune_cli.py", "studies/robust.py",
                 "studies/robust_cli.py", "studies/robust_terms.py", "studies/certificate.py"}
_WINDOW = 4096  # samples per query of the plan


# ----------------------------------------------------------------------------- identity
def _canonical(x):
    """Plain JSON data of the raw numbers of ``x`` (vehicles by their file parameters, no derived matrices)."""
    from ..model.vehicle import Vehicle

    if isinstance(x, Vehicle):  # its parameters (init fields), not the matrices derived from them
        # plane, damping_terms, thrusters (issue 8) only when set, so that a vehicle without them keeps its hash
        unset = {"plane": x.plane in (None, "horizontal"), "damping_terms": not len(x.damping_terms),
                 "thrusters": not x.thrusters}
        keys = [f.name for f in dataclasses.fields(x)
                if f.init and f.name not in ("name", "description") and not unset.get(f.name)]
        return {k: _canonical(getattr(x, k)) if isinstance(getattr(x, k), (bool, str, tuple)) or getattr(x, k) is None
                else np.asarray(getattr(x, k), dtype=float).tolist() for k in keys}
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return {"type": type(x).__name__, **{f.name: _canonical(getattr(x, f.name)) for f in dataclasses.fields(x)}}
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, dict):
        return {str(k): _canonical(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_canonical(v) for v in x]
    if x is None or isinstance(x, (bool, int, float, str)):
        return x
    return repr(x)


def _sha256(doc) -> str:
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def _model_doc(scenario, controllers) -> dict:
    return {
        "plant": _canonical(scenario.plant),
        # every field of each law: gains, limits, its model, switches such as PID's anti_windup
        "controllers": [{"name": c.name, **_canonical(c)} for c in sorted(controllers, key=lambda c: c.name)],
        "reference": _canonical(scenario.reference),
        "options": {k: _canonical(v) for k, v in scenario.options.items() if k not in ("dt", "t_final", "log_every")},
    }


def model_sha256(scenario, controllers) -> str:
    """Hash of the numbers a run depends on besides the draws, dt and t_final.

    The nominal plant, every field of every law (gains, limits, model, switches
    such as PID's ``anti_windup``), the reference and the scenario's options
    (``control_period``, ``eta0``, ``nu0``, ...). Raw parameters only (no derived
    matrices), written with exact float reprs, so the hash is the same on every machine.

    Parameters
    ----------
    scenario : Scenario
    controllers : sequence of LawController
        The laws of the sweep.
    """
    return _sha256(_model_doc(scenario, controllers))


def scenario_sha256(scenario) -> str:
    """SHA-256 of the scenario file's text; for a scenario built in Python, of its content.

    Parameters
    ----------
    scenario : Scenario
    """
    if scenario.source:
        try:
            return hashlib.sha256(Path(scenario.source).read_bytes()).hexdigest()
        except OSError:
            return "unreadable"
    doc = {"name": scenario.name, "controller": _canonical(scenario.controller),
           "options": {k: _canonical(v) for k, v in scenario.options.items()},
           "baselines": {k: _canonical(v) for k, v in sorted(scenario.baselines.items())},
           **_model_doc(scenario, [])}
    return "in-memory:" + _sha256(doc)


@functools.cache
def code_identity() -> str:
    """The code a run's numbers depend on: numpy and numba versions, a hash of quasivel's computing modules
    and the batch engine asked for (``$QUASIVEL_BATCH_ENGINE``: the vectorized and the scalar engine agree
    to about 1e-11 of each quantity's scale, not to the bit). The engine that ran each row is in the
    row (the ``engine`` column: ``vectorized`` or ``scalar``).

    Modules that only present results (:data:`_PRESENTATION`: CLI, plots, reports)
    are left out. Computed once per process.
    """
    import numba

    root = Path(__file__).parents[1]  # the package: every subpackage
    h = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        if f.relative_to(root).as_posix() in _PRESENTATION:
            continue
        h.update(f.relative_to(root).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    engine = os.environ.get("QUASIVEL_BATCH_ENGINE", "auto").strip().lower() or "auto"
    return (f"numpy {np.__version__}, numba {numba.__version__}, source {h.hexdigest()[:16]}, "
            f"batch engine {engine} (the engine that ran each row: its engine column)")


@functools.cache
def cpu_identity() -> str:
    """The CPU the kernel is compiled for (numba's target: host name and features, unless overridden)."""
    import llvmlite.binding as llvm
    import numba

    name = numba.config.CPU_NAME or llvm.get_host_cpu_name()
    features = numba.config.CPU_FEATURES or llvm.get_host_cpu_features().flatten()
    digest = hashlib.sha256(",".join(sorted(features.split(","))).encode()).hexdigest()[:10]
    return f"{platform.machine()} {name} (features {digest})"


def process_identity() -> tuple[str, str]:
    """``(code_identity(), cpu_identity())`` of this process; what a Dask worker is checked against."""
    return code_identity(), cpu_identity()


# ----------------------------------------------------------------------------- the lock
class SweepLock:
    """An exclusive lock on ``<file>.lock`` while a sweep writes ``<file>`` (``fcntl.flock``).

    Released by the kernel when the process dies, so a killed sweep never leaves
    a stale lock; the lock file is removed on :meth:`release`.

    Parameters
    ----------
    path : Path
        The sweep file.
    """

    def __init__(self, path: Path):
        self.db = Path(path)
        self.path = self.db.with_name(self.db.name + ".lock")
        self._fd = None

    def acquire(self) -> "SweepLock":
        """Take the lock or raise :class:`ConfigError` at once if another sweep holds it."""
        if fcntl is None:  # pragma: no cover
            return self
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                holder = os.read(fd, 32).decode(errors="replace").strip()
                os.close(fd)
                pid = f" (pid {holder})" if holder.isdigit() else ""
                raise ConfigError(f"is in use by another quasivel sweep{pid}; wait for it to finish or choose "
                                  "another --out", source=str(self.db)) from None
            try:  # the holder before us may have removed the file after we opened it: lock the current one
                current = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                current = False
            if current:
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        return self

    def release(self):
        """Remove the lock file and release the lock (in that order, see :meth:`acquire`)."""
        if self._fd is None:
            return
        try:
            os.unlink(self.path)
        except FileNotFoundError:
            pass
        os.close(self._fd)
        self._fd = None

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()


# ----------------------------------------------------------------------------- the database
def connect(path: Path, *, readonly: bool = False) -> sqlite3.Connection:
    """A connection in autocommit mode (transactions are explicit), 30 s busy timeout.

    Parameters
    ----------
    path : Path
    readonly : bool
        Open with ``mode=ro`` (never creates the file).
    """
    uri = path.resolve().as_uri() + ("?mode=ro" if readonly else "?mode=rwc")
    try:
        return sqlite3.connect(uri, uri=True, isolation_level=None, timeout=30.0)
    except sqlite3.OperationalError as exc:
        raise ConfigError(f"cannot open: {exc}", source=str(path)) from None


def check_sqlite(path: Path):
    """Refuse a non-empty file without the SQLite header (SQLite itself takes a short file for an empty one).

    Parameters
    ----------
    path : Path
    """
    if path.is_dir():
        raise ConfigError("is a directory, expected a .sqlite file", source=str(path))
    try:
        with open(path, "rb") as f:
            head = f.read(len(_SQLITE_MAGIC))
    except FileNotFoundError:
        return
    if head and head != _SQLITE_MAGIC:
        raise ConfigError("is not a SQLite file (left untouched)", source=str(path))


def tables(con: sqlite3.Connection, path: Path) -> set[str]:
    """Names of the tables; a file SQLite cannot read is refused (and ``con`` closed).

    Parameters
    ----------
    con : sqlite3.Connection
    path : Path
        For the message.
    """
    try:
        return {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    except sqlite3.DatabaseError:
        con.close()
        raise ConfigError("is not a SQLite file (left untouched)", source=str(path)) from None


def read_meta(con: sqlite3.Connection) -> dict[str, str]:
    """The ``meta`` table as a dict.

    Parameters
    ----------
    con : sqlite3.Connection
    """
    return dict(con.execute("SELECT key, value FROM meta"))


def _same(key: str, ours: str, theirs: str | None) -> bool:
    if theirs is None:
        return False
    if key in ("dt", "t_final"):
        return float(ours) == float(theirs)
    if key == "controllers":
        return sorted(ours.split(",")) == sorted(theirs.split(","))
    return ours == theirs


def _refusal(key: str, ours: str, theirs: str | None) -> str:
    label, there = IDENTITY[key], "not recorded" if theirs is None else repr(theirs)
    if key == "scenario_sha256" and ours.startswith("in-memory:"):
        label = "scenario built in Python (its content)"
    if key == "cpu":
        return (f"written on another CPU: {there} there, {ours!r} here; the compiled kernel may round differently, "
                "so resuming would mix runs of two CPUs (resume on that CPU type, or choose another --out)")
    if key in ("schema_version", "quasivel_version", "code"):
        return (f"written by another version of quasivel: {label} is {there} there, {ours!r} here; resuming would "
                "mix runs of two code versions (finish it with that version, or choose another --out)")
    return (f"written by another sweep: {label} is {there} there, {ours!r} here (to resume, give the same "
            "scenario, SPEC, seed, dt, t_final and controllers; or choose another --out)")


def _schema() -> list[str]:
    metric_cols = ", ".join([f"{m} REAL" for m in SCALAR_METRICS] + [f"{m} TEXT" for m in AXIS_METRICS])
    return [
        "CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)",
        "CREATE TABLE IF NOT EXISTS runs (sample INTEGER NOT NULL, controller TEXT NOT NULL, seed INTEGER NOT NULL, "
        "status TEXT NOT NULL, steps INTEGER NOT NULL, reason TEXT, params TEXT NOT NULL, engine TEXT, "
        f"{metric_cols}, PRIMARY KEY (sample, controller))",
    ]


def open_for_sweep(path: Path, meta: dict[str, str]) -> sqlite3.Connection:
    """Create the file, or check that it belongs to this sweep; never modifies a foreign file.

    Hold a :class:`SweepLock` first. A resumed file is checkpointed at once, so
    the chunks of an earlier, killed sweep move from the ``-wal`` file into the file.

    Parameters
    ----------
    path : Path
    meta : dict of str
        The ``meta`` of this sweep; every key of :data:`IDENTITY` must agree with the file's.

    Raises
    ------
    ConfigError
        Not SQLite, not a sweep, or another sweep (the message names the field).
    """
    check_sqlite(path)
    con = connect(path)
    found = tables(con, path)
    try:
        if found and not {"meta", "runs"} <= found:
            raise ConfigError("is a SQLite file but not a quasivel sweep (no meta/runs tables); left untouched",
                              source=str(path))
        if not found:
            con.execute("PRAGMA journal_mode = WAL")
            con.execute("BEGIN IMMEDIATE")
            for stmt in _schema():
                con.execute(stmt)
            con.executemany("INSERT OR IGNORE INTO meta (key, value) VALUES (?, ?)", meta.items())
            con.execute("COMMIT")
        con.execute("PRAGMA synchronous = NORMAL")  # WAL + NORMAL: a killed process never corrupts the file
        theirs = read_meta(con)
        for key in IDENTITY:
            if not _same(key, meta[key], theirs.get(key)):
                raise ConfigError(_refusal(key, meta[key], theirs.get(key)), source=str(path), key=key)
        checkpoint(con)
    except sqlite3.OperationalError as exc:
        con.close()
        raise ConfigError(f"cannot write: {exc}", source=str(path)) from None
    except BaseException:
        con.close()
        raise
    return con


def commit(con: sqlite3.Connection, rows: list[tuple]) -> int:
    """Insert one chunk's rows in one transaction (all or none); return how many were new.

    Parameters
    ----------
    con : sqlite3.Connection
    rows : list of tuple
        In the order of :data:`RUN_COLUMNS`; a row already in the file is skipped.
    """
    sql = f"INSERT OR IGNORE INTO runs ({', '.join(RUN_COLUMNS)}) VALUES ({', '.join('?' * len(RUN_COLUMNS))})"
    con.execute("BEGIN IMMEDIATE")
    try:
        inserted = con.executemany(sql, rows).rowcount
    except BaseException:
        con.execute("ROLLBACK")
        raise
    con.execute("COMMIT")
    return max(0, inserted)


def checkpoint(con: sqlite3.Connection):
    """Copy the ``-wal`` file into the database and truncate it (waits at most 2 s for readers).

    Parameters
    ----------
    con : sqlite3.Connection
    """
    try:
        con.execute("PRAGMA busy_timeout = 2000")
        con.execute("PRAGMA wal_checkpoint(TRUNCATE)").fetchall()
        con.execute("PRAGMA busy_timeout = 30000")
    except sqlite3.Error:  # a reader in a long transaction: the WAL stays part of the file
        pass


_DONE = "SELECT sample FROM runs WHERE sample >= ? AND sample < ? GROUP BY sample HAVING count(*) >= ?"


def done_count(con: sqlite3.Connection, samples: int, n_controllers: int) -> int:
    """How many of the samples ``0 .. samples-1`` have a row for every controller.

    Parameters
    ----------
    con : sqlite3.Connection
    samples, n_controllers : int
    """
    return con.execute(f"SELECT count(*) FROM ({_DONE})", (0, samples, n_controllers)).fetchone()[0]


def plan_chunks(con: sqlite3.Connection, samples: int, n_controllers: int, chunk_size: int):
    """Yield the samples still to run, in order, as lists of ``chunk_size`` (the last may be shorter).

    Reads the file :data:`_WINDOW` samples at a time when the plan reaches them,
    so memory is bounded whatever ``samples`` is; the sample indices alone fix
    the draws, so the chunking never changes the rows.

    Parameters
    ----------
    con : sqlite3.Connection
    samples : int
        Samples ``0 .. samples-1``.
    n_controllers : int
        A sample is done when it has this many rows.
    chunk_size : int
    """
    chunk: list[int] = []
    for a in range(0, samples, _WINDOW):
        b = min(samples, a + _WINDOW)
        done = {r[0] for r in con.execute(_DONE, (a, b, n_controllers))}
        for i in range(a, b):
            if i not in done:
                chunk.append(i)
                if len(chunk) == chunk_size:
                    yield chunk
                    chunk = []
    if chunk:
        yield chunk
