"""delta of (37), vectorized over states, and its exact maximum over an entry-wise box of factors.

``delta = Upsilon_hat^T (M~ nu_r_dot + C~ nu_r + D~ nu_r + g~)`` (Herman & Adamski 2017,
Sec. 3.2) for many states at once: :func:`delta_terms`, from the NumPy forms
:func:`coriolis_times`, :func:`damping_times` and :func:`restoring_many` (checked against
the per-state methods of :class:`~quasivel.model.vehicle.Vehicle` in tests/test_robust_bound.py).

The entry-wise box. :meth:`UncertaintySpec.sample <quasivel.model.uncertainty.UncertaintySpec.sample>`
gives every entry of a matrix its own factor (the same for ``[i, j]`` and ``[j, i]``), so the
plants of a box form a box of ``E`` factors ``f_e`` in ``[lo_e, hi_e]`` (``E`` up to a few
dozen), whose ``2^E`` corners cannot be listed. But for a fixed state delta is affine in the
factors: M is linear in m, I_g and M_A (Fossen 2011, eq. 3.44), C(nu) is linear in M, D in
D_lin and D_quad, g in W and B, and the SPEC's ``mass`` moves W (and a derived B = W) with m.
So with ``P_e`` the change of the plant per unit of ``f_e``::

    delta(f) = delta(1) - sum_e (f_e - 1) delta_lin(P_e),

and ``max |delta_i|`` over the box is ``max(up_i, -down_i)`` with
``up = delta(1) + sum_e max(G_e (lo_e - 1), G_e (hi_e - 1))``, ``G_e = -delta_lin(P_e)``
(``down`` with min): exact, at a corner that depends on the state (:func:`box_maximum`,
:func:`corner_factors`). Corners may be no valid vehicle (M indefinite), so the value bounds
the valid plants from above. The offsets ``r_g``, ``r_b`` enter multiplied by the mass and
break the affinity: a box with them has no exact form (:func:`entry_partials` returns None).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.uncertainty import ABSOLUTE, UncertaintySpec
from ..model.vehicle import Vehicle, rigid_body_inertia

__all__ = ["coriolis_times", "damping_times", "restoring_many", "restoring_from", "restoring_coefficients",
           "delta_terms", "EntryBox", "entry_partials", "box_maximum", "corner_factors"]


def coriolis_times(M: np.ndarray, nu: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``C(nu) b`` for many states: the skew-symmetric C of M (Fossen 2011, Thm. 3.2), rows of ``nu`` and ``b``.

    C depends on M only through ``a = M nu`` and linearly, so ``C_hat(nu) - C(nu)`` is
    this function of ``M_hat - M``. 6 DOF: ``C b = [-a1 x b2, -a1 x b1 - a2 x b2]``
    with ``a = [a1, a2]``; 3 DOF (u, v, r): ``[-a_v b_r, a_u b_r, a_v b_u - a_u b_v]``.

    Parameters
    ----------
    M : ndarray, shape (n, n) or (E, n, n)
        Inertia matrix (or a difference of two); a stack of E gives a result of shape (E, S, n).
    nu, b : ndarray, shape (S, n)
        Body velocities (m/s, rad/s) and the vectors C(nu) multiplies.
    """
    a = nu @ np.swapaxes(M, -1, -2)
    if M.shape[-1] == 6:
        a1, a2, b1, b2 = a[..., :3], a[..., 3:], b[:, :3], b[:, 3:]
        return np.concatenate([-np.cross(a1, b2), -np.cross(a1, b1) - np.cross(a2, b2)], axis=-1)
    return np.stack([-a[..., 1] * b[:, 2], a[..., 0] * b[:, 2], a[..., 1] * b[:, 0] - a[..., 0] * b[:, 1]], axis=-1)


def damping_times(D_lin: np.ndarray, D_quad: np.ndarray, nu: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``D(nu) b = D_lin b + D_quad (|nu| * b)`` for many states (``D[i, j] = D_lin + D_quad |nu_j|``).

    Parameters
    ----------
    D_lin, D_quad : ndarray, shape (n, n) or (E, n, n)
        Linear and quadratic damping (or differences of two vehicles'); a stack gives shape (E, S, n).
    nu, b : ndarray, shape (S, n)
        Body velocities (m/s, rad/s) and the vectors D(nu) multiplies.
    """
    return b @ np.swapaxes(D_lin, -1, -2) + (np.abs(nu) * b) @ np.swapaxes(D_quad, -1, -2)


def restoring_coefficients(v: Vehicle) -> np.ndarray:
    """``[W - B, x_g W - x_b B, y_g W - y_b B, z_g W - z_b B]`` of ``vehicle``: g(eta) is linear in them.

    Parameters
    ----------
    v : Vehicle
    """
    W, B = v.weight, v.buoyancy
    return np.array([W - B, *(np.asarray(v.r_g) * W - np.asarray(v.r_b) * B)])


def restoring_from(c: np.ndarray, phi: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """g(eta) (Fossen 2011, eq. 4.6) from :func:`restoring_coefficients` ``c`` at many attitudes.

    Parameters
    ----------
    c : ndarray, shape (4,) or (E, 4)
        ``[W - B, x_g W - x_b B, y_g W - y_b B, z_g W - z_b B]`` (N, N m), or a difference of two;
        a stack gives shape (E, S, 6).
    phi, theta : ndarray, shape (S,)
        Roll and pitch (rad).
    """
    c = np.asarray(c, dtype=float)
    WB, X, Y, Z = (c[..., k, None] for k in range(4))
    sth, cth, sphi, cphi = np.sin(theta), np.cos(theta), np.sin(phi), np.cos(phi)
    return np.stack([WB * sth, -WB * cth * sphi, -WB * cth * cphi,
                     -Y * cth * cphi + Z * cth * sphi, Z * sth + X * cth * cphi, -X * cth * sphi - Y * sth], axis=-1)


def restoring_many(vehicle: Vehicle, eta: np.ndarray) -> np.ndarray:
    """g(eta) of (1) for many attitudes (Fossen 2011, eq. 4.6); zero in 3 DOF.

    Parameters
    ----------
    vehicle : Vehicle
    eta : ndarray, shape (S, n)
        Positions and Euler angles (m, rad); only phi, theta matter.
    """
    if vehicle.dof == 3:
        return np.zeros((eta.shape[0], 3))
    return restoring_from(restoring_coefficients(vehicle), eta[:, 3], eta[:, 4])


def delta_terms(model: Vehicle, plant: Vehicle, Lambda, eta, nu, z, nu_d, nu_d_dot) -> np.ndarray:
    """``delta = Upsilon_hat^T (M~ nu_r_dot + C~ nu_r + D~ nu_r + g~)`` of (37) for many states.

    Parameters
    ----------
    model : Vehicle
        The controller's model (the hats: M_hat, C_hat, D_hat, g_hat, Upsilon_hat).
    plant : Vehicle
        The true vehicle.
    Lambda : array_like, shape (n,)
        The gain of (15).
    eta, nu, z, nu_d, nu_d_dot : ndarray, shape (S, n)
        Attitude (rad; positions unused), body velocity, integral (14), desired velocity and its derivative.

    Returns
    -------
    ndarray, shape (S, n)
        ``delta`` per state and axis (N, N m, in the quasi-velocity frame of Upsilon_hat).
    """
    Lam = np.asarray(Lambda, dtype=float)
    nu_r = nu_d + Lam * z
    nu_r_dot = nu_d_dot + Lam * (nu_d - nu)
    dM = model.M - plant.M
    r = (nu_r_dot @ dM.T + coriolis_times(dM, nu, nu_r)
         + damping_times(model.linear_damping - plant.linear_damping,
                         model.quadratic_damping - plant.quadratic_damping, nu, nu_r))
    if model.dof == 6:
        r = r + restoring_from(restoring_coefficients(model) - restoring_coefficients(plant), eta[:, 3], eta[:, 4])
    return r @ model.Upsilon  # row s: Upsilon_hat^T r_s


@dataclass(frozen=True, eq=False)
class EntryBox:
    """The entry-wise box of a SPEC around a vehicle: E factors and the plant's change per unit of each.

    Attributes
    ----------
    keys : tuple of str
        The SPEC key of each factor.
    entries : tuple
        ``(i, j)`` (``i <= j``) of a matrix entry (and its mirror), or None for a scalar key.
    lo, hi : ndarray, shape (E,)
        The factor's bounds.
    dM, dD_lin, dD_quad : ndarray, shape (E, n, n)
        Change of M, D_lin, D_quad per unit of the factor.
    dc : ndarray, shape (E, 4)
        Change of the restoring coefficients ``[W - B, x_g W - x_b B, y_g W - y_b B, z_g W - z_b B]``.
    nominal : Vehicle
        The vehicle at all factors 1.
    """

    keys: tuple
    entries: tuple
    lo: np.ndarray
    hi: np.ndarray
    dM: np.ndarray
    dD_lin: np.ndarray
    dD_quad: np.ndarray
    dc: np.ndarray
    nominal: Vehicle


def entry_partials(spec: UncertaintySpec, nominal: Vehicle) -> EntryBox | None:
    """The :class:`EntryBox` of ``spec`` around ``nominal``; None when the box has ``r_g`` or ``r_b``.

    The plant is ``nominal`` plus ``sum_e (f_e - 1) x partial_e``. Zero entries (which the
    draws leave zero) have no factor; a mass moves W and, when the vehicle derives B = W and
    the SPEC has no ``buoyancy``, B (the rule of :meth:`UncertaintySpec.sample`).

    Parameters
    ----------
    spec : UncertaintySpec
        Uniform ranges and intervals only (:meth:`UncertaintySpec.bounds`).
    nominal : Vehicle
        The vehicle the box is around.
    """
    bounds = spec.bounds()
    if ABSOLUTE & set(bounds):
        return None
    n = nominal.dof
    zero = np.zeros((n, n))
    r_g, r_b = np.asarray(nominal.r_g), np.asarray(nominal.r_b)
    rows: list = []

    def add(key, ij, dM=zero, dDl=zero, dDq=zero, dW=0.0, dB=0.0):
        rows.append((key, ij, *bounds[key], dM, dDl, dDq, np.array([dW - dB, *(r_g * dW - r_b * dB)])))

    for key in bounds:
        if key == "mass":
            dB = nominal.weight if nominal.buoyancy_derived and "buoyancy" not in bounds else 0.0
            inertia0 = np.zeros((3, 3)) if n == 6 else 0.0
            add(key, None, dM=rigid_body_inertia(nominal.mass, inertia0, r_g, n), dW=nominal.weight, dB=dB)
        elif key == "buoyancy":
            add(key, None, dB=nominal.buoyancy)
        elif key == "inertia" and n == 3:
            dM = np.zeros((3, 3))
            dM[2, 2] = nominal.inertia
            add(key, None, dM=dM)
        else:
            A = np.asarray(getattr(nominal, key), dtype=float)
            S = 0.5 * (A + A.T) if key in ("inertia", "added_mass") else A  # M holds the symmetric part
            k = A.shape[0]
            for i in range(k):
                for j in range(i, k):
                    if A[i, j] == 0 and A[j, i] == 0:
                        continue
                    E = np.zeros((k, k))
                    E[i, j] = E[j, i] = 1.0
                    P = E * S
                    if key == "inertia":  # I_g is the lower-right block of M_RB
                        dM = np.zeros((6, 6))
                        dM[3:, 3:] = P
                        add(key, (i, j), dM=dM)
                    elif key == "added_mass":
                        add(key, (i, j), dM=P)
                    elif key == "linear_damping":
                        add(key, (i, j), dDl=P)
                    else:
                        add(key, (i, j), dDq=P)
    if not rows:
        rows.append(("mass", None, 1.0, 1.0, zero, zero, zero, np.zeros(4)))  # nothing uncertain: the nominal
    cols = list(zip(*rows))
    return EntryBox(keys=tuple(cols[0]), entries=tuple(cols[1]), lo=np.array(cols[2]), hi=np.array(cols[3]),
                    dM=np.array(cols[4]), dD_lin=np.array(cols[5]), dD_quad=np.array(cols[6]), dc=np.array(cols[7]),
                    nominal=nominal)


def _gradients(model: Vehicle, box: EntryBox, Lambda, rows) -> np.ndarray:
    """``G_e = d delta / d f_e`` at every state, shape (E, S, n): minus delta of each unit change of the plant."""
    eta, nu, z, nu_d, nu_d_dot = rows
    Lam = np.asarray(Lambda, dtype=float)
    nu_r = nu_d + Lam * z
    nu_r_dot = nu_d_dot + Lam * (nu_d - nu)
    r = nu_r_dot @ np.swapaxes(box.dM, -1, -2) + coriolis_times(box.dM, nu, nu_r) \
        + damping_times(box.dD_lin, box.dD_quad, nu, nu_r)
    if model.dof == 6:
        r = r + restoring_from(box.dc, eta[:, 3], eta[:, 4])
    return -(r @ model.Upsilon)


def box_maximum(model: Vehicle, box: EntryBox, Lambda, rows):
    """``max |delta_i|`` over the entry-wise box at each state, and whether the maximum is ``+delta`` there.

    Parameters
    ----------
    model : Vehicle
        The controller's model (the hats).
    box : EntryBox
        From :func:`entry_partials`.
    Lambda : array_like, shape (n,)
        The gain of (15).
    rows : tuple of ndarray, shape (S, n)
        ``eta, nu, z, nu_d, nu_d_dot``.

    Returns
    -------
    value : ndarray, shape (S, n)
    upper : ndarray of bool, shape (S, n)
        True where the maximum is ``max delta_i`` (else ``-min delta_i``).
    """
    base = delta_terms(model, box.nominal, Lambda, *rows)
    G = _gradients(model, box, Lambda, rows)
    a, b = G * (box.lo - 1.0)[:, None, None], G * (box.hi - 1.0)[:, None, None]
    up = base + np.maximum(a, b).sum(axis=0)
    down = base + np.minimum(a, b).sum(axis=0)
    upper = up >= -down
    return np.where(upper, up, -down), upper


def corner_factors(model: Vehicle, box: EntryBox, Lambda, row, axis: int, upper: bool) -> dict:
    """The corner of the box where ``|delta_axis|`` is largest at one state: ``{key: factor or {"i,j": factor}}``.

    Parameters
    ----------
    model : Vehicle
    box : EntryBox
        From :func:`entry_partials`.
    Lambda : array_like, shape (n,)
    row : tuple of ndarray, shape (1, n)
        The state.
    axis : int
    upper : bool
        From :func:`box_maximum` at this state and axis.
    """
    g = _gradients(model, box, Lambda, row)[:, 0, axis]
    pick_hi = (g * (box.hi - 1.0) >= g * (box.lo - 1.0)) == bool(upper)
    out: dict = {}
    for key, ij, f in zip(box.keys, box.entries, np.where(pick_hi, box.hi, box.lo)):
        if ij is None:
            out[key] = float(f)
        else:
            out.setdefault(key, {})[f"{ij[0]},{ij[1]}"] = float(f)
    return out
