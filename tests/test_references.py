"""Desired velocities nu_d(t) and their derivatives, against forms that share no code with the kernel.

Three independent checks (issue 7, point 9):

* the paper's (39), written here from the formula of Herman & Adamski (2017), against
  both the compiled reference (``VelocityReference.evaluate``, ``_kernel.reference_row``)
  and the NumPy form (``VelocityReference.evaluate_numpy``, what ``simulate_ivp`` uses);
* every derivative against a central finite difference of the value;
* the compiled kernel against the NumPy form on random profiles, and the
  piecewise-linear branch inside a closed-loop run against the NumPy form and
  against ``simulate_ivp``.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import quasivel as qv
from quasivel.engine import _kernel

PI = np.pi


def eq39(t):
    """(39): ``nu_d = [sin(pi/20 t) + 2, 0, sin(pi/25 t), 0, 0, 0.1 cos(pi/15 t)]`` and its time derivative."""
    t = np.asarray(t, dtype=float)
    z = np.zeros_like(t)
    nu_d = np.stack([np.sin(PI / 20 * t) + 2, z, np.sin(PI / 25 * t), z, z, 0.1 * np.cos(PI / 15 * t)], axis=-1)
    nu_d_dot = np.stack([PI / 20 * np.cos(PI / 20 * t), z, PI / 25 * np.cos(PI / 25 * t), z, z,
                         -0.1 * PI / 15 * np.sin(PI / 15 * t)], axis=-1)
    return nu_d, nu_d_dot


T = np.linspace(0.0, 150.0, 3001)  # past the 50 s and 30 s periods of (39)
FORMS = {"kernel": lambda ref, t: ref.evaluate(t), "numpy": lambda ref, t: ref.evaluate_numpy(t)}
PLANAR = [0, 1, 5]  # (u, v, r) of the 6-DOF vector


@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("dof", [6, 3])
def test_paper39_equals_the_formula_of_the_paper(form, dof):
    nu_d, nu_d_dot = FORMS[form](qv.paper39(dof), T)
    want, want_dot = eq39(T)
    cols = slice(None) if dof == 6 else PLANAR
    np.testing.assert_allclose(nu_d, want[:, cols], rtol=0, atol=1e-14)
    np.testing.assert_allclose(nu_d_dot, want_dot[:, cols], rtol=0, atol=1e-14)


def test_scalar_time_gives_one_row():
    ref = qv.paper39()
    for form in FORMS.values():
        nu_d, nu_d_dot = form(ref, 3.0)
        assert nu_d.shape == nu_d_dot.shape == (6,)
        np.testing.assert_allclose(nu_d, eq39(3.0)[0], atol=1e-14)


def _pwl():
    return qv.piecewise_linear([1.0, 2.5, 4.0, 7.0], [[0.0, 0, 0], [1.0, -0.5, 0.1], [1.0, 0.5, -0.2], [-2.0, 0, 0]])


REFERENCES = {
    "paper39": qv.paper39(6),
    "paper39-3dof": qv.paper39(3),
    "constant": qv.constant([1.0, -0.2, 0.3, 0.0, 0.05, -0.1]),
    "sinusoids": qv.sinusoids([0.5, 0, 0], [[0, 0.3, 2.0, 0.4], [2, -0.2, 0.7, -1.0], [0, 0.1, 5.0, 0.0]]),
    "piecewise_linear": _pwl(),
}


@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("name", REFERENCES)
def test_derivative_matches_a_central_difference(form, name):
    ref, f = REFERENCES[name], FORMS[form]
    h = 1e-5
    t = np.linspace(0.0, 10.0, 1001) + 0.00123
    t = t[np.min(np.abs(t[:, None] - ref.times[None, :]), axis=1, initial=np.inf) > 2 * h]  # off the breakpoints
    fd = (f(ref, t + h)[0] - f(ref, t - h)[0]) / (2 * h)
    nu_d_dot = f(ref, t)[1]
    np.testing.assert_allclose(nu_d_dot, fd, rtol=0, atol=1e-7 * max(1.0, np.abs(nu_d_dot).max()))
    if name != "constant":
        assert np.abs(nu_d_dot).max() > 0.01  # a derivative that is zero everywhere would pass trivially


def test_piecewise_linear_is_linear_between_breakpoints_and_held_outside():
    """Hand values: halfway between breakpoints, before the first and after the last."""
    ref = _pwl()
    for form in FORMS.values():
        nu_d, nu_d_dot = form(ref, np.array([0.0, 1.75, 3.25, 5.5, 9.0]))
        np.testing.assert_allclose(nu_d[:, 0], [0.0, 0.5, 1.0, -0.5, -2.0], atol=1e-15)
        np.testing.assert_allclose(nu_d[:, 1], [0.0, -0.25, 0.0, 0.25, 0.0], atol=1e-15)
        np.testing.assert_allclose(nu_d_dot[:, 0], [0.0, 1 / 1.5, 0.0, -1.0, 0.0], atol=1e-15)
        np.testing.assert_allclose(nu_d_dot[:, 1], [0.0, -1 / 3, 1 / 1.5, -0.5 / 3, 0.0], atol=1e-15)


finite = st.floats(-5.0, 5.0, allow_nan=False)


@st.composite
def references(draw):
    n = draw(st.sampled_from([3, 6]))
    offset = draw(st.lists(finite, min_size=n, max_size=n))
    terms = draw(st.lists(st.tuples(st.integers(0, n - 1), finite, st.floats(0.0, 10.0), finite), max_size=4))
    k = draw(st.integers(0, 5))
    gaps = draw(st.lists(st.floats(0.01, 3.0), min_size=k, max_size=k))
    times = draw(finite) + np.cumsum(gaps)
    values = draw(st.lists(st.lists(finite, min_size=n, max_size=n), min_size=k, max_size=k))
    ref = qv.VelocityReference(offset=offset, terms=[list(r) for r in terms] or np.zeros((0, 4)), times=times,
                               values=np.array(values).reshape(k, n))
    return ref


@settings(max_examples=60, deadline=None, derandomize=True)
@given(references(), st.lists(st.floats(-10.0, 20.0), min_size=1, max_size=20))
def test_kernel_reference_equals_the_numpy_form(ref, ts):
    ts = np.concatenate([ts, ref.times])  # the breakpoints themselves (right-hand slope in both)
    a, a_dot = ref.evaluate(ts)
    b, b_dot = ref.evaluate_numpy(ts)
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a_dot, b_dot, rtol=1e-12, atol=1e-12)


@pytest.fixture(scope="module")
def case3_loop():
    sc = qv.load_scenario("case3")
    # breakpoints on the 0.01 s step grid: within a step the table is linear, so RK4 integrates z exactly
    ref = qv.piecewise_linear([0.0, 0.3, 0.8, 1.5], [[0.0, 0, 0, 0, 0, 0], [1.0, 0.2, -0.3, 0.05, 0, 0.1],
                                                     [1.2, -0.1, 0.0, 0.0, 0.1, -0.1], [0.5, 0, 0, 0, 0, 0]])
    return sc.plant, sc.controller, ref


def test_piecewise_linear_branch_of_the_closed_loop_kernel(case3_loop):
    """A run with a table reference: the nu_d the kernel logs is the NumPy form at every sample."""
    plant, ctrl, ref = case3_loop
    r = qv.simulate(plant, ctrl, ref, t_final=2.0, dt=0.01)
    np.testing.assert_allclose(r.nu_d, ref.evaluate_numpy(r.t)[0], rtol=0, atol=1e-14)
    assert np.ptp(r.nu_d[:, 0]) > 1.0  # the table, not a constant


def test_piecewise_linear_closed_loop_equals_solve_ivp(case3_loop):
    """nu_d_dot of the table enters law (13): the kernel run against solve_ivp with the NumPy reference."""
    plant, ctrl, ref = case3_loop
    dt = 0.01
    r = qv.simulate(plant, ctrl, ref, t_final=2.0, dt=dt)
    ivp = qv.simulate_ivp(plant, ctrl, ref, t_final=2.0, dt=dt)
    assert np.max(np.abs(r.nu - ivp.nu)) < 1e-7
    assert np.max(np.abs(r.tau - ivp.tau)) < 1e-6 * np.max(np.abs(ivp.tau))
    assert np.max(np.abs(r.nu)) > 0.5  # it moved


def test_simulate_ivp_does_not_use_the_compiled_reference(monkeypatch, case3_loop):
    """The oracle takes nu_d from the NumPy form: with the kernel's reference disabled it still runs."""
    plant, ctrl, _ = case3_loop

    def broken(*args, **kwargs):
        raise AssertionError("simulate_ivp called the compiled reference")

    monkeypatch.setattr(_kernel, "reference_table", broken)
    monkeypatch.setattr(qv.VelocityReference, "evaluate", broken)
    r = qv.simulate_ivp(plant, ctrl, qv.paper39(), t_final=0.05, dt=0.01)
    np.testing.assert_allclose(r.nu_d, eq39(r.t)[0], atol=1e-14)


def test_describe_names_the_reference():
    assert "(39)" in qv.paper39().describe() and "Herman & Adamski" in qv.paper39(3).describe()
    assert "(39)" not in qv.sinusoids([2.0, 0, 0, 0, 0, 0], [[0, 1.0, PI / 20, 0.0]], name="paper39").describe()
    assert "4 breakpoints" in _pwl().describe() and "1..7 s" in _pwl().describe()
    assert "3 sinusoid" in REFERENCES["sinusoids"].describe()
