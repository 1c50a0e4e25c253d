"""The kinematic outer loop: from a pose reference to the desired velocity that law (13) tracks (NumPy form).

For a pose reference ``eta_d(t)`` with ``eta_d_dot`` and ``eta_d_ddot`` (from the reference model,
:mod:`quasivel.guidance.reference_model`), the outer loop is the kinematic (first-order) loop
that a cascaded position controller puts around a velocity controller::

    e      = eta - eta_d                             (angles wrapped to [-pi, pi))
    nu_d   = J(eta)^-1 (eta_d_dot - K_p e)           (G1)
    nu_d_dot = d/dt[J(eta)^-1] w + J(eta)^-1 w_dot,  w = eta_d_dot - K_p e,
               w_dot = eta_d_ddot - K_p (J(eta) nu - eta_d_dot)              (G2)

with the kinematics (2) of the paper, ``eta_dot = J(eta) nu``. With ``nu = nu_d`` exactly the
position error obeys ``e_dot = -K_p e``; the inner law (13) makes ``nu -> nu_d`` (Theorem 1),
so the cascade converges when ``K_p`` is below the inner loop's bandwidth (docs/guidance.md).
``nu_d_dot`` is exact (through ``d/dt J^-1``, not a finite difference): law (13) needs it.

The derivative of ``J^-1`` is written per block:

* 6 DOF, ``J = diag(R(Theta), T(Theta))`` (Fossen 2011, eqs. 2.18, 2.28): ``d/dt R^T = -S(omega)
  R^T`` (``R_dot = R S(omega)``, eq. 2.56), so the linear part is ``-omega x v_d + R^T w_p_dot``;
  ``T^-1 = [[1, 0, -s_theta], [0, c_phi, c_theta s_phi], [0, -s_phi, c_theta c_phi]]`` (eq. 2.28
  inverted; regular at every attitude) is differentiated along ``Theta_dot = T(Theta) omega``;
* the horizontal plane, ``J = R(psi)`` (eq. 2.41): ``d/dt R^T = r dR^T/dpsi``;
* the vertical plane, ``J = [[c, s, 0], [-s, c, 0], [0, 0, 1]]`` in theta
  (:func:`quasivel.model.kinematics.J_vertical`): ``d/dt J^T = q dJ^T/dtheta``.

With quaternion attitude (:func:`outer_loop_quaternion`) the angular part uses the attitude error
on the quaternion instead of Euler-angle differences, and nothing divides by ``cos theta``: with
``q_e = q_d^* (x) q = [eta_e, eps_e]`` (the rotation from the desired attitude to the body's) and
the desired frame's own body rate ``omega_r = T(Theta_d)^-1 Theta_d_dot``::

    omega_d = R(q_e)^T omega_r - 2 K_p s eps_e,   s = sign(eta_e)    (G1q)

(``2 eps_e ~ e`` for small errors: the same gain as (G1)), and its derivative, with
``omega_e = omega - R(q_e)^T omega_r`` and ``eps_e_dot = 1/2 (eta_e omega_e + eps_e x omega_e)``
(Fossen 2011, eq. 2.82 for ``q_e``)::

    omega_d_dot = -omega x R(q_e)^T omega_r + R(q_e)^T omega_r_dot - 2 K_p s eps_e_dot    (G2q)

(``d/dt R(q_e)^T = -S(omega) R(q_e)^T + R(q_e)^T S(omega_r)``). The linear part is (G1)-(G2) with
``R(q)``.

The compiled form is :func:`quasivel.guidance.kernel.outer_loop_row`; ``tests/test_guidance.py``
holds the two together, against an independent implementation and against a finite difference.
"""

from __future__ import annotations

import numpy as np

from ..model.attitude import Rquat, quat_from_euler, quat_product
from ..model.kinematics import J, Rzyx, Smtrx, Tzyx

__all__ = ["angle_indices", "wrap_angle", "pose_error", "T_inv", "outer_loop", "outer_loop_quaternion"]


def angle_indices(n: int) -> tuple[int, ...]:
    """The angle components of eta: ``(3, 4, 5)`` for 6 DOF, ``(2,)`` in a plane.

    Parameters
    ----------
    n : int
        Degrees of freedom (3 or 6).
    """
    return (3, 4, 5) if n == 6 else (2,)


def wrap_angle(a):
    """An angle (or array of them) wrapped to ``[-pi, pi)`` (rad).

    Parameters
    ----------
    a : float or array_like
        Angle(s) (rad).
    """
    return (np.asarray(a, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


def pose_error(eta, eta_d) -> np.ndarray:
    """``e = eta - eta_d`` with the angle components wrapped to ``[-pi, pi)`` (m, rad).

    Parameters
    ----------
    eta, eta_d : array_like, shape (n,) or (K, n)
        Pose and desired pose (m, rad): one, or one per row.
    """
    e = np.asarray(eta, dtype=float) - np.asarray(eta_d, dtype=float)
    idx = list(angle_indices(e.shape[-1]))
    e[..., idx] = wrap_angle(e[..., idx])
    return e


def T_inv(phi: float, theta: float) -> np.ndarray:
    """``T(Theta)^-1``: body angular velocity from Euler-angle rates, ``omega = T^-1 Theta_dot``.

    The inverse of Fossen (2011) eq. 2.28; unlike ``T`` it is regular at every attitude.

    Parameters
    ----------
    phi, theta : float
        Roll and pitch (rad).
    """
    cf, sf, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
    return np.array([[1.0, 0.0, -st], [0.0, cf, ct * sf], [0.0, -sf, ct * cf]])


def _T_inv_dot(phi, theta, phi_dot, theta_dot) -> np.ndarray:
    cf, sf, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
    return np.array([[0.0, 0.0, -ct * theta_dot],
                     [0.0, -sf * phi_dot, -st * theta_dot * sf + ct * cf * phi_dot],
                     [0.0, -cf * phi_dot, -st * theta_dot * cf - ct * sf * phi_dot]])


def outer_loop_quaternion(p, q, nu, eta_d, eta_d_dot, eta_d_ddot, K_p):
    """Desired velocity and its derivative with the attitude error on the quaternion, (G1q)-(G2q) (6 DOF).

    Parameters
    ----------
    p : array_like, shape (3,)
        Position (m, NED).
    q : array_like, shape (4,)
        Unit quaternion ``[eta, eps1, eps2, eps3]`` (body to NED).
    nu : array_like, shape (6,)
        Body velocity (m/s, rad/s).
    eta_d, eta_d_dot, eta_d_ddot : array_like, shape (6,)
        Desired pose (Euler angles) and its first two derivatives.
    K_p : array_like, shape (6,)
        Outer-loop gains (1/s).

    Returns
    -------
    nu_d, nu_d_dot : ndarray, shape (6,)
    """
    p, q, nu = np.asarray(p, dtype=float), np.asarray(q, dtype=float), np.asarray(nu, dtype=float)
    eta_d, ed, edd = (np.asarray(a, dtype=float) for a in (eta_d, eta_d_dot, eta_d_ddot))
    K_p = np.asarray(K_p, dtype=float)
    R = Rquat(q)
    omega = nu[3:]
    w_p = ed[:3] - K_p[:3] * (p - eta_d[:3])
    v_d = R.T @ w_p
    v_d_dot = -Smtrx(omega) @ v_d + R.T @ (edd[:3] - K_p[:3] * (R @ nu[:3] - ed[:3]))
    phi_d, theta_d = eta_d[3], eta_d[4]
    omega_r = T_inv(phi_d, theta_d) @ ed[3:]
    omega_r_dot = _T_inv_dot(phi_d, theta_d, ed[3], ed[4]) @ ed[3:] + T_inv(phi_d, theta_d) @ edd[3:]
    q_d = quat_from_euler(*eta_d[3:])
    q_e = quat_product(q_d * np.array([1.0, -1.0, -1.0, -1.0]), q)
    eta_e, eps_e = q_e[0], q_e[1:]
    s = 1.0 if eta_e >= 0 else -1.0
    Re_T = Rquat(q_e).T
    omega_rb = Re_T @ omega_r
    omega_e = omega - omega_rb
    eps_dot = 0.5 * (eta_e * omega_e + Smtrx(eps_e) @ omega_e)
    omega_d = omega_rb - 2.0 * K_p[3:] * s * eps_e
    omega_d_dot = -Smtrx(omega) @ omega_rb + Re_T @ omega_r_dot - 2.0 * K_p[3:] * s * eps_dot
    return np.concatenate([v_d, omega_d]), np.concatenate([v_d_dot, omega_d_dot])


def outer_loop(eta, nu, eta_d, eta_d_dot, eta_d_ddot, K_p, plane: str | None = None, attitude: str = "euler"):
    """Desired velocity (G1) and its exact derivative (G2) of the kinematic outer loop (module docstring).

    Parameters
    ----------
    eta : array_like, shape (n,)
        Pose ``[x y z phi theta psi]``, ``[x y psi]`` or ``[x z theta]`` (m, rad; NED, Euler angles).
    nu : array_like, shape (n,)
        Body velocity (m/s, rad/s): ``eta_dot = J(eta) nu`` in (2).
    eta_d, eta_d_dot, eta_d_ddot : array_like, shape (n,)
        Desired pose and its first two derivatives (m, rad; /s; /s^2).
    K_p : array_like, shape (n,)
        Outer-loop gains (1/s), one per DOF.
    plane : {None, "horizontal", "vertical"}
        For n = 3: the plane (None: horizontal).
    attitude : {"euler", "quaternion"}
        6 DOF: the attitude error as Euler-angle differences (G1)-(G2), or on the quaternion of
        ``eta``'s angles, (G1q)-(G2q) (:func:`outer_loop_quaternion`; regular at pitch 90 deg).

    Returns
    -------
    nu_d, nu_d_dot : ndarray, shape (n,)
        Desired body velocity (m/s, rad/s) and its derivative (m/s^2, rad/s^2).
    """
    if attitude == "quaternion" and np.size(eta) == 6:
        e = np.asarray(eta, dtype=float)
        return outer_loop_quaternion(e[:3], quat_from_euler(*e[3:]), nu, eta_d, eta_d_dot, eta_d_ddot, K_p)
    eta, nu = np.asarray(eta, dtype=float), np.asarray(nu, dtype=float)
    eta_d_dot, eta_d_ddot = np.asarray(eta_d_dot, dtype=float), np.asarray(eta_d_ddot, dtype=float)
    K_p = np.asarray(K_p, dtype=float)
    n = eta.size
    w = eta_d_dot - K_p * pose_error(eta, eta_d)
    if n == 6:
        phi, theta, psi = eta[3:6]
        R = Rzyx(phi, theta, psi)
        eta_dot = np.concatenate([R @ nu[:3], Tzyx(phi, theta) @ nu[3:]])
        w_dot = eta_d_ddot - K_p * (eta_dot - eta_d_dot)
        v_d = R.T @ w[:3]
        omega_d = T_inv(phi, theta) @ w[3:]
        v_d_dot = -Smtrx(nu[3:]) @ v_d + R.T @ w_dot[:3]
        omega_d_dot = (_T_inv_dot(phi, theta, eta_dot[3], eta_dot[4]) @ w[3:]
                       + T_inv(phi, theta) @ w_dot[3:])
        return np.concatenate([v_d, omega_d]), np.concatenate([v_d_dot, omega_d_dot])
    Jm = J(eta, plane)
    eta_dot = Jm @ nu
    w_dot = eta_d_ddot - K_p * (eta_dot - eta_d_dot)
    a = eta[2]
    c, s = np.cos(a), np.sin(a)
    if plane == "vertical":  # J^T = [[c, -s], [s, c]] in theta; dJ^T/dtheta
        dJt = np.array([[-s, -c, 0.0], [c, -s, 0.0], [0.0, 0.0, 0.0]])
    else:  # R(psi)^T = [[c, s], [-s, c]]; dR^T/dpsi
        dJt = np.array([[-s, c, 0.0], [-c, -s, 0.0], [0.0, 0.0, 0.0]])
    return Jm.T @ w, nu[2] * (dJt @ w) + Jm.T @ w_dot
