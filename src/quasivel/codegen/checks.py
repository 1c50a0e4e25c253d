"""The checks the generated C applies to what can change after generation: one table, read by Python and C.

A scenario's gains and initial state are checked when it loads (the controllers through
:func:`quasivel.control.base.positive_gain`, the loader's limits on ``eta0`` and ``nu0``, the
dissipativity condition of Theorem 1 on the reference's range). In the FMUs they are parameters
again (``k_D_1``, ``eta0_1``, ...), and ``qv_law_set_gain`` changes a gain of the tunable C law;
both apply the rules of this module, written into the C by :mod:`quasivel.codegen.c_gains`
(``qv_law_set_gain``) and :mod:`quasivel.codegen.c_fmi2` (``fmi2SetReal``,
``fmi2ExitInitializationMode``):

* :data:`GAIN_RULES`: per law kind and gain, what the controller asks of each entry: finite,
  ``> 0`` (or ``>= 0``), at most :data:`quasivel.control.base.MAX_GAIN`, with the reason the
  controller names (``Theorem 1 needs Lambda > 0``);
* :func:`initial_state_rule`: ``eta0`` and ``nu0`` finite and within the loader's limits;
* :func:`dissipation_bounds`: the one check that depends on several values, ``Upsilon^T D(nu)
  Upsilon + k_D > 0`` on the reference's range (:class:`DissipationRule`), as two bounds the
  FMU evaluates on the whole ``k_D`` vector at ``fmi2ExitInitializationMode``.

:meth:`Rule.refusal` is the Python reading of a rule, :meth:`Rule.c_refused` the C one; the
messages are the same text (tests/test_fmu_checks.py compares them, and every rule with the
scenario loader and ``RealTimeLaw``, just inside and just outside its bounds).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

__all__ = ["Rule", "DissipationRule", "GAIN_RULES", "LIMIT_RULES", "gain_rule", "initial_state_rule",
           "check_controller", "dissipation_bounds", "format_value", "positive_definite"]


def format_value(x: float) -> str:
    """``x`` as the FMU's messages print it: the shortest of ``%.15g``, ``%.16g``, ``%.17g`` that reads back.

    ``nan``, ``inf`` and ``-inf`` for the non-finite values (the C prints the same).

    Parameters
    ----------
    x : float
    """
    x = float(x)
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    for digits in (15, 16):
        s = "%.*g" % (digits, x)
        if float(s) == x:
            return s
    return "%.17g" % x


@dataclass(frozen=True)
class Rule:
    """The values a parameter may take: finite, above ``lower`` (``strict``: ``>``, else ``>=``), ``<= upper``.

    Attributes
    ----------
    name : str
        The quantity (``Lambda``, ``eta0``), for the message.
    lower, upper : float
        Bounds (SI units of the quantity); ``upper`` is inclusive.
    strict : bool
        Whether ``lower`` itself is refused.
    below : str
        Why a value that is not finite or is below ``lower`` is refused (``must be finite and > 0
        (Theorem 1 needs Lambda > 0)``): the controller's message.
    above : str
        Why a value above ``upper`` is refused.
    """

    name: str
    lower: float
    strict: bool
    upper: float
    below: str
    above: str

    def accepts(self, value: float) -> bool:
        """Whether ``value`` passes the rule.

        Parameters
        ----------
        value : float
        """
        v = float(value)
        return math.isfinite(v) and (v > self.lower if self.strict else v >= self.lower) and v <= self.upper

    def refusal(self, value: float, variable: str | None = None) -> str | None:
        """None if ``value`` passes, else the one line the FMU logs: ``Lambda_1 = 0: must be finite and > 0 (...)``.

        Parameters
        ----------
        value : float
        variable : str, optional
            The FMU variable (``Lambda_1``); default the rule's name.
        """
        if self.accepts(value):
            return None
        why = self.above if math.isfinite(float(value)) and float(value) > self.upper else self.below
        return f"{variable or self.name} = {format_value(value)}: {why}"

    def c_refused(self, v: str) -> str:
        """A C expression, true when the double ``v`` is refused (the negation of :meth:`accepts`).

        Parameters
        ----------
        v : str
            A C expression of type double (evaluated up to three times).
        """
        from .c_literals import c_double

        op = ">" if self.strict else ">="
        return f"!(isfinite({v}) && {v} {op} {c_double(self.lower)} && {v} <= {c_double(self.upper)})"


def _gain(name: str, allow_zero: bool = False, why: str | None = None) -> Rule:
    """The rule :func:`quasivel.control.base.positive_gain` applies to ``name`` (its messages, word for word)."""
    from ..control.base import MAX_GAIN

    sign = ">= 0" if allow_zero else "> 0"
    why = f"Theorem 1 needs {name} > 0" if why is None else why
    return Rule(name, 0.0, not allow_zero, MAX_GAIN, f"must be finite and {sign} ({why})",
                f"larger than any physical gain (at most {MAX_GAIN:g}): the force it asks for overflows")


#: Per law kind (the names of :mod:`quasivel.engine.layout`'s constants) the rule of each gain, as the
#: controller checks it (:class:`quasivel.control.LawController` for LAW28, the baselines' ``GAINS``
#: and the PID's derivative gain, which may be 0).
GAIN_RULES = {
    "LAW28": {g: _gain(g) for g in ("k_D", "k_I", "Lambda")},
    "PID": {"K_P": _gain("K_P"), "K_I": _gain("K_I"), "K_D": _gain("K_D", True, "a derivative gain")},
    "COMPUTED_TORQUE": {g: _gain(g) for g in ("K_P", "K_I")},
    "SMC": {g: _gain(g) for g in ("Lambda", "K", "phi")},
}

#: The limits and the robust term's gains, for every law that has them (compiled in: not FMU parameters).
LIMIT_RULES = {
    "tau_max": _gain("tau_max", why="actuator limits"),
    "beta": _gain("beta", True, "beta of (37) bounds |delta_i| from above"),
    "boundary_layer": _gain("boundary_layer", True, "the boundary layer phi is a width; 0 means the sign function"),
}


def gain_rule(kind: str, name: str) -> Rule:
    """The rule of gain ``name`` of a law of kind ``kind`` (``"LAW28"``, ``"PID"``, ``"COMPUTED_TORQUE"``, ``"SMC"``).

    Parameters
    ----------
    kind : str
    name : str
    """
    return GAIN_RULES[kind][name]


def initial_state_rule(block: str) -> Rule:
    """The scenario loader's rule for an entry of ``eta0`` (m, rad) or ``nu0`` (m/s, rad/s).

    Finite, ``|value| <=`` :data:`quasivel.sim.scenarios.MAX_POSITION` (eta0) or
    :data:`quasivel.sim.references.MAX_VELOCITY` (nu0); the pitch of eta0 is checked apart (the
    Euler-angle singularity, at ``fmi2ExitInitializationMode`` and by the RK4 step).

    Parameters
    ----------
    block : {"eta0", "nu0"}
    """
    from ..sim.references import MAX_VELOCITY
    from ..sim.scenarios import MAX_POSITION

    limit, unit = {"eta0": (MAX_POSITION, "m, rad"), "nu0": (MAX_VELOCITY, "m/s, rad/s")}[block]
    why = f"must be finite and |{block}| <= {limit:g} ({unit}), the scenario loader's limit"
    return Rule(block, -limit, False, limit, why, why)


def check_controller(ctrl, kind: str, source: str | None = None) -> None:
    """Refuse a controller whose gains or limits break a rule of this module (ConfigError naming it).

    The controllers check the same rules when they are built, so this holds for any controller
    of the package; generating C from one asserts it (and catches a table that drifted).

    Parameters
    ----------
    ctrl : controller object
        Its gains by name (``k_D``, ``K_P``, ...), ``tau_max``, ``beta``, ``boundary_layer``.
    kind : str
        Its law kind, as in :func:`gain_rule`.
    source : str, optional
        The scenario's file, named in the error.
    """
    rules = {**GAIN_RULES[kind], **LIMIT_RULES}
    for name, rule in rules.items():
        values = getattr(ctrl, name, None)
        if values is None:
            continue
        for i, v in enumerate(np.asarray(values, dtype=float).ravel()):
            why = rule.refusal(v, f"{name}[{i}]")
            if why is not None:
                raise ConfigError(f"gain {why}", source=source, key=f"controller.{name}")


def positive_definite(S, k) -> bool:
    """Whether ``S + diag(k)`` is positive definite: its Cholesky factorization, loop for loop as the FMU's C.

    Parameters
    ----------
    S : sequence of float, length n * n
        A symmetric matrix, row-major.
    k : sequence of float, length n
    """
    n = len(k)
    a = [float(x) for x in S]
    for i in range(n):
        a[i * n + i] += float(k[i])
    for j in range(n):
        d = a[j * n + j]
        for p in range(j):
            d -= a[j * n + p] * a[j * n + p]
        if not d > 0.0:
            return False
        d = math.sqrt(d)
        a[j * n + j] = d
        for i in range(j + 1, n):
            t = a[i * n + j]
            for p in range(j):
                t -= a[i * n + p] * a[j * n + p]
            a[i * n + j] = t / d
    return True


@dataclass(frozen=True)
class DissipationRule:
    """Theorem 1's dissipation on the reference's range, as the FMU checks it on the whole ``k_D`` vector.

    The loader (:func:`quasivel.sim.scenario_tables.check_dissipativity`) requires the smallest
    eigenvalue ``m(k)`` of ``sym(Upsilon^T D(nu) Upsilon) + diag(k)`` over the box of the
    reference's velocities to be > 0 (gvc and slotine_li), searching a grid
    (:func:`quasivel.model.dissipativity.dissipativity_margin`). A ``k`` is accepted when

    * ``margin0 + min(k) > 0``, which implies ``m(k) > 0`` (Weyl's inequality): with ``margin0 >=
      0`` (the model's damping alone dissipates on the box, as for every vehicle shipped) every
      ``k > 0``, exactly as the loader;
    * or, where the loader's grid is one point (no damping terms and a diagonal ``D_quad >= 0``:
      D(nu) grows with every ``|nu_k|``, so the least eigenvalue is at the box's smallest speeds),
      ``S + diag(k)`` is positive definite with ``S`` the matrix at that point: the loader's rule
      exactly;
    * or, on a grid of several points, ``margin + min(k - k_D) > 0`` (Weyl again): then a ``k``
      the loader accepts may be refused, never the converse.

    Attributes
    ----------
    margin0 : float
        ``m(0)``: the model's damping alone on the box (N s/m, ...).
    margin : float
        ``m(k_D)`` with the law's own ``k_D`` (> 0: the loader accepted it).
    k_D : tuple of float
        The law's own ``k_D``.
    S : tuple of float or None
        ``sym(Upsilon^T D(nu) Upsilon)`` at the grid's one point, row-major; None for several.
    at : str
        Where ``margin0`` is found (``|u| = 0.2, |v| = 0, |r| = 0``), for the message.
    """

    margin0: float
    margin: float
    k_D: tuple
    S: tuple | None
    at: str

    @property
    def why(self) -> str:
        """Why a ``k_D`` is refused: the text after ``k_D = (...):`` in the FMU's message."""
        if self.S is not None:
            return (f"Theorem 1 needs Upsilon^T D(nu) Upsilon + k_D > 0 where the reference goes, and it is not "
                    f"positive definite at {self.at}: raise k_D")
        return (f"Theorem 1 needs Upsilon^T D(nu) Upsilon + k_D > 0 where the reference goes; it holds when "
                f"min(k_D) > {format_value(-self.margin0)} or min(k_D - the scenario's k_D) > "
                f"{format_value(-self.margin)}: raise k_D")

    def accepts(self, k) -> bool:
        """Whether the vector ``k`` passes (the C's test, in the same order of operations).

        Parameters
        ----------
        k : array_like, shape (n,)
        """
        k = [float(x) for x in k]
        if self.margin0 + min(k) > 0.0:
            return True
        if self.S is not None:
            return positive_definite(self.S, k)
        return self.margin + min(a - b for a, b in zip(k, self.k_D)) > 0.0


def dissipation_bounds(scenario, ctrl) -> DissipationRule | None:
    """The :class:`DissipationRule` of a gvc or slotine_li law; the loader's check applied first.

    Parameters
    ----------
    scenario : Scenario
        Its reference and ``t_final`` give the box, as the loader's.
    ctrl : controller object
        The law generated.

    Returns
    -------
    DissipationRule or None
        None for a law without the condition (pid, computed_torque, smc).

    Raises
    ------
    ConfigError
        The loader's, when the controller's own gains fail the condition.
    """
    from ..control import GVCController, SlotineLiController
    from ..model.dissipativity import damping_matrix, dissipativity_margin
    from ..sim.scenario_tables import check_dissipativity, reference_box

    if not isinstance(ctrl, (GVCController, SlotineLiController)):
        return None
    t_final = float(scenario.options.get("t_final") or 60.0)
    check_dissipativity(ctrl, scenario.reference, t_final, scenario.source)
    model = ctrl.model
    Upsilon = model.Upsilon if isinstance(ctrl, GVCController) else np.eye(model.dof)  # (38): Upsilon = I
    box = np.column_stack(reference_box(scenario.reference, t_final))
    k_D = np.asarray(ctrl.k_D, dtype=float)
    margin0, nu = dissipativity_margin(model, Upsilon, np.zeros(model.dof), box)
    margin, _ = dissipativity_margin(model, Upsilon, k_D, box)
    D_quad, terms = model.quadratic_damping, np.asarray(model.damping_terms)
    one_point = terms.size == 0 and np.array_equal(D_quad, np.diag(np.diag(D_quad))) and np.all(np.diag(D_quad) >= 0)
    S = None
    if one_point:  # the grid's one point: D(nu) there, as the loader's search forms it
        A = Upsilon.T @ damping_matrix(model.linear_damping, D_quad, terms, nu) @ Upsilon
        S = tuple(float(x) for x in (0.5 * (A + A.T)).ravel())
    at = ", ".join(f"|{label}| = {abs(float(x)):.3g}" for label, x in zip(model.labels, nu))
    return DissipationRule(float(margin0), float(margin), tuple(float(x) for x in k_D), S, at)
