"""The trajectory file formats of ``quasivel run --format`` and a writer of the chosen ones."""

from __future__ import annotations

from pathlib import Path

from ..errors import ArgumentError

__all__ = ["FORMATS", "parse_formats", "write_trajectory"]

#: Accepted names, in the order files are written; each writes ``trajectory.<name>``.
FORMATS = ("csv", "mat", "parquet")


def parse_formats(text: str, option: str = "--format", choices: tuple[str, ...] = FORMATS) -> tuple[str, ...]:
    """The formats of a comma list such as ``"csv,mat,parquet"``, in ``choices`` order, each once.

    Parameters
    ----------
    text : str
        Comma-separated names (case and spaces ignored).
    option : str
        The option named in the error message.
    choices : tuple of str
        The accepted names (default :data:`FORMATS`; ``quasivel run`` adds ``bag``).

    Raises
    ------
    ArgumentError
        One line naming ``option``: an empty list or an unknown name.
    """
    names = [s.strip().lower() for s in str(text).split(",")]
    if not any(names) or "" in names:
        raise ArgumentError(f"{option} {text!r}: empty format name; give a comma list of {', '.join(choices)}")
    twice = sorted({s for s in names if names.count(s) > 1})
    if twice:
        raise ArgumentError(f"{option} {text!r}: '{twice[0]}' is given more than once")
    unknown = [s for s in names if s not in choices]
    if unknown:
        raise ArgumentError(f"{option} {text!r}: unknown format '{unknown[0]}'; choose from {', '.join(choices)}")
    return tuple(f for f in choices if f in names)


def write_trajectory(result, out_dir, formats=("csv",)) -> list[Path]:
    """Write ``out_dir/trajectory.<format>`` for each format, by the :class:`~quasivel.Result` writers.

    Parameters
    ----------
    result : Result
        The samples to write (all of them, in every format).
    out_dir : str or Path
        An existing directory.
    formats : sequence of str
        Names from :data:`FORMATS`.

    Returns
    -------
    list of Path
        The files written.
    """
    from .mat import write_mat
    from .parquet import write_parquet

    writers = {"csv": result.to_csv, "mat": lambda path: write_mat(result, path),
               "parquet": lambda path: write_parquet(result, path)}
    return [writers[f](Path(out_dir) / f"trajectory.{f}") for f in formats]
