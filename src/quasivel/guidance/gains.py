"""How fast the outer loop may be: the inner velocity loop's poles, per axis, and the rule for K_p.

A law of the family (28) leaves the velocity error ``nu~`` with the dynamics (the paper's Sec. 3,
with ``s = nu~ + Lambda z`` and ``z_dot = nu~``) ``M s_dot + (C + D + K_D) s + k_I z = 0``. About rest
and per axis i (the diagonal entries ``M_ii``, ``D_lin,ii``, ``K_D,ii``), its poles are the roots of::

    lambda^2 + (a_i + Lambda_i) lambda + a_i Lambda_i + k_I,i / M_ii = 0,   a_i = (D_lin,ii + K_D,ii) / M_ii

and ``sigma_i = min |Re lambda|`` is the rate at which the inner loop makes ``nu -> nu_d``. The outer
loop assumes ``nu = nu_d``; it is a valid assumption when its own pole ``K_p,i`` is well below
``sigma_i``: the rule of docs/guidance.md is ``K_p,i <= sigma_i / 3`` (:func:`suggested_K_p`), and the
reference model's ``omega_i <= K_p,i`` (its default is ``K_p / 2``). With a sampled controller of
period h, also ``K_p h << 1`` (it is, when the inner loop's own ``sigma h`` is small).
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError

__all__ = ["inner_loop_poles", "inner_loop_rate", "suggested_K_p"]


def inner_loop_poles(controller) -> np.ndarray:
    """The poles of each axis's linearised velocity-error dynamics (module docstring), shape (n, 2).

    Parameters
    ----------
    controller : LawController
        A law of the family (28) (GVC, Slotine-Li), whose model, ``K_D``, ``k_I`` and ``Lambda`` are used.

    Raises
    ------
    ConfigError
        For a law outside the family (PID, SMC, ...): the rule is written for (28).
    """
    if not all(hasattr(controller, k) for k in ("K_D", "k_I", "Lambda")):
        raise ConfigError(f"the inner-loop rule is written for the family (28) (gvc, slotine_li), not "
                          f"{getattr(controller, 'name', type(controller).__name__)}", key="controller.type")
    m = controller.model
    M = np.diag(np.asarray(m.M, dtype=float))
    D = np.diag(np.asarray(m.linear_damping, dtype=float))
    K_D = np.diag(np.asarray(controller.K_D, dtype=float))
    k_I = np.asarray(controller.k_I, dtype=float)
    k_I = np.diag(k_I) if k_I.ndim == 2 else k_I
    Lam = np.asarray(controller.Lambda, dtype=float)
    a = (D + K_D) / M
    return np.array([np.roots([1.0, a_i + l_i, a_i * l_i + kI_i / M_i])
                     for a_i, l_i, kI_i, M_i in zip(a, Lam, k_I, M)])


def inner_loop_rate(controller) -> np.ndarray:
    """``sigma_i = min |Re lambda|`` per axis (1/s): how fast the inner loop makes ``nu -> nu_d``.

    Parameters
    ----------
    controller : LawController
        A law of the family (28).
    """
    return np.min(np.abs(inner_loop_poles(controller).real), axis=1)


def suggested_K_p(controller, factor: float = 3.0) -> np.ndarray:
    """The largest outer-loop gains of the rule, ``K_p,i = sigma_i / factor`` (1/s).

    Parameters
    ----------
    controller : LawController
        A law of the family (28).
    factor : float
        How many times slower than the inner loop the outer loop is (3 by the rule).
    """
    return inner_loop_rate(controller) / float(factor)
