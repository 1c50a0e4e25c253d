"""A controller for a real control loop: one compiled call per control period, every input checked."""

from __future__ import annotations

import math
import numbers

import numba as nb
import numpy as np

from ..engine import entries, structures
from ..errors import ArgumentError

__all__ = ["RealTimeLaw"]

#: The arguments of :func:`quasivel.engine._kernel.law_rt` its result codes refer to, in order.
_ARGS = ("x", "nu_d", "nu_d_dot", "out")

_IN = nb.types.Array(nb.float64, 1, "C", readonly=True)  # accepts writable arrays too
#: The one signature of the real-time law:
_IN2 = nb.types.Array(nb.float64, 2, "C", readonly=True)
#: ``(x, nu_d, nu_d_dot, c, M_A, d_terms, vert, buf, h, out) -> code``
_LAW_RT_SIGNATURE = nb.int64(_IN, _IN, _IN, _IN, _IN, _IN2, nb.int64, nb.float64[::1], nb.float64, nb.float64[::1])


def _law_rt():
    """:func:`quasivel.engine._kernel.law_rt` compiled (or loaded from the cache) for its one signature.

    Then locked, as ``numba.njit(signature)`` locks a dispatcher: a call with any other
    argument types raises ``TypeError`` instead of compiling a new version in the control
    loop. Done on first use rather than at import, which would load the kernel for every
    command.
    """
    f = entries.law_rt
    if _LAW_RT_SIGNATURE.args not in f.overloads:
        f.compile(_LAW_RT_SIGNATURE)
    f.disable_compile()
    return f


class RealTimeLaw:
    """Low-latency evaluation of a controller, e.g. the GVC law (13), at a fixed control rate.

    The constants are packed once; each call runs the compiled law on the caller's
    state, about 1 µs. Every call checks its inputs in the compiled code (lengths,
    finiteness; the type, rank and layout by the compiled signature), for a few
    nanoseconds, and raises :class:`~quasivel.errors.ArgumentError` (a ``ValueError``)
    naming the argument instead of computing with bad data. The integral state z is the
    caller's, as in the closed loop: integrate ``z_dot = gate * (nu_d - nu)`` (14) at
    your control rate.

    Parameters
    ----------
    controller : LawController or PIDController or ComputedTorqueController or SlidingModeController
        E.g. :class:`GVCController` or :class:`SlotineLiController`; any controller with
        ``kernel_arrays()``.
    period : float
        Control period h (s), keyword only and required: the time between two calls. A
        PID's derivative term is ``K_D (e - e_prev) / h``. :meth:`from_scenario` takes it
        from a scenario.

    Attributes
    ----------
    tau, tau_cmd : ndarray, shape (n,)
        Applied and commanded tau of the last call (N, N m): views of an internal buffer
        that the next call overwrites; copy them to keep them.
    lyapunov : float
        L of (30) at the last call (J).

    Examples
    --------
    Each call returns a new array, safe to keep (a list of them holds every call's tau):

    >>> rt = RealTimeLaw(GVCController(auv, [10] * 6, [10] * 6, [1.5] * 6), period=0.01)  # doctest: +SKIP
    >>> tau = rt(x, nu_d, nu_d_dot)   # x = [eta, nu, z]: 1-D float64 arrays  # doctest: +SKIP

    Without allocation, pass ``out=``; the next call with the same ``out`` overwrites it:

    >>> out = np.empty(6)  # doctest: +SKIP
    >>> rt(x, nu_d, nu_d_dot, out=out)  # doctest: +SKIP
    """

    def __init__(self, controller, *, period: float):
        self._h = _period(period)
        n = controller.model.dof
        self.n = n
        self.controller = controller
        self._law = _law_rt()
        self._c = np.ascontiguousarray(controller.kernel_arrays(), dtype=np.float64)
        # [T (2n), w (3n), a (n), tau_cmd (n), tau (n), cs (2n + 1), L]: see quasivel.engine._kernel.law_rt
        self._buf = np.zeros(11 * n + 2)
        self._M_A, self._d_terms = structures.law_extras(controller, self._c)
        self._vert = 1 if getattr(controller.model, "plane", None) == "vertical" else 0
        self.tau_cmd = self._buf[6 * n : 7 * n]
        self.tau = self._buf[7 * n : 8 * n]
        self(np.zeros(3 * n), np.zeros(n), np.zeros(n))  # load the compiled law now, not in the loop
        self.reset()

    @classmethod
    def from_scenario(cls, scenario, controller: str | None = None) -> "RealTimeLaw":
        """The law of a scenario at the scenario's control rate.

        Parameters
        ----------
        scenario : Scenario
            Its ``control_period`` is the period, else its ``dt`` (the law is then evaluated
            once per integration step, as :meth:`Scenario.simulate` does).
        controller : str, optional
            A controller name (``"pid"``, ``"smc"``, ...) resolved by
            :meth:`Scenario.controller_for`; default the scenario's own controller.

        Returns
        -------
        RealTimeLaw
        """
        from .. import features
        from ..guidance.references import refuse_pose

        ctrl = scenario.controller if controller is None else scenario.controller_for(controller)
        features.check("realtime", scenario, ctrl)
        refuse_pose(scenario.reference, "RealTimeLaw.from_scenario (the velocity law alone; "
                    "quasivel.control.PoseLaw.from_scenario is the law behind the outer loop)", scenario.source)
        return cls(ctrl, period=scenario.control_period)

    @property
    def period(self) -> float:
        """Control period h (s)."""
        return self._h

    @property
    def lyapunov(self) -> float:
        """L of (30) at the last call (J)."""
        return float(self._buf[10 * self.n + 1])

    @property
    def gate(self) -> np.ndarray:
        """Integrator gate per axis: integrate ``z_dot = gate * (nu_d - nu)``; 0 while a PID's anti-windup holds."""
        return self._buf[8 * self.n : 9 * self.n]

    def reset(self):
        """Forget the controller's memory (a PID's previous error); the gate opens."""
        n = self.n
        self._buf[8 * n : 9 * n] = 1.0
        self._buf[9 * n : 10 * n + 2] = 0.0

    def __call__(self, x: np.ndarray, nu_d: np.ndarray, nu_d_dot: np.ndarray, out: np.ndarray | None = None
                 ) -> np.ndarray:
        """Applied (saturated) tau of the law.

        Every array is 1-D, C-contiguous, float64 and finite (the inputs may be read-only).

        Parameters
        ----------
        x : ndarray, shape (3n,)
            State ``[eta, nu, z]``: position and Euler angles (m, rad), body velocity
            (m/s, rad/s), integral (14) of the velocity error (m, rad).
        nu_d, nu_d_dot : ndarray, shape (n,)
            Desired body velocity and its derivative (m/s, rad/s; m/s^2, rad/s^2).
        out : ndarray, shape (n,), optional
            Where to write tau, for a loop that must not allocate (positionally it costs
            about 0.1 µs less than as ``out=``); default a new array.

        Returns
        -------
        ndarray, shape (n,)
            tau (N, N m): ``out`` if given, else a new array that no later call changes.

        Raises
        ------
        ArgumentError
            A ``ValueError`` naming the argument: wrong type, rank, layout or length, or a
            non-finite entry. Nothing is computed and the controller's memory is unchanged.
        """
        if out is None:
            out = np.empty(self.n)
        try:
            code = self._law(x, nu_d, nu_d_dot, self._c, self._M_A, self._d_terms, self._vert, self._buf, self._h, out)
        except TypeError:
            err = self._type_error(x, nu_d, nu_d_dot, out)
            if err is None:
                raise
            raise err from None
        if code:
            raise self._value_error(code, (x, nu_d, nu_d_dot, out)) from None
        return out

    # ------------------------------------------------------------------ error messages (off the fast path)
    def _lengths(self):
        n = self.n
        return {"x": (3 * n, f"x = [eta, nu, z] of a {n}-DOF law"), "nu_d": (n, "one per DOF"),
                "nu_d_dot": (n, "one per DOF"), "out": (n, "one per DOF")}

    def _type_error(self, *args) -> ArgumentError | None:
        """The error for the first argument the compiled signature rejects, or None."""
        for name, a in zip(_ARGS, args):
            length = self._lengths()[name][0]
            writable = " writable" if name == "out" else ""
            if not isinstance(a, np.ndarray):
                got = f"a {type(a).__name__}"
            elif a.dtype != np.float64:
                got = f"an array of {a.dtype}"
            elif a.ndim != 1:
                got = f"a {a.ndim}-D array"
            elif not a.flags.c_contiguous:
                got = "an array that is not contiguous (np.ascontiguousarray makes one)"
            elif name == "out" and not a.flags.writeable:
                got = "a read-only array"
            else:
                continue
            return ArgumentError(f"RealTimeLaw: {name} must be a{writable} 1-D contiguous float64 ndarray "
                                 f"of {length} entries, got {got}")
        return None

    def _value_error(self, code: int, args) -> ArgumentError:
        if code < 0:
            name = _ARGS[-code - 1]
            length, what = self._lengths()[name]
            return ArgumentError(f"RealTimeLaw: {name} must have {length} entries ({what}), "
                                 f"got {args[-code - 1].shape[0]}")
        name, a = _ARGS[code - 1], args[code - 1]
        i = int(np.flatnonzero(~np.isfinite(a))[0])
        where = ""
        if name == "x":
            n = self.n
            where = f" ({('eta', 'nu', 'z')[i // n]}[{i % n}])"
        return ArgumentError(f"RealTimeLaw: {name}[{i}] = {float(a[i])!r} is not finite{where}; "
                             "every input must be a finite number")


def _period(period) -> float:
    if (not isinstance(period, numbers.Real) or isinstance(period, (bool, np.bool_))
            or not math.isfinite(period) or period <= 0):
        raise ArgumentError(f"RealTimeLaw: period must be a finite number of seconds > 0 (the control period), "
                            f"got {period!r}")
    return float(period)
