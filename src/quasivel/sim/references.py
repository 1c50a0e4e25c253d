"""Desired body velocities nu_d(t) with exact derivatives.

A :class:`VelocityReference` is the sum of three parts, each possibly empty:
a constant ``offset``, sinusoids ``A sin(omega t + phi)`` on chosen axes, and a
piecewise-linear table (held constant outside its time range). Every built-in
profile, including the paper's (39), is one of these, so the compiled kernel
evaluates all of them with one function.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..engine import entries
from .._config import _short
from ..errors import ConfigError

__all__ = ["VelocityReference", "paper39", "constant", "sinusoids", "piecewise_linear"]


#: Largest magnitude of a desired velocity (m/s, rad/s) and of an angular frequency (rad/s) accepted in a
#: reference: far beyond any vehicle, small enough that nu_d, its derivative and the control stay finite.
MAX_VELOCITY = 1e4
MAX_OMEGA = 1e6
_TERM_COLUMNS = "[axis, amplitude, omega (rad/s), phase (rad)]"


def _numbers(x, key: str, what: str) -> np.ndarray:
    """``x`` as a float array, or a ConfigError naming ``key``."""
    try:
        a = np.array(x, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"must be {what} (finite floats), got {_short(x)}", key=key) from None
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"has non-finite entries (nan or inf): {_short(x)}", key=key)
    return a


def _check_velocities(a: np.ndarray, key: str) -> None:
    if a.size and np.max(np.abs(a)) > MAX_VELOCITY:
        raise ConfigError(f"desired velocities must be within +-{MAX_VELOCITY:g} (m/s, rad/s), "
                          f"got {np.max(np.abs(a)):g}", key=key)


@dataclass(frozen=True, eq=False)
class VelocityReference:
    """Desired velocity ``nu_d(t) = offset + sum_k A_k sin(omega_k t + phi_k) e_{axis_k} + pwl(t)``.

    Parameters
    ----------
    offset : ndarray, shape (n,)
        Constant part (m/s, rad/s), n = 3 or 6.
    terms : ndarray, shape (K, 4)
        Rows ``[axis, amplitude, omega (rad/s), phase (rad)]``.
    times : ndarray, shape (T,)
        Strictly increasing breakpoints of the piecewise-linear part (s); may be empty.
    values : ndarray, shape (T, n)
        Values at the breakpoints.
    name : str
        Label for metadata.

    Raises
    ------
    ConfigError
        Naming the part (``reference.offset``, ``reference.terms``, ``reference.times``,
        ``reference.values``) that is malformed.
    """

    offset: np.ndarray
    terms: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    values: np.ndarray | None = None
    name: str = "reference"

    def __post_init__(self):
        off = _numbers(self.offset, "reference.offset", "3 or 6 numbers")
        if off.ndim != 1 or off.size not in (3, 6):
            raise ConfigError(f"must be 3 or 6 numbers, got shape {off.shape}", key="reference.offset")
        _check_velocities(off, "reference.offset")
        n = off.size
        terms = _numbers(self.terms, "reference.terms", f"a list of rows {_TERM_COLUMNS}")
        if terms.size == 0:
            terms = np.zeros((0, 4))
        if terms.ndim == 1 and terms.size == 4:
            terms = terms.reshape(1, 4)  # a single row
        if terms.ndim != 2 or terms.shape[1] != 4:
            got = f"rows of {terms.shape[1]} numbers" if terms.ndim == 2 else f"shape {terms.shape}"
            raise ConfigError(f"each row must be 4 numbers {_TERM_COLUMNS}, got {got}", key="reference.terms")
        for k, (axis, A, w, _) in enumerate(terms):
            if axis != round(axis) or not 0 <= axis < n:
                raise ConfigError(f"row {k}: axis must be an integer 0..{n - 1} (the index in nu), got {axis:g}",
                                  key="reference.terms")
            if abs(A) > MAX_VELOCITY or abs(w) > MAX_OMEGA:
                raise ConfigError(f"row {k}: amplitude must be within +-{MAX_VELOCITY:g} and omega within "
                                  f"+-{MAX_OMEGA:g} rad/s, got {A:g} and {w:g}", key="reference.terms")
        times = _numbers(self.times, "reference.times", "a list of numbers (s)")
        if times.ndim > 1:
            raise ConfigError(f"must be a list of numbers (s), got shape {times.shape}", key="reference.times")
        times = times.reshape(-1)
        if self.values is None:
            values = np.zeros((times.size, n))
        else:
            values = _numbers(self.values, "reference.values", f"a list of rows of {n} numbers")
        if times.size or values.size:
            if values.shape != (times.size, n):
                raise ConfigError(f"must have one row of {n} numbers per time ({times.size} times), "
                                  f"got shape {values.shape}", key="reference.values")
            with np.errstate(over="ignore"):
                spans = np.diff(times)
            if np.any(spans <= 0):
                raise ConfigError("times must be strictly increasing", key="reference.times")
            if not np.all(np.isfinite(spans)):
                raise ConfigError("times are too far apart (their differences overflow)", key="reference.times")
            _check_velocities(values, "reference.values")
        values = values.reshape(times.size, n)
        for k, v in (("offset", off), ("terms", terms), ("times", times), ("values", values)):
            v.setflags(write=False)
            object.__setattr__(self, k, v)
        # writable copies for the kernel: its compiled signature must not depend on array flags
        object.__setattr__(self, "_arrays", entries.RefArrays(np.array(off), np.array(terms), np.array(times),
                                                               np.array(values), np.zeros((0, 3 * n)), np.zeros(n)))

    @property
    def dof(self) -> int:
        """Number of components of nu_d (3 or 6)."""
        return self.offset.size

    def kernel_arrays(self) -> entries.RefArrays:
        """The profile packed for the compiled kernel (built once; do not modify)."""
        return self._arrays

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray]:
        """``(nu_d, nu_d_dot)`` at time(s) ``t`` from the compiled kernel; shapes ``(n,)`` or ``(len(t), n)``.

        Parameters
        ----------
        t : float or array_like
            Time(s) (s).
        """
        ts = np.atleast_1d(np.asarray(t, dtype=float))
        nu_d, nu_d_dot = entries.reference_table(ts, self.kernel_arrays(), self.dof)
        if np.ndim(t) == 0:
            return nu_d[0], nu_d_dot[0]
        return nu_d, nu_d_dot

    def evaluate_numpy(self, t) -> tuple[np.ndarray, np.ndarray]:
        """``(nu_d, nu_d_dot)`` written with NumPy from the formula, sharing no code with the kernel.

        The independent form used by :func:`~quasivel.sim.simulate.simulate_ivp` and the tests:
        ``np.sin``/``np.cos`` for the sinusoids, ``np.interp`` for the table, whose derivative
        is the slope of the segment holding ``t`` (the right-hand one at a breakpoint), zero
        outside the table.

        Parameters
        ----------
        t : float or array_like
            Time(s) (s).
        """
        ts = np.atleast_1d(np.asarray(t, dtype=float)).reshape(-1)
        n = self.dof
        nu_d = np.tile(self.offset, (ts.size, 1))
        nu_d_dot = np.zeros((ts.size, n))
        for axis, A, w, ph in self.terms:
            nu_d[:, int(axis)] += A * np.sin(w * ts + ph)
            nu_d_dot[:, int(axis)] += A * w * np.cos(w * ts + ph)
        if self.times.size:
            for i in range(n):
                nu_d[:, i] += np.interp(ts, self.times, self.values[:, i])
            if self.times.size > 1:
                slope = np.diff(self.values, axis=0) / np.diff(self.times)[:, None]
                inside = (ts > self.times[0]) & (ts < self.times[-1])
                seg = np.searchsorted(self.times, ts[inside], side="right") - 1
                nu_d_dot[inside] += slope[seg]
        if np.ndim(t) == 0:
            return nu_d[0], nu_d_dot[0]
        return nu_d, nu_d_dot

    def __call__(self, t):
        """``nu_d(t)``.

        Parameters
        ----------
        t : float or array_like
            Time(s) (s).
        """
        return self.evaluate(t)[0]

    def derivative(self, t):
        """``d nu_d / dt`` at ``t`` (exact).

        Parameters
        ----------
        t : float or array_like
            Time(s) (s).
        """
        return self.evaluate(t)[1]

    def describe(self) -> str:
        """One line saying what this reference is, e.g. for ``quasivel run``."""
        if self.name == "paper39" and _same(self, paper39(self.dof)):
            return f"paper39, the desired velocity (39) of Herman & Adamski (2017), {self.dof} DOF"
        parts = []
        if np.any(self.offset) or not (self.terms.size or self.times.size):
            parts.append(f"constant {_fmt(self.offset)}")
        if self.terms.size:
            parts.append(f"{len(self.terms)} sinusoid(s)")
        if self.times.size:
            parts.append(f"a table of {self.times.size} breakpoints over t = {self.times[0]:g}..{self.times[-1]:g} s")
        return f"{self.name}: " + " + ".join(parts)


def _same(a: VelocityReference, b: VelocityReference) -> bool:
    return all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("offset", "terms", "times", "values"))


def _fmt(a) -> str:
    return np.array2string(np.asarray(a), precision=4, separator=", ", suppress_small=True, max_line_width=10**6)


def constant(values, name: str = "constant") -> VelocityReference:
    """A constant desired velocity.

    Parameters
    ----------
    values : array_like, shape (n,)
        nu_d (m/s, rad/s), n = 3 or 6.
    name : str
        Label for metadata.
    """
    try:
        return VelocityReference(offset=values, name=name)
    except ConfigError as exc:  # the constant is given as ``values``
        raise ConfigError(exc.problem, key="reference.values") from None


def sinusoids(offset, terms, name: str = "sinusoids") -> VelocityReference:
    """A constant plus sinusoids.

    Parameters
    ----------
    offset : array_like, shape (n,)
        Constant part (m/s, rad/s).
    terms : array_like, shape (K, 4)
        Rows ``[axis, amplitude, omega (rad/s), phase (rad)]``: ``A sin(omega t + phase)`` on that axis.
    name : str
        Label for metadata.
    """
    return VelocityReference(offset=offset, terms=terms, name=name)


def piecewise_linear(times, values, name: str = "piecewise_linear") -> VelocityReference:
    """Linear interpolation in a table; held at the end values outside it.

    Parameters
    ----------
    times : array_like, shape (T,)
        Strictly increasing breakpoints (s).
    values : array_like, shape (T, n)
        nu_d at the breakpoints (m/s, rad/s).
    name : str
        Label for metadata.
    """
    v = _numbers(values, "reference.values", "a list of rows of 3 or 6 numbers")
    if v.ndim != 2 or v.shape[1] not in (3, 6):
        raise ConfigError(f"must be a list of rows of 3 or 6 numbers, got shape {v.shape}", key="reference.values")
    return VelocityReference(offset=np.zeros(v.shape[1]), times=times, values=v, name=name)


def paper39(dof: int = 6) -> VelocityReference:
    """The desired velocity (39) of Herman & Adamski (2017).

    ``nu_d = [sin(pi t/20) + 2, 0, sin(pi t/25), 0, 0, 0.1 cos(pi t/15)]``;
    for 3 DOF its (u, v, r) components ``[sin(pi t/20) + 2, 0, 0.1 cos(pi t/15)]``.

    Parameters
    ----------
    dof : {6, 3}
        Degrees of freedom of the vehicle.
    """
    if dof == 6:
        off, terms = [2.0, 0, 0, 0, 0, 0], [[0, 1.0, np.pi / 20, 0.0], [2, 1.0, np.pi / 25, 0.0],
                                             [5, 0.1, np.pi / 15, np.pi / 2]]
    elif dof == 3:
        off, terms = [2.0, 0, 0], [[0, 1.0, np.pi / 20, 0.0], [2, 0.1, np.pi / 15, np.pi / 2]]
    else:
        raise ConfigError(f"paper39 is defined for 3 or 6 DOF, not {dof}")
    return sinusoids(off, terms, name="paper39")
