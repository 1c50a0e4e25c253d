"""Tracking metrics of a :class:`~quasivel.sim.simulate.Result`: the one definition of each.

All integrals use the trapezoidal rule on the logged samples; errors are
``nu~ = nu_d - nu`` per axis (m/s, rad/s).

Clock. ``t`` is the simulation clock as logged (``Result.t``), which need not
start at 0: the ITAE weight ``t`` and the windows "after 5 s" and "the last
10 s" are read on that clock, exactly as the compiled kernel computes the same
metrics for :func:`quasivel.simulate_batch` (``quasivel.engine.entries.accumulate``).
Durations are counted from the first sample ``t[0]``: the settling time is
``t_s - t[0]``.

Settling time (:func:`settling_time_of`): with ``j`` the last sample at which
``|e| >= band``, the time ``t[j + 1] - t[0]`` from which ``|e|`` stays below the
band; **0** when ``|e| < band`` at every sample (the error never leaves the band),
**inf** when the last sample is still outside it (not settled within the run).

Overshoot (:func:`overshoot_of`): how far the error crosses zero, relative to
its initial value, ``max(0, max_k(-sign(e_0) e_k)) / |e_0|``; **0** for an error
that starts at zero (``|e_0| <= ZERO_ERROR``).
"""

from __future__ import annotations

import numpy as np

from ..engine import entries

__all__ = ["worst_rms_text", "iae", "ise", "itae", "rms_after", "max_abs_after", "saturation_fraction", "summary", "settling_time",
           "settling_time_of", "overshoot", "overshoot_of", "control_energy", "comparison_row", "AFTER_TIMES",
           "SETTLING_BAND", "ZERO_ERROR", "tau_variation", "sliding_xi", "max_abs_s_xi_after", "max_abs_z",
           "LAST_WINDOW"]

#: Times (s) after which the maximum |error| is reported in summaries.
AFTER_TIMES = (5.0, 10.0, 20.0, 30.0)


#: Length (s) of the closing window of ``rms_last_10s`` and ``max_abs_s_xi_last_10s`` (the kernel's).
LAST_WINDOW = entries.LAST


def _trapz(y, t):
    return np.trapezoid(y, t, axis=0) if hasattr(np, "trapezoid") else np.trapz(y, t, axis=0)


def iae(result) -> np.ndarray:
    """Integral of absolute error per axis, ``int |nu~| dt``.

    Parameters
    ----------
    result : Result
        A logged run.
    """
    return _trapz(np.abs(result.error), result.t)


def ise(result) -> np.ndarray:
    """Integral of squared error per axis, ``int nu~^2 dt``.

    Parameters
    ----------
    result : Result
        A logged run.
    """
    return _trapz(result.error**2, result.t)


def rms_after(result, t0: float) -> np.ndarray:
    """RMS error per axis over ``t >= t0``.

    Parameters
    ----------
    result : Result
        A logged run.
    t0 : float
        Start of the window on the simulation clock (s).
    """
    m = result.t >= t0 - 1e-12
    return np.sqrt(np.mean(result.error[m] ** 2, axis=0))


def max_abs_after(result, t0: float) -> np.ndarray:
    """Maximum |error| per axis over ``t >= t0`` (nan if no sample).

    Parameters
    ----------
    result : Result
        A logged run.
    t0 : float
        Start of the window on the simulation clock (s).
    """
    m = result.t >= t0 - 1e-12
    if not np.any(m):
        return np.full(result.dof, np.nan)
    return np.max(np.abs(result.error[m]), axis=0)


def saturation_fraction(result) -> np.ndarray:
    """Fraction of the samples in which each axis of the law's command was clipped to ``+-tau_max``.

    ``tau_cmd`` against ``clip(tau_cmd, -tau_max, tau_max)`` (``metadata["tau_max"]``; none: never
    saturated), not against the applied ``tau``: with thrusters the applied force is ``T f``, which
    a thruster's lag or an unattainable allocation makes differ from the command without any
    clipping (:meth:`~quasivel.sim.result.Result.thruster_summary` reports the thrusters' own bounds).

    Parameters
    ----------
    result : Result
        A logged run.
    """
    tau_cmd = np.asarray(result.tau_cmd, dtype=float)
    tau_max = result.metadata.get("tau_max")
    if tau_max is None:
        return np.zeros(tau_cmd.shape[1])
    lim = np.asarray(tau_max, dtype=float)
    return np.mean(np.abs(tau_cmd - np.clip(tau_cmd, -lim, lim)) > 1e-12 * (1 + np.abs(tau_cmd)), axis=0)


def tau_variation(result) -> np.ndarray:
    """The chattering measure: total variation of the applied tau per second, per axis.

    ``sum_k |tau_k - tau_(k-1)| / (t_K - t_0)`` over the logged samples (N/s, N m/s); on a run
    logged every step it is the kernel's ``tau_variation``. A law that switches (the sign
    function of (37)) has a large one; a boundary layer trades it against accuracy.

    Parameters
    ----------
    result : Result
        A logged run.
    """
    T = float(result.t[-1] - result.t[0])
    if T <= 0:
        return np.zeros(result.dof)
    return np.sum(np.abs(np.diff(result.tau, axis=0)), axis=0) / T


def sliding_xi(result, controller) -> np.ndarray:
    """``s_xi = Upsilon^-1 (nu~ + Lambda z)`` at every sample, shape (K, n) (m/s, rad/s).

    ``Upsilon`` is the controller's (its model's, for (13); I for (38) and the baselines) and
    ``Lambda`` its gain of (15) (0 for a law without one, e.g. the PID: then s_xi = nu~).

    Parameters
    ----------
    result : Result
        A logged run.
    controller : LawController or a baseline controller
        The law that ran.
    """
    n = result.dof
    Lam = np.asarray(getattr(controller, "Lambda", np.zeros(n)), dtype=float)
    s = result.error + Lam * result.z
    if hasattr(controller, "Upsilon"):
        return np.linalg.solve(controller.Upsilon, s.T).T
    return s


def max_abs_s_xi_after(result, controller, t0: float) -> np.ndarray:
    """Maximum ``|s_xi|`` per axis over ``t >= t0`` (:func:`sliding_xi`; nan if no sample).

    Parameters
    ----------
    result : Result
        A logged run.
    controller : LawController or a baseline controller
        The law that ran.
    t0 : float
        Start of the window on the simulation clock (s).
    """
    m = result.t >= t0 - 1e-12
    if not np.any(m):
        return np.full(result.dof, np.nan)
    return np.max(np.abs(sliding_xi(result, controller)[m]), axis=0)


def max_abs_z(result) -> np.ndarray:
    """Maximum ``|z|`` per axis, z the integral (14) of the velocity error (m, rad).

    Parameters
    ----------
    result : Result
        A logged run.
    """
    return np.max(np.abs(result.z), axis=0)


def summary(result, controller=None) -> dict:
    """Per-axis tracking summary: the content of ``summary.json``.

    Per axis: IAE, RMS error over the last 10 s, max |error| after 5, 10, 20 and
    30 s, max |tau| (applied), the fraction of time saturated, the chattering measure
    :func:`tau_variation`, max |z| and (given the controller) max |s_xi| over the last
    10 s; plus the final Lyapunov function L (20).

    Parameters
    ----------
    result : Result
        A logged run.
    controller : LawController, optional
        The law that ran, for ``max_abs_s_xi_last_10s`` (left out without it).
    """
    t_end = float(result.t[-1])
    rms = rms_after(result, t_end - LAST_WINDOW)
    cols = {
        "iae": iae(result),
        "rms_last_10s": rms,
        **{f"max_abs_error_after_{int(a)}s": max_abs_after(result, a) for a in AFTER_TIMES},
        "max_abs_tau": np.max(np.abs(result.tau), axis=0),
        "max_abs_tau_cmd": np.max(np.abs(result.tau_cmd), axis=0),
        "saturated_fraction": saturation_fraction(result),
        "tau_variation": tau_variation(result),
        "max_abs_z": max_abs_z(result),
    }
    if controller is not None:
        cols["max_abs_s_xi_last_10s"] = max_abs_s_xi_after(result, controller, t_end - LAST_WINDOW)
    axes = {
        lab: {k: (None if np.isnan(v[i]) else float(v[i])) for k, v in cols.items()}
        for i, lab in enumerate(result.labels)
    }
    return {
        "scenario": result.metadata.get("scenario"),
        "vehicle": result.metadata.get("vehicle"),
        "controller": result.metadata.get("controller"),
        "dt": result.metadata.get("dt"),
        "t_final": t_end,
        "axes": axes,
        "final_lyapunov": float(result.lyapunov[-1]),
        "max_lyapunov": float(np.max(result.lyapunov)),
    }


def itae(result) -> np.ndarray:
    """Integral of time-weighted absolute error per axis, ``int t |nu~| dt`` (t the simulation clock).

    Parameters
    ----------
    result : Result
        A logged run.
    """
    return _trapz(result.t[:, None] * np.abs(result.error), result.t)


#: Settling bands of :func:`settling_time`: |error| below this for good (m/s on linear, rad/s on angular axes).
SETTLING_BAND = {6: np.array([0.02, 0.02, 0.02, 0.002, 0.002, 0.002]), 3: np.array([0.02, 0.02, 0.002])}


def settling_time_of(t, e, band) -> np.ndarray:
    """Settling time of each column of ``e``: how long after ``t[0]`` the signal stays below ``band``.

    Parameters
    ----------
    t : ndarray, shape (K,)
        Sample times (s), increasing; ``t[0]`` need not be 0.
    e : ndarray, shape (K,) or (K, n)
        The signal, e.g. the velocity error (m/s, rad/s) or a force (N).
    band : float or array_like, shape (n,)
        Band half-width, same units as ``e``; "inside" means ``|e| < band``.

    Returns
    -------
    ndarray, shape () or (n,)
        ``t[j + 1] - t[0]`` with ``j`` the last sample with ``|e| >= band``;
        0 if ``|e| < band`` at every sample; inf if the last sample is outside the band.
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(e, dtype=float)
    scalar = e.ndim == 1
    e2 = e[:, None] if scalar else e
    out_of_band = np.abs(e2) >= np.broadcast_to(np.asarray(band, dtype=float), (e2.shape[1],))
    K = len(t)
    # index of the last sample outside the band (-1 if none)
    last = np.where(out_of_band.any(axis=0), K - 1 - np.argmax(out_of_band[::-1], axis=0), -1)
    out = np.where(last < 0, 0.0, np.inf)
    settled = (last >= 0) & (last < K - 1)
    out[settled] = t[last[settled] + 1] - t[0]
    return out[0] if scalar else out


def settling_time(result, band=None) -> np.ndarray:
    """Per axis, :func:`settling_time_of` the velocity error with the band ``SETTLING_BAND`` (s).

    Parameters
    ----------
    result : Result
        A logged run.
    band : float or array_like, shape (n,), optional
        Band per axis (m/s, rad/s); default ``SETTLING_BAND[n]``.
    """
    band = SETTLING_BAND[result.dof] if band is None else np.broadcast_to(band, (result.dof,))
    return settling_time_of(result.t, result.error, band)


#: An error whose initial magnitude is at most this (m/s, rad/s) "starts at zero" (no overshoot defined).
ZERO_ERROR = 1e-9


def overshoot_of(e) -> np.ndarray:
    """Overshoot of each column of ``e``: how far it crosses zero, relative to its initial value.

    Parameters
    ----------
    e : ndarray, shape (K,) or (K, n)
        The signal, typically a velocity error (m/s, rad/s).

    Returns
    -------
    ndarray, shape () or (n,)
        ``max(0, max_k(-sign(e_0) e_k)) / |e_0|``; 0 where ``|e_0| <= ZERO_ERROR``.
    """
    e = np.asarray(e, dtype=float)
    scalar = e.ndim == 1
    e2 = e[:, None] if scalar else e
    e0 = e2[0]
    out = np.zeros(e2.shape[1])
    nz = np.abs(e0) > ZERO_ERROR
    out[nz] = np.max(-np.sign(e0[nz]) * e2[:, nz], axis=0) / np.abs(e0[nz])
    out = np.maximum(out, 0.0)
    return out[0] if scalar else out


def overshoot(result) -> np.ndarray:
    """Per axis, :func:`overshoot_of` the velocity error (a fraction of its initial value).

    Parameters
    ----------
    result : Result
        A logged run.
    """
    return overshoot_of(result.error)


def control_energy(result) -> np.ndarray:
    """Per axis, the actuator work ``int |tau_i nu_i| dt`` (J).

    Parameters
    ----------
    result : Result
        A logged run.
    """
    return _trapz(np.abs(result.tau * result.nu), result.t)


def comparison_row(result, controller=None) -> dict:
    """The metrics of one controller in a comparison (``metrics.csv`` of ``quasivel compare``).

    Parameters
    ----------
    result : Result
        A logged run.
    controller : LawController, optional
        The law that ran, for ``max_abs_s_xi_last_10s`` (left out without it).
    """
    row = {}
    per_axis = {
        "iae": iae(result), "ise": ise(result), "itae": itae(result), "settling_time": settling_time(result),
        "overshoot": overshoot(result), "control_energy": control_energy(result),
        "peak_tau": np.max(np.abs(result.tau), axis=0), "saturated_fraction": saturation_fraction(result),
        "tau_variation": tau_variation(result), "max_abs_z": max_abs_z(result),
    }
    if controller is not None:
        t_end = float(result.t[-1])
        per_axis["max_abs_s_xi_last_10s"] = max_abs_s_xi_after(result, controller, t_end - LAST_WINDOW)
    for k, v in per_axis.items():
        for lab, x in zip(result.labels, v):
            row[f"{k}_{lab}"] = float(x)
        if k in ("iae", "ise", "itae", "control_energy"):
            row[f"{k}_total"] = float(np.sum(v))
    row["settling_time_max"] = float(np.max(per_axis["settling_time"]))
    return row


#: The unit of each velocity axis, by its label.
_UNITS = {"u": "m/s", "v": "m/s", "w": "m/s", "p": "rad/s", "q": "rad/s", "r": "rad/s"}


def worst_rms_text(summary: dict) -> str:
    """The one-line verdict of a run: "worst RMS velocity error over the last 10 s: u 0.011 m/s, q 0.0733 rad/s".

    The worst linear and the worst angular axis with their units; "over the whole 3 s run" for a run
    of 10 s or less; with a pose reference also the RMS position error over the same window.

    Parameters
    ----------
    summary : dict
        :func:`summary` of the run (with ``t_final``; ``position`` with a pose reference).
    """
    axes = summary["axes"]
    linear = {k: a["rms_last_10s"] for k, a in axes.items() if _UNITS.get(k) == "m/s"}
    angular = {k: a["rms_last_10s"] for k, a in axes.items() if _UNITS.get(k) == "rad/s"}
    t_final = summary["t_final"]
    window = "over the last 10 s" if t_final > 10.0 else f"over the whole {t_final:g} s run"
    parts = [f"{k} {v:.3g} {_UNITS[k]}" for group in (linear, angular) if group
             for k, v in [max(group.items(), key=lambda kv: kv[1])]]
    text = f"worst RMS velocity error {window}: " + ", ".join(parts)
    if "position" in summary:
        text += f"; RMS position error {window}: {summary['position']['position_error']['rms_last_10s']:.3g} m"
    return text
