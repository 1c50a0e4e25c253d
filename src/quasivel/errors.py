"""Exceptions raised by quasivel.

Every user error derives from :class:`QuasivelError`; the command-line tool
prints its message (one line, no traceback) and exits with a non-zero code.
"""

from __future__ import annotations

__all__ = [
    "QuasivelError",
    "ArgumentError",
    "ConfigError",
    "DecompositionError",
    "GainError",
    "SimulationError",
]


class QuasivelError(Exception):
    """Base class of the errors a user can cause and fix."""


class ConfigError(QuasivelError, ValueError):
    """A vehicle or scenario description is malformed.

    Parameters
    ----------
    problem : str
        What is wrong, in words.
    source : str, optional
        The file (or other origin) of the description.
    key : str, optional
        The dotted key inside the file, e.g. ``"plant.added_mass"``.
    """

    def __init__(self, problem: str, *, source: str | None = None, key: str | None = None):
        self.problem = problem
        self.source = source
        self.key = key
        parts = []
        if source:
            parts.append(str(source))
        if key:
            parts.append(f"key '{key}'")
        prefix = ": ".join(parts)
        super().__init__(f"{prefix}: {problem}" if prefix else problem)

    def located(self, source: str | None = None, prefix: str | None = None) -> "ConfigError":
        """A copy of this error with the file and a key prefix filled in.

        Parameters
        ----------
        source : str, optional
            The file (or argument) the error belongs to; kept if the error already names one.
        prefix : str, optional
            Prepended to the key with a dot, e.g. ``"plant"`` turns ``mass`` into ``plant.mass``.
        """
        key = self.key
        if prefix:
            key = f"{prefix}.{key}" if key else prefix
        return ConfigError(self.problem, source=self.source or source, key=key)


class DecompositionError(QuasivelError, ValueError):
    """The inertia matrix M admits no decomposition M = Upsilon^-T N Upsilon^-1."""


class GainError(QuasivelError, ValueError):
    """A controller gain is not a positive diagonal matrix of the right size."""


class ArgumentError(QuasivelError, ValueError):
    """An argument of a call has the wrong type, shape or value (e.g. a state of the wrong length)."""


class SimulationError(QuasivelError, RuntimeError):
    """A simulation stopped early: a state or force non-finite or beyond its divergence bound, or the
    Euler-angle singularity (docs/limits.md).

    Attributes
    ----------
    time : float
        Simulated time (s) at which the run stopped.
    quantity : str
        The state component or commanded force that failed, e.g. ``"nu[2] (w)"`` or ``"tau_cmd[0] (X)"``.
    partial : Result or None
        The samples logged before the failure, so that finished work is kept.
    """

    def __init__(self, message: str, *, time: float, quantity: str, partial=None):
        super().__init__(message)
        self.time = time
        self.quantity = quantity
        self.partial = partial
