"""The compiled form of the guidance layer: the outer loop and the reference model (numba).

* :func:`outer_loop_row`, called from the closed loop (``quasivel.engine._kernel.advance``) at each
  control tick: the desired velocity (G1) and its exact derivative (G2) of
  :mod:`quasivel.guidance.outer_loop` from the controller's measurement and the pose table's row;
* :func:`reference_model_table`: the limited third-order model of
  :mod:`quasivel.guidance.reference_model`, integrated by RK4 over a run's steps.

Only numba and math are imported here: this file is part of the compiled kernel's cache key
(:mod:`quasivel._cache`), and nothing else of the guidance layer is. ``tests/test_guidance.py``
holds each function to its NumPy form.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

__all__ = ["outer_loop_row", "reference_model_table", "POSE_COLUMNS"]

_inline = nb.njit(inline="always", nogil=True, error_model="numpy")
_cached = nb.njit(cache=True, nogil=True, error_model="numpy")


def POSE_COLUMNS(n: int) -> int:
    """Columns of a pose table row ``[eta_d, eta_d_dot, eta_d_ddot]``: 3n.

    Parameters
    ----------
    n : int
        Degrees of freedom.
    """
    return 3 * n


@_inline
def _wrap(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@_inline
def _quat_of_euler(phi, theta, psi):
    """The unit quaternion of zyx Euler angles (:func:`quasivel.model.attitude.quat_from_euler`)."""
    hp, ht, hs = 0.5 * phi, 0.5 * theta, 0.5 * psi
    cp, sp, ct, st, cy, sy = math.cos(hp), math.sin(hp), math.cos(ht), math.sin(ht), math.cos(hs), math.sin(hs)
    return (cp * ct * cy + sp * st * sy, sp * ct * cy - cp * st * sy, cp * st * cy + sp * ct * sy,
            cp * ct * sy - sp * st * cy)


@_inline
def _angular_quaternion(y, pose, k, K_p, T, row):
    """The angular rows (G1q)-(G2q) of :func:`quasivel.guidance.outer_loop.outer_loop_quaternion`: the
    body's quaternion from ``y``'s angles (a rotation, regular at any pitch), the desired one from ``pose``."""
    q0, q1, q2, q3 = _quat_of_euler(y[3], y[4], y[5])
    pd, td = pose[k, 3], pose[k, 4]
    d0, d1, d2, d3 = _quat_of_euler(pd, td, pose[k, 5])
    # q_e = q_d^* (x) q
    e0 = d0 * q0 + d1 * q1 + d2 * q2 + d3 * q3
    e1 = d0 * q1 - d1 * q0 - d2 * q3 + d3 * q2
    e2 = d0 * q2 + d1 * q3 - d2 * q0 - d3 * q1
    e3 = d0 * q3 - d1 * q2 + d2 * q1 - d3 * q0
    s = 1.0 if e0 >= 0.0 else -1.0
    # omega_r = T^-1(Theta_d) Theta_d_dot and its derivative
    cf, sf, cth, sth = math.cos(pd), math.sin(pd), math.cos(td), math.sin(td)
    a0, a1, a2 = pose[k, 9], pose[k, 10], pose[k, 11]
    b0, b1, b2 = pose[k, 15], pose[k, 16], pose[k, 17]
    r0 = a0 - sth * a2
    r1 = cf * a1 + cth * sf * a2
    r2 = -sf * a1 + cth * cf * a2
    rd0 = -cth * a1 * a2 + b0 - sth * b2
    rd1 = -sf * a0 * a1 + (-sth * a1 * sf + cth * cf * a0) * a2 + cf * b1 + cth * sf * b2
    rd2 = -cf * a0 * a1 + (-sth * a1 * cf - cth * sf * a0) * a2 - sf * b1 + cth * cf * b2
    # R(q_e)^T = I - 2 e0 S(eps) + 2 S(eps)^2, applied to omega_r and omega_r_dot
    c0 = e2 * r2 - e3 * r1
    c1 = e3 * r0 - e1 * r2
    c2 = e1 * r1 - e2 * r0
    b0 = r0 - 2.0 * e0 * c0 + 2.0 * (e2 * c2 - e3 * c1)
    b1 = r1 - 2.0 * e0 * c1 + 2.0 * (e3 * c0 - e1 * c2)
    b2 = r2 - 2.0 * e0 * c2 + 2.0 * (e1 * c1 - e2 * c0)
    c0 = e2 * rd2 - e3 * rd1
    c1 = e3 * rd0 - e1 * rd2
    c2 = e1 * rd1 - e2 * rd0
    g0 = rd0 - 2.0 * e0 * c0 + 2.0 * (e2 * c2 - e3 * c1)
    g1 = rd1 - 2.0 * e0 * c1 + 2.0 * (e3 * c0 - e1 * c2)
    g2 = rd2 - 2.0 * e0 * c2 + 2.0 * (e1 * c1 - e2 * c0)
    p, q, r = y[9], y[10], y[11]
    w0, w1, w2 = p - b0, q - b1, r - b2  # omega_e
    f0 = 0.5 * (e0 * w0 + e2 * w2 - e3 * w1)  # eps_e_dot
    f1 = 0.5 * (e0 * w1 + e3 * w0 - e1 * w2)
    f2 = 0.5 * (e0 * w2 + e1 * w1 - e2 * w0)
    T[row, 3] = b0 - 2.0 * K_p[3] * s * e1
    T[row, 4] = b1 - 2.0 * K_p[4] * s * e2
    T[row, 5] = b2 - 2.0 * K_p[5] * s * e3
    T[row, 9] = -(q * b2 - r * b1) + g0 - 2.0 * K_p[3] * s * f0
    T[row, 10] = -(r * b0 - p * b2) + g1 - 2.0 * K_p[4] * s * f1
    T[row, 11] = -(p * b1 - q * b0) + g2 - 2.0 * K_p[5] * s * f2


@_cached
def outer_loop_row(y, pose, k, K_p, T, row, vertical, quat, n):
    """``T[row, :n] = nu_d`` and ``T[row, n:2n] = nu_d_dot`` from ``y = [eta, nu, ...]`` and ``pose[k]``.

    ``pose[k] = [eta_d, eta_d_dot, eta_d_ddot]`` (3n); ``K_p`` (n, 1/s). 6 DOF with Euler angles
    (``quat``: the attitude error on the quaternion of ``y``'s angles, :func:`_angular_quaternion`),
    or a plane (``vertical``: ``[x z theta]``, else ``[x y psi]``).
    """
    if n == 6:
        phi, th, psi = y[3], y[4], y[5]
        cf, sf, ct, st, cp, sp = math.cos(phi), math.sin(phi), math.cos(th), math.sin(th), math.cos(psi), math.sin(psi)
        R00, R01, R02 = cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st
        R10, R11, R12 = sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf
        R20, R21, R22 = -st, ct * sf, ct * cf
        u, v, w, p, q, r = y[6], y[7], y[8], y[9], y[10], y[11]
        # eta_dot = J(eta) nu
        ed0 = R00 * u + R01 * v + R02 * w
        ed1 = R10 * u + R11 * v + R12 * w
        ed2 = R20 * u + R21 * v + R22 * w
        ed3 = ed4 = ed5 = 0.0
        if not quat:  # the Euler-angle rates (singular at cos theta = 0): only the Euler form reads them
            tt = st / ct
            ed3 = p + sf * tt * q + cf * tt * r
            ed4 = cf * q - sf * r
            ed5 = sf / ct * q + cf / ct * r
        e0 = y[0] - pose[k, 0]
        e1 = y[1] - pose[k, 1]
        e2 = y[2] - pose[k, 2]
        e3 = _wrap(y[3] - pose[k, 3])
        e4 = _wrap(y[4] - pose[k, 4])
        e5 = _wrap(y[5] - pose[k, 5])
        w0 = pose[k, 6] - K_p[0] * e0
        w1 = pose[k, 7] - K_p[1] * e1
        w2 = pose[k, 8] - K_p[2] * e2
        w3 = pose[k, 9] - K_p[3] * e3
        w4 = pose[k, 10] - K_p[4] * e4
        w5 = pose[k, 11] - K_p[5] * e5
        wd0 = pose[k, 12] - K_p[0] * (ed0 - pose[k, 6])
        wd1 = pose[k, 13] - K_p[1] * (ed1 - pose[k, 7])
        wd2 = pose[k, 14] - K_p[2] * (ed2 - pose[k, 8])
        wd3 = pose[k, 15] - K_p[3] * (ed3 - pose[k, 9])
        wd4 = pose[k, 16] - K_p[4] * (ed4 - pose[k, 10])
        wd5 = pose[k, 17] - K_p[5] * (ed5 - pose[k, 11])
        vd0 = R00 * w0 + R10 * w1 + R20 * w2  # R^T w_p
        vd1 = R01 * w0 + R11 * w1 + R21 * w2
        vd2 = R02 * w0 + R12 * w1 + R22 * w2
        T[row, 0], T[row, 1], T[row, 2] = vd0, vd1, vd2
        T[row, 6] = -(q * vd2 - r * vd1) + R00 * wd0 + R10 * wd1 + R20 * wd2
        T[row, 7] = -(r * vd0 - p * vd2) + R01 * wd0 + R11 * wd1 + R21 * wd2
        T[row, 8] = -(p * vd1 - q * vd0) + R02 * wd0 + R12 * wd1 + R22 * wd2
        if quat:
            _angular_quaternion(y, pose, k, K_p, T, row)
            return
        T[row, 3] = w3 - st * w5  # T^-1 w_Theta
        T[row, 4] = cf * w4 + ct * sf * w5
        T[row, 5] = -sf * w4 + ct * cf * w5
        # d/dt(T^-1) w_Theta + T^-1 w_Theta_dot, along phi_dot = ed3, theta_dot = ed4
        T[row, 9] = -ct * ed4 * w5 + wd3 - st * wd5
        T[row, 10] = (-sf * ed3 * w4 + (-st * ed4 * sf + ct * cf * ed3) * w5 + cf * wd4 + ct * sf * wd5)
        T[row, 11] = (-cf * ed3 * w4 + (-st * ed4 * cf - ct * sf * ed3) * w5 - sf * wd4 + ct * cf * wd5)
    else:
        a = y[2]
        c, s = math.cos(a), math.sin(a)
        u, v, r = y[3], y[4], y[5]
        if vertical:  # J = [[c, s], [-s, c]]: x_dot = c u + s w, z_dot = -s u + c w
            ed0 = c * u + s * v
            ed1 = -s * u + c * v
        else:  # R(psi)
            ed0 = c * u - s * v
            ed1 = s * u + c * v
        ed2 = r
        w0 = pose[k, 3] - K_p[0] * (y[0] - pose[k, 0])
        w1 = pose[k, 4] - K_p[1] * (y[1] - pose[k, 1])
        w2 = pose[k, 5] - K_p[2] * _wrap(y[2] - pose[k, 2])
        wd0 = pose[k, 6] - K_p[0] * (ed0 - pose[k, 3])
        wd1 = pose[k, 7] - K_p[1] * (ed1 - pose[k, 4])
        wd2 = pose[k, 8] - K_p[2] * (ed2 - pose[k, 5])
        if vertical:  # J^T = [[c, -s], [s, c]], dJ^T/dtheta = [[-s, -c], [c, -s]]
            T[row, 0] = c * w0 - s * w1
            T[row, 1] = s * w0 + c * w1
            T[row, 3] = r * (-s * w0 - c * w1) + c * wd0 - s * wd1
            T[row, 4] = r * (c * w0 - s * w1) + s * wd0 + c * wd1
        else:  # R^T = [[c, s], [-s, c]], dR^T/dpsi = [[-s, c], [-c, -s]]
            T[row, 0] = c * w0 + s * w1
            T[row, 1] = -s * w0 + c * w1
            T[row, 3] = r * (-s * w0 + c * w1) + c * wd0 + s * wd1
            T[row, 4] = r * (-c * w0 - s * w1) - s * wd0 + c * wd1
        T[row, 2] = w2
        T[row, 5] = wd2


@_inline
def _rm_rhs(x, r, omega, zeta, vmax, amax, f, acc, n):
    for i in range(n):
        ed, vd, ad = x[i], x[n + i], x[2 * n + i]
        k = 2.0 * zeta[i] + 1.0
        w = omega[i]
        jerk = w * w * w * (r[i] - ed) - k * w * w * vd - k * w * ad
        if (ad >= amax[i] and jerk > 0.0) or (ad <= -amax[i] and jerk < 0.0):
            jerk = 0.0
        a = min(max(ad, -amax[i]), amax[i])
        if (vd >= vmax[i] and a > 0.0) or (vd <= -vmax[i] and a < 0.0):
            a = 0.0
        f[i] = min(max(vd, -vmax[i]), vmax[i])
        f[n + i] = a
        f[2 * n + i] = jerk
        acc[i] = a


@_cached
def reference_model_table(r_table, eta0, omega, zeta, vmax, amax, dt, stride):
    """The rows ``[eta_d, eta_d_dot, eta_d_ddot]`` at steps ``0, stride, ...`` (and the last), as
    :func:`quasivel.guidance.reference_model.tabulate`."""
    n = eta0.shape[0]
    N = r_table.shape[0] - 1
    rows = N // stride + 1
    if N % stride != 0:
        rows += 1
    out = np.empty((rows, 3 * n))
    x = np.zeros(3 * n)
    for i in range(n):
        x[i] = eta0[i]
    xs = np.empty(3 * n)
    K = np.empty((4, 3 * n))
    acc = np.empty(n)
    j = 0
    for i in range(N + 1):
        r = r_table[i]
        if i % stride == 0 or i == N:
            _rm_rhs(x, r, omega, zeta, vmax, amax, K[0], acc, n)
            for m in range(n):
                out[j, m] = x[m]
                out[j, n + m] = K[0, m]
                out[j, 2 * n + m] = acc[m]
            j += 1
        if i == N:
            break
        for s in range(4):
            if s == 0:
                for m in range(3 * n):
                    xs[m] = x[m]
            else:
                hs = dt if s == 3 else 0.5 * dt
                for m in range(3 * n):
                    xs[m] = x[m] + hs * K[s - 1, m]
            _rm_rhs(xs, r, omega, zeta, vmax, amax, K[s], acc, n)
        for m in range(3 * n):
            x[m] += dt / 6.0 * (K[0, m] + 2.0 * K[1, m] + 2.0 * K[2, m] + K[3, m])
    return out
