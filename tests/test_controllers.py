"""Controller (13) in quasi-velocities, its nu-form (27)/(28), the special case (38), and the compiled law."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import quasivel as qv
from quasivel.engine import _kernel
from quasivel.engine.structures import law_extras

VEHICLES = {name: qv.load_vehicle(name) for name in qv.builtin_vehicles()}


def _state(rng, n):
    eta = rng.normal(size=n) * 0.4
    nu, z, nu_d, nu_d_dot = rng.normal(size=(4, n))
    return eta, nu, z, nu_d, nu_d_dot


def _gains(rng, n):
    return rng.uniform(0.5, 100, size=(3, n))


@settings(max_examples=150, deadline=None)
@given(name=st.sampled_from(sorted(VEHICLES)), seed=st.integers(0, 2**31))
def test_13_and_27_agree(name, seed):
    v = VEHICLES[name]
    rng = np.random.default_rng(seed)
    k_D, k_I, Lam = _gains(rng, v.dof)
    c = qv.GVCController(v, k_D, k_I, Lam)
    args = _state(rng, v.dof)
    tau13 = c(*args).tau_cmd
    tau27 = qv.gvc_torque_nu_form(v, k_D, k_I, Lam, *args)
    assert np.max(np.abs(tau13 - tau27)) <= 1e-9 * max(1.0, np.max(np.abs(tau27)))


@settings(max_examples=150, deadline=None)
@given(name=st.sampled_from(sorted(VEHICLES)), seed=st.integers(0, 2**31),
       kind=st.sampled_from(["gvc", "slotine_li"]), saturate=st.booleans())
def test_compiled_law_matches_python_law(name, seed, kind, saturate):
    v = VEHICLES[name]
    n = v.dof
    rng = np.random.default_rng(seed)
    k_D, k_I, Lam = _gains(rng, n)
    c = qv.CONTROLLERS[kind](v, k_D, k_I, Lam, tau_max=np.full(n, 50.0) if saturate else None)
    eta, nu, z, _, _ = _state(rng, n)
    ref = qv.paper39(n)
    t = rng.uniform(0, 60)
    nu_d, nu_d_dot = ref.evaluate(t)
    sig = c(eta, nu, z, nu_d, nu_d_dot)
    tau_cmd, tau = np.empty(n), np.empty(n)
    L = _kernel.law_v(np.concatenate([eta, nu, z]), nu_d, nu_d_dot, c.kernel_arrays(), law_extras(c), tau_cmd, tau,
                    _kernel.initial_state(n), 1.0, getattr(c.model, "plane", None) == "vertical")
    scale = max(1.0, np.max(np.abs(sig.tau_cmd)))
    assert np.max(np.abs(tau_cmd - sig.tau_cmd)) <= 1e-9 * scale
    assert np.max(np.abs(tau - sig.tau)) <= 1e-9 * scale
    assert L == pytest.approx(sig.lyapunov, rel=1e-9, abs=1e-12)  # (30) in the kernel, (20) in Python


def test_38_equals_13_when_M_is_diagonal():
    rng = np.random.default_rng(3)
    v = qv.Vehicle(dof=6, mass=100.0, inertia=[10, 20, 30], added_mass=[5, 10, 20, 1, 2, 3],
                   linear_damping=[10] * 6, quadratic_damping=[30] * 6, r_b=[0, 0, -0.1], buoyancy=990.0)
    assert np.array_equal(v.Upsilon, np.eye(6))
    k_D, k_I, Lam = _gains(rng, 6)
    gvc, sl = qv.GVCController(v, k_D, k_I, Lam), qv.SlotineLiController(v, k_D, k_I, Lam)
    for _ in range(20):
        args = _state(rng, 6)
        assert np.allclose(gvc(*args).tau_cmd, sl(*args).tau_cmd, rtol=1e-12, atol=1e-10)


def test_38_differs_from_13_on_a_coupled_vehicle():
    """On the non-diagonal M of the underwater vehicle, (38) lacks the coupled gain Upsilon^-T k_D Upsilon^-1."""
    v = VEHICLES["underwater_250"]
    g = np.full(6, 10.0)
    gvc, sl = qv.GVCController(v, g, g, g), qv.SlotineLiController(v, g, g, g)
    assert not np.allclose(gvc.K_D, sl.K_D)
    s = np.eye(6)[0]
    args = (np.zeros(6), -s, np.zeros(6), np.zeros(6), np.zeros(6))
    assert not np.allclose(gvc(*args).tau_cmd, sl(*args).tau_cmd)


def test_velocity_gain_carries_the_inertia_couplings():
    """Sec. 3.3 point 1: K_D = Upsilon^-T k_D Upsilon^-1; with k_D = c N it is c M."""
    v = VEHICLES["underwater_250"]
    c = qv.GVCController(v, 0.5 * v.N, np.ones(6), np.ones(6))
    assert np.allclose(c.K_D, 0.5 * v.M, rtol=1e-12, atol=1e-12)


def test_quasi_velocity_terms_are_consistent():
    v = VEHICLES["airship_as500"]
    rng = np.random.default_rng(4)
    c = qv.GVCController(v, *_gains(rng, 6))
    eta, nu, z, nu_d, nu_d_dot = _state(rng, 6)
    sig = c(eta, nu, z, nu_d, nu_d_dot)
    T = sig.terms
    assert np.allclose(v.Upsilon @ T["xi"], nu)  # (3)
    assert np.allclose(v.Upsilon @ T["s_xi"], nu_d - nu + c.Lambda * z)  # (16)
    assert np.allclose(np.linalg.solve(v.Upsilon.T, T["pi"]), sig.tau_cmd)  # (12)


def test_saturation_clips_each_axis():
    v = VEHICLES["airship_as500"]
    c = qv.GVCController(v, [95] * 6, [85] * 6, [0.35] * 6, tau_max=v.tau_max)
    sig = c(np.zeros(6), np.zeros(6), np.zeros(6), [2, 0, 0, 0, 0, 0.1], np.zeros(6))
    assert np.all(np.abs(sig.tau) <= v.tau_max)
    assert np.abs(sig.tau_cmd[0]) > v.tau_max[0] and sig.tau[0] == pytest.approx(np.sign(sig.tau_cmd[0]) * v.tau_max[0])
    unclipped = np.abs(sig.tau_cmd) <= v.tau_max
    assert np.array_equal(sig.tau[unclipped], sig.tau_cmd[unclipped])


@pytest.mark.parametrize("bad", [0.0, -1.0, np.nan, np.inf])
@pytest.mark.parametrize("gain", ["k_D", "k_I", "Lambda"])
def test_gains_must_be_positive(bad, gain):
    v = VEHICLES["cybership2"]
    g = {"k_D": [1.0, 1, 1], "k_I": [1.0, 1, 1], "Lambda": [1.0, 1, 1]}
    g[gain] = [1.0, bad, 1.0]
    with pytest.raises(qv.GainError, match=rf"{gain}\[1\]"):
        qv.GVCController(v, **g)
    with pytest.raises(qv.GainError, match=gain):
        qv.GVCController(v, **{**g, gain: [1.0, 2.0]})


_BAD_GAINS = [
    ("10", "str"), (True, "bool"), (1 + 2j, "complex"), (np.float64(np.nan), "finite"), (np.inf, "finite"),
    ([1.0, "2", 1.0], "str"), ([1.0, False, 1.0], "bool"), (np.array([1 + 0j] * 3), "complex"),
    (np.array(["1", "2", "3"]), "str"), ([1.0, 2.0], "entries"), ([[1.0, 2.0], [3.0]], "numbers"), (None, "None"),
]


@pytest.mark.parametrize("bad, why", _BAD_GAINS, ids=[repr(b) for b, _ in _BAD_GAINS])
@pytest.mark.parametrize("kind", sorted(qv.CONTROLLERS))
def test_every_gain_of_every_controller_must_be_real_numbers(kind, bad, why):
    """Strings, booleans, complex and non-finite numbers are not gains, even where NumPy would convert them."""
    cls = qv.CONTROLLERS[kind]
    v = VEHICLES["cybership2"]
    names = [g for g in qv.control.gain_names(cls) if g != "anti_windup"]
    good = {g: [1.0] * v.dof for g in names}
    assert isinstance(cls(v, **good, tau_max=[5.0] * 3), cls)
    for gain in (*names, "tau_max"):
        if bad is None and gain in ("K_D", "tau_max", "beta", "boundary_layer"):
            continue  # None means "no derivative" / "no limits" / "no robust term" / "the sign" there
        kw = {**good, "tau_max": [5.0] * 3, gain: bad}
        with pytest.raises(qv.GainError, match=rf"\b{gain}\b.*{why}"):
            cls(v, **kw)


def test_pid_anti_windup_must_be_a_bool():
    v = VEHICLES["cybership2"]
    with pytest.raises(qv.GainError, match="anti_windup"):
        qv.CONTROLLERS["pid"](v, K_P=[1.0] * 3, K_I=[1.0] * 3, anti_windup="no")
