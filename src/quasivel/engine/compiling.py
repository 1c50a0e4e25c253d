"""What a first call does while numba compiles the engine: says so on stderr, and keeps Python's GC out of the way.

Numba compiles an entry of :mod:`quasivel.engine.entries` on its first call in a fresh cache
(seconds to tens of seconds; a cache hit loads it in milliseconds and fires no compile). This
module listens to numba's ``numba:compile`` events (``numba.core.event``) for quasivel's own
functions, and around the outermost one:

* after :data:`NOTICE_AFTER` seconds of compiling it writes one line to stderr naming what compiles
  and where the machine code is kept, and a second line with the time when it is done, so a first
  ``quasivel run`` or a sweep's first chunk does not look hung;
* it switches the cyclic garbage collector off (``gc.disable()``) and instead collects the
  young generations once after each compiled function (``gc.collect(1)``).
  Numba's typing and lowering allocate millions of short-lived objects; with the collector's
  automatic thresholds a first compile took 0-8 % longer (``benchmarks/compile_gc.py``,
  benchmarks/README.md). One collection per function keeps the garbage of the compile bounded (the
  same peak memory), and the collector is switched back on when the compile ends.

A compile in one thread is serialized by numba's compiler lock, so one depth counter per process
suffices. ``QUASIVEL_COMPILE_NOTICE=0`` silences the lines (``quasivel warmup``'s workers, which
report each entry's time themselves, do so).
"""

from __future__ import annotations

import gc
import os
import sys
import threading
import time

from numba.core import config, event

__all__ = ["NOTICE_AFTER", "GC_OFF", "GC_COLLECT", "NOTICE_ENV", "install"]

#: Seconds of compiling after which the first line is written.
NOTICE_AFTER = 1.0
#: Switch the collector off while quasivel's functions compile (False: its automatic collections
#: run as usual, the baseline of ``benchmarks/compile_gc.py``).
GC_OFF = True
#: The generation ``gc.collect`` is called with after each function numba compiles while the
#: collector is off.
GC_COLLECT = 1
#: Environment variable: ``0`` silences the lines (the GC tuning stays); the C builds read it too.
from .._cbuild import NOTICE_ENV  # noqa: E402

_PACKAGE = __name__.split(".")[0]


def _ours(ev) -> bool:
    d = ev.data.get("dispatcher") if isinstance(ev.data, dict) else None
    return getattr(getattr(d, "py_func", None), "__module__", "").startswith(_PACKAGE + ".")


def _name(ev) -> str:
    return ev.data["dispatcher"].py_func.__qualname__


class _Listener(event.Listener):
    """Counts nested compiles; acts at the outermost one's start and end."""

    def __init__(self):
        self.depth = 0
        self.t0 = 0.0
        self.timer = None
        self.said = False
        self.gc_was_on = True

    def on_start(self, ev):
        if self.depth == 0:
            if not _ours(ev):
                return
            self.t0 = time.perf_counter()
            self.said = False
            self.gc_was_on = gc.isenabled()
            if GC_OFF:
                gc.disable()
            if os.environ.get(NOTICE_ENV, "1") != "0":
                self.timer = threading.Timer(NOTICE_AFTER, self._say, (_name(ev),))
                self.timer.daemon = True
                self.timer.start()
        self.depth += 1

    def on_end(self, ev):
        if self.depth == 0:
            return
        self.depth -= 1
        if GC_OFF:
            gc.collect(GC_COLLECT)
        if self.depth:
            return
        if self.timer is not None:
            self.timer.cancel()
            self.timer.join()  # a first line being written finishes before the second
            self.timer = None
        if GC_OFF and self.gc_was_on:
            gc.enable()
        if self.said:
            _write(f"quasivel: compiled {_name(ev)} in {time.perf_counter() - self.t0:.1f} s\n")

    def _say(self, name):
        self.said = True
        where = config.CACHE_DIR or "numba's default cache directory"
        _write(f"quasivel: compiling the engine's {name} for this machine (first use of this form; "
               f"kept in {where}) ...\n")


def _write(text: str) -> None:
    try:
        sys.stderr.write(text)
        sys.stderr.flush()
    except (OSError, ValueError, AttributeError):  # no stderr (a daemon), or closed
        pass


_installed = None


def install() -> None:
    """Register the listener once per process (the engine's modules call it at import)."""
    global _installed
    if _installed is None:
        _installed = _Listener()
        event.register("numba:compile", _installed)
