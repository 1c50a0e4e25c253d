"""The data contract between Python and the compiled engine, in one public place.

Every flat array the compiled kernel reads or writes is described here by one table of named
fields, from which the offsets, sizes and slices follow; the packing of a law
(:func:`quasivel.control.base.pack_law`), the slicing of a run's log
(:func:`quasivel.sim.simulate.simulate_closed_loop`), the metrics' names (the batch, the sweep
store), the real-time law's buffer and the C code generator read them from here.
``tests/test_layout.py`` holds the compiled kernel's own offsets
(:func:`quasivel.engine._kernel_law.law_layout`, :func:`quasivel.engine._kernel_metrics.metrics_size`)
to these tables.

Layouts (n the degrees of freedom, ne the length of eta: n, or 7 with a quaternion; k thrusters):

* the closed-loop state ``x = [eta (ne), nu (n), z (n)]`` (``state_layout``, by variant);
* the law ``c`` (:data:`LAW_FIELDS`, :func:`law_fields`, :func:`law_size`): the controller's model
  ``M, D_lin, D_quad`` (n x n), ``K_D`` (n x n), ``hydro = [W, B, r_g, r_b]`` (8), ``k_I``, ``Lambda``,
  ``tau_max`` (n), ``kind`` (1: ``LAW28``, ``PID``, ``COMPUTED_TORQUE``, ``SMC``),
  the kind's gains ``g1, g2, g3`` (n), ``robust`` (1), ``beta``, ``phi`` (n) of (37), ``Upsilon_inv``
  (n x n);
* a log row (:func:`log_fields`): ``[x, nu_d, tau_cmd, tau, L, f (k), f_cmd (k)]``;
* the thrusters' structure ``Act`` (``act_structure``, allocation methods ``METHODS``);
* the per-run metrics (:func:`metrics_fields`): the per-axis blocks of ``AXIS_METRICS`` (n each),
  ``SCALAR_METRICS``, then the previous applied tau (n, working memory).
"""

from __future__ import annotations

from ._kernel import bounds_size, log_width, n_log_samples, state_layout, state_size
from ._kernel_law import COMPUTED_TORQUE, LAW28, PID, SMC
from ._kernel_metrics import AXIS_METRICS, SCALAR_METRICS, metrics_size
from .structures import METHODS, act_structure

__all__ = ["LAW28", "PID", "COMPUTED_TORQUE", "SMC", "LAW_KINDS", "LAW_FIELDS", "law_fields", "law_size",
           "law_offsets", "state_layout", "log_fields", "metrics_fields", "AXIS_METRICS", "SCALAR_METRICS",
           "metrics_size", "bounds_size", "log_width", "n_log_samples", "state_size", "METHODS", "act_structure"]

#: The law kinds by name.
LAW_KINDS = {"law28": LAW28, "pid": PID, "computed_torque": COMPUTED_TORQUE, "smc": SMC}

#: The law array's fields in order, each with its size as a function of n ("nn": n x n).
LAW_FIELDS = (("M", "nn"), ("D_lin", "nn"), ("D_quad", "nn"), ("K_D", "nn"), ("hydro", 8), ("k_I", "n"),
              ("Lambda", "n"), ("tau_max", "n"), ("kind", 1), ("g1", "n"), ("g2", "n"), ("g3", "n"),
              ("robust", 1), ("beta", "n"), ("phi", "n"), ("Upsilon_inv", "nn"))


def _size(spec, n: int) -> int:
    return n * n if spec == "nn" else n if spec == "n" else int(spec)


def _slices(fields, n: int) -> dict[str, slice]:
    out, o = {}, 0
    for name, spec in fields:
        s = _size(spec, n)
        out[name] = slice(o, o + s)
        o += s
    out["size"] = o
    return out


def law_fields(n: int) -> dict[str, slice]:
    """The slice of each field of the law array ``c`` (:data:`LAW_FIELDS`), and ``"size"``.

    Parameters
    ----------
    n : int
        Degrees of freedom.
    """
    return _slices(LAW_FIELDS, n)


def law_size(n: int) -> int:
    """Length of the law array ``c``.

    Parameters
    ----------
    n : int
        Degrees of freedom.
    """
    return law_fields(n)["size"]


def law_offsets(n: int) -> tuple[int, ...]:
    """The offsets the compiled law reads (:func:`quasivel.engine._kernel_law.law_layout`'s order):
    ``K_D, hydro, k_I, Lambda, tau_max, kind, g1, g2, g3, robust, beta, phi, Upsilon_inv``.

    Parameters
    ----------
    n : int
        Degrees of freedom.
    """
    f = law_fields(n)
    return tuple(f[k].start for k in ("K_D", "hydro", "k_I", "Lambda", "tau_max", "kind", "g1", "g2", "g3",
                                      "robust", "beta", "phi", "Upsilon_inv"))


def log_fields(n: int, ne: int | None = None, k: int = 0) -> dict[str, slice]:
    """The slices of a log row ``[eta, nu, z, nu_d, tau_cmd, tau, L, f, f_cmd]``, and ``"size"``.

    Parameters
    ----------
    n : int
        Degrees of freedom.
    ne : int, optional
        Length of eta (default n; 7 with a quaternion).
    k : int
        Thrusters (0: no thrust columns).
    """
    ne = n if ne is None else ne
    return _slices((("eta", ne), ("nu", n), ("z", n), ("nu_d", n), ("tau_cmd", n), ("tau", n), ("lyapunov", 1),
                    ("thrust", k), ("thrust_cmd", k)), n)


def metrics_fields(n: int) -> dict[str, slice]:
    """The slice of each metric in the per-run metrics array (per-axis ones n wide), and ``"size"``.

    Parameters
    ----------
    n : int
        Degrees of freedom.
    """
    fields = [(name, "n") for name in AXIS_METRICS] + [(name, 1) for name in SCALAR_METRICS] + [("tau_prev", "n")]
    return _slices(fields, n)
