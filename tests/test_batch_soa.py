"""The structure-of-arrays batch kernel (engine/_kernel_soa.py) against the scalar batch kernel and single runs.

Each run of :func:`quasivel.engine._kernel_soa.run_batch_soa` must equal the scalar kernel's run on the
same packed arrays: the same status, steps and stopping quantity, and the final state and every
metric within 1e-12 relative to the scale of that quantity over the batch (the SoA kernel computes
sin/cos with its own polynomials and without reassociation, so it is not bit-identical). The batches
are perturbed case3 plants (benchmark 2 of ``benchmarks/run.py``), 13 runs (not a multiple of the
block width), some of them stopped in the middle of a block by tightened stopping rules.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import quasivel as qv
from quasivel.engine import _kernel, _kernel_soa
from quasivel.sim import batch
from quasivel.engine._kernel_metrics import AXIS_METRICS, metrics_size
from quasivel.engine._kernel_soa_blocks import _NA, check_layout
from quasivel.engine._kernel_soa_math import REDUCE_MAX, W, needs_libm, sincos

RTOL = 1e-12


def _perturbed(sc, B, seed=0):
    rng = np.random.default_rng(seed)
    return [sc.plant.scaled(mass=f, buoyancy=f, added_mass=rng.uniform(0.7, 1.3),
                            linear_damping=rng.uniform(0.5, 1.5), quadratic_damping=rng.uniform(0.5, 1.5))
            for f in rng.uniform(0.8, 1.2, size=B)]


def _packed(scenario, plants, **kw):
    """The batch as simulate_batch packs it for the kernels (not run)."""
    return batch.pack_batch(scenario, plants, **kw)


def _run(pb, engine):
    """Run a copy of the packed batch on one engine: its final states, metrics, statuses, steps and info."""
    pb = pb._replace(**{f: getattr(pb, f).copy() for f in ("X", "MT", "status", "steps", "INFO")})
    assert batch.run_packed(pb, engine) == (engine == "soa")
    return pb.X, pb.MT, pb.status, pb.steps, pb.INFO


def _scalar(pb):
    return _run(pb, "scalar")


def _soa(pb):
    return _run(pb, "soa")


def _close(a, b, rtol=RTOL):
    """Largest |a - b| relative to each column's scale over the runs; nan entries must agree."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert np.array_equal(np.isnan(a), np.isnan(b))
    ok = np.isfinite(b)
    d = np.where(ok, np.abs(a - b), 0.0)
    s = np.max(np.where(ok, np.abs(b), 0.0), axis=0)
    worst = float(np.max(d.max(axis=0) / np.where(s > 0, s, 1.0)))
    assert worst <= rtol, worst
    return worst


@pytest.fixture(scope="module")
def case3():
    sc = qv.load_scenario("case3")
    return sc, _perturbed(sc, 13)


# ----------------------------------------------------------------------------- building blocks
def test_sincos_within_two_ulp_of_libm():
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.uniform(-4.0, 4.0, 20000), rng.uniform(-REDUCE_MAX, REDUCE_MAX, 20000),
                        rng.uniform(-1e-6, 1e-6, 2000), [0.0, -0.0, math.pi / 4, 1.0, -2.5]])
    f = _kernel_soa.nb.njit(lambda x: sincos(x))
    got = np.array([f(xi) for xi in x])
    for k, ref in ((0, np.sin(x)), (1, np.cos(x))):
        ulp = np.abs(got[:, k] - ref) / np.spacing(np.abs(ref))
        assert ulp.max() <= 2.0, (k, ulp.max(), x[np.argmax(ulp)])


def test_needs_libm_outside_the_reduced_range():
    g = _kernel_soa.nb.njit(lambda x: needs_libm(x))
    assert not g(REDUCE_MAX) and not g(-1.0)
    assert g(2 * REDUCE_MAX) and g(math.nan) and g(math.inf)


def test_group_layout_matches_the_metrics_layout():
    assert _NA == len(AXIS_METRICS)
    for n in (3, 6):
        check_layout(n)
        assert metrics_size(n) == _NA * n + 3 + n
    assert W >= 2 and W % 2 == 0


def test_soa_supported_refuses_what_it_does_not_do(case3):
    sc, plants = case3
    pb = _packed(sc, plants[:2], dt=0.01, t_final=0.1)
    X, t0, dt, n_steps, hold, P, C, LX, ENV, ACT, SENS, flags, ref, MT, status, steps, LIM, INFO, v = pb[:19]
    assert _kernel_soa.soa_supported(v, C, P, LX, ENV, ACT, SENS, flags)
    assert not _kernel_soa.soa_supported(_kernel.Q6, C, P, LX, ENV, ACT, SENS, flags)
    kind = _kernel.law_layout.py_func(6)[5]
    C2 = C.copy()
    C2[1, kind] = _kernel.PID
    assert not _kernel_soa.soa_supported(v, C2, P, LX, ENV, ACT, SENS, flags)
    assert not _kernel_soa.soa_supported(v, C, P, LX, ENV, ACT, SENS, np.array([0, 1]))  # the feed-forward
    current = _kernel.Env(np.zeros((2, 3)), np.zeros((2, 3, 3)))
    assert _kernel_soa.soa_supported(v, C, P, LX, current, ACT, SENS, flags)  # a current in 6 DOF
    many = ACT._replace(T=np.zeros((2, 6, _kernel_soa.KMAX + 1)))
    assert not _kernel_soa.soa_supported(v, C, P, LX, ENV, many, SENS, flags)
    h3 = _packed(None, [qv.load_vehicle("hovercraft")] * 2, controllers=[qv.load_scenario("hovercraft").controller] * 2,
                 reference=qv.load_scenario("hovercraft").reference, dt=0.01, t_final=0.1)
    assert _kernel_soa.soa_supported(h3.v, h3.C, h3.P, h3.LX, h3.ENV, h3.ACT, h3.SENS, h3.flags)
    h3_current = _kernel.Env(np.zeros((2, 3)), np.zeros((2, 3, 3)))
    assert not _kernel_soa.soa_supported(h3.v, h3.C, h3.P, h3.LX, h3_current, h3.ACT, h3.SENS, h3.flags)


# ----------------------------------------------------------------------------- E6 against the scalar kernel
def test_e6_equals_the_scalar_batch_with_stops_inside_a_block(case3):
    sc, plants = case3
    pb = _packed(sc, plants, dt=0.01, t_final=12.0)
    assert pb.v == _kernel.E6
    LIM = pb.LIM
    m, n = 18, 6
    # run 1: |x| bound 3 m (BOUND at ~1.5 s); run 2: a tau_cmd[2] bound (at a control tick, from the
    # first step); run 4: a pitch bound of 1e-4 rad on the state (BOUND on eta[4]); run 6: cos_min so
    # close to 1 that the pitch singularity stops it; run 9: |x| <= 10 m (later); runs 1-6 share a block
    LIM[1, 0] = 3.0
    LIM[2, m + 2] = 1e-3
    LIM[4, 4] = 1e-4
    LIM[6, m + n] = math.cos(2e-5)
    LIM[9, 0] = 10.0
    X, MT, status, steps, INFO = _soa(pb)
    Xb, MTb, stb, spb, INFOb = _scalar(pb)
    assert np.array_equal(status, stb) and np.array_equal(steps, spb)
    assert np.array_equal(INFO[:, 0], INFOb[:, 0])
    stopped = np.flatnonzero(stb != _kernel.OK)
    assert set(stopped) >= {1, 2, 4, 6, 9}, stb
    assert len(set(spb[[1, 4, 6, 9]])) == 4 and spb[9] > spb[1]  # at different steps
    assert stb[6] == _kernel.SINGULAR and stb[1] == _kernel.BOUND and spb[2] == 0
    ok = stb == _kernel.OK
    assert ok.sum() >= 7
    _close(INFO[:, 1:], INFOb[:, 1:])
    _close(X, Xb)
    _close(MT[ok], MTb[ok])
    _close(MT[~ok], MTb[~ok], 1e-10)  # the partial sums of the stopped runs (stop times of a few seconds)


def test_e6_runs_equal_single_runs(case3):
    sc, plants = case3
    pb = _packed(sc, plants, dt=0.01, t_final=20.0)
    X, MT, status, steps, INFO = _soa(pb)
    assert np.all(status == _kernel.OK) and np.all(steps == 2000)
    one = []
    for p in plants:
        r = qv.simulate(p, sc.controller, sc.reference, dt=0.01, t_final=20.0)
        one.append(np.concatenate([r.eta[-1], r.nu[-1], r.z[-1]]))
    _close(X, np.array(one))


def test_e6_batch_of_one_and_zero_steps(case3):
    sc, plants = case3
    pb = _packed(sc, plants[:1], dt=0.01, t_final=0.01)
    for got, want in zip(_soa(pb), _scalar(pb)):
        _close(np.atleast_2d(got), np.atleast_2d(want))


# ----------------------------------------------------------------------------- 3 DOF
def test_h3_equals_the_scalar_batch():
    sc = qv.load_scenario("hovercraft")
    rng = np.random.default_rng(5)
    plants = [sc.plant.scaled(mass=f, linear_damping=rng.uniform(0.7, 1.3)) for f in rng.uniform(0.8, 1.2, 11)]
    pb = _packed(None, plants, controllers=[sc.controller] * 11, reference=sc.reference, dt=0.01,
                             t_final=15.0)
    assert pb.v == _kernel.H3
    pb.LIM[3, 1] = 0.02  # run 3 stops on |y|
    X, MT, status, steps, INFO = _soa(pb)
    Xb, MTb, stb, spb, INFOb = _scalar(pb)
    assert np.array_equal(status, stb) and np.array_equal(steps, spb) and stb[3] == _kernel.BOUND
    ok = stb == _kernel.OK
    _close(X, Xb)
    _close(MT[ok], MTb[ok])


def test_v3_equals_the_scalar_batch():
    sc = qv.load_scenario("case3_vertical")
    rng = np.random.default_rng(6)
    plants = [sc.plant.scaled(mass=f, buoyancy=f, linear_damping=rng.uniform(0.7, 1.3))
              for f in rng.uniform(0.9, 1.1, 9)]
    pb = _packed(sc, plants, dt=0.01, t_final=10.0)
    assert pb.v == _kernel.V3
    X, MT, status, steps, INFO = _soa(pb)
    Xb, MTb, stb, spb, INFOb = _scalar(pb)
    assert np.array_equal(status, stb) and np.array_equal(steps, spb)
    _close(X, Xb)
    _close(MT[stb == 0], MTb[stb == 0])


# ----------------------------------------------------------------------------- the real-vehicle features
def test_e6_with_current_thrusters_and_sensors_equals_the_scalar_batch():
    """bluerov2_current: a varying current, eight thrusters (QP allocation, lag), noisy delayed
    measurements and the 10 Hz discrete controller, each run with its own current and noise."""
    sc = qv.load_scenario("bluerov2_current")
    rng = np.random.default_rng(7)
    B = 11
    plants = [sc.plant.scaled(mass=f, added_mass=rng.uniform(0.8, 1.2), linear_damping=rng.uniform(0.7, 1.3))
              for f in rng.uniform(0.9, 1.1, B)]
    envs = [dataclasses.replace(sc.options["environment"], mu=0.2, sigma=0.05, seed=i) for i in range(B)]
    sens = [dataclasses.replace(sc.options["sensors"], seed=10 + i, delay=0.01 * (i % 3)) for i in range(B)]
    pb = _packed(sc, plants, t_final=12.0, environments=envs, sensors=sens)
    assert pb.v == _kernel.E6 and pb.ACT.T.shape[-1] == 8 and pb.ENV.times.shape[-1] > 1
    assert len(set(pb.SENS.delay)) == 3
    pb.LIM[4, 0] = 1.0  # run 4 stops on |x| (in the middle of a block)
    X, MT, status, steps, INFO = _soa(pb)
    Xb, MTb, stb, spb, INFOb = _scalar(pb)
    assert np.array_equal(status, stb) and np.array_equal(steps, spb) and np.array_equal(INFO[:, 0], INFOb[:, 0])
    assert stb[4] == _kernel.BOUND and 0 < spb[4] < 1200 and np.sum(stb == _kernel.OK) == B - 1
    ok = stb == _kernel.OK
    _close(X, Xb)
    _close(MT[ok], MTb[ok])
    # and the features matter: without the current or the noise the runs end elsewhere
    still = _soa(_packed(sc, plants, t_final=12.0, sensors=sens, environments=[None] * B))
    assert np.max(np.abs(still[0][ok] - X[ok])) > 1e-2


# ----------------------------------------------------------------------------- the robust term of (37)
def test_robust_term_lanes_with_and_without_it_equal_the_scalar_batch(case3):
    """beta > 0 with a boundary layer (phi > 0), with the sign (phi = 0), and beta = 0, mixed in one
    block (the lanes of a block differ in whether their robust term is on), 11 runs: not a multiple of W."""
    sc, plants = case3
    c0 = sc.controller
    n = c0.model.dof
    rng = np.random.default_rng(9)
    ctrls = []
    for i in range(11):
        kind = i % 3
        beta = None if kind == 2 else rng.uniform(0.5, 5.0, n)
        phi = rng.uniform(0.01, 0.1, n) if kind == 0 else (np.zeros(n) if kind == 1 else None)
        ctrls.append(qv.GVCController(c0.model, c0.k_D, c0.k_I, c0.Lambda, tau_max=c0.tau_max, beta=beta,
                                      boundary_layer=phi))
    pb = _packed(None, plants[:11], controllers=ctrls, reference=sc.reference, dt=0.01, t_final=8.0)
    assert pb.v == _kernel.E6 and _kernel_soa.soa_supported(pb.v, pb.C, pb.P, pb.LX)
    X, MT, status, steps, INFO = _soa(pb)
    Xb, MTb, stb, spb, INFOb = _scalar(pb)
    assert np.array_equal(status, stb) and np.array_equal(steps, spb)
    ok = stb == _kernel.OK
    assert ok.sum() >= 9
    _close(X, Xb)
    _close(MT[ok], MTb[ok])
    # the term is really on where beta > 0: those runs differ from the same plant without it
    plain = _packed(None, plants[:11], controllers=[ctrls[2]] * 11, reference=sc.reference, dt=0.01, t_final=8.0)
    Xp = _soa(plain)[0]
    assert not np.allclose(X[0], Xp[0], rtol=1e-9, atol=0) and not np.allclose(X[1], Xp[1], rtol=1e-9, atol=0)
    np.testing.assert_array_equal(X[2], Xp[2])


def test_discrete_integrator_in_the_planes_equals_the_scalar_batch():
    """The discrete integrator on the vectorized kernel in H3 and V3 (a batch not a multiple of W)."""
    for name in ("hovercraft", "case3_vertical"):
        sc = qv.load_scenario(name)
        sc.options.pop("actuators", None)
        sc.options["integrator"] = "discrete"
        rng = np.random.default_rng(7)
        plants = [sc.plant.scaled(linear_damping=rng.uniform(0.7, 1.3)) for _ in range(5)]
        pb = _packed(sc, plants, dt=0.01, t_final=6.0, control_period=0.05)
        X, MT, status, steps, INFO = _soa(pb)
        Xb, MTb, stb, spb, INFOb = _scalar(pb)
        assert np.array_equal(status, stb) and np.array_equal(steps, spb), name
        _close(X, Xb)
        _close(MT[stb == 0], MTb[stb == 0])


def test_batch_result_names_the_engine_that_ran(case3):
    sc, plants = case3
    auto = qv.simulate_batch(sc, plants[:3], dt=0.01, t_final=0.5, engine="auto")
    scalar = qv.simulate_batch(sc, plants[:3], dt=0.01, t_final=0.5, engine="scalar")
    assert auto.metadata["engine"] == "vectorized" and scalar.metadata["engine"] == "scalar"
    _close(auto.final_state, scalar.final_state, 1e-11)
