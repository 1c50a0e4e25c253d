"""python-control systems of a vehicle (1)-(2) and of a scenario's closed loop: :func:`to_iosystem`.

Both are :class:`control.NonlinearIOSystem` built on the package's NumPy model
(:meth:`quasivel.Vehicle.acceleration`, :func:`quasivel.model.kinematics.J`) and the controller's own
``__call__`` (for GVC the quasi-velocity form (13)), so ``control.linearize``,
``control.input_output_response`` and ``control.interconnect`` work on them. The control is
continuous (no zero-order hold: :func:`quasivel.sim.simulate` holds it over each ``dt``).

Signal names, for n = 6 (3 DOF: the planar subset ``x, y, psi`` / ``u, v, r`` / ``X, Y, N``):

=============  =========================================  =======================
signal         names                                      units
=============  =========================================  =======================
eta            ``x y z phi theta psi``                    m, rad
nu             ``u v w p q r``                            m/s, rad/s
tau            ``X Y Z K M N``                            N, N m
z (14)         ``z_u z_v z_w z_p z_q z_r``                m, rad
nu_d           ``u_d v_d w_d p_d q_d r_d``                m/s, rad/s
nu_d_dot       ``u_d_dot ... r_d_dot``                    m/s^2, rad/s^2
L (20)/(30)    ``L``                                      J
=============  =========================================  =======================

The names of eta, nu and tau are the columns of ``trajectory.csv``.
"""

from __future__ import annotations

import numpy as np

from ..errors import ArgumentError, ConfigError
from ..model.kinematics import J
from ..sim.result import signal_labels
from ..model.vehicle import Vehicle

__all__ = ["to_iosystem", "plant_iosystem", "controller_iosystem", "closed_loop_iosystem", "signal_names"]


def _control():
    """The ``control`` module, or a one-line error saying how to install it."""
    try:
        import control
    except ImportError:  # pragma: no cover - control is in the [control] and [test] extras
        raise ArgumentError("to_iosystem needs python-control: pip install 'quasivel[control]'") from None
    return control


def signal_names(n: int, plane: str | None = None) -> dict[str, list[str]]:
    """The signal names of the systems of this module for n degrees of freedom (see the module table).

    Parameters
    ----------
    n : {6, 3}
        Degrees of freedom.
    plane : str, optional
        ``"vertical"`` for a 3-DOF vertical-plane vehicle (``x, z, theta``; ``u, w, q``; ``X, Z, M``).

    Returns
    -------
    dict
        ``eta``, ``nu``, ``tau``, ``z``, ``nu_d``, ``nu_d_dot`` to lists of n names.
    """
    labels = signal_labels(n, plane)
    nu = list(labels["nu"])
    return {
        "eta": list(labels["eta"]), "nu": nu, "tau": list(labels["tau"]), "z": [f"z_{k}" for k in nu],
        "nu_d": [f"{k}_d" for k in nu], "nu_d_dot": [f"{k}_d_dot" for k in nu],
    }


def plant_iosystem(vehicle: Vehicle, name: str | None = None):
    """The vehicle (1)-(2) as a NonlinearIOSystem: input tau, state and output ``[eta, nu]``.

    ``d/dt [eta, nu] = [J(eta) nu, M^-1 (tau - C(nu) nu - D(nu) nu - g(eta))]``.

    Parameters
    ----------
    vehicle : Vehicle
        The plant.
    name : str, optional
        The system's name; default the vehicle's.
    """
    control = _control()
    n = vehicle.dof
    s = signal_names(n, getattr(vehicle, "plane", None))

    def updfcn(t, x, u, params):
        eta, nu = x[:n], x[n:]
        return np.concatenate([J(eta) @ nu, vehicle.acceleration(eta, nu, u)])

    return control.nlsys(updfcn, None, inputs=s["tau"], states=s["eta"] + s["nu"], outputs=s["eta"] + s["nu"],
                         name=name or vehicle.name)


def _check_law(controller) -> None:
    if getattr(controller, "name", "") == "pid":
        raise ConfigError("to_iosystem does not model a PID's derivative memory and anti-windup; "
                          "use a gvc, slotine_li, computed_torque or smc controller")


def controller_iosystem(controller, name: str = "controller"):
    """A controller as a NonlinearIOSystem: state z (14), inputs ``[eta, nu, nu_d, nu_d_dot]``,
    outputs ``[tau, z, L]`` (applied tau, saturated where the controller saturates).

    ``control.interconnect([plant_iosystem(v), controller_iosystem(c)], inplist=..., outlist=...)``
    connects it to a plant by the signal names.

    Parameters
    ----------
    controller : LawController
        Any law of the package but PID (its derivative memory is not a continuous state).
    name : str
        The system's name.
    """
    control = _control()
    _check_law(controller)
    n = controller.model.dof
    s = signal_names(n, getattr(controller.model, "plane", None))

    def updfcn(t, z, u, params):
        return u[2 * n : 3 * n] - u[n : 2 * n]  # z_dot = nu_d - nu (14)

    def outfcn(t, z, u, params):
        sig = controller(u[:n], u[n : 2 * n], z, u[2 * n : 3 * n], u[3 * n :])
        return np.concatenate([sig.tau, z, [sig.lyapunov]])

    return control.nlsys(updfcn, outfcn, inputs=s["eta"] + s["nu"] + s["nu_d"] + s["nu_d_dot"], states=s["z"],
                         outputs=s["tau"] + s["z"] + ["L"], name=name)


def closed_loop_iosystem(scenario, name: str | None = None):
    """The scenario's closed loop: inputs ``[nu_d, nu_d_dot]``, states ``[eta, nu, z]``,
    outputs ``[eta, nu, z, tau, L]``.

    The scenario's plant driven by its controller (whose model may differ from the plant);
    feed it the scenario's reference, ``scenario.reference.evaluate(t)``.

    Parameters
    ----------
    scenario : Scenario
        The experiment.
    name : str, optional
        The system's name; default the scenario's.
    """
    control = _control()
    from .. import features

    features.check("python_control", scenario)
    plant, law = scenario.plant, scenario.controller
    _check_law(law)
    n = plant.dof
    s = signal_names(n, getattr(plant, "plane", None))

    def signal(x, u):
        eta, nu, z = x[:n], x[n : 2 * n], x[2 * n :]
        return law(eta, nu, z, u[:n], u[n:])

    def updfcn(t, x, u, params):
        eta, nu = x[:n], x[n : 2 * n]
        tau = signal(x, u).tau
        return np.concatenate([J(eta) @ nu, plant.acceleration(eta, nu, tau), u[:n] - nu])

    def outfcn(t, x, u, params):
        sig = signal(x, u)
        return np.concatenate([x, sig.tau, [sig.lyapunov]])

    return control.nlsys(updfcn, outfcn, inputs=s["nu_d"] + s["nu_d_dot"], states=s["eta"] + s["nu"] + s["z"],
                         outputs=s["eta"] + s["nu"] + s["z"] + s["tau"] + ["L"], name=name or scenario.name)


def to_iosystem(obj, *, name: str | None = None):
    """A python-control ``NonlinearIOSystem`` of a vehicle or of a scenario's closed loop.

    Parameters
    ----------
    obj : Vehicle or Scenario
        A :class:`~quasivel.Vehicle`: the plant (:func:`plant_iosystem`; input tau, state and
        output ``[eta, nu]``). A :class:`~quasivel.Scenario`: its closed loop
        (:func:`closed_loop_iosystem`; inputs ``[nu_d, nu_d_dot]``, states ``[eta, nu, z]``,
        outputs ``[eta, nu, z, tau, L]``).
    name : str, optional
        The system's name; default the vehicle's or scenario's.

    Raises
    ------
    ArgumentError
        ``obj`` is neither (one line naming its type).
    ConfigError
        The scenario's controller is a PID.

    """
    from ..sim.scenarios import Scenario

    if isinstance(obj, Vehicle):
        return plant_iosystem(obj, name)
    if isinstance(obj, Scenario):
        return closed_loop_iosystem(obj, name)
    raise ArgumentError(f"to_iosystem: expected a Vehicle or a Scenario (qv.load_vehicle, qv.load_scenario), "
                        f"got {type(obj).__name__}")
