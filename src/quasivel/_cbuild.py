"""Building a C text into a shared library in the compiled kernel's cache directory, once.

The engine's C parts (the thrust allocation, :mod:`quasivel.model.allocation_c`; the single run,
:mod:`quasivel.engine.run_c`) are built by the C compiler the first time a cache directory needs
them, under a name that is a hash of their text: a changed source builds afresh, and two processes
building at once both leave a whole file (the build is staged and renamed). Only the standard
library is imported here.

A build says so on stderr, one line before and one after (``QUASIVEL_COMPILE_NOTICE=0``,
:data:`NOTICE_ENV`, silences them, as it does numba's compile notice of
:mod:`quasivel.engine.compiling`).
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from . import _cache
from .errors import QuasivelError

__all__ = ["cache_dir", "build", "NOTICE_ENV"]

#: Environment variable: ``0`` silences the lines a build (or a numba compile) writes to stderr.
NOTICE_ENV = "QUASIVEL_COMPILE_NOTICE"
#: Seconds a wait for a build may last before it is announced (as numba's compile notice).
NOTICE_AFTER = 1.0


def cache_dir() -> Path:
    """The compiled kernel's cache directory, or a per-user one under the temporary directory if it is not writable."""
    d = Path(_cache.configure_numba_cache())  # the user's NUMBA_CACHE_DIR if set
    try:
        d.mkdir(parents=True, exist_ok=True)
        if os.access(d, os.W_OK | os.X_OK):
            return d
    except OSError:
        pass
    return Path(tempfile.gettempdir()) / f"quasivel-{getattr(os, 'getuid', lambda: 0)()}" / d.name


def build(text: str, stem: str, cc: str, flags, what: str, hint: str, quiet: bool = False) -> Path:
    """The shared library of the C ``text``: ``<cache>/<stem>-<hash of text and flags>.so``, built if absent.

    Parameters
    ----------
    text : str
        The whole translation unit.
    stem : str
        The library's name before its hash.
    cc : str
        The C compiler.
    flags : sequence of str
        Its options (``-shared`` among them).
    what : str
        What is built, for the error message ("the thrust allocation").
    hint : str
        How to do without it, appended to the error message.
    quiet : bool
        Write no line to stderr (a build in the background, :func:`quasivel.engine.run_c.prebuild`).

    Raises
    ------
    QuasivelError
        The compiler failed: the message gives its first error line and ``hint``.
    """
    key = hashlib.sha256("\0".join([text, cc, *flags]).encode()).hexdigest()[:16]
    out = cache_dir() / f"{stem}-{key}.so"
    if out.is_file():
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    staged = out.with_name(f"{out.name}.{os.getpid()}.tmp")
    loud = not quiet and os.environ.get(NOTICE_ENV, "").strip() != "0"
    if loud:
        print(f"quasivel: building {what} for this machine with {cc} (once; kept in {out.parent}) ...",
              file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix=f"{stem}-") as tmp:
        src = Path(tmp) / f"{stem}.c"
        src.write_text(text)
        try:
            res = subprocess.run([cc, *flags, "-o", str(staged), str(src), "-lm"], capture_output=True, text=True,
                                 timeout=300)
            problem = None if res.returncode == 0 and staged.is_file() else next(
                (ln for ln in res.stderr.splitlines() if "error" in ln), res.stderr.strip()[:200])
        except (OSError, subprocess.TimeoutExpired) as exc:
            problem = str(exc)
    if problem is not None:
        staged.unlink(missing_ok=True)
        raise QuasivelError(f"building {what} with {cc} failed: {problem}; {hint}")
    os.replace(staged, out)
    if loud:
        print(f"quasivel: built {what} in {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
    return out
