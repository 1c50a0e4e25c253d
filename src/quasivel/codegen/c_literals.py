"""C literals that read back as exactly the Python numbers they come from.

Every generated unit (the law, the plant, the allocation, the guidance, the FMUs) writes its
constants through these two functions, so that the C computes with the bits Python has.
"""

from __future__ import annotations

import math

from ..errors import ConfigError

__all__ = ["c_double", "c_array"]


def c_double(x: float) -> str:
    """A C double literal that reads back as exactly ``x``: ``%.17g``, ``HUGE_VAL`` for +-inf.

    Parameters
    ----------
    x : float
        A finite number, or +-inf (an axis without saturation).

    Raises
    ------
    ConfigError
        For NaN, which no law constant may be.
    """
    x = float(x)
    if math.isnan(x):
        raise ConfigError("a constant of the law is NaN: cannot generate C for it")
    if math.isinf(x):
        return "HUGE_VAL" if x > 0 else "-HUGE_VAL"
    s = "%.17g" % x
    if not any(ch in s for ch in ".en"):
        s += ".0"  # a double literal (and -0.0 keeps its sign)
    return s


def c_array(name: str, values, comment: str, per_line: int = 6) -> str:
    """A ``static const double name[]`` definition of ``values`` (flattened) under a comment.

    Parameters
    ----------
    name : str
        The C identifier.
    values : array_like
        The numbers (:func:`c_double` each).
    comment : str
        What they are, with units.
    per_line : int
        Numbers per line.
    """
    import numpy as np

    vals = [c_double(v) for v in np.asarray(values, dtype=float).ravel()]
    rows = [", ".join(vals[i:i + per_line]) for i in range(0, len(vals), per_line)]
    body = ",\n    ".join(rows)
    return f"/* {comment} */\nstatic const double {name}[{len(vals)}] = {{\n    {body}\n}};\n"
