"""The run that happened, in words: the rows of report.html's parameter table.

Every feature of the scenario that ran is named, on or off: the current (constant, or the
Gauss–Markov process with its parameters and seed), current feed-forward, the sensors (noise,
bias, delay, seed), the thrusters and their allocation, the controller's integrator and period,
the attitude, and what bounds tau: the command's ``tau_max``, the thrusters' bounds, or nothing.
The rows come from ``Result.metadata`` (what the simulator recorded, overrides included), the
scenario adding what the metadata does not carry (descriptions, thruster dynamics, the thrust
configuration matrix behind each axis's capacity).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["number_text", "parameter_rows", "tau_limits", "rms_window", "thruster_orientations"]

_METHODS = {"qp": "qp (exact box-constrained weighted least squares)", "pinv": "pinv (clipped pseudo-inverse)"}


def number_text(v) -> str:
    """A number or a vector as short text: 6 significant digits, ``[a, b, ...]`` for a sequence.

    Parameters
    ----------
    v : float, int, str, sequence or ndarray
        The value.
    """
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(number_text(x) for x in v) + "]"
    if isinstance(v, (float, np.floating)):
        return f"{float(v):.6g}"
    return str(v)


def rms_window(result) -> str:
    """The closing window of the ``rms_last_10s`` metrics in words: the last 10 s, or the whole run if shorter.

    Parameters
    ----------
    result : Result
        The logged run.
    """
    from ..sim.metrics import LAST_WINDOW

    span = float(result.t[-1] - result.t[0]) if len(result.t) else 0.0
    if span >= LAST_WINDOW:
        return f"the last {LAST_WINDOW:g} s"
    return f"the whole {span:g} s run (shorter than {LAST_WINDOW:g} s)"


def thruster_orientations(scenario) -> list[str] | None:
    """Each thruster's orientation, ``horizontal``, ``vertical`` or ``inclined``, when a 6-DOF vehicle mixes them.

    None when there is no scenario, no thruster, a 3-DOF vehicle, or one orientation for all.

    Parameters
    ----------
    scenario : Scenario or None
        The run's scenario (its plant's thrusters' directions, body axes, z down).
    """
    plant = getattr(scenario, "plant", None)
    if plant is None or plant.dof != 6 or not plant.thrusters:
        return None
    words = []
    for th in plant.thrusters:
        dz = abs(float(th.direction[2]))
        words.append("horizontal" if dz < 1e-9 else "vertical" if abs(dz - 1.0) < 1e-9 else "inclined")
    return words if len(set(words)) > 1 else None


def _linear(dof: int) -> int:
    """How many of the axes are linear (the rest angular): 3 of 6, 2 of 3."""
    return 3 if dof == 6 else 2


def _uniform(values) -> bool:
    return len(set(values)) <= 1


def _current(env: dict | None) -> str:
    if env is None:
        return "none (still water)"
    v = np.asarray(env["velocity"], dtype=float)
    speed, heading = float(np.hypot(v[0], v[1])), math.degrees(math.atan2(v[1], v[0])) % 360.0
    text = (f"v_c = {number_text(v)} m/s (NED) at t = 0: {speed:.4g} m/s horizontal towards {heading:.4g} deg"
            + (f", {v[2]:.4g} m/s down" if v[2] else ""))
    if env.get("sigma", 0.0) == 0.0 and env.get("sigma_direction", 0.0) == 0.0:
        return f"constant {text}"
    lo, hi = env.get("speed_min", 0.0), env.get("speed_max", math.inf)
    return (f"Gauss–Markov (Fossen 2011, Sec. 8.3) from {text}; speed: mu = {env['mu']:g} 1/s, "
            f"sigma = {env['sigma']:g} m/s/√s, within [{lo:g}, {hi:g}] m/s; direction: "
            f"mu = {env['mu_direction']:g} 1/s, sigma = {env['sigma_direction']:g} rad/√s; "
            f"sampled every {env['period']:g} s, seed {env['seed']}")


def _sensors(sensors: dict | None, period) -> str:
    if sensors is None:
        return "none: the law reads the true state"
    parts = []
    for key, what, unit in (("noise_eta", "noise σ_η", "m, rad"), ("noise_nu", "noise σ_ν", "m/s, rad/s"),
                            ("bias_eta", "bias η", "m, rad"), ("bias_nu", "bias ν", "m/s, rad/s")):
        v = np.asarray(sensors.get(key, 0.0), dtype=float)
        if np.any(v != 0.0):
            parts.append(f"{what} = {number_text(v)} ({unit})")
    noise = "; ".join(parts) if parts else "no noise, no bias"
    delay = float(sensors.get("delay", 0.0))
    return (f"{noise}; delay {'none' if delay == 0 else f'{delay:g} s'}; read every {period} s; "
            f"seed {sensors.get('seed', 0)}")


def _allocation(md: dict, scenario) -> str:
    act, thr = md.get("actuators"), md.get("thrusters") or []
    plant = getattr(scenario, "plant", None)
    k = len(thr) or len(getattr(plant, "thrusters", ()) or ())
    if not act or not act.get("allocation"):
        return "none: the law's τ acts on the vehicle directly" + (
            f" (its {k} thrusters are not used)" if k else "")
    w = act.get("weights")
    text = (f"{k} thrusters ({', '.join(d['name'] for d in thr)}), method {_METHODS.get(act['method'], act['method'])}"
            f", weights {'all 1' if w is None else number_text(w)}")
    if plant is not None and plant.thrusters:
        tc = [th.time_constant for th in plant.thrusters]
        rl = [th.rate_limit for th in plant.thrusters]
        lag = (("none" if tc[0] == 0 else f"{tc[0]:g} s each") if _uniform(tc) else f"{number_text(tc)} s")
        rate = (("none" if math.isinf(rl[0]) else f"{rl[0]:g} N/s each") if _uniform(rl) else f"{number_text(rl)} N/s")
        text += f"; thrust lag T_c {lag}, rate limit {rate}"
    return text


def tau_limits(result, scenario=None) -> str:
    """What bounds tau in this run, in words: the command's ``tau_max``, the thrusters, or nothing.

    With allocation, tau = T f is bounded by the thrusters' bounds f_min <= f <= f_max; with the
    scenario (so the thrust configuration matrix T), also the largest force or moment each axis
    gets on its own, in both directions (:func:`quasivel.model.thrusters.axis_capacity`).

    Parameters
    ----------
    result : Result
        The run (its metadata: ``tau_max``, ``actuators``, ``thrusters``).
    scenario : Scenario, optional
        Where it came from (the plant's thrusters).
    """
    md = result.metadata
    parts = []
    if md.get("tau_max") is not None:
        parts.append(f"the command is clipped to ±tau_max = {number_text(md['tau_max'])} (N, N m)")
    act, thr = md.get("actuators"), md.get("thrusters") or []
    if act and act.get("allocation") and thr:
        lo, hi = [d["f_min"] for d in thr], [d["f_max"] for d in thr]
        each = (f"each f_i in [{lo[0]:g}, {hi[0]:g}] N" if _uniform(lo) and _uniform(hi)
                else "f_i within each thruster's bounds (table under the thrust figure)")
        text = f"the {len(thr)} thrusters bound τ = T f: {each}"
        plant = getattr(scenario, "plant", None)
        if plant is not None and len(plant.thrusters) == len(thr) and plant.thruster_matrix.size:
            from ..model.thrusters import axis_capacity

            cap = axis_capacity(plant.thruster_matrix, lo, hi)
            nl = _linear(plant.dof)
            axes = [f"{lab} {c:.4g} {'N' if i < nl else 'N m'}" + (" (not in both directions)" if c == 0 else "")
                    for i, (lab, c) in enumerate(zip(plant.labels, cap))]
            text += ("; on one axis alone they give at most (either direction, axis_capacity): "
                     + ", ".join(axes))
        parts.append(text)
    return "; ".join(parts) if parts else "none (unsaturated)"


def parameter_rows(result, scenario=None) -> list[tuple[str, str]]:
    """``(parameter, value)`` rows describing the run: vehicle, reference, law and gains, every feature.

    Parameters
    ----------
    result : Result
        The logged run; its metadata says what ran.
    scenario : Scenario, optional
        Where it came from (names, descriptions, the plant's thrusters); without it the metadata alone.
    """
    md = result.metadata
    rows = []
    if scenario is not None:
        p = scenario.plant
        rows += [("scenario", f"{scenario.name} ({scenario.source or 'built-in'})"),
                 ("description", scenario.description),
                 ("vehicle", f"{p.name}: {p.dof} DOF, m = {float(p.mass):.6g} kg"
                  + (f" — {p.description}" if getattr(p, "description", "") else "")),
                 ("reference", scenario.describe_reference().removeprefix("reference: "))]
    else:
        rows += [("vehicle", md.get("vehicle", "")), ("reference", md.get("reference", ""))]
    if md.get("plane"):
        rows.append(("plane", f"{md['plane']} (3 DOF: {', '.join(result.labels)})"))
    rows.append(("controller", f"{md.get('controller', '')} (model: {md.get('controller_model', '')})"))
    rows += [(f"gain {k}", number_text(v)) for k, v in (md.get("gains") or {}).items()]
    period = md.get("control_period")
    discrete = md.get("controller_integrator") == "discrete"
    rows += [
        ("limits on τ", tau_limits(result, scenario)),
        ("current", _current(md.get("environment"))),
        ("current feed-forward", "on: the law's C_A and D terms at ν_r = ν − ν_c with the known current"
         if md.get("current_feedforward") else "off: the law sees the ground velocity ν"
         + ("; the integral action rejects the current" if md.get("environment") else "")),
        ("sensors", _sensors(md.get("sensors"), f"{period:g}" if isinstance(period, (int, float)) else period)),
        ("allocation", _allocation(md, scenario)),
        ("integrator (law)", f"discrete: the law runs every {period} s, holds τ and owns z" if discrete
         else "continuous: z = ∫ν~ dt is part of the integrated state, the paper's (14)"),
        ("control period", f"{period} s"),
        ("attitude", {"quaternion": "quaternion (unit quaternion integrated; regular at pitch ±90 deg)"}.get(
            md.get("attitude", "euler"), "euler (Euler angles; singular at pitch ±90 deg)")),
        ("dt", f"{md.get('dt')} s ({md.get('integrator', 'rk4')}, zero-order hold)"),
        ("t_final", f"{float(result.t[-1]):g} s"),
        ("log_every", str(md.get("log_every", 1))),
        ("samples logged", str(len(result.t))),
    ]
    return rows
