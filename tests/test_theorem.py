"""Theorem 1 of Herman & Adamski (2017), checked on every built-in vehicle.

With the exact model and no saturation, the Lyapunov function (20) never rises
(beyond integration error), and it obeys the exponential bound of the proof:
from (24)-(25), ``L_dot <= -lambda_m(A) |x|^2 <= -(2 lambda_m(A) / lambda_M(P)) L`` with
``x = [s_xi, z]``, ``P = blockdiag(N, k_I)`` and ``A = blockdiag(Upsilon^T D Upsilon + k_D, Lambda k_I)``.
"""

import numpy as np
import pytest
from scipy.linalg import solve_triangular

import quasivel as qv

GAINS = {6: ([10.0] * 6, [10.0] * 6, [1.5] * 6), 3: ([10.0, 10.0, 5.0], [8.0, 8.0, 4.0], [1.0, 1.0, 1.5])}


def _run(name, controller_cls=qv.GVCController, dt=1e-3, t_final=20.0):
    v = qv.load_vehicle(name)
    n = v.dof
    # gains per kg for the heavy vehicles (the 1863 kg RexROV): k_D / M and k_I / M, and so the decay rate,
    # as for the 250 kg vehicle
    k_D, k_I, Lam = GAINS[n]
    scale = max(1.0, v.mass / 250.0)
    c = controller_cls(v, [scale * k for k in k_D], [scale * k for k in k_I], Lam)  # exact model, no tau_max
    rng = np.random.default_rng(11)
    nu0 = rng.normal(size=n) * 0.3
    z0 = rng.normal(size=n) * 0.2
    r = qv.simulate(v, c, qv.paper39(n), t_final=t_final, dt=dt, nu0=nu0, z0=z0)
    return v, c, r


@pytest.mark.parametrize("name", qv.builtin_vehicles())
def test_lyapunov_function_never_rises_and_decays_exponentially(name):
    v, c, r = _run(name)
    # L logged by the kernel in the form (30) equals (20) in quasi-velocities
    s = r.error + c.Lambda * r.z
    s_xi = solve_triangular(v.Upsilon, s.T, unit_diagonal=True).T  # (16)
    L20 = 0.5 * np.sum(v.N * s_xi**2, axis=1) + 0.5 * np.sum(c.k_I * r.z**2, axis=1)
    assert np.allclose(r.lyapunov, L20, rtol=1e-9, atol=1e-15)
    L = r.lyapunov
    # (23): L_dot <= 0. The only rises allowed are integration / zero-order-hold error.
    rises = np.diff(L)
    assert np.max(rises) <= 1e-9 * L[0], f"L rose by {np.max(rises):.3g} (L0 = {L[0]:.3g})"
    # exponential bound of the proof
    Ups = v.Upsilon
    A11 = Ups.T @ (0.5 * (v.linear_damping + v.linear_damping.T)) @ Ups + np.diag(c.k_D)
    lam_A = min(np.linalg.eigvalsh(A11)[0], np.min(c.Lambda * c.k_I))
    lam_P = max(np.max(v.N), np.max(c.k_I))
    gamma = 2 * lam_A / lam_P
    bound = L[0] * np.exp(-gamma * r.t)
    # floor 1e-9 L0 as for the rises: a light, fast vehicle (hovercraft, gamma = 1.35/s) reaches the RK4/ZOH
    # floor (~1.7e-10 L0 at dt = 1 ms, first order in dt) before the bound does
    assert np.all(L <= bound * (1 + 1e-9) + 1e-9 * L[0])
    # and the decay is real: s_xi and z go to zero (26)
    x_norm = np.sqrt(np.sum(s_xi**2, axis=1) + np.sum(r.z**2, axis=1))
    assert x_norm[-1] < 1e-2 * x_norm[0]
    assert L[-1] < 1e-4 * L[0]


@pytest.mark.parametrize("name", qv.builtin_vehicles())
def test_special_case_38_is_also_stable(name):
    """(38) is the same proof with Upsilon = I and N replaced by M: L of (30) never rises."""
    v, c, r = _run(name, qv.SlotineLiController, t_final=10.0)
    assert np.max(np.diff(r.lyapunov)) <= 1e-9 * r.lyapunov[0]
    assert r.lyapunov[-1] < 1e-2 * r.lyapunov[0]


def test_saturation_or_model_error_can_break_monotonicity():
    """The check above can fail: Case 2's wrong model (34) lets L rise, as the robustness section expects."""
    sc = qv.load_scenario("case2")
    r = sc.simulate(dt=0.01, t_final=30.0)
    assert np.max(np.diff(r.lyapunov)) > 1e-9 * r.lyapunov[0]
