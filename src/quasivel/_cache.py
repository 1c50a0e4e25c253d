"""Where Numba keeps the compiled kernel: one directory however quasivel is started.

Numba's default is a ``__pycache__`` next to the sources, while ``make paper``
used to point ``NUMBA_CACHE_DIR`` at the repository's ``.numba_cache``; each
way of starting the package then compiled the kernel afresh (about 13 s).
Importing :mod:`quasivel` now sets ``NUMBA_CACHE_DIR``, unless the user has
set it, to a per-user directory before Numba is imported, so ``quasivel``,
``python -m quasivel``, ``import quasivel`` and the worker processes of a sweep
(which inherit the environment) all read and write the same cache.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

__all__ = ["configure_numba_cache", "default_cache_dir"]

#: The environment variable Numba reads its cache directory from.
ENV = "NUMBA_CACHE_DIR"


def default_cache_dir() -> Path:
    """The per-user cache directory of the compiled kernel.

    ``$XDG_CACHE_HOME/quasivel/numba`` (``~/.cache/quasivel/numba`` when
    ``XDG_CACHE_HOME`` is unset; ``%LOCALAPPDATA%\\quasivel\\numba`` on Windows).

    Returns
    -------
    pathlib.Path
        The directory (not created).
    """
    if os.name == "nt" and os.environ.get("LOCALAPPDATA"):
        base = Path(os.environ["LOCALAPPDATA"])
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "quasivel" / "numba"


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return os.access(path, os.W_OK | os.X_OK)


def configure_numba_cache() -> str:
    """Set ``NUMBA_CACHE_DIR`` to :func:`default_cache_dir` unless the user has set it.

    A cache directory that cannot be created falls back to one under the
    system's temporary directory. If Numba was imported before quasivel, its
    already-read configuration is updated too.

    Returns
    -------
    str
        The cache directory in use.
    """
    chosen = os.environ.get(ENV)
    if not chosen:
        path = default_cache_dir()
        if not _writable(path):
            import tempfile

            path = Path(tempfile.gettempdir()) / f"quasivel-numba-{os.getuid() if hasattr(os, 'getuid') else 'user'}"
            _writable(path)  # created here; if even that fails, Numba reports the directory it cannot use
        chosen = os.environ[ENV] = str(path)
        numba = sys.modules.get("numba")
        if numba is not None and not getattr(numba.config, "CACHE_DIR", ""):
            numba.config.CACHE_DIR = chosen
    return chosen
