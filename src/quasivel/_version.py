"""The installed distribution's version (``quasivel.__version__``), from the standard library only.

The one source is ``version`` in pyproject.toml. The subpackages that stamp files with it
(the generated C, the FMUs, the result files, report.html, the sweep store) read it here,
not from :mod:`quasivel` itself, so that nothing below the top-level package imports it.
"""

from __future__ import annotations

from functools import cache

__all__ = ["version"]


@cache
def version() -> str:
    """The installed quasivel's version, or ``"0+unknown"`` for a source tree never installed."""
    from importlib.metadata import PackageNotFoundError, version as _dist_version

    try:
        return _dist_version("quasivel")
    except PackageNotFoundError:
        return "0+unknown"
