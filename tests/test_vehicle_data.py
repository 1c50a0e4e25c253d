"""The built-in vehicle files: every derived number recomputed from its inputs.

Each test rebuilds a number of ``src/quasivel/data/vehicles/*.toml`` from the
inputs cited in ``docs/vehicles.md`` with formulas written out here (numpy only,
independent of quasivel), then compares it with the file (read with tomllib) at
the rounding used in the file (6 significant digits, so rel 1e-5; rel 1e-3 where
the doc says so). The last tests load every file with ``quasivel.load_vehicle``
and check the validated model (M symmetric positive definite, N > 0, damping
positive semi-definite) and the M and N quoted in docs/vehicles.md.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
from helpers import loduha_ravani

DATA = Path(__file__).resolve().parents[1] / "src" / "quasivel" / "data" / "vehicles"
NAMES = ("airship_as500", "underwater_250", "cybership2")
G = 9.81
RTOL = 1e-5  # files carry 6 significant digits


def load(name: str) -> dict:
    with open(DATA / f"{name}.toml", "rb") as f:
        return tomllib.load(f)


def close(actual, expected, rtol=RTOL, atol=0.0):
    np.testing.assert_allclose(np.asarray(actual, dtype=float), np.asarray(expected, dtype=float),
                               rtol=rtol, atol=atol)


def trapezoid(f, x):
    """Trapezoidal rule on a uniform grid."""
    return (x[1] - x[0]) * (f.sum() - 0.5 * (f[0] + f[-1]))


def diag_or_matrix(x, n):
    a = np.asarray(x, dtype=float)
    return np.diag(a) if a.shape == (n,) else a


# =============================================================== airship_as500 (doc §1)
RHO_AIR = 1.225  # kg/m^3
VOLUME = 15.0  # m^3
FINENESS = 4.0  # L/D
NU_AIR = 1.5e-5  # m^2/s
U_REF = 2.0  # m/s
C_DC = 1.2  # cross-flow drag coefficient of a circular cylinder


def spheroid():
    """Semi-axes from V = 4/3 pi a b^2 and a = 4 b."""
    b = (VOLUME / (4.0 / 3.0 * np.pi * FINENESS)) ** (1.0 / 3.0)
    return FINENESS * b, b


def lamb_alpha_beta_integrals(a, b):
    """Lamb (1932) §373 definitions, integrated numerically (independent of the closed forms).

    alpha0 = a b^2 int_0^inf dl / ((a^2+l)^{3/2} (b^2+l)),
    beta0  = a b^2 int_0^inf dl / ((a^2+l)^{1/2} (b^2+l)^2).
    """
    x = np.linspace(-40.0, 40.0, 400001)  # l = exp(x), dl = l dx
    lam = np.exp(x)
    fa = lam / ((a * a + lam) ** 1.5 * (b * b + lam))
    fb = lam / ((a * a + lam) ** 0.5 * (b * b + lam) ** 2)
    return a * b * b * trapezoid(fa, x), a * b * b * trapezoid(fb, x)


def lamb_closed_form(a, b):
    e = np.sqrt(1.0 - (b / a) ** 2)
    lg = np.log((1.0 + e) / (1.0 - e))
    alpha0 = 2.0 * (1.0 - e**2) / e**3 * (0.5 * lg - e)
    beta0 = 1.0 / e**2 - (1.0 - e**2) / (2.0 * e**3) * lg
    return e, alpha0, beta0


def test_airship_geometry_mass_weight():
    d = load("airship_as500")
    a, b = spheroid()
    close([a, b], [3.85515, 0.963787])  # doc §1.2
    close(4.0 / 3.0 * np.pi * a * b * b, VOLUME, rtol=1e-12)
    m = RHO_AIR * VOLUME
    assert d["mass"] == pytest.approx(m, rel=1e-12) == pytest.approx(18.375)  # paper's value
    # W and B are derived (W = m g, B = W: neutrally buoyant), so they follow the mass
    assert "weight" not in d and "buoyancy" not in d
    v = __import__("quasivel").load_vehicle("airship_as500")
    close(v.weight, m * G)
    close(v.buoyancy, RHO_AIR * VOLUME * G)
    assert v.weight == v.buoyancy and v.weight_derived and v.buoyancy_derived
    assert d["r_b"] == [0.0, 0.0, 0.0]
    assert d["r_g"] == [0.0, 0.0, 0.6]


def test_airship_inertia_solid_spheroid():
    d = load("airship_as500")
    a, b = spheroid()
    m = RHO_AIR * VOLUME
    close(d["inertia"], [0.4 * m * b * b, m * (a * a + b * b) / 5.0, m * (a * a + b * b) / 5.0])
    close(d["inertia"], [6.8273, 58.0321, 58.0321])


def test_airship_lamb_k_factors_and_added_mass():
    d = load("airship_as500")
    a, b = spheroid()
    e, alpha0, beta0 = lamb_closed_form(a, b)
    ia, ib = lamb_alpha_beta_integrals(a, b)
    close([alpha0, beta0], [ia, ib], rtol=1e-6)  # closed forms = Lamb's integrals
    close(e, np.sqrt(15.0) / 4.0, rtol=1e-12)
    k1 = alpha0 / (2.0 - alpha0)
    k2 = beta0 / (2.0 - beta0)
    kp = e**4 * (beta0 - alpha0) / ((2.0 - e**2) * (2.0 * e**2 - (2.0 - e**2) * (beta0 - alpha0)))
    close([alpha0, beta0], [0.150814, 0.924593])  # doc §1.5
    close([k1, k2, kp], [0.0815573, 0.859761, 0.607938])
    close([k1, k2, kp], [0.0816, 0.8598, 0.6079], rtol=1e-3)  # the values
    m_f = RHO_AIR * VOLUME  # displaced air
    I_f = m_f * (a * a + b * b) / 5.0  # displaced air, about a transverse axis
    expected = [k1 * m_f, k2 * m_f, k2 * m_f, 0.0, kp * I_f, kp * I_f]
    close(d["added_mass"], expected)
    close(d["added_mass"], [1.50, 15.80, 15.80, 0.0, 35.3, 35.3], rtol=2e-3)  # the values


def test_airship_quadratic_damping():
    d = load("airship_as500")
    a, b = spheroid()
    L, D = 2 * a, 2 * b
    Re = U_REF * L / NU_AIR
    Cf = 0.455 / np.log10(Re) ** 2.58  # Prandtl-Schlichting turbulent flat plate
    CD = Cf * (3.0 * (L / D) + 4.5 * (D / L) ** 0.5 + 21.0 * (D / L) ** 2)  # Hoerner, frontal area
    close([Re, Cf, CD], [1.02804e6, 0.00444775, 0.0692182])  # doc §1.6.1
    X_uu = 0.5 * RHO_AIR * CD * np.pi * b * b
    # cross-flow drag: 1/2 rho C_dc * int D(x) dx and strip theory int D(x) |x|^3 dx, numerically
    x = np.linspace(-a, a, 400001)
    Dx = 2 * b * np.sqrt(np.clip(1 - (x / a) ** 2, 0.0, None))
    Rx = Dx / 2
    area = trapezoid(Dx, x)
    close(area, np.pi * a * b, rtol=1e-6)
    strip = trapezoid(Dx * np.abs(x) ** 3, x)
    close(strip, 8 * b * a**4 / 15, rtol=1e-6)
    Y_vv = 0.5 * RHO_AIR * C_DC * np.pi * a * b
    N_rr = 0.5 * RHO_AIR * C_DC * 8 * b * a**4 / 15
    # roll: skin friction 1/2 rho Cf (p R)^2 on the surface 2 pi R dx, arm R (slender: ds ~ dx)
    roll = trapezoid(2 * np.pi * Rx**4, x)
    close(roll, 32 * np.pi * a * b**4 / 15, rtol=1e-6)
    K_pp = 0.5 * RHO_AIR * Cf * 32 * np.pi * a * b**4 / 15
    close(d["quadratic_damping"], [X_uu, Y_vv, Y_vv, K_pp, N_rr, N_rr])
    close(d["quadratic_damping"], [0.123719, 8.57944, 8.57944, 0.0607323, 83.4508, 83.4508])
    assert d["linear_damping"] == [0.0] * 6


def test_airship_actuator_limits_from_paper():
    assert load("airship_as500")["tau_max"] == [107.0, 13.0, 40.0, 27.0, 267.0, 27.0]


# =============================================================== underwater_250 (doc §2)
# RexROV, UUV Simulator uuv_descriptions/models/rexrov/urdf/rexrov.gazebo.xacro (Berg 2012)
REX_MASS = 1862.87
REX_VOLUME = 1.83826
REX_RHO = 1028.0
REX_COB_UP = 0.3  # m above the CG (ROS z up)
REX_INERTIA_URDF = {"ixx": 525.39, "ixy": 1.44, "ixz": 33.41, "iyy": 794.20, "iyz": 2.6, "izz": 691.23}
REX_ADDED_MASS = [
    [779.79, -6.8773, -103.32, 8.5426, -165.54, -7.8033],
    [-6.8773, 1222, 51.29, 409.44, -5.8488, 62.726],
    [-103.32, 51.29, 3659.9, 6.1112, -386.42, 10.774],
    [8.5426, 409.44, 6.1112, 534.9, -10.027, 21.019],
    [-165.54, -5.8488, -386.42, -10.027, 842.69, -1.1162],
    [-7.8033, 62.726, 10.775, 21.019, -1.1162, 224.32],
]
REX_LINEAR = [-74.82, -69.48, -728.4, -268.8, -309.77, -105]  # X_u sense
REX_QUADRATIC = [-748.22, -992.53, -1821.01, -672, -774.44, -523.27]  # X_|u|u sense
ROT = np.array([0, 0, 0, 1, 1, 1])  # 1 for the angular DOFs (p, q, r)
# ROS (x fwd, y left, z up) -> Fossen (x fwd, y starboard, z down): flip y and z, so
# v, w and their rotations q, r change sign. Applied to the rigid-body inertia only: UUV
# Simulator's HMFossen multiplies the xacro added mass and damping by ToNED(velocity)
# (HydrodynamicModel.cc), so those are in Fossen's axes already (doc §2.4).
FLIP = np.array([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])


def froude(lam, mass_exp, length_exp, time_exp):
    """Froude scaling: length lam, mass lam^3, time lam^(1/2)."""
    return lam ** (3 * mass_exp + length_exp + 0.5 * time_exp)


def rex_lambda():
    return (250.0 / REX_MASS) ** (1.0 / 3.0)


def test_underwater_scale_mass_weight_buoyancy():
    d = load("underwater_250")
    lam = rex_lambda()
    close(lam, 0.511979)
    close(lam, 0.512, rtol=1e-3)
    assert d["mass"] == 250.0
    close(REX_MASS * froude(lam, 1, 0, 0), 250.0, rtol=1e-12)
    assert "weight" not in d  # W = m g is derived and follows the mass; B = rho g V is given
    close(__import__("quasivel").load_vehicle("underwater_250").weight, 250.0 * G)
    close(d["buoyancy"], REX_RHO * G * REX_VOLUME * froude(lam, 0, 3, 0))
    close(d["buoyancy"], 2487.86)
    assert d["r_g"] == [0.0, 0.0, 0.0]
    close(d["r_b"], [0.0, 0.0, -REX_COB_UP * lam], atol=1e-12)


def test_underwater_inertia_tensor():
    d = load("underwater_250")
    lam = rex_lambda()
    u = REX_INERTIA_URDF
    # URDF ixy, ixz, iyz are entries of the inertia tensor (not products of inertia)
    I_ros = np.array([[u["ixx"], u["ixy"], u["ixz"]], [u["ixy"], u["iyy"], u["iyz"]], [u["ixz"], u["iyz"], u["izz"]]])
    s = FLIP[3:]
    I_ned = np.outer(s, s) * I_ros  # = T3 I T3
    expected = I_ned * froude(lam, 1, 2, 0)
    close(d["inertia"], expected)
    close(np.asarray(d["inertia"])[0, 2], -33.41 * lam**5)


def test_underwater_added_mass():
    d = load("underwater_250")
    lam = rex_lambda()
    A = np.asarray(REX_ADDED_MASS, dtype=float)
    asym = np.abs(A - A.T)
    assert asym.max() == pytest.approx(0.001, abs=1e-9)  # entries [2, 5]/[5, 2]: 10.774 vs 10.775
    assert {tuple(ix) for ix in np.argwhere(asym > 1e-12)} == {(2, 5), (5, 2)}
    A_sym = 0.5 * (A + A.T)
    A_ned = A_sym  # already in Fossen's axes: no T A T (doc §2.4)
    # units: kg m^(rot_i + rot_j)
    scale = froude(lam, 1, ROT[:, None] + ROT[None, :], 0)
    expected = A_ned * scale
    got = np.asarray(d["added_mass"], dtype=float)
    close(got, expected, atol=1e-6 * np.abs(expected).max())
    close(np.abs(got[np.abs(expected) > 0.1]), np.abs(expected[np.abs(expected) > 0.1]))
    np.testing.assert_array_equal(got, got.T)  # exactly symmetric as written
    close(got[1, 3], 409.44 * lam**4)
    # the eight coupling pairs that T A T would have flipped (one index in {u, p}, the other in
    # {v, w, q, r}) keep the published sign
    flipped = {(i, j) for i in range(6) for j in range(i + 1, 6) if FLIP[i] * FLIP[j] < 0}
    assert flipped == {(0, 1), (0, 2), (0, 4), (0, 5), (1, 3), (2, 3), (3, 4), (3, 5)}
    for i, j in flipped:
        assert np.sign(got[i, j]) == np.sign(A_sym[i, j]) != 0


def test_underwater_damping():
    d = load("underwater_250")
    lam = rex_lambda()
    # linear: force/velocity = kg/s, moment/rate = kg m^2/s
    lin = -np.asarray(REX_LINEAR) * froude(lam, 1, 2 * ROT, -1)
    # quadratic: force/velocity^2 = kg/m, moment/rate^2 = kg m^2
    quad = -np.asarray(REX_QUADRATIC) * froude(lam, 1, 3 * ROT - 1, 0)
    close(d["linear_damping"], lin)
    close(d["quadratic_damping"], quad)
    close(froude(lam, 1, 0, -1), lam**2.5, rtol=1e-12)
    close(froude(lam, 1, 2, -1), lam**4.5, rtol=1e-12)
    close(froude(lam, 1, -1, 0), lam**2, rtol=1e-12)
    close(froude(lam, 1, 2, 0), lam**5, rtol=1e-12)
    assert "tau_max" not in d


# =============================================================== cybership2 (doc §3)
# Skjetne, Smogeli & Fossen (2004), Modeling, Identification and Control 25(1)
CS2 = {
    "m": 23.8, "I_z": 1.760, "x_g": 0.046,
    "X_udot": -2.0, "Y_vdot": -10.0, "Y_rdot": 0.0, "N_vdot": 0.0, "N_rdot": -1.0,
    "X_u": -0.72253, "X_uu": -1.32742, "X_uuu": -5.86643,
    "Y_v": -0.88965, "Y_vv": -36.47287, "Y_rv": -0.805, "Y_r": -7.250, "Y_vr": -0.845, "Y_rr": -3.450,
    "N_v": 0.03130, "N_vv": 3.95645, "N_rv": 0.130, "N_r": -1.900, "N_vr": 0.080, "N_rr": -0.750,
}


def test_cybership2_mass_and_inertia():
    d = load("cybership2")
    p = CS2
    assert d["mass"] == p["m"]
    assert d["r_g"] == [p["x_g"], 0.0, 0.0]
    # Skjetne's I_z enters M_33 = I_z - N_rdot directly: it is about the body origin.
    close(d["inertia"], p["I_z"] - p["m"] * p["x_g"] ** 2, rtol=1e-12)
    close(d["inertia"], 1.7096392, rtol=1e-12)
    close(d["added_mass"], [-p["X_udot"], -p["Y_vdot"], -p["N_rdot"]], rtol=1e-12)
    assert p["Y_rdot"] == p["N_vdot"] == 0.0
    assert "tau_max" not in d


def test_cybership2_damping_kept_and_omitted():
    d = load("cybership2")
    p = CS2
    full_lin = -np.array([[p["X_u"], 0, 0], [0, p["Y_v"], p["Y_r"]], [0, p["N_v"], p["N_r"]]])
    kept_lin = full_lin.copy()
    kept_lin[1, 2] = 0.0  # Y_r omitted
    close(d["linear_damping"], kept_lin, rtol=1e-12)
    close(d["quadratic_damping"], [-p["X_uu"], -p["Y_vv"], -p["N_rr"]], rtol=1e-12)
    # why Y_r is omitted: with it the symmetric part of D_lin is indefinite (doc §3.4)
    lam_full = np.linalg.eigvalsh(0.5 * (full_lin + full_lin.T))
    close(lam_full[0], -2.24971, rtol=1e-5)
    assert np.linalg.eigvalsh(0.5 * (kept_lin + kept_lin.T))[0] > 0
    # largest -Y_r compatible with a PSD D_lin: ((-Y_r - N_v)/2)^2 <= Y_v N_r
    y_max = 2 * np.sqrt(p["Y_v"] * p["N_r"]) + p["N_v"]
    close(y_max, 2.63156, rtol=1e-5)
    # why Y_|r|r, N_|v|v are omitted although the form D_quad[i,j] |nu_j| could hold them:
    # at v = 0 the symmetric part of D(nu) becomes indefinite for |r| > 0.8845 rad/s.
    Dq = np.diag([-p["X_uu"], -p["Y_vv"], -p["N_rr"]])
    Dq[1, 2], Dq[2, 1] = -p["Y_rr"], -p["N_vv"]

    def min_eig(r):
        D = kept_lin + Dq * np.abs(np.array([0.0, 0.0, r]))[None, :]
        return np.linalg.eigvalsh(0.5 * (D + D.T))[0]

    # boundary: Y_v (N_r + N_rr r) = ((Y_rr r + N_v)/2)^2 (positive sense), solved for r
    c = [-(p["Y_rr"] / 2) ** 2, p["Y_v"] * p["N_rr"] - p["Y_rr"] * p["N_v"] / 2,
         p["Y_v"] * p["N_r"] - (p["N_v"] / 2) ** 2]
    r_star = max(np.roots(c).real)
    close(r_star, 0.884515, rtol=1e-5)
    assert min_eig(0.99 * r_star) > 0 > min_eig(1.01 * r_star)


# =============================================================== loaded models (doc §1.8, §2.7, §3.6)
def rigid_body(m, I_g, r_g):
    """Fossen (2011) eq. 3.44, written out here independently of quasivel."""
    S = np.array([[0, -r_g[2], r_g[1]], [r_g[2], 0, -r_g[0]], [-r_g[1], r_g[0], 0]])
    return np.block([[m * np.eye(3), -m * S], [m * S, I_g - m * S @ S]])


def expected_M(d):
    n = d["dof"]
    if n == 6:
        I_g = diag_or_matrix(d["inertia"], 3)
    else:
        I_g = np.diag([1.0, 1.0, d["inertia"]])
    M = rigid_body(d["mass"], I_g, np.asarray(d["r_g"], dtype=float))
    if n == 3:
        M = M[np.ix_([0, 1, 5], [0, 1, 5])]
    return M + diag_or_matrix(d["added_mass"], n)


# M diagonal and N as quoted in docs/vehicles.md
DOC_M_DIAG = {
    "airship_as500": [19.8736, 34.1731, 34.1731, 13.4423, 99.927, 93.312],
    "underwater_250": [354.649, 413.994, 741.164, 37.2981, 57.5814, 32.2066],
    "cybership2": [25.8, 33.8, 2.76],
}
DOC_N = {
    "airship_as500": [19.8736, 34.1731, 34.1731, 9.8854, 93.8108, 93.312],
    "underwater_250": [354.649, 413.992, 740.509, 35.3853, 56.229, 32.1453],
    "cybership2": [25.8, 33.8, 2.72454],
}


@pytest.mark.parametrize("name", NAMES)
def test_every_number_has_a_source_comment(name):
    """Each assignment line carries '# unit; source', or a comment line sits right above it."""
    lines = (DATA / f"{name}.toml").read_text().splitlines()
    for i, line in enumerate(lines):
        s = line.strip()
        if not s or s.startswith("#") or "=" not in s or s.split("=")[0].strip() in ("name", "description"):
            continue
        if s.split("=")[0].strip().replace("_", "").isalpha():
            has_trailing = "#" in s and ";" in s.split("#", 1)[1]
            above = lines[i - 1].strip() if i else ""
            assert has_trailing or above.startswith("#"), f"{name}.toml line {i + 1} lacks a source: {line}"


@pytest.mark.parametrize("name", NAMES)
def test_load_vehicle_validates(name):
    quasivel = __import__("quasivel")
    d = load(name)
    v = quasivel.load_vehicle(name)
    n = d["dof"]
    assert v.dof == n and v.name == name
    M = expected_M(d)
    close(v.M, M, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(v.M, v.M.T, rtol=0, atol=1e-12)
    assert np.linalg.eigvalsh(M)[0] > 0
    close(np.diag(M), DOC_M_DIAG[name])
    Ups, N = loduha_ravani(M)
    assert np.all(N > 0)
    close(v.N, N, rtol=1e-10)
    close(N, DOC_N[name])
    close(Ups.T @ M @ Ups, np.diag(N), rtol=0, atol=1e-9 * np.abs(M).max())
    for D in (v.linear_damping, v.quadratic_damping):
        assert np.linalg.eigvalsh(0.5 * (D + D.T))[0] >= -1e-12
    close(v.weight, d.get("weight", d["mass"] * G))
    close(v.buoyancy, d.get("buoyancy", v.weight))
    assert set(quasivel.builtin_vehicles()) >= set(NAMES)


def test_airship_coupling_from_cg_offset():
    """z_g = 0.6 m couples surge-pitch and sway-roll in M_RB (doc §1.3)."""
    M = expected_M(load("airship_as500"))
    m = RHO_AIR * VOLUME
    close([M[0, 4], M[4, 0]], [m * 0.6, m * 0.6], rtol=1e-12)
    close([M[1, 3], M[3, 1]], [-m * 0.6, -m * 0.6], rtol=1e-12)
    off = M - np.diag(np.diag(M))
    assert np.count_nonzero(off) == 4


def test_doc_intermediate_numbers():
    """The remaining numbers quoted in docs/vehicles.md, recomputed."""
    a, b = spheroid()
    m = RHO_AIR * VOLUME
    close([2 * a, 2 * b], [7.71029, 1.92757])
    close([np.pi * b * b, np.pi * a * b], [2.91818, 11.6727])
    close([8 * b * a**4 / 15, 32 * np.pi * a * b**4 / 15], [113.538, 22.2932])
    close(1.0 * 2 * b / NU_AIR, 1.29e5, rtol=5e-3)
    close(0.6 * m * G, 108.155)
    close(m * 0.6**2, 6.615, rtol=1e-12)
    lam = rex_lambda()
    close([lam**3, lam**4, lam**5, lam**2.5, lam**4.5, lam**2],
          [0.134202, 0.0687084, 0.0351773, 0.187556, 0.0491628, 0.262123])
    close([REX_MASS * G, REX_RHO * G * REX_VOLUME], [18274.8, 18538.3])
    close(REX_RHO * G * REX_VOLUME * lam**3 - 250 * G, 35.36, rtol=1e-3)
    close(0.001 / 3659.9, 2.73e-7, rtol=1e-3)
    close(0.5 * (10.774 + 10.775), 10.7745, rtol=1e-12)
    p = CS2
    close(p["m"] * p["x_g"], 1.0948, rtol=1e-12)
    close(p["I_z"] + p["m"] * p["x_g"] ** 2 - p["N_rdot"], 2.81036)
    D = -np.array([[p["X_u"], 0, 0], [0, p["Y_v"], 0], [0, p["N_v"], p["N_r"]]])
    close(np.linalg.eigvalsh(0.5 * (D + D.T)), [0.72253, 0.889408, 1.90024])


@pytest.mark.parametrize(
    "name, eig_range, cond, upsilon",
    [
        ("airship_as500", (8.6752, 101.418), 11.69, {(0, 4): -0.554756, (1, 3): 0.322622}),
        ("underwater_250", (31.9821, 742.806), 23.23, {(1, 3): -0.06796, (0, 2): 0.03905, (2, 4): 0.03645}),
        ("cybership2", None, 12.4, {(1, 2): -0.03239}),
    ],
)
def test_doc_eigenvalues_condition_upsilon(name, eig_range, cond, upsilon):
    M = expected_M(load(name))
    lam = np.linalg.eigvalsh(M)
    if eig_range is not None:
        close([lam[0], lam[-1]], eig_range)
    close(lam[-1] / lam[0], cond, rtol=5e-3)
    Ups, _ = loduha_ravani(M)
    for (i, j), val in upsilon.items():
        close(Ups[i, j], val, rtol=5e-4)
    if name == "airship_as500":
        off = Ups - np.eye(6)
        assert np.count_nonzero(np.abs(off) > 1e-14) == 2


def test_doc_underwater_largest_couplings():
    """§2.7 names the four largest couplings of M and the three largest entries of Upsilon."""
    M = expected_M(load("underwater_250"))
    iu = np.triu_indices(6, 1)
    order = np.argsort(-np.abs(M[iu]))[:4]
    assert [(int(iu[0][k]), int(iu[1][k])) for k in order] == [(1, 3), (2, 4), (0, 2), (0, 4)]
    close(M[iu][order], [28.132, -26.5503, -13.8657, -11.374])
    Ups, _ = loduha_ravani(M)
    order = np.argsort(-np.abs(Ups[iu]))[:3]
    assert [(int(iu[0][k]), int(iu[1][k])) for k in order] == [(1, 3), (0, 2), (2, 4)]
