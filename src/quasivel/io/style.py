"""What every figure shares, PNG (Matplotlib) and ``report.html`` (Plotly) alike.

* :data:`PALETTE`: the colours, one tuple for both writers (an axis, a thruster or a controller
  keeps its colour across panels, files and formats). It is Matplotlib's ``tab10``, so figures
  that use ``"C0"`` ... ``"C9"`` draw the same colours.
* :func:`paper_case`: whether a run is one of the paper's Cases 1-3 (Herman & Adamski 2017,
  Sec. 4), the one test behind the paper's figure numbers (:data:`PAPER_FIGURES`) and the claim
  markers (:data:`CLAIM_TIME`) in titles; any other scenario gets neither.
* :func:`overlay_labels`: the legend entries of runs drawn over each other, saying so when two
  runs give the same traces ("slotine_li = gvc here: Upsilon = I").
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["PALETTE", "color", "PAPER_CASES", "PAPER_FIGURES", "CLAIM_TIME", "paper_case", "paper_figure",
           "coinciding", "overlay_labels", "COINCIDE_TOLERANCE"]

#: The colours of every figure (Matplotlib's ``tab10``, hex), in order.
PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
           "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")

#: The built-in scenarios of the paper's Sec. 4, in order.
PAPER_CASES = ("case1", "case2", "case3")

#: The paper's figure for (case, figure key): Fig. 3 is the desired velocity of all cases.
PAPER_FIGURES = {("case1", "velocity_errors"): 4, ("case1", "control"): 5, ("case2", "velocity_errors"): 6,
                 ("case2", "control"): 7, ("case3", "velocity_errors"): 8, ("case3", "control"): 9,
                 **{(c, "desired_velocities"): 3 for c in PAPER_CASES}}

#: The time (s) after which the paper's claims speak of the errors ("after about 30 s", Sec. 4).
CLAIM_TIME = 30.0

#: Two traces coincide when they differ by at most this fraction of their scale (:func:`coinciding`).
COINCIDE_TOLERANCE = 1e-9

#: The law each paper case runs (the shipped files' ``[controller] type``).
_PAPER_LAW = "gvc"


def color(i: int) -> str:
    """The ``i``-th colour of :data:`PALETTE` (cycling).

    Parameters
    ----------
    i : int
        Index of the axis, thruster or run.
    """
    return PALETTE[i % len(PALETTE)]


def paper_case(metadata: dict) -> str | None:
    """The paper's case a run is (``"case1"``, ``"case2"``, ``"case3"``), or None for any other run.

    A run is the paper's when it came from the shipped scenario file of that name (not a user's
    file that happens to be called ``case3.toml``) and runs the paper's law, GVC; a changed step or
    horizon keeps it the paper's case.

    Parameters
    ----------
    metadata : dict
        ``Result.metadata``: its ``scenario``, ``scenario_file`` and ``controller``.
    """
    from .. import _config

    name = metadata.get("scenario")
    if name not in PAPER_CASES or metadata.get("controller") != _PAPER_LAW:
        return None
    source, shipped = metadata.get("scenario_file"), _config.builtin_path("scenarios", name)
    if not source or shipped is None:
        return None
    try:
        same = Path(source).resolve() == shipped.resolve()
    except OSError:
        same = False
    return name if same else None


def paper_figure(metadata: dict, key: str) -> int | None:
    """The number of the paper's figure that a figure of a run corresponds to, or None.

    Parameters
    ----------
    metadata : dict
        ``Result.metadata`` (:func:`paper_case`).
    key : str
        The figure: ``desired_velocities``, ``velocity_errors`` or ``control``.
    """
    case = paper_case(metadata)
    return PAPER_FIGURES.get((case, key)) if case else None


def coinciding(a: np.ndarray, b: np.ndarray, tolerance: float = COINCIDE_TOLERANCE) -> bool:
    """Whether two logged traces are the same to round-off, axis by axis.

    ``max_t |a_i - b_i| <= tolerance * max_t max(|a_i|, |b_i|)`` for every column ``i``; arrays
    of different shapes never coincide.

    Parameters
    ----------
    a, b : ndarray, shape (K, n)
        The traces (samples x axes).
    tolerance : float
        Fraction of each axis's scale.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        return False
    if a.size == 0:
        return True
    a2, b2 = a.reshape(len(a), -1), b.reshape(len(b), -1)
    scale = np.maximum(np.abs(a2).max(axis=0), np.abs(b2).max(axis=0))
    return bool(np.all(np.abs(a2 - b2).max(axis=0) <= tolerance * scale))


def _upsilon_is_identity(result) -> bool:
    """The law's model is the plant (same vehicle) and the plant's Upsilon (3) is the identity."""
    md = result.metadata
    U = md.get("plant_Upsilon")
    if U is None or md.get("controller_model") != md.get("vehicle"):
        return False
    U = np.asarray(U, dtype=float)
    return bool(np.allclose(U, np.eye(len(U)), rtol=0.0, atol=1e-12))


def overlay_labels(results: dict) -> dict:
    """The legend entry of each run in an overlay, and which earlier run it coincides with.

    A run whose velocity error and applied tau both equal an earlier run's (:func:`coinciding`)
    is labelled ``"<name> = <earlier> here"``, with the reason when it is known: for
    ``slotine_li`` and ``gvc``, ``": Upsilon = I"`` when the law's model is the plant and its
    Upsilon (in the metadata) is the identity, so that (13) is (38). Any other run keeps its name.

    Parameters
    ----------
    results : dict of str to Result
        The runs, by name (controller), in drawing order.

    Returns
    -------
    dict of str to (str, str or None)
        By name: ``(label, name of the earlier run it coincides with, or None)``.
    """
    out, seen = {}, []
    for name, r in results.items():
        same = next((o for o, ro in seen if len(ro.t) == len(r.t) and coinciding(ro.error, r.error)
                     and coinciding(ro.tau, r.tau)), None)
        if same is None:
            out[name] = (name, None)
        else:
            why = ""
            pair = {name, same} == {"gvc", "slotine_li"}
            if pair and _upsilon_is_identity(r) and _upsilon_is_identity(results[same]):
                why = ": Upsilon = I"
            out[name] = (f"{name} = {same} here{why}", same)
        seen.append((name, r))
    return out
