"""Thrust allocation as dependency-free C99, for the generated law (:mod:`quasivel.codegen.c_law`).

The C text is a loop-for-loop transcription of the compiled kernel's allocation,
:mod:`quasivel.model.allocation_kernel` (``allocate_qp``: the exact two-stage box-constrained
least squares of :func:`quasivel.model.allocation.allocate`, Fossen 2011, Sec. 11.2.2, solved by
the active sets of Stark & Parker's BVLS and Nocedal & Wright 2006, Alg. 16.3; ``allocate_pinv``:
the clipped weighted pseudo-inverse), with the scenario's configuration matrix ``T`` (n x k),
thrust bounds ``f_min``, ``f_max`` and weights ``w`` baked in as ``static const`` arrays and its
tolerances as macros. The kernel's scratch arrays become fixed-size arrays on the stack
(``QV_MM = max(QV_N, QV_K)``; 5.2 kB for k = 16 in 6 DOF), so the C allocates nothing.

What the law allocates is what the kernel allocates (:func:`quasivel.engine._kernel.advance`,
:func:`quasivel.engine._kernel_blocks.allocate_into`): the law's saturated ``tau``, once per control
tick. The result is the commanded thrust ``f_cmd``; the thrusters' lag and rate limit are the
plant's and are not generated. The C functions are in ``quasivel/model/qv_alloc.c``, the file the
compiled engine allocates with too (:mod:`quasivel.model.allocation_c`), pasted into ``qv_law.c``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

__all__ = ["CAlloc", "c_alloc", "K_MAX"]

#: The most thrusters the generated allocation takes (its scratch lives on the stack).
K_MAX = 16


@dataclass(frozen=True, eq=False)
class CAlloc:
    """The allocation part of the generated law.

    Attributes
    ----------
    k : int
        Thrusters (``QV_K``).
    method : str
        ``"qp"`` or ``"pinv"`` (``QV_ALLOC_METHOD``).
    T : ndarray, shape (n, k)
        Configuration matrix baked in (N/N, N m/N).
    f_min, f_max, weights : ndarray, shape (k,)
        Thrust bounds (N) and the weights of ``sum(w f^2)``.
    source : str
        C text: constants and static functions, ending with
        ``static int qv_allocate(const double tau[QV_N], double f[QV_K])``.
    """

    k: int
    method: str
    T: np.ndarray
    f_min: np.ndarray
    f_max: np.ndarray
    weights: np.ndarray
    source: str


def c_alloc(scenario) -> CAlloc | None:
    """The C allocation of ``scenario``'s thrusters, or None when its ``[actuators] allocation`` is off.

    Parameters
    ----------
    scenario : Scenario
        Its plant's thrusters (``thruster_matrix``, ``f_min``, ``f_max``) and ``[actuators]``
        (``method``, ``weights``), read as the kernel reads them
        (:func:`quasivel.engine.structures.act_structure`).

    Raises
    ------
    ConfigError
        More than :data:`K_MAX` thrusters, naming the scenario file.
    """
    from ..model.allocation_c import tolerance_defines
    from ..engine.layout import METHODS, act_structure
    from .c_literals import c_array

    act = act_structure(scenario.plant, scenario.options.get("actuators"), scenario.options["dt"])
    k = int(act.T.shape[1])
    if k == 0:
        return None
    if k > K_MAX:
        raise ConfigError(f"vehicle '{scenario.plant.name}' has {k} thrusters; the C allocation takes at most {K_MAX}",
                          source=scenario.source, key="actuators.allocation")
    method = {v: name for name, v in METHODS.items()}[int(act.method)]
    T = np.array(act.T, dtype=float)
    tol = tolerance_defines()
    data = "\n".join([
        c_array("qv_T", T, f"thrust configuration matrix T (N/N, N m/N), {T.shape[0]} x {k} row-major: "
                           "tau = T f (Fossen 2011, eq. 11.24)", per_line=k if k <= 8 else 8),
        c_array("qv_f_min", act.f_min, "lower thrust bounds f_min (N)"),
        c_array("qv_f_max", act.f_max, "upper thrust bounds f_max (N)"),
        c_array("qv_w", act.weights, "weights w of the cost sum(w f^2)"),
    ])
    source = (_PREAMBLE.replace("@TOL@", tol).replace("@DATA@", data)
              .replace("@METHOD@", str(int(act.method))) + _algorithm())
    return CAlloc(k=k, method=method, T=T, f_min=np.array(act.f_min), f_max=np.array(act.f_max),
                  weights=np.array(act.weights), source=source)


_PREAMBLE = """\
/* ---- thrust allocation: quasivel.model.allocation_kernel in C (Fossen 2011, Sec. 11.2.2) ---- */
#define QV_MM (QV_N > QV_K ? QV_N : QV_K)
#define QV_TM(i, j) qv_T[(i) * QV_K + (j)]
@TOL@

static const int qv_alloc_method = @METHOD@;  /* 0: exact two-stage QP, 1: clipped pseudo-inverse */

@DATA@
"""


def _algorithm() -> str:
    """The C text of the algorithm (:data:`quasivel.model.allocation_c.SOURCE`), without its file comment."""
    from ..model.allocation_c import SOURCE

    text = SOURCE.read_text()
    return "\n" + text[text.index("*/\n") + 3:]
