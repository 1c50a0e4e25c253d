"""LQR velocity tracking on the linearized plant, run next to the GVC law (docs/python-control.md).

The design: linearize the plant (:func:`~quasivel.interop.control.plant_iosystem`) with
``control.linearize`` at a trim ``(eta_0, nu_0, tau_0)`` (hover: all zero but ``tau_0 = g(eta_0)``),
keep its velocity block ``nu_dot ~ A_v (nu - nu_0) + B_v (tau - tau_0)``, augment it with the
integral (14) ``z_dot = nu_d - nu`` and solve ``control.lqr`` for the state ``[nu - nu_d, z]``:

``tau = tau_0 + B_v^-1 (nu_d_dot - A_v (nu_d - nu_0)) - K_nu (nu - nu_d) - K_z z``

(the linear model's feedforward plus LQR feedback with integral action, an "LQI" law).
:func:`compare_lqr_gvc` runs it and the scenario's own controller on the same plant, reference
and integrator (python-control's ``input_output_response``) and returns their errors and forces.

In ``quasivel compare SCENARIO --controllers gvc,lqr`` the law is :func:`scenario_lqr`: linearized
about the reference's mean velocity, with Bryson weights whose force scales put its gain on
``nu~`` at the GVC law's (its bandwidth, so that it runs at the scenario's step); it has no
compiled form and runs by :func:`simulate_lqr`, the NumPy closed loop
:func:`quasivel.sim.numpy_loop.simulate_numpy` (the kernel's fixed-step RK4 and zero-order hold).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..control.base import ControlSignal
from ..guidance.references import refuse_pose
from .control import _control, closed_loop_iosystem, plant_iosystem

__all__ = ["LQIController", "lqi_design", "bryson_weights", "compare_lqr_gvc", "scenario_lqr", "simulate_lqr"]


@dataclass(frozen=True, eq=False)
class LQIController:
    """The LQR law of the module docstring; called like the package's laws.

    Attributes
    ----------
    model : Vehicle
        The vehicle it was designed on.
    K : ndarray, shape (n, 2n)
        ``[K_nu, K_z]`` from ``control.lqr``.
    A_v, B_v : ndarray, shape (n, n)
        The velocity block of the linearization.
    nu_0, tau_0 : ndarray, shape (n,)
        The trim.
    tau_max : ndarray or None
        Actuator limits (clip per axis), as the scenario's controller.
    """

    model: object
    K: np.ndarray
    A_v: np.ndarray
    B_v: np.ndarray
    nu_0: np.ndarray
    tau_0: np.ndarray
    tau_max: np.ndarray | None = None
    name = "lqr"

    @property
    def gains(self) -> dict:
        """``K_nu``, ``K_z`` (n x n) and the trim ``nu_0``, ``tau_0`` as plain lists, for ``gains.json``."""
        n = self.model.dof
        return {"K_nu": self.K[:, :n].tolist(), "K_z": self.K[:, n:].tolist(), "nu_0": self.nu_0.tolist(),
                "tau_0": self.tau_0.tolist()}

    def saturate(self, tau_cmd: np.ndarray) -> np.ndarray:
        """Clip each axis to ``+-tau_max`` (a copy, unchanged without limits).

        Parameters
        ----------
        tau_cmd : ndarray, shape (n,)
            Commanded generalized forces (N, N m).
        """
        tau_cmd = np.asarray(tau_cmd, dtype=float)
        return tau_cmd.copy() if self.tau_max is None else np.clip(tau_cmd, -self.tau_max, self.tau_max)

    def __call__(self, eta, nu, z, nu_d, nu_d_dot) -> ControlSignal:
        """tau of the law; ``lyapunov`` is 0 (the law has none of (20)).

        Parameters
        ----------
        eta, nu, z, nu_d, nu_d_dot : ndarray, shape (n,)
            As for :class:`~quasivel.GVCController`.
        """
        n = self.model.dof
        e = np.asarray(nu) - np.asarray(nu_d)
        ff = np.linalg.solve(self.B_v, np.asarray(nu_d_dot) - self.A_v @ (np.asarray(nu_d) - self.nu_0))
        tau_cmd = self.tau_0 + ff - self.K[:, :n] @ e - self.K[:, n:] @ np.asarray(z)
        tau = tau_cmd if self.tau_max is None else np.clip(tau_cmd, -self.tau_max, self.tau_max)
        return ControlSignal(tau_cmd=tau_cmd, tau=tau, lyapunov=0.0)


def bryson_weights(n: int, e_max=(0.05, 0.005), z_max=(0.05, 0.005), tau_ref=(100.0, 100.0)):
    """Bryson's rule ``Q = diag(1/e_max^2, 1/z_max^2)``, ``R = diag(1/tau_ref^2)``, linear then angular axes.

    The defaults are the "near zero" errors of the paper report (0.05 m/s, 0.005 rad/s; the same for z
    in m, rad) and 100 N, 100 N m of force.

    Parameters
    ----------
    n : {6, 3}
        Degrees of freedom.
    e_max, z_max, tau_ref : (float, float)
        Linear and angular scales.
    """
    lin = [True] * 3 + [False] * 3 if n == 6 else [True, True, False]
    pick = lambda pair: np.array([pair[0] if a else pair[1] for a in lin], dtype=float)  # noqa: E731
    Q = np.diag(np.concatenate([pick(e_max) ** -2, pick(z_max) ** -2]))
    R = np.diag(pick(tau_ref) ** -2)
    return Q, R


def lqi_design(vehicle, Q=None, R=None, *, eta_0=None, nu_0=None, tau_max=None) -> LQIController:
    """The LQR law on the plant linearized by ``control.linearize`` at the trim ``(eta_0, nu_0)``.

    Parameters
    ----------
    vehicle : Vehicle
        The model to design on.
    Q, R : ndarray, optional
        Weights of ``[nu - nu_d, z]`` (2n x 2n) and tau (n x n); default :func:`bryson_weights`.
    eta_0, nu_0 : array_like, optional
        The trim (default zero: hover); ``tau_0 = (C(nu_0) + D(nu_0)) nu_0 + g(eta_0)`` makes ``nu_dot = 0``.
    tau_max : array_like, optional
        Actuator limits of the law.
    """
    control = _control()
    n = vehicle.dof
    eta_0 = np.zeros(n) if eta_0 is None else np.asarray(eta_0, dtype=float)
    nu_0 = np.zeros(n) if nu_0 is None else np.asarray(nu_0, dtype=float)
    tau_0 = (vehicle.coriolis(nu_0) + vehicle.damping(nu_0)) @ nu_0 + vehicle.restoring(eta_0)
    lin = control.linearize(plant_iosystem(vehicle), np.concatenate([eta_0, nu_0]), tau_0)
    A_v, B_v = np.asarray(lin.A)[n:, n:], np.asarray(lin.B)[n:, :]
    if Q is None or R is None:
        Q0, R0 = bryson_weights(n)
        Q, R = Q0 if Q is None else Q, R0 if R is None else R
    A_a = np.block([[A_v, np.zeros((n, n))], [-np.eye(n), np.zeros((n, n))]])
    B_a = np.vstack([B_v, np.zeros((n, n))])
    K, _, _ = control.lqr(A_a, B_a, Q, R)
    return LQIController(vehicle, np.asarray(K), A_v, B_v, nu_0, tau_0,
                         None if tau_max is None else np.asarray(tau_max, dtype=float))


def _run(scenario, t_final, dt):
    refuse_pose(scenario.reference, "the LQR baseline (python-control)", scenario.source)
    control = _control()
    t = np.arange(0.0, t_final + dt / 2, dt)
    nu_d, nu_d_dot = scenario.reference.evaluate_numpy(t)
    n = scenario.plant.dof
    resp = control.input_output_response(closed_loop_iosystem(scenario), t, np.vstack([nu_d.T, nu_d_dot.T]),
                                         np.zeros(3 * n), solve_ivp_kwargs={"rtol": 1e-8, "atol": 1e-10})
    y = np.asarray(resp.outputs).T
    return t, nu_d - y[:, n : 2 * n], y[:, 3 * n : 4 * n]


def compare_lqr_gvc(scenario, lqr: LQIController | None = None, *, t_final: float | None = None,
                    dt: float = 0.01, last: float = 10.0) -> dict:
    """Run the scenario's controller and an LQR law on its plant and reference; errors and forces of both.

    Parameters
    ----------
    scenario : Scenario
        Plant, reference, horizon and the law to compare with (GVC in case1-3).
    lqr : LQIController, optional
        Default :func:`lqi_design` on the controller's model about hover, with its ``tau_max``.
    t_final : float, optional
        Horizon (s); default the scenario's.
    dt : float
        Output grid of the reference and the results (s); the integrator (RK45) steps on its own.
    last : float
        The RMS error is taken over the last ``last`` seconds.

    Returns
    -------
    dict
        ``{"gvc": row, "lqr": row, "K": lqr.K}``, each row with ``rms_last`` and ``max_abs_error``
        (per axis, of ``nu_d - nu``), ``max_abs_tau`` (per axis) and ``t``, ``error``, ``tau`` arrays.
    """
    law = scenario.controller
    if lqr is None:
        lqr = lqi_design(law.model, tau_max=law.tau_max)
    t_final = float(t_final or scenario.options.get("t_final") or 60.0)
    rows = {}
    for key, sc in (("gvc", scenario), ("lqr", dataclasses.replace(scenario, controller=lqr))):
        t, err, tau = _run(sc, t_final, dt)
        tail = t >= t[-1] - last
        rows[key] = {"rms_last": np.sqrt(np.mean(err[tail] ** 2, axis=0)), "max_abs_error": np.abs(err).max(axis=0),
                     "max_abs_tau": np.abs(tau).max(axis=0), "t": t, "error": err, "tau": tau}
    rows["K"] = lqr.K
    return rows


def _mean_reference(scenario, t_final: float | None = None) -> np.ndarray:
    """The mean of the reference nu_d over the scenario's horizon (601 samples)."""
    refuse_pose(scenario.reference, "the LQR baseline (python-control)", scenario.source)
    t = np.linspace(0.0, float(t_final or scenario.options.get("t_final") or 60.0), 601)
    return np.asarray(scenario.reference.evaluate_numpy(t)[0]).mean(axis=0)


def scenario_lqr(scenario, *, t_final: float | None = None, e_max=(0.05, 0.005)) -> LQIController:
    """The LQR law of ``quasivel compare --controllers lqr``, on the scenario's controller model.

    :func:`lqi_design` at the trim ``nu_0`` = the mean of the reference over the horizon (``eta_0``
    the scenario's ``eta0``, else 0), with Bryson's weights ``Q = diag(1/e_max^2, 1/e_max^2)``,
    ``R = diag(1/tau_ref^2)`` and ``tau_ref_i = e_max_i G_ii``, ``G = M Lambda + K_D`` the GVC gain
    on ``nu~`` of (27) at hover: the LQR's gain on ``nu~`` is then about the GVC law's, a bandwidth
    the scenario's step resolves (with the weights of :func:`bryson_weights` it would need a step
    below 1 ms). The actuator limits are the scenario controller's.

    Parameters
    ----------
    scenario : Scenario
        Its controller (GVC or Slotine-Li: ``model``, ``Lambda``, ``K_D``, ``tau_max``), reference and horizon.
    t_final : float, optional
        Horizon of the mean velocity (s); default the scenario's.
    e_max : (float, float)
        The "near zero" velocity errors (m/s, rad/s), linear then angular axes; the same for z (m, rad).

    Raises
    ------
    ConfigError
        For a scenario controller without ``Lambda`` and ``K_D`` (the GVC gain to match).
    """
    from ..errors import ConfigError

    law = scenario.controller
    if not (hasattr(law, "Lambda") and hasattr(law, "K_D")):
        raise ConfigError(f"the LQR law matches a GVC or Slotine-Li controller's gains; the scenario's is "
                          f"'{law.name}'", source=getattr(scenario, "source", None) or scenario.name)
    model = law.model
    n = model.dof
    e, _ = bryson_weights(n, e_max=e_max, z_max=e_max, tau_ref=(1.0, 1.0))
    e_scale = np.diag(e)[:n] ** -0.5
    G = np.diag(model.M @ np.diag(law.Lambda) + law.K_D)
    R = np.diag((e_scale * G) ** -2)
    eta0 = scenario.options.get("eta0")
    return lqi_design(model, e, R, eta_0=None if eta0 is None else np.asarray(eta0, dtype=float),
                      nu_0=_mean_reference(scenario, t_final), tau_max=law.tau_max)


def simulate_lqr(scenario, controller: LQIController, **overrides):
    """Run ``controller`` on the scenario by the NumPy closed loop (it has no compiled form).

    :func:`quasivel.sim.numpy_loop.simulate_numpy`, the same fixed-step RK4 and zero-order hold as the
    kernel, with the scenario's current, actuators, sensors, integrator and attitude.

    Parameters
    ----------
    scenario : Scenario
        Plant, reference and run options.
    controller : LQIController
        E.g. :func:`scenario_lqr`.
    **overrides
        ``t_final``, ``dt``, ``control_period``, ``log_every``, ``eta0``, ``nu0`` (None keeps the scenario's);
        ``z0`` other than None is refused (the NumPy loop starts at z = 0).

    Returns
    -------
    Result
        ``metadata["loop"] = "numpy"``.
    """
    from ..errors import ConfigError
    from ..io.report import every_kth_sample
    from ..sim.numpy_loop import simulate_numpy

    opts = {**scenario.options, **{k: v for k, v in overrides.items() if v is not None}}
    if opts.pop("z0", None) is not None:
        raise ConfigError("the LQR law runs by the NumPy loop, which starts at z = 0", key="z0")
    log_every = int(opts.pop("log_every", None) or 1)
    keys = ("t_final", "dt", "control_period", "environment", "actuators", "sensors", "integrator",
            "current_feedforward", "attitude", "eta0", "nu0")
    kw = {k: opts[k] for k in keys if opts.get(k) is not None}
    kw.setdefault("t_final", 60.0)
    kw.setdefault("dt", 1e-3)
    r = simulate_numpy(scenario.plant, controller, scenario.reference, **kw)
    r.metadata.update({"scenario": scenario.name, "scenario_file": scenario.source, "loop": "numpy"})
    return every_kth_sample(r, log_every)
