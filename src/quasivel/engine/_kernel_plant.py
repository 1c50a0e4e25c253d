"""Compiled plant block: the model (1)-(2) of Herman & Adamski (2017) after Fossen (2011), with a current.

The NumPy forms these functions are tested against are :class:`quasivel.model.vehicle.Vehicle`
(``coriolis``, ``damping``, ``restoring``, ``acceleration``), :mod:`quasivel.model.kinematics`,
:mod:`quasivel.model.attitude` and :mod:`quasivel.model.environment`.

The plant's constants are one named structure, :data:`Plant` (every matrix flattened row-major,
so that the inlined loops index ``M[i * n + j]`` as the flat kernel did)::

    Plant(M, Minv, M_RB, M_A, D_lin, D_quad, d_terms, restoring)

``d_terms`` (m x 5) are the extra damping terms ``D[i, j] += c |nu_k|^p`` (rows ``[i, j, k, p, c]``),
``restoring = [W, B, r_g (3), r_b (3)]``.

The model's form is chosen at compile time by the variant ``v`` (:data:`H3`, :data:`V3`, :data:`E6`,
:data:`Q6`): 3-DOF horizontal ``nu = [u, v, r]``, 3-DOF vertical ``nu = [u, w, q]``, 6 DOF with Euler
angles (``eta`` of length 6), 6 DOF with a unit quaternion (``eta = [x, y, z, q_w, q_x, q_y, q_z]``,
length 7). Every function is compiled with ``v``, ``n`` and ``ne`` constants (literal arguments of
:func:`derivatives_v`, a called block; the small terms inlined into it), so that LLVM folds the
branches of the other variants away.
"""

from __future__ import annotations

import math
from collections import namedtuple

from ._kernel_metrics import block, inline

#: The plant's constants (module docstring).
Plant = namedtuple("Plant", "M Minv M_RB M_A D_lin D_quad d_terms restoring")

#: Model variants (compile-time constants): 3-DOF horizontal, 3-DOF vertical, 6-DOF Euler, 6-DOF quaternion.
H3, V3, E6, Q6 = 0, 1, 2, 3

OK, SINGULAR = 0, 2


def variant(dof: int, plane: str | None, attitude: str = "euler") -> int:
    """The variant constant of a vehicle's form of the model.

    Parameters
    ----------
    dof : int
        3 or 6.
    plane : str or None
        ``"horizontal"`` or ``"vertical"`` for 3 DOF.
    attitude : str
        ``"euler"`` or ``"quaternion"`` (6 DOF).
    """
    if dof == 6:
        return Q6 if attitude == "quaternion" else E6
    return V3 if plane == "vertical" else H3


def eta_length(v: int) -> int:
    """Length of eta in the state for variant ``v`` (7 with a quaternion).

    Parameters
    ----------
    v : int
        The variant.
    """
    return 7 if v == Q6 else (6 if v == E6 else 3)


# ----------------------------------------------------------------------------- model terms
@inline
def coriolis_times(M, mo, nu, no, v, vo, out, a, n, vert):
    """``out[:n] = C(nu) v`` (Fossen 2011, Thm. 3.2) for M at ``M[mo:]``; ``a`` scratch (= M nu).

    ``vert``: the 3-DOF vertical plane ``[u, w, q]``, where C is the 6-DOF C restricted to
    v = p = r = 0 (the negative of the horizontal form).
    """
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += M[mo + i * n + j] * nu[no + j]
        a[i] = acc
    if n == 6:
        # C v = [v2 x a1, v1 x a1 + v2 x a2]
        out[0] = v[vo + 4] * a[2] - v[vo + 5] * a[1]
        out[1] = v[vo + 5] * a[0] - v[vo + 3] * a[2]
        out[2] = v[vo + 3] * a[1] - v[vo + 4] * a[0]
        out[3] = v[vo + 1] * a[2] - v[vo + 2] * a[1] + v[vo + 4] * a[5] - v[vo + 5] * a[4]
        out[4] = v[vo + 2] * a[0] - v[vo + 0] * a[2] + v[vo + 5] * a[3] - v[vo + 3] * a[5]
        out[5] = v[vo + 0] * a[1] - v[vo + 1] * a[0] + v[vo + 3] * a[4] - v[vo + 4] * a[3]
    elif vert:
        out[0] = a[1] * v[vo + 2]
        out[1] = -a[0] * v[vo + 2]
        out[2] = a[0] * v[vo + 1] - a[1] * v[vo + 0]
    else:
        out[0] = -a[1] * v[vo + 2]
        out[1] = a[0] * v[vo + 2]
        out[2] = a[1] * v[vo + 0] - a[0] * v[vo + 1]


@inline
def add_damping_times(Dl, lo, Dq, qo, nu, no, v, vo, out, n):
    """``out[:n] += D(nu) v``, ``D[i, j] = D_lin[i, j] + D_quad[i, j] |nu_j|`` (D_lin at ``Dl[lo:]``, D_quad at ``Dq[qo:]``)."""
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += (Dl[lo + i * n + j] + Dq[qo + i * n + j] * abs(nu[no + j])) * v[vo + j]
        out[i] += acc


@inline
def add_damping_terms(terms, nu, no, v, vo, out):
    """``out[i] += c |nu_k|^p v_j`` for each row ``[i, j, k, p, c]`` of ``terms`` (none: no operation)."""
    for r in range(terms.shape[0]):
        i, j, k = int(terms[r, 0]), int(terms[r, 1]), int(terms[r, 2])
        mag = abs(nu[no + k])
        if terms[r, 3] == 2.0:
            mag = mag * mag
        out[i] += terms[r, 4] * mag * v[vo + j]


@inline
def add_restoring(h, ho, sphi, cphi, sth, cth, out):
    """``out[:6] += g(eta)`` (Fossen 2011, eq. 4.6) with ``[W, B, r_g, r_b]`` at ``h[ho:]``."""
    W, B = h[ho], h[ho + 1]
    xg, yg, zg = h[ho + 2], h[ho + 3], h[ho + 4]
    xb, yb, zb = h[ho + 5], h[ho + 6], h[ho + 7]
    WB = W - B
    out[0] += WB * sth
    out[1] += -WB * cth * sphi
    out[2] += -WB * cth * cphi
    out[3] += -(yg * W - yb * B) * cth * cphi + (zg * W - zb * B) * cth * sphi
    out[4] += (zg * W - zb * B) * sth + (xg * W - xb * B) * cth * cphi
    out[5] += -(xg * W - xb * B) * cth * sphi - (yg * W - yb * B) * sth


@inline
def add_restoring_vertical(h, ho, sth, cth, out):
    """``out[:3] += g`` of the vertical plane: rows (u, w, q) of eq. 4.6 with phi = 0, ``[W, B, r_g, r_b]`` at ``h[ho:]``."""
    W, B = h[ho], h[ho + 1]
    WB = W - B
    out[0] += WB * sth
    out[1] += -WB * cth
    out[2] += (h[ho + 4] * W - h[ho + 7] * B) * sth + (h[ho + 2] * W - h[ho + 5] * B) * cth


@inline
def add_restoring_R(h, ho, R, out):
    """``out[:6] += g`` from the rotation matrix (Fossen 2011, eq. 4.5): ``-[(W - B) k; (W r_g - B r_b) x k]``,
    ``k = R^T e_3`` (the third row of R, row-major in ``R``), ``[W, B, r_g, r_b]`` at ``h[ho:]``."""
    W, B = h[ho], h[ho + 1]
    k1, k2, k3 = R[6], R[7], R[8]
    WB = W - B
    ax, ay, az = W * h[ho + 2] - B * h[ho + 5], W * h[ho + 3] - B * h[ho + 6], W * h[ho + 4] - B * h[ho + 7]
    out[0] += -WB * k1
    out[1] += -WB * k2
    out[2] += -WB * k3
    out[3] += -(ay * k3 - az * k2)
    out[4] += -(az * k1 - ax * k3)
    out[5] += -(ax * k2 - ay * k1)


@inline
def rotation_euler(phi, theta, psi, R):
    """``R = Rzyx(phi, theta, psi)`` (Fossen 2011, eq. 2.18), row-major into ``R`` (9)."""
    sphi, cphi = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    spsi, cpsi = math.sin(psi), math.cos(psi)
    R[0] = cpsi * cth
    R[1] = -spsi * cphi + cpsi * sth * sphi
    R[2] = spsi * sphi + cpsi * cphi * sth
    R[3] = spsi * cth
    R[4] = cpsi * cphi + sphi * sth * spsi
    R[5] = -cpsi * sphi + sth * spsi * cphi
    R[6] = -sth
    R[7] = cth * sphi
    R[8] = cth * cphi


@inline
def rotation_quat(x, o, R):
    """``R = R(q)`` (Fossen 2011, eq. 2.72) of the unit quaternion ``q = x[o:o + 4]`` (scalar first)."""
    w, e1, e2, e3 = x[o], x[o + 1], x[o + 2], x[o + 3]
    R[0] = 1.0 - 2.0 * (e2 * e2 + e3 * e3)
    R[1] = 2.0 * (e1 * e2 - e3 * w)
    R[2] = 2.0 * (e1 * e3 + e2 * w)
    R[3] = 2.0 * (e1 * e2 + e3 * w)
    R[4] = 1.0 - 2.0 * (e1 * e1 + e3 * e3)
    R[5] = 2.0 * (e2 * e3 - e1 * w)
    R[6] = 2.0 * (e1 * e3 - e2 * w)
    R[7] = 2.0 * (e2 * e3 + e1 * w)
    R[8] = 1.0 - 2.0 * (e1 * e1 + e2 * e2)


@inline
def euler_of_R(R, out, o):
    """Zyx Euler angles ``[phi, theta, psi]`` of the rotation ``R`` into ``out[o:o + 3]``."""
    out[o] = math.atan2(R[7], R[8])
    out[o + 1] = -math.asin(min(max(R[6], -1.0), 1.0))
    out[o + 2] = math.atan2(R[3], R[0])


@inline
def body_current(vc, R, v, nu, no, nuc, nucd, n):
    """``nu_c`` and ``nu_c_dot`` (Fossen 2011, Sec. 10.3) of the NED current ``vc = [v_c (3), v_c_dot (3)]``.

    6 DOF: ``nu_c = [R^T v_c; 0]``, ``nu_c_dot = [-S(omega) R^T v_c + R^T v_c_dot; 0]`` (``R`` row-major);
    3-DOF horizontal: ``R = R(psi)`` on ``[v_N, v_E]`` (``R[0] = cos psi``, ``R[3] = sin psi``), omega = r;
    vertical: ``[x_dot, z_dot] = [[c, s], [-s, c]] [u, w]`` on ``[v_N, v_D]`` (``R[0] = cos theta``,
    ``R[3] = sin theta``), omega = q. The angular entries are zero.
    """
    if n == 6:
        for i in range(3):
            a = 0.0
            b = 0.0
            for j in range(3):
                a += R[3 * j + i] * vc[j]
                b += R[3 * j + i] * vc[3 + j]
            nuc[i] = a
            nucd[i] = b
            nuc[3 + i] = 0.0
            nucd[3 + i] = 0.0
        p, q, r = nu[no + 3], nu[no + 4], nu[no + 5]
        a1, a2, a3 = nuc[0], nuc[1], nuc[2]
        nucd[0] += -(q * a3 - r * a2)
        nucd[1] += -(r * a1 - p * a3)
        nucd[2] += -(p * a2 - q * a1)
    elif v == V3:
        c, s = R[0], R[3]
        nuc[0] = c * vc[0] - s * vc[2]
        nuc[1] = s * vc[0] + c * vc[2]
        nuc[2] = 0.0
        q = nu[no + 2]
        nucd[0] = c * vc[3] - s * vc[5] - q * nuc[1]
        nucd[1] = s * vc[3] + c * vc[5] + q * nuc[0]
        nucd[2] = 0.0
    else:
        c, s = R[0], R[3]
        nuc[0] = c * vc[0] + s * vc[1]
        nuc[1] = -s * vc[0] + c * vc[1]
        nuc[2] = 0.0
        r = nu[no + 2]
        nucd[0] = c * vc[3] + s * vc[4] + r * nuc[1]
        nucd[1] = -s * vc[3] + c * vc[4] - r * nuc[0]
        nucd[2] = 0.0


# ----------------------------------------------------------------------------- the plant
@block
def derivatives_v(x, tau, T, row, CT, current, p, dx, do, wk, cs, cos_min, discrete, v, n, ne):
    """Closed-loop right-hand side, tau held: ``dx[do:do + ne + 2n] = [eta_dot, nu_dot (1), z_dot (14)]``.

    ``x = [eta (ne), nu (n), z (n)]``; nu_d is ``T[row, :n]``. Without a current (``current`` False)
    ``M nu_dot = tau - C(nu) nu - D(nu) nu - g(eta)``, the flat kernel's operations to the bit; with one
    (the NED current and its rate in ``CT[row]``) Fossen's (2011) eq. 10.1,
    ``M nu_dot = tau - C_RB(nu) nu - C_A(nu_r) nu_r - D(nu_r) nu_r - g(eta) + M_A nu_c_dot``, nu_r = nu - nu_c.
    ``z_dot`` is gated by ``cs[:n]`` (1 but during a PID's anti-windup) and zero with the discrete
    integrator (the controller owns z). ``wk`` is scratch (:data:`quasivel.engine._kernel.Work`).
    Returns SINGULAR where ``|cos(theta)| < cos_min`` with Euler angles (dx is then not written), else OK.
    """
    NU = ne
    status = OK
    rhs, a, R = wk.rhs, wk.a, wk.R
    if v == E6:
        sphi, cphi = math.sin(x[3]), math.cos(x[3])
        sth, cth = math.sin(x[4]), math.cos(x[4])
        spsi, cpsi = math.sin(x[5]), math.cos(x[5])
    if current:
        if v == Q6:
            rotation_quat(x, 3, R)
        elif v == E6:
            rotation_euler(x[3], x[4], x[5], R)
        else:
            R[0] = math.cos(x[2])
            R[3] = math.sin(x[2])
        nuc, nucd, vr = wk.nuc, wk.nucd, wk.vr
        body_current(CT[row], R, v, x, NU, nuc, nucd, n)
        for i in range(n):
            vr[i] = x[NU + i] - nuc[i]
        coriolis_times(p.M_RB, 0, x, NU, x, NU, rhs, a, n, v == V3)
        coriolis_times(p.M_A, 0, vr, 0, vr, 0, wk.tmp, a, n, v == V3)
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += p.M_A[i * n + j] * nucd[j]
            rhs[i] += wk.tmp[i] - acc
        add_damping_times(p.D_lin, 0, p.D_quad, 0, vr, 0, vr, 0, rhs, n)
        add_damping_terms(p.d_terms, vr, 0, vr, 0, rhs)
    else:
        coriolis_times(p.M, 0, x, NU, x, NU, rhs, a, n, v == V3)
        add_damping_times(p.D_lin, 0, p.D_quad, 0, x, NU, x, NU, rhs, n)
        add_damping_terms(p.d_terms, x, NU, x, NU, rhs)
    if v == E6:
        if abs(cth) < cos_min:
            status = SINGULAR
        else:
            add_restoring(p.restoring, 0, sphi, cphi, sth, cth, rhs)
            u, vv, w, pp, q, r = x[6], x[7], x[8], x[9], x[10], x[11]
            # eta_dot = Rzyx nu1 (Fossen 2011, eq. 2.18) and Tzyx nu2 (eq. 2.28)
            dx[do + 0] = cpsi * cth * u + (-spsi * cphi + cpsi * sth * sphi) * vv + (spsi * sphi + cpsi * cphi * sth) * w
            dx[do + 1] = spsi * cth * u + (cpsi * cphi + sphi * sth * spsi) * vv + (-cpsi * sphi + sth * spsi * cphi) * w
            dx[do + 2] = -sth * u + cth * sphi * vv + cth * cphi * w
            icth = 1.0 / cth
            dx[do + 3] = pp + (sphi * q + cphi * r) * sth * icth
            dx[do + 4] = cphi * q - sphi * r
            dx[do + 5] = (sphi * q + cphi * r) * icth
    elif v == Q6:
        if not current:
            rotation_quat(x, 3, R)
        add_restoring_R(p.restoring, 0, R, rhs)
        for i in range(3):  # p_dot = R(q) nu1 (Fossen 2011, eq. 2.83)
            dx[do + i] = R[3 * i] * x[7] + R[3 * i + 1] * x[8] + R[3 * i + 2] * x[9]
        w, e1, e2, e3 = x[3], x[4], x[5], x[6]
        pp, q, r = x[10], x[11], x[12]
        # q_dot = 1/2 q (x) [0, omega] (Fossen 2011, eq. 2.85)
        dx[do + 3] = 0.5 * (-e1 * pp - e2 * q - e3 * r)
        dx[do + 4] = 0.5 * (w * pp - e3 * q + e2 * r)
        dx[do + 5] = 0.5 * (e3 * pp + w * q - e1 * r)
        dx[do + 6] = 0.5 * (-e2 * pp + e1 * q + w * r)
    elif v == V3:
        sth, cth = math.sin(x[2]), math.cos(x[2])
        add_restoring_vertical(p.restoring, 0, sth, cth, rhs)
        dx[do + 0] = cth * x[3] + sth * x[4]
        dx[do + 1] = -sth * x[3] + cth * x[4]
        dx[do + 2] = x[5]
    else:
        spsi, cpsi = math.sin(x[2]), math.cos(x[2])
        dx[do + 0] = cpsi * x[3] - spsi * x[4]
        dx[do + 1] = spsi * x[3] + cpsi * x[4]
        dx[do + 2] = x[5]
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += p.Minv[i * n + j] * (tau[j] - rhs[j])
        dx[do + ne + i] = acc
        if discrete:
            dx[do + ne + n + i] = 0.0
        else:
            dx[do + ne + n + i] = cs[i] * (T[row, i] - x[NU + i])
    return status
