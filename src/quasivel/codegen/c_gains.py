"""The gains of the generated law as per-instance data: ``qv_law_set_gain`` (for the FMUs' parameters).

By default (:func:`quasivel.codegen.c_law.c_law` with ``tunable=False``) every gain is a
``static const`` array. With ``tunable=True`` the law's state also holds its gains: the
scenario's gain vectors as written in its ``[controller]`` table (:func:`gain_blocks`), and
the packed arrays the step reads, derived from them as the package derives them
(``kernel_arrays``):

* gvc, slotine_li: ``k_D``, ``k_I``, ``Lambda``; the step reads
  ``K_D = Upsilon^-T diag(k_D) Upsilon^-1`` (27), ``k_I`` and ``Lambda`` of (13), (15);
* pid: ``K_P``, ``K_I``, ``K_D``; the step reads ``diag(K_P)``, ``K_I``, ``K_D``;
* computed_torque: ``K_P``, ``K_I`` (``g1``, ``g2``);
* smc: ``Lambda``, ``K``, ``phi`` (``Lambda``, ``g1``, ``g2``).

``qv_law_init`` sets the scenario's values; ``qv_law_set_gain(s, block, axis, value)``
changes one (``block`` in the order of the list, ``axis`` 0..QV_N-1) and re-derives what
depends on it; it returns -1 and changes nothing for an index out of range or a value the
gain's rule refuses: the rule the controller applies when a scenario loads
(:data:`quasivel.codegen.checks.GAIN_RULES`: finite, > 0, or >= 0 for a PID's ``K_D``, at most
1e12). The condition on several gains at once (the dissipation of Theorem 1, on ``k_D``) is
the FMU's, at ``fmi2ExitInitializationMode`` (:func:`quasivel.codegen.checks.dissipation_bounds`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["gain_blocks", "kind_name", "tunable_parts"]

#: Per law kind (quasivel.engine._kernel's constants, by name): (gain, its description with units, target).
_TABLE = {
    "LAW28": (("k_D", "velocity gain k_D of (13), quasi-velocity axis {i}", "K_D"),
              ("k_I", "integral gain k_I of (13), axis {i}", "k_I"),
              ("Lambda", "gain Lambda of nu_r = nu_d + Lambda z (15), axis {i} (1/s)", "Lambda")),
    "PID": (("K_P", "proportional gain K_P, axis {i}", "K_D diag"),
            ("K_I", "integral gain K_I, axis {i}", "k_I"),
            ("K_D", "derivative gain K_D, axis {i}", "g1")),
    "COMPUTED_TORQUE": (("K_P", "proportional gain K_P (1/s), axis {i}", "g1"),
                        ("K_I", "integral gain K_I (1/s^2), axis {i}", "g2")),
    "SMC": (("Lambda", "gain Lambda of s = nu~ + Lambda z (1/s), axis {i}", "Lambda"),
            ("K", "switching gain K, axis {i}", "g1"),
            ("phi", "boundary layer phi, axis {i}", "g2")),
}


def kind_name(kind: int) -> str:
    """The name of a packed law's kind (``"LAW28"``, ``"PID"``, ``"COMPUTED_TORQUE"``, ``"SMC"``).

    Parameters
    ----------
    kind : int
        ``quasivel.engine.layout.LAW28``, ``PID``, ...
    """
    from ..engine import layout

    return next(name for name in _TABLE if getattr(layout, name) == kind)


def gain_blocks(controller, kind: int) -> tuple:
    """The law's tunable gains: ``((name, values (n,), description template), ...)`` in block order.

    Parameters
    ----------
    controller : controller object
        Its gain attributes (``k_D``, ``K_P``, ...), as the scenario gave them.
    kind : int
        The packed law's kind (``quasivel.engine._kernel.LAW28``, ``PID``, ...).
    """
    return tuple((name, np.array(getattr(controller, name), dtype=float).ravel(), what)
                 for name, what, _ in _TABLE[kind_name(kind)])


def tunable_parts(controller, kind: int) -> dict:
    """C snippets of the tunable law for :mod:`quasivel.codegen.c_law`.

    Keys: ``header`` (defines and the prototype), ``member`` (struct fields), ``init`` (for
    ``qv_law_init``), ``data`` (the scenario's gain values), ``function`` (``qv_law_set_gain``),
    ``doubles`` (the extra doubles of the state), ``blocks`` (:func:`gain_blocks`), ``rules``
    (the :class:`~quasivel.codegen.checks.Rule` of each block).

    Parameters
    ----------
    controller : controller object
    kind : int
        As in :func:`gain_blocks`.
    """
    from .c_literals import c_array
    from .checks import gain_rule

    blocks = gain_blocks(controller, kind)
    targets = [t for _, _, t in _TABLE[kind_name(kind)]]
    names = ", ".join(f'"{b[0]}"' for b in blocks)
    header = (f"#define QV_GAIN_BLOCKS {len(blocks)}  /* tunable gains, QV_N values each: {names} */\n"
              f"#define QV_GAINS (QV_GAIN_BLOCKS * QV_N)\n"
              f"#define QV_GAIN_NAMES {names}\n"
              "int    qv_law_set_gain(qv_law *s, int block, int axis, double value);  /* 0, or -1: refused */\n")
    member = ("    double gain[QV_GAINS];      /* the tunable gains, block after block (QV_GAIN_NAMES) */\n"
              "    double K_D[QV_N * QV_N];    /* what the step reads, derived from them */\n"
              "    double k_I[QV_N], Lambda[QV_N], g1[QV_N], g2[QV_N];\n")
    init = ("    for (i = 0; i < QV_GAINS; ++i)\n        s->gain[i] = qv_gain0[i];\n"
            "    for (i = 0; i < QV_N * QV_N; ++i)\n        s->K_D[i] = qv_K_D[i];\n"
            "    for (i = 0; i < QV_N; ++i) {\n        s->k_I[i] = qv_k_I[i];\n        s->Lambda[i] = qv_Lambda[i];\n"
            "        s->g1[i] = qv_g1[i];\n        s->g2[i] = qv_g2[i];\n    }\n")
    data = c_array("qv_gain0", np.concatenate([b[1] for b in blocks]),
                   f"the scenario's tunable gains {', '.join(b[0] for b in blocks)} (QV_N each)")
    cases = []
    for b, target in enumerate(targets):
        if target == "K_D":  # K_D = Upsilon^-T diag(k_D) Upsilon^-1 (27), Upsilon^-1 = I for slotine_li
            body = ("        for (i = 0; i < QV_N; ++i)\n            for (j = 0; j < QV_N; ++j) {\n"
                    "                double acc = 0.0;\n                for (k = 0; k < QV_N; ++k)\n"
                    "                    acc += qv_Upsilon_inv[k * QV_N + i] * s->gain[k] * qv_Upsilon_inv[k * QV_N + j];\n"
                    "                s->K_D[i * QV_N + j] = acc;\n            }\n")
        elif target == "K_D diag":
            body = "        s->K_D[axis * QV_N + axis] = value;\n"
        else:
            body = f"        s->{target}[axis] = value;\n"
        cases.append(f"    case {b}:\n{body}        break;\n")
    rules = [gain_rule(kind_name(kind), name) for name, _, _ in blocks]
    refused = "".join(f"    case {b}:  /* {r.name}: {r.below} */\n        return {r.c_refused('value')};\n"
                      for b, r in enumerate(rules))
    function = f"""\
/* whether the gain rule of block (quasivel.codegen.checks.GAIN_RULES, the scenario loader's) refuses value */
static int qv_gain_refused(int block, double value)
{{
    switch (block) {{
{refused}    default:
        return 1;
    }}
}}

int qv_law_set_gain(qv_law *s, int block, int axis, double value)
{{
    int i, j, k;
    if (block < 0 || block >= QV_GAIN_BLOCKS || axis < 0 || axis >= QV_N || qv_gain_refused(block, value))
        return -1;
    s->gain[block * QV_N + axis] = value;
    switch (block) {{
{''.join(cases)}    default:
        break;
    }}
    (void)i;
    (void)j;
    (void)k;
    return 0;
}}
"""
    return {"header": header, "member": member, "init": init, "data": data, "function": function,
            "doubles": " + QV_GAINS + QV_N * QV_N + 4 * QV_N", "blocks": blocks, "rules": tuple(rules)}
