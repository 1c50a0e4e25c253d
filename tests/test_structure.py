"""Sec. 3.3 of Herman & Adamski (2017): which entries of Upsilon vanish and why, and the kinetic
energy carried by each quasi-velocity, ``K_i = 1/2 N_i xi_i^2``.

Oracles share no code with what they check: Upsilon column by column from
``M Upsilon = Upsilon^-T N`` (lower triangular), i.e. ``Upsilon[:j, j] = -M[:j, :j]^-1 M[:j, j]``
by a dense solve (not the Cholesky factor of :mod:`quasivel.model.decomposition`); the rigid-body terms
against ``Vehicle.M_RB`` (built from ``S(r_g)`` blocks); the energies against
``Vehicle.kinetic_energy`` and ``Vehicle.quasi_velocity``.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import quasivel as qv
from quasivel.cli import main
from quasivel.errors import ArgumentError
from quasivel.io.report import every_kth_sample, paper, write_run
from quasivel.sim.scenarios import load_scenario
from quasivel.sim.simulate import Result
from quasivel.model.structure import ZERO_RTOL, format_structure, rigid_body_terms, upsilon_structure
from quasivel.model.vehicle import Vehicle
from quasivel.model.vehicle_file import builtin_vehicles, load_vehicle

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


# --------------------------------------------------------------------------- oracles
def upsilon_oracle(M: np.ndarray) -> np.ndarray:
    """Unit upper triangular Upsilon with M Upsilon lower triangular (column-wise dense solves)."""
    n = len(M)
    U = np.eye(n)
    for j in range(1, n):
        U[:j, j] = -np.linalg.solve(M[:j, :j], M[:j, j])
    return U


def scaled_zero(M: np.ndarray, U: np.ndarray, rtol: float = ZERO_RTOL) -> np.ndarray:
    """Off-diagonal upper entries of U that are zero to rtol in the scaling diag(sqrt(M_ii))."""
    d = np.sqrt(np.diag(M))
    return np.triu(np.abs(U) * d[:, None] / d[None, :] <= rtol, 1)


def _pairs(n):
    return [(i, j) for i in range(n) for j in range(i + 1, n)]


def fill_in_vehicle(**changes) -> Vehicle:
    """3 DOF: M[u, v] != 0 (added mass), M[v, r] = m x_g != 0, M[u, r] = 0 (y_g = 0, M_A[u, r] = 0):
    Upsilon[u, r] != 0 only by fill-in through v."""
    params = dict(dof=3, mass=20.0, inertia=2.0, r_g=[0.1, 0.0, 0.0],
                  added_mass=[[2.0, 1.5, 0.0], [1.5, 10.0, 0.0], [0.0, 0.0, 1.0]],
                  linear_damping=[1.0, 1.0, 1.0], name="fill_in")
    params.update(changes)
    return Vehicle(**params)


def random_vehicle(rng, dof: int, zero_fraction: float = 0.5) -> Vehicle:
    """A valid vehicle with random r_g, inertia tensor and a sparse symmetric added mass."""
    r_g = rng.normal(scale=0.3, size=3) * (rng.random(3) > zero_fraction)
    n = dof
    A = rng.normal(size=(n, n)) * (rng.random((n, n)) > zero_fraction)
    M_A = 0.5 * (A + A.T) + np.diag(np.full(n, 5.0 + n))  # diagonally dominant: positive definite
    if dof == 6:
        B = rng.normal(scale=0.3, size=(3, 3)) * (rng.random((3, 3)) > zero_fraction)
        inertia = 0.5 * (B + B.T) + 4.0 * np.eye(3)
    else:
        inertia = 3.0
    return Vehicle(dof=dof, mass=10.0, inertia=inertia, r_g=r_g, added_mass=M_A,
                   linear_damping=np.ones(n), name="random")


# --------------------------------------------------------------------------- the terms of M
@pytest.mark.parametrize("dof", [3, 6])
def test_rigid_body_terms_sum_to_M_RB_of_eq_3_44(dof):
    rng = np.random.default_rng(11 + dof)
    for _ in range(20):
        v = random_vehicle(rng, dof, zero_fraction=0.0)
        for i, j in _pairs(dof):
            terms = rigid_body_terms(v, i, j)
            assert sum(t.value for t in terms) == pytest.approx(v.M_RB[i, j], rel=1e-12, abs=1e-14)
            assert sum(t.value for t in rigid_body_terms(v, j, i)) == pytest.approx(v.M_RB[j, i], rel=1e-12,
                                                                                    abs=1e-14)


def test_rigid_body_terms_name_fossen_entries():
    v = load_vehicle("airship_as500")
    lab = v.labels
    text = {(lab[i], lab[j]): " + ".join(t.text for t in rigid_body_terms(v, i, j)) for i, j in _pairs(6)}
    assert text[("u", "q")] == "m z_g" and text[("u", "r")] == "-m y_g" and text[("v", "p")] == "-m z_g"
    assert text[("v", "r")] == "m x_g" and text[("w", "p")] == "m y_g" and text[("w", "q")] == "-m x_g"
    assert text[("u", "v")] == "" and text[("p", "q")] == "I_g[x, y] + -m x_g y_g"
    v3 = load_vehicle("cybership2")
    assert [t.text for t in rigid_body_terms(v3, 1, 2)] == ["m x_g"]  # M_RB[v, r] = m x_g in 3 DOF
    assert [t.text for t in rigid_body_terms(v3, 0, 2)] == ["-m y_g"]


# --------------------------------------------------------------------------- the zero pattern
@pytest.mark.parametrize("name", builtin_vehicles())
def test_reported_zero_pattern_is_the_computed_upsilons(name):
    v = load_vehicle(name)
    s = upsilon_structure(v)
    U = upsilon_oracle(v.M)
    np.testing.assert_allclose(v.Upsilon, U, atol=1e-12)
    expected = scaled_zero(v.M, U)
    np.testing.assert_array_equal(s.Upsilon_zero, expected)
    assert s.kept == len(_pairs(v.dof)) - int(expected.sum())
    # no built-in vehicle has an exact cancellation: every zero is explained structurally
    for c in s.couplings:
        assert c.cause in ("direct", "fill-in", "decoupled"), (c.row, c.col, c.cause)
        assert (c.cause == "decoupled") == expected[c.i, c.j]
        assert c.M_zero == (abs(v.M[c.i, c.j]) <= ZERO_RTOL * np.sqrt(v.M[c.i, c.i] * v.M[c.j, c.j]))
    text = format_structure(s)
    assert text.splitlines()[-1] == (f"the law keeps {s.kept} of {v.dof * (v.dof - 1) // 2} coupling terms of "
                                     f"Upsilon (and {s.K_D_kept} of {v.dof * (v.dof - 1) // 2} of "
                                     "K_D = Upsilon^-T k_D Upsilon^-1)")
    assert len([ln for ln in text.splitlines() if ln.startswith("  Upsilon[")]) == v.dof * (v.dof - 1) // 2


@pytest.mark.parametrize("dof", [3, 6])
def test_pattern_and_causes_on_random_sparse_vehicles(dof):
    """Generic values: zero exactly where no chain of couplings through earlier axes exists."""
    rng = np.random.default_rng(7 * dof)
    seen = set()
    for _ in range(40):
        v = random_vehicle(rng, dof)
        s = upsilon_structure(v)
        expected = scaled_zero(v.M, upsilon_oracle(v.M))
        np.testing.assert_array_equal(s.Upsilon_zero, expected)
        for c in s.couplings:
            seen.add(c.cause)
            assert c.cause != "cancellation"  # random values do not cancel
            if c.cause == "direct":
                assert not c.M_zero and c.chain == (c.i, c.j)
            if c.cause == "fill-in":
                assert c.M_zero and len(c.chain) >= 3
                assert all(k < c.j for k in c.chain[1:-1])
                for a, b in zip(c.chain, c.chain[1:]):
                    assert not np.isclose(v.M[a, b], 0.0)
    assert {"direct", "fill-in", "decoupled"} <= seen


def cancelling_vehicle() -> Vehicle:
    """3 DOF with M[v, r] = M[u, r] M[u, v] / M[u, u]: Upsilon[v, r] = 0 by cancellation, yet
    K_D[v, r] = L[v, u] k_u L[r, u] != 0 (L = Upsilon^-T)."""
    m, a_uu, b, a = 20.0, 2.0, 1.5, 0.8
    M_uu = m + a_uu
    c = a * b / M_uu
    return Vehicle(dof=3, mass=m, inertia=2.0, added_mass=[[a_uu, b, a], [b, 10.0, c], [a, c, 1.0]],
                   linear_damping=[1.0, 1.0, 1.0], name="cancelling")


@pytest.mark.parametrize("name", builtin_vehicles() + ["fill_in", "cancelling"])
def test_K_D_pattern_is_the_computed_gains(name):
    v = {"fill_in": fill_in_vehicle, "cancelling": cancelling_vehicle}.get(name, lambda: load_vehicle(name))()
    s = upsilon_structure(v)
    k_D = np.random.default_rng(3).uniform(1.0, 50.0, v.dof)
    W = np.linalg.inv(upsilon_oracle(v.M))
    K_D = W.T @ np.diag(k_D) @ W  # (27): Upsilon^-T k_D Upsilon^-1
    nonzero = np.abs(K_D) > 1e-9 * np.sqrt(np.outer(np.diag(K_D), np.diag(K_D)))
    np.testing.assert_array_equal(s.K_D_nonzero, nonzero)
    assert s.K_D_kept == int(np.triu(nonzero, 1).sum())
    if name == "cancelling":
        vr = next(c for c in s.couplings if (c.row, c.col) == ("v", "r"))
        assert vr.cause == "cancellation" and nonzero[1, 2]
        assert s.K_D_kept == s.kept + 1


def test_cybership_y_g_zero_removes_the_coupling_u_r():
    """The paper's Sec. 3.3 point 3a on CyberShip II (y_g = 0, diagonal M_A)."""
    v = load_vehicle("cybership2")
    assert v.r_g[1] == 0.0
    s = upsilon_structure(v)
    text = format_structure(s)
    assert ("Upsilon[u, r] = 0: M[u, r] = -m y_g + M_A[u, r] = 0 (y_g = 0, M_A[u, r] = 0), no fill-in"
            in text)
    assert any(n.startswith("y_g = 0") and "M_RB[u, r]" in n for n in s.notes)
    assert any("M_A is diagonal" in n for n in s.notes)


@pytest.mark.parametrize("name, y_g", [("cybership2", 0.05), ("airship_as500", 0.1)])
def test_y_g_nonzero_gains_the_couplings(name, y_g):
    v = load_vehicle(name)
    s0 = upsilon_structure(v)
    r_g = v.r_g.copy()
    r_g[1] = y_g
    w = v.replace(r_g=r_g)
    s1 = upsilon_structure(w)
    lab = w.labels
    gained = {(lab[c.i], lab[c.j]) for c in s1.couplings if not c.Upsilon_zero} - \
             {(lab[c.i], lab[c.j]) for c in s0.couplings if not c.Upsilon_zero}
    # the terms of y_g in M_RB (Fossen 2011, eq. 3.44) become couplings
    terms_with_y_g = {(lab[i], lab[j]) for i, j in _pairs(w.dof)
                      if any(nm == "y_g" for t in rigid_body_terms(w, i, j) for nm, _ in t.factors)
                      and abs(sum(t.value for t in rigid_body_terms(w, i, j))) > 0}
    assert ("u", "r") in gained and terms_with_y_g <= gained | {(lab[c.i], lab[c.j]) for c in s0.couplings
                                                                 if not c.Upsilon_zero}
    np.testing.assert_array_equal(s1.Upsilon_zero, scaled_zero(w.M, upsilon_oracle(w.M)))
    assert s1.kept > s0.kept
    assert not any(n.startswith("y_g = 0") for n in s1.notes)
    ur = next(c for c in s1.couplings if (c.row, c.col) == ("u", "r"))
    assert ur.cause == "direct" and f"y_g = {y_g:g} m" in format_structure(s1)


def test_fill_in_is_reported_as_fill_in():
    v = fill_in_vehicle()
    assert v.M[0, 2] == 0.0 and v.M[0, 1] != 0.0 and v.M[1, 2] != 0.0
    U = upsilon_oracle(v.M)
    assert not scaled_zero(v.M, U)[0, 2]  # Upsilon[u, r] != 0 although M[u, r] = 0
    s = upsilon_structure(v)
    ur = next(c for c in s.couplings if (c.row, c.col) == ("u", "r"))
    assert ur.cause == "fill-in" and ur.M_zero and not ur.Upsilon_zero and ur.chain == (0, 1, 2)
    assert ur.Upsilon_value == pytest.approx(U[0, 2], rel=1e-12)
    line = next(ln for ln in format_structure(s).splitlines() if ln.startswith("  Upsilon[u, r]"))
    assert "fill-in" in line and "u -> v -> r" in line and "M[u, v] != 0, M[v, r] != 0" in line
    assert "M[u, r] = -m y_g + M_A[u, r] = 0 (y_g = 0, M_A[u, r] = 0)" in line
    # without the added-mass coupling u-v there is no chain: the entry vanishes
    w = fill_in_vehicle(added_mass=[2.0, 10.0, 1.0])
    assert next(c for c in upsilon_structure(w).couplings if (c.row, c.col) == ("u", "r")).cause == "decoupled"


def test_exact_cancellation_is_named():
    """M[u, r] chosen so that (M[:2, :2]^-1 M[:2, r])_u = 0: a chain exists, the terms cancel."""
    v0 = fill_in_vehicle()
    M = v0.M
    m_ur = M[0, 1] * M[1, 2] / M[1, 1]
    A = np.array(v0.added_mass, dtype=float)
    A[0, 2] = A[2, 0] = m_ur
    v = fill_in_vehicle(added_mass=A)
    ur = next(c for c in upsilon_structure(v).couplings if (c.row, c.col) == ("u", "r"))
    assert not ur.M_zero and ur.Upsilon_zero and ur.cause == "cancellation"
    assert abs(upsilon_oracle(v.M)[0, 2]) < 1e-12


def test_diagonal_M_gives_upsilon_identity_and_law_38():
    v = Vehicle(dof=6, mass=5.0, inertia=[1.0, 2.0, 3.0], added_mass=[1, 2, 3, 0.1, 0.2, 0.3],
                linear_damping=np.ones(6), name="diag")
    s = upsilon_structure(v)
    assert s.kept == 0 and s.K_D_kept == 0 and all(c.cause == "decoupled" for c in s.couplings)
    assert any("(38)" in n for n in s.notes)


def test_show_prints_the_structure():
    r = CliRunner().invoke(main, ["show", "cybership2"])
    assert r.exit_code == 0, r.output
    v = load_vehicle("cybership2")
    kept = 3 - int(scaled_zero(v.M, upsilon_oracle(v.M)).sum())
    assert "M = M_RB + M_A" in r.stdout  # the summary is still there
    assert "Upsilon[u, r] = 0: M[u, r] = -m y_g + M_A[u, r] = 0 (y_g = 0, M_A[u, r] = 0), no fill-in" in r.stdout
    assert f"the law keeps {kept} of 3 coupling terms of Upsilon" in r.stdout
    # the README quotes this output: its quoted lines are what `show` prints
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    quoted = [q for q in readme.split("`") if q.startswith(("Upsilon[u, r] = 0:", "the law keeps"))]
    assert len(quoted) == 2 and all(q in r.stdout for q in quoted)


# --------------------------------------------------------------------------- K_i = 1/2 N_i xi_i^2
@pytest.fixture(scope="module")
def case2_run():
    """Case 2: the plant (50 % mass) differs from the controller's model, so 'which M' matters."""
    sc = load_scenario("case2")
    return sc, sc.simulate(dt=0.01, t_final=4.0)


def test_quasi_velocity_energy_sums_to_the_plants_kinetic_energy(case2_run):
    sc, r = case2_run
    K = r.quasi_velocity_energy
    assert K.shape == (len(r.t), 6) and np.all(K >= 0)
    E = np.array([sc.plant.kinetic_energy(nu) for nu in r.nu])
    assert E.max() > 1.0  # the vehicle moves
    np.testing.assert_allclose(K.sum(axis=1), E, rtol=1e-12, atol=1e-12 * E.max())
    xi = np.array([sc.plant.quasi_velocity(nu) for nu in r.nu])
    np.testing.assert_allclose(K, 0.5 * sc.plant.N * xi ** 2, rtol=1e-12, atol=1e-14 * E.max())
    # the controller's model (nominal mass) would give another energy: the plant's decomposition is used
    E_model = np.array([sc.controller.model.kinetic_energy(nu) for nu in r.nu])
    assert np.max(np.abs(E_model - K.sum(axis=1))) > 0.1 * E.max()


def test_quasi_velocity_energy_of_the_verification_path():
    sc = load_scenario("case3")
    r = qv.simulate_ivp(sc.plant, sc.controller, sc.reference, t_final=0.5, dt=0.01, rtol=1e-6, atol=1e-8)
    E = np.array([sc.plant.kinetic_energy(nu) for nu in r.nu])
    np.testing.assert_allclose(r.quasi_velocity_energy.sum(axis=1), E, rtol=1e-12, atol=1e-15)


def test_energy_survives_decimation_and_truncation(case2_run):
    _, r = case2_run
    K = r.quasi_velocity_energy
    np.testing.assert_array_equal(every_kth_sample(r, 7).quasi_velocity_energy,
                                  K[np.r_[np.arange(0, len(r.t), 7), len(r.t) - 1]])
    np.testing.assert_array_equal(r.truncated(10).quasi_velocity_energy, K[:10])


def test_a_result_without_the_plant_has_no_energy():
    k = 3
    z = np.zeros((k, 3))
    r = Result(t=np.arange(k, dtype=float), eta=z, nu=z + 1.0, nu_d=z, tau=z, tau_cmd=z, z=z,
               lyapunov=np.zeros(k))
    with pytest.raises(ArgumentError, match="plant_Upsilon") as exc:
        r.quasi_velocity_energy
    assert "\n" not in str(exc.value)
    assert not any(c.startswith("K1") for c in r.columns())


def _read_csv(path: Path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def test_csv_columns_K1_to_Kn_after_the_old_ones(case2_run, tmp_path):
    _, r = case2_run
    header, data = _read_csv(r.to_csv(tmp_path / "t.csv"))
    old = "t,x,y,z,phi,theta,psi,u,v,w,p,q,r,u_d,v_d,w_d,p_d,q_d,r_d,X,Y,Z,K,M,N,L".split(",")
    assert header == old + [f"K{i}" for i in range(1, 7)]
    np.testing.assert_array_equal(data[:, len(old):], r.quasi_velocity_energy)  # shortest round-trip form
    np.testing.assert_array_equal(data[:, header.index("L")], r.lyapunov)


def test_run_writes_the_energy_figure_and_3dof_columns(tmp_path):
    sc = load_scenario("case1")
    out = tmp_path / "run"
    result, _ = write_run(sc, out, dt=0.05, t_final=2.0)
    blob = (out / "quasi_velocity_energy.png").read_bytes()
    assert blob[:8] == PNG_MAGIC and len(blob) > 1000
    for name in ("desired_velocities.png", "velocity_errors.png", "control.png"):
        assert (out / name).exists()
    header, data = _read_csv(out / "trajectory.csv")
    np.testing.assert_allclose(data[:, header.index("K1"):].sum(axis=1),
                               [sc.plant.kinetic_energy(nu) for nu in result.nu], rtol=1e-12, atol=1e-12)
    # 3 DOF: K1..K3
    from quasivel.control import GVCController
    from quasivel.sim.references import paper39

    v = load_vehicle("cybership2")
    ctrl = GVCController(v, k_D=[5.0] * 3, k_I=[2.0] * 3, Lambda=[1.0] * 3)
    r3 = qv.simulate(v, ctrl, paper39(3), dt=0.01, t_final=1.0)
    header3, _ = _read_csv(r3.to_csv(tmp_path / "p.csv"))
    assert header3[-4:] == ["L", "K1", "K2", "K3"]


def test_paper_writes_the_energy_figure_in_each_case(tmp_path):
    paper(tmp_path / "p", dt=0.05, t_final=1.0, plots=True)
    for case in ("case1", "case2", "case3"):
        assert (tmp_path / "p" / case / "quasi_velocity_energy.png").read_bytes()[:8] == PNG_MAGIC
