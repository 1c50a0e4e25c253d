"""The model terms of the generated law as C99: C(nu) v, the extra damping terms and g(eta), by form of the model.

The controller's own model (the hats of (34)) enters the law of :mod:`quasivel.codegen.c_law` as
``C(nu) v_c + D(nu) v_c + g(eta)``. What differs between the forms of the model is written here,
each snippet the compiled kernel's function transcribed term for term and in its order
(:mod:`quasivel.engine._kernel_plant`, inlined into :func:`quasivel.engine._kernel.law_n`):

* ``C(nu) v`` (Fossen 2011, Thm. 3.2; ``coriolis_times``): 6 DOF, the horizontal plane
  ``nu = [u, v, r]`` and the vertical plane ``nu = [u, w, q]`` (the 6-DOF C restricted to
  ``v = p = r = 0``, the negative of the horizontal form);
* ``g(eta)``: eq. 4.6 in 6 DOF (``add_restoring``), its rows u, w, q at ``phi = 0`` in the vertical
  plane with ``eta = [x, z, theta]`` (``add_restoring_vertical``), none in the horizontal plane;
* the model's ``[[damping_terms]]`` ``D(nu)[i, j] += c |nu_k|^p`` (rows ``[i, j, k, p, c]``,
  p 1 or 2; ``add_damping_terms``): one statement per term, its constant printed with ``%.17g``,
  added after ``D_lin + D_quad |nu|`` and before ``g(eta)``, as the kernel adds them. A
  model-free law (PID) has none, as :func:`quasivel.engine.structures.law_extras` packs none.
"""

from __future__ import annotations

__all__ = ["coriolis_c", "restoring_c", "damping_terms_c", "has_restoring"]

_CORIOLIS = {
    6: """\
    /* C v = [v2 x a1, v1 x a1 + v2 x a2], a = M nu (Fossen 2011, Thm. 3.2) */
    out[0] = v[4] * a[2] - v[5] * a[1];
    out[1] = v[5] * a[0] - v[3] * a[2];
    out[2] = v[3] * a[1] - v[4] * a[0];
    out[3] = v[1] * a[2] - v[2] * a[1] + v[4] * a[5] - v[5] * a[4];
    out[4] = v[2] * a[0] - v[0] * a[2] + v[5] * a[3] - v[3] * a[5];
    out[5] = v[0] * a[1] - v[1] * a[0] + v[3] * a[4] - v[4] * a[3];
""",
    "horizontal": """\
    /* 3 DOF, the horizontal plane (u, v, r), a = M nu */
    out[0] = -a[1] * v[2];
    out[1] = a[0] * v[2];
    out[2] = a[1] * v[0] - a[0] * v[1];
""",
    "vertical": """\
    /* 3 DOF, the vertical plane (u, w, q), a = M nu: the 6-DOF C at v = p = r = 0 */
    out[0] = a[1] * v[2];
    out[1] = -a[0] * v[2];
    out[2] = a[0] * v[1] - a[1] * v[0];
""",
}

_RESTORING = {
    6: """\
    {
        /* + g(eta) (Fossen 2011, eq. 4.6) */
        const double sphi = sin(eta[3]), cphi = cos(eta[3]), sth = sin(eta[4]), cth = cos(eta[4]);
        const double W = qv_hydro[0], B = qv_hydro[1], WB = W - B;
        const double xg = qv_hydro[2], yg = qv_hydro[3], zg = qv_hydro[4];
        const double xb = qv_hydro[5], yb = qv_hydro[6], zb = qv_hydro[7];
        tc[0] += WB * sth;
        tc[1] += -WB * cth * sphi;
        tc[2] += -WB * cth * cphi;
        tc[3] += -(yg * W - yb * B) * cth * cphi + (zg * W - zb * B) * cth * sphi;
        tc[4] += (zg * W - zb * B) * sth + (xg * W - xb * B) * cth * cphi;
        tc[5] += -(xg * W - xb * B) * cth * sphi - (yg * W - yb * B) * sth;
    }
""",
    "vertical": """\
    {
        /* + g(eta) of the vertical plane: rows u, w, q of eq. 4.6 at phi = 0, eta = [x, z, theta] */
        const double sth = sin(eta[2]), cth = cos(eta[2]);
        const double W = qv_hydro[0], B = qv_hydro[1], WB = W - B;
        tc[0] += WB * sth;
        tc[1] += -WB * cth;
        tc[2] += (qv_hydro[4] * W - qv_hydro[7] * B) * sth + (qv_hydro[2] * W - qv_hydro[5] * B) * cth;
    }
""",
}


def _form(n: int, plane) -> int | str:
    if n == 6:
        return 6
    if plane not in (None, "horizontal", "vertical"):
        raise ValueError(f"plane must be None, 'horizontal' or 'vertical', got {plane!r}")
    return "vertical" if plane == "vertical" else "horizontal"


def coriolis_c(n: int, plane=None) -> str:
    """The body of ``qv_coriolis_times`` after ``a = M nu``: ``out = C(nu) v`` (Fossen 2011, Thm. 3.2).

    Parameters
    ----------
    n : int
        Degrees of freedom, 6 or 3.
    plane : {None, "horizontal", "vertical"}
        The model's plane (3 DOF); None is the horizontal plane in 3 DOF.
    """
    return _CORIOLIS[_form(n, plane)]


def has_restoring(n: int, plane=None) -> bool:
    """Whether the law has a g(eta) (6 DOF and the vertical plane), and so the ``qv_hydro`` constants.

    Parameters
    ----------
    n : int
        Degrees of freedom, 6 or 3.
    plane : {None, "horizontal", "vertical"}
        The model's plane (3 DOF).
    """
    return _form(n, plane) in _RESTORING


def restoring_c(n: int, plane=None) -> str:
    """The step's ``tc += g(eta)`` from ``qv_hydro = [W, B, r_g, r_b]`` ("" in the horizontal plane).

    Parameters
    ----------
    n : int
        Degrees of freedom, 6 or 3.
    plane : {None, "horizontal", "vertical"}
        The model's plane (3 DOF).
    """
    return _RESTORING.get(_form(n, plane), "")


def damping_terms_c(terms, labels, out: str = "tc", nu: str = "nu", v: str = "v_c") -> str:
    """The step's ``tc[i] += c |nu_k|^p v_c[j]``, one statement per row ``[i, j, k, p, c]`` of ``terms``.

    The kernel's ``add_damping_terms`` in its order and rounding: ``(c * m) * v_c[j]`` with
    ``m = |nu_k|`` or ``|nu_k| * |nu_k|``. "" without terms.

    Parameters
    ----------
    terms : array_like, shape (m, 5)
        The model's damping terms (``Vehicle.damping_terms``, checked by its constructor).
    labels : sequence of str
        Names of the components of nu, for the comments (``Vehicle.labels``).
    out, nu, v : str, optional
        The C arrays written and read: ``out[i] += c |nu[k]|^p v[j]`` (the law's ``tc``, ``nu``, ``v_c``;
        the plant's :mod:`quasivel.codegen.c_plant` passes its own).

    Raises
    ------
    ValueError
        A power other than 1 or 2 (the model's constructor refuses those).
    """
    import numpy as np

    from .c_literals import c_double

    rows = np.asarray(terms, dtype=float).reshape(-1, 5)
    if not len(rows):
        return ""
    lines = [f"    /* + the model's extra damping terms, D(nu)[i][j] += c |nu_k|^p, times {v} */\n"]
    for i, j, k, p, c in rows:
        i, j, k = int(i), int(j), int(k)
        if p == 1.0:
            mag = f"fabs({nu}[{k}])"
        elif p == 2.0:
            mag = f"(fabs({nu}[{k}]) * fabs({nu}[{k}]))"
        else:
            raise ValueError(f"damping term power must be 1 or 2, got {p:g}")
        lines.append(f"    {out}[{i}] += {c_double(c)} * {mag} * {v}[{j}];  "
                     f"/* D[{labels[i]}][{labels[j]}] += c |{labels[k]}|{'' if p == 1.0 else '^2'} */\n")
    return "".join(lines)
