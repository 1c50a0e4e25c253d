"""The RexROV at full scale (docs/vehicles.md §6): every derived number recomputed from the sources.

The raw numbers below are copied from UUV Simulator (repository ``uuvsimulator/uuv_simulator``, commit
bfb40cb153684a0703173117b6bbf4258e8e71c5): ``uuv_descriptions/urdf/rexrov_base.xacro``,
``rexrov.gazebo.xacro``, ``rexrov_actuators.xacro``, ``common.urdf.xacro`` (d2r), the default fluid
density of ``uuv_gazebo_plugins/src/BuoyantObject.cc`` and ``uuv_thruster_manager/config/rexrov/``
(``thruster_manager.yaml``, ``TAM.yaml``). Each test rebuilds a number of ``rexrov.toml`` from them with
formulas written out here (numpy and scipy only), compares it with the file (read with tomllib) and with
the page; the last tests load the file with ``quasivel.load_vehicle`` and run ``quasivel show rexrov``.
"""

from __future__ import annotations

import re
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog
from helpers import loduha_ravani

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "src" / "quasivel" / "data" / "vehicles"
DOC = ROOT / "docs" / "vehicles.md"
G = 9.81
RTOL = 1e-5  # files and the page carry 6 significant digits

# --------------------------------------------------------------- UUV Simulator, as published (ROS axes)
MASS = 1862.87  # rexrov_base.xacro, "Mass, see p.28 in Berg2012"
INERTIA_URDF = {"ixx": 525.39, "ixy": 1.44, "ixz": 33.41, "iyy": 794.20, "iyz": 2.6, "izz": 691.23}
VOLUME = 1.83826  # rexrov.gazebo.xacro, "Volume, see p.31 in Berg2012"
RHO = 1028.0  # BuoyantObject.cc, fluidDensity default
COB = (0.0, 0.0, 0.3)  # rexrov.gazebo.xacro cob, link frame (z up)
ADDED_MASS = [  # rexrov.gazebo.xacro, "Added mass: see p.28 in Berg2012"
    [779.79, -6.8773, -103.32, 8.5426, -165.54, -7.8033],
    [-6.8773, 1222, 51.29, 409.44, -5.8488, 62.726],
    [-103.32, 51.29, 3659.9, 6.1112, -386.42, 10.774],
    [8.5426, 409.44, 6.1112, 534.9, -10.027, 21.019],
    [-165.54, -5.8488, -386.42, -10.027, 842.69, -1.1162],
    [-7.8033, 62.726, 10.775, 21.019, -1.1162, 224.32],
]
LINEAR = [-74.82, -69.48, -728.4, -268.8, -309.77, -105]  # "see p.31 in Berg2012"
QUADRATIC = [-748.22, -992.53, -1821.01, -672, -774.44, -523.27]  # "see p.30 in Berg2012"
D2R = 0.01745329  # common.urdf.xacro
# rexrov_actuators.xacro: thruster_id -> origin xyz (m), rpy (deg)
THRUSTERS = [
    ((-0.890895, 0.334385, 0.528822), (0, -74.53, -53.21)),
    ((-0.890895, -0.334385, 0.528822), (0, -74.53, 53.21)),
    ((0.890895, 0.334385, 0.528822), (0, -105.47, 53.21)),
    ((0.890895, -0.334385, 0.528822), (0, -105.47, -53.21)),
    ((-0.412125, 0.505415, 0.129), (0, 0, 45)),
    ((-0.412125, -0.505415, 0.129), (0, 0, -45)),
    ((0.412125, 0.505415, 0.129), (0, 0, 135)),
    ((0.412125, -0.505415, 0.129), (0, 0, -135)),
]
DYN_TIME_CONSTANT = 0.05  # rexrov_actuators.xacro
MAX_THRUST = 2000.0  # thruster_manager.yaml
TAM = np.array([  # uuv_thruster_manager/config/rexrov/TAM.yaml (ROS axes), as stored
    [0.15974268848446743, 0.15974268848446743, -0.1597424266785477, -0.1597424266785477,
     0.7071068613706476, 0.7071068613706476, -0.7071065406341925, -0.7071065406341925],
    [-0.2136101154609486, 0.2136101154609486, -0.21360976537047976, 0.21360976537047976,
     0.7071067010024383, -0.7071067010024383, 0.7071070217388206, -0.7071070217388206],
    [0.9637701967007046, 0.9637701967007046, 0.9637703176884092, 0.9637703176884092,
     0.0, 0.0, 0.0, 0.0],
    [0.4352320257020549, -0.4352320257020549, 0.43523188102298654, -0.43523188102298654,
     -0.09121676442931455, 0.09121676442931455, -0.09121680580430785, 0.09121680580430785],
    [0.9430934973994073, 0.9430934973994073, -0.9430934667380183, -0.9430934667380183,
     0.09121678511681354, 0.09121678511681354, -0.09121674374181084, -0.09121674374181084],
    [0.13688862492470316, -0.13688862492470316, -0.1368884005748274, 0.1368884005748274,
     -0.6487987634902757, 0.6487987634902757, 0.6487987335687417, -0.6487987335687417],
])
# ROS (x forward, y left, z up) -> Fossen (x forward, y starboard, z down): negate y and z
FLIP3 = np.array([1.0, -1.0, -1.0])
FLIP6 = np.array([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])


def load(name: str = "rexrov") -> dict:
    with open(DATA / f"{name}.toml", "rb") as f:
        return tomllib.load(f)


def close(actual, expected, rtol=RTOL, atol=0.0):
    np.testing.assert_allclose(np.asarray(actual, dtype=float), np.asarray(expected, dtype=float),
                               rtol=rtol, atol=atol)


def section() -> str:
    """The text of docs/vehicles.md §6."""
    text = DOC.read_text()
    start = text.index("## §6 `rexrov`")
    nxt = re.search(r"\n## ", text[start + 1:])
    return text[start: start + 1 + nxt.start()] if nxt else text[start:]


def inertia_fossen():
    u = INERTIA_URDF
    I_ros = np.array([[u["ixx"], u["ixy"], u["ixz"]], [u["ixy"], u["iyy"], u["iyz"]], [u["ixz"], u["iyz"], u["izz"]]])
    return np.outer(FLIP3, FLIP3) * I_ros  # T3 I T3, T3 = diag(1, -1, -1)


def added_mass_sym():
    A = np.asarray(ADDED_MASS, dtype=float)
    return 0.5 * (A + A.T)  # not axis-converted (doc §2.4, §6.4)


def mass_matrix():
    """M = diag(m I3, I_g) + (A + A^T)/2 (r_g = 0), written out."""
    M = np.zeros((6, 6))
    M[:3, :3] = MASS * np.eye(3)
    M[3:, 3:] = inertia_fossen()
    return M + added_mass_sym()


def thrust_axis_ros(rpy_deg):
    """The joint frame's x axis (the thrust direction, joint axis 1 0 0) after the URDF rotation Rz Ry Rx."""
    r, p, y = (a * D2R for a in rpy_deg)
    Rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    Rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx @ np.array([1.0, 0.0, 0.0])


def source_thrusters():
    """Positions and directions in Fossen axes from the xacro."""
    pos = np.array([xyz for xyz, _ in THRUSTERS]) * FLIP3
    dirs = np.array([thrust_axis_ros(rpy) for _, rpy in THRUSTERS]) * FLIP3
    return pos, dirs


def config_matrix(positions, directions):
    """Columns [d; r x d], written out."""
    cols = [[dx, dy, dz, y * dz - z * dy, z * dx - x * dz, x * dy - y * dx]
            for (x, y, z), (dx, dy, dz) in zip(positions, directions)]
    return np.array(cols, dtype=float).T


def file_thrusters(d):
    th = d["thrusters"]
    return (np.array([t["position"] for t in th]), np.array([t["direction"] for t in th]),
            np.array([t["f_min"] for t in th]), np.array([t["f_max"] for t in th]))


def pure_axis_limits(T, f_min, f_max):
    """Largest +tau_i and -tau_i with T f = tau_i e_i, f_min <= f <= f_max (LP per axis and sign)."""
    n, _ = T.shape
    out = np.zeros((n, 2))
    for i in range(n):
        others = np.delete(T, i, axis=0)
        for s, sign in enumerate((1.0, -1.0)):
            r = linprog(-sign * T[i], A_eq=others, b_eq=np.zeros(n - 1), bounds=list(zip(f_min, f_max)),
                        method="highs")
            assert r.status == 0
            out[i, s] = sign * T[i] @ r.x
    return out


# =============================================================== the file against the sources
def test_the_file_names_its_sources():
    """Every source file and the UUV Simulator commit are named (the per-line '# unit; source' check is
    tests/test_vehicle_sources.py's, as for the other vehicles)."""
    text = (DATA / "rexrov.toml").read_text()
    for s in ("rexrov_base.xacro", "rexrov.gazebo.xacro", "rexrov_actuators.xacro", "thruster_manager.yaml",
              "uuvsimulator/uuv_simulator", "bfb40cb153684a0703173117b6bbf4258e8e71c5"):
        assert s in text, s


def test_rigid_body():
    d = load()
    assert d["name"] == "rexrov" and d["dof"] == 6
    assert d["mass"] == MASS
    I = inertia_fossen()
    np.testing.assert_array_equal(d["inertia"], I)  # exactly the published entries, signs converted
    close(I, [[525.39, -1.44, -33.41], [-1.44, 794.2, 2.6], [-33.41, 2.6, 691.23]], rtol=1e-15)  # doc §6.2
    assert np.linalg.eigvalsh(I)[0] > 0
    assert d["r_g"] == [0.0, 0.0, 0.0]
    np.testing.assert_array_equal(d["r_b"], np.asarray(COB) * FLIP3 + 0.0)
    assert d["r_b"] == [0.0, 0.0, -0.3]


def test_weight_and_buoyancy():
    d = load()
    assert "weight" not in d  # W = m g is derived
    W, B = MASS * G, RHO * G * VOLUME
    close(d["buoyancy"], B)
    close([W, B], [18274.8, 18538.3])  # doc §6.3
    close(B - W, 263.5, rtol=2e-4)
    close((B - W) / W, 0.0144, rtol=2e-3)  # 1.44 %
    close(MASS / VOLUME, 1013.39)  # the density at which B = W
    close(1000 * G * VOLUME, 18033.3)
    close(1000 * G * VOLUME - W, -241.4, rtol=2e-4)
    close(-d["r_b"][2] * B, 5561.48)  # -z_b B (N m/rad)
    # the same numbers as underwater_250's full-scale ones (doc §2.6)
    close([W, B], [18274.8, 18538.3])


def test_added_mass():
    d = load()
    A = np.asarray(ADDED_MASS, dtype=float)
    asym = np.abs(A - A.T)
    assert {tuple(ix) for ix in np.argwhere(asym > 1e-12)} == {(2, 5), (5, 2)}  # 10.774 vs 10.775
    close(asym.max(), 0.001, rtol=1e-9)
    got = np.asarray(d["added_mass"], dtype=float)
    assert got.shape == (6, 6)
    np.testing.assert_array_equal(got, got.T)  # exactly symmetric as written
    close(got, added_mass_sym(), rtol=1e-15)
    assert got[2, 5] == got[5, 2] == 10.7745  # doc §6.4
    mask = asym == 0
    np.testing.assert_array_equal(got[mask], A[mask])  # every other entry as published, no sign change


def test_damping():
    d = load()
    np.testing.assert_array_equal(d["linear_damping"], -np.asarray(LINEAR, dtype=float))
    np.testing.assert_array_equal(d["quadratic_damping"], -np.asarray(QUADRATIC, dtype=float))
    assert min(d["linear_damping"]) > 0 and min(d["quadratic_damping"]) > 0
    assert "damping_terms" not in d


def test_thrusters_reproduce_the_stored_tam():
    d = load()
    pos, dirs, f_min, f_max = file_thrusters(d)
    assert [t["name"] for t in d["thrusters"]] == [f"thruster_{i}" for i in range(8)]
    src_pos, src_dirs = source_thrusters()
    close(pos, src_pos, rtol=0, atol=1e-15)
    close(dirs, src_dirs, rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0, rtol=0, atol=1e-12)
    T = config_matrix(pos, dirs)
    # T = diag(1, -1, -1, 1, -1, -1) TAM (doc §6.6)
    diff = np.abs(T - FLIP6[:, None] * TAM)
    assert diff.max() < 1e-15
    assert np.linalg.matrix_rank(T) == 6
    s = np.linalg.svd(T, compute_uv=False)
    close(s[0] / s[-1], 2.69591)
    # the angles of doc §6.6
    th = -74.53 * D2R
    close([np.cos(th), np.sin(th)], [0.266734, -0.963770])
    close(90 - 74.53, 15.47, rtol=1e-12)
    close(dirs[0], [0.159743, 0.213610, -0.963770])
    close(dirs[4], [0.707107, -0.707107, 0.0], atol=1e-12)
    (x, y, z), (dx, dy, dz) = pos[0], dirs[0]
    close([y * dz, -z * dy, z * dx, -x * dz, x * dy, -y * dx],
          [0.322270, 0.112962, -0.084476, -0.858618, -0.190304, 0.053416], rtol=2e-5)
    close(T[3:, 0], [0.435232, -0.943093, -0.136889])
    # mirrored entries differ by the truncated d2r only
    close(TAM[0, 4], 0.7071068614, rtol=1e-10)
    close(TAM[0, 6], -0.7071065406, rtol=1e-10)
    # the near-vertical thrusters push up (-z), the horizontal ones have no z component
    assert np.all(dirs[:4, 2] < -0.96) and np.all(dirs[4:, 2] == 0.0)
    np.testing.assert_array_equal(-pos[:4, 2], [0.528822] * 4)
    np.testing.assert_array_equal(-pos[4:, 2], [0.129] * 4)
    # limits and dynamics
    np.testing.assert_array_equal(f_max, [MAX_THRUST] * 8)
    np.testing.assert_array_equal(f_min, [-MAX_THRUST] * 8)
    assert all(t["time_constant"] == DYN_TIME_CONSTANT for t in d["thrusters"])
    assert all("rate_limit" not in t for t in d["thrusters"])


def test_rotor_lag_against_thrust_lag():
    """UUV Simulator lags the rotor speed x, thrust = k x|x|: a step from rest reaches 63.2 % at 0.0792 s."""
    tau = DYN_TIME_CONSTANT
    target = 1 - np.exp(-1)
    close(target, 0.632, rtol=1e-3)
    t = -tau * np.log(1 - np.sqrt(target))  # (1 - exp(-t/tau))^2 = 1 - 1/e
    close(t, 0.0792, rtol=1e-3)
    close((1 - np.exp(-t / tau)) ** 2, target, rtol=1e-12)
    # linearized about a non-zero operating point, the thrust has the same time constant
    x0, dx = 1.0, 1e-6
    k = 0.00031
    step = lambda s: k * (x0 + dx * (1 - np.exp(-s / tau))) ** 2  # noqa: E731
    close((step(tau) - step(0)) / (step(50 * tau) - step(0)), target, rtol=1e-5)


def test_tau_max_from_the_thrusters():
    d = load()
    pos, dirs, f_min, f_max = file_thrusters(d)
    T = config_matrix(pos, dirs)
    lim = pure_axis_limits(T, f_min, f_max)
    doc = [5533.25, 5298.70, 7710.16, 3261.41, 7379.89, 6285.50]
    close(lim[:, 0], doc)
    close(lim[:, 1], doc)  # both signs equal by symmetry
    close(d["tau_max"], lim.min(axis=1))
    # rounded down to 6 significant digits, so attainable
    digits = 6 - np.ceil(np.log10(lim.min(axis=1))).astype(int)
    rounded_down = np.floor(lim.min(axis=1) * 10.0**digits) / 10.0**digits
    np.testing.assert_array_equal(d["tau_max"], rounded_down)
    np.testing.assert_array_equal(d["tau_max"], [5533.25, 5298.70, 7710.16, 3261.41, 7379.89, 6285.49])
    assert np.all(np.asarray(d["tau_max"]) <= lim.min(axis=1))
    # the closed forms of doc §6.7, from the magnitudes of the columns
    h, v = np.abs(T[:, 4]), np.abs(T[:, 0])
    close([h[0], h[1], h[3], h[4], h[5]], [0.707107, 0.707107, 0.0912168, 0.0912168, 0.648799])
    close(v, [0.159743, 0.213610, 0.963770, 0.435232, 0.943093, 0.136889])
    f4 = 4 * MAX_THRUST
    close(lim[:, 0], [f4 * (h[0] - h[4] * v[0] / v[4]), f4 * (h[1] - h[3] * v[1] / v[3]), f4 * v[2],
                      f4 * (v[3] - v[1] * h[3] / h[1]), f4 * (v[4] - v[0] * h[4] / h[0]), f4 * (h[5] + v[5])])
    close([f4 * h[0], f4 * h[4], f4 * h[4] * v[0] / v[4]], [5656.85, 729.734, 123.604])  # the surge example
    # box bounds (other axes free)
    box_hi = np.sum(np.maximum(T * f_max, T * f_min), axis=1)
    box_lo = np.sum(np.minimum(T * f_max, T * f_min), axis=1)
    close(box_hi, [6934.79, 7365.73, 7710.16, 4211.59, 8274.48, 6285.50])
    close(-box_lo, box_hi)
    # every pure wrench at tau_max is attainable, 0.1 % beyond it is not
    for i in range(6):
        r = linprog(np.zeros(8), A_eq=T, b_eq=d["tau_max"][i] * np.eye(6)[i], bounds=list(zip(f_min, f_max)),
                    method="highs")
        assert r.status == 0
        r = linprog(np.zeros(8), A_eq=T, b_eq=1.001 * lim[i, 0] * np.eye(6)[i], bounds=list(zip(f_min, f_max)),
                    method="highs")
        assert r.status == 2


def test_mass_matrix_and_decomposition():
    M = mass_matrix()
    close(np.diag(M), [2642.66, 3084.87, 5522.77, 1060.29, 1636.89, 915.55], rtol=1e-12)
    iu = np.triu_indices(6, 1)
    order = np.argsort(-np.abs(M[iu]))[:4]
    assert [(int(iu[0][k]), int(iu[1][k])) for k in order] == [(1, 3), (2, 4), (0, 4), (0, 2)]
    close(M[iu][order], [409.44, -386.42, -165.54, -103.32], rtol=1e-12)
    lam = np.linalg.eigvalsh(M)
    close([lam[0], lam[-1]], [906.143, 5564.57])
    close(lam[-1] / lam[0], 6.141, rtol=1e-4)
    Ups, N = loduha_ravani(M)
    close(N, [2642.66, 3084.85, 5517.89, 1005.91, 1598.45, 913.809])
    close(Ups.T @ M @ Ups, np.diag(N), rtol=0, atol=1e-9 * np.abs(M).max())
    order = np.argsort(-np.abs(Ups[iu]))[:3]
    assert [(int(iu[0][k]), int(iu[1][k])) for k in order] == [(1, 3), (2, 4), (0, 4)]
    close(Ups[iu][order], [-0.132734, 0.0711851, 0.0653908])


def test_underwater_250_is_this_vehicle_froude_scaled():
    """doc §6.8: M_250 = S M S, S = diag(lambda^1.5 I3, lambda^2.5 I3); N_250 = lambda^3, lambda^5 times N."""
    u = load("underwater_250")
    lam = (u["mass"] / MASS) ** (1.0 / 3.0)
    close(lam, 0.511979)
    M250 = np.zeros((6, 6))
    M250[:3, :3] = u["mass"] * np.eye(3)
    M250[3:, 3:] = np.asarray(u["inertia"], dtype=float)
    M250 += np.asarray(u["added_mass"], dtype=float)
    S = np.diag([lam**1.5] * 3 + [lam**2.5] * 3)
    SMS = S @ mass_matrix() @ S
    close(M250, SMS, rtol=RTOL, atol=1e-5 * np.abs(SMS).max())
    Ups, N = loduha_ravani(mass_matrix())
    Ups250, N250 = loduha_ravani(M250)
    close(N250, N * np.diag(S) ** 2, rtol=1e-5)
    close(Ups250, np.linalg.inv(S) @ Ups @ S, rtol=0, atol=1e-5)
    close(N[0] * lam**3, 354.649)
    close(np.linalg.cond(M250), 23.23, rtol=1e-3)


def test_doc_section_quotes_the_numbers():
    text = section()
    for s in ("1862.87 kg", "18274.8 N", "18538.3 N", "263.5 N", "1013.39", "18033.3 N", "5561.48 N m/rad",
              "10.7745", "[[525.39, −1.44, −33.41], [−1.44, 794.2, 2.6], [−33.41, 2.6, 691.23]]",
              "r_b = [0, 0, −0.3] m", "2.5 × 10⁻¹⁶", "2.69591", "f_min = −2000 N, f_max = 2000 N", "0.0792 s",
              "5533.25", "5298.70", "7710.16", "3261.41", "7379.89", "6285.50", "6934.79", "7365.73", "4211.59",
              "8274.48", "6285.4979", "[5533.25, 5298.70, 7710.16, 3261.41, 7379.89,\n6285.49]", "5656.85", "729.734", "123.604",
              "[2642.66, 3084.87, 5522.77, 1060.29, 1636.89, 915.55]", "906.143 … 5564.57", "cond(M) = 6.141",
              "[2642.66, 3084.85, 5517.89, 1005.91, 1598.45, 913.809]", "−0.132734", "0.0711851", "0.0653908",
              "bfb40cb153684a0703173117b6bbf4258e8e71c5", "rexrov_actuators.xacro", "thruster_manager.yaml"):
        assert s in text, s
    for row in ("74.82 | 69.48 | 728.4 | 268.8 | 309.77 | 105", "748.22 | 992.53 | 1821.01 | 672 | 774.44 | 523.27"):
        assert row in text, row
    assert "`rexrov` (§6)" in DOC.read_text()


# =============================================================== loaded by quasivel
def test_loaded_rexrov_matches_the_independent_forms():
    import quasivel as qv

    assert "rexrov" in qv.builtin_vehicles()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # loads without a damping or thruster-layout warning
        v = qv.load_vehicle("rexrov")
    d = load()
    assert v.name == "rexrov" and v.dof == 6
    close(v.M, mass_matrix(), rtol=1e-12, atol=1e-12)
    Ups, N = loduha_ravani(mass_matrix())
    close(v.N, N, rtol=1e-10)
    close(v.Upsilon, Ups, rtol=1e-9, atol=1e-12)
    close(v.weight, MASS * G, rtol=1e-12)
    close(v.buoyancy, d["buoyancy"], rtol=1e-15)
    close(v.r_b, [0.0, 0.0, -0.3], rtol=1e-15)
    close(v.tau_max, d["tau_max"], rtol=1e-15)
    pos, dirs, f_min, f_max = file_thrusters(d)
    close(v.thruster_matrix, FLIP6[:, None] * TAM, rtol=0, atol=1e-15)
    assert len(v.thrusters) == 8
    close([t.f_min for t in v.thrusters], f_min, rtol=1e-15)
    close([t.f_max for t in v.thrusters], f_max, rtol=1e-15)
    close([t.time_constant for t in v.thrusters], [DYN_TIME_CONSTANT] * 8, rtol=1e-15)
    rng = np.random.default_rng(7)
    for nu in [np.zeros(6), *rng.normal(size=(10, 6))]:
        expected = np.diag(-np.asarray(LINEAR, dtype=float) - np.asarray(QUADRATIC, dtype=float) * np.abs(nu))
        close(v.damping(nu), expected, rtol=1e-12, atol=1e-12)


def test_show_rexrov():
    from click.testing import CliRunner

    import quasivel as qv
    from quasivel.cli import main

    r = CliRunner().invoke(main, ["show", "rexrov"])
    assert r.exit_code == 0, r.output
    out = r.stdout
    v = qv.load_vehicle("rexrov")
    for s in ("rexrov", "6 DOF", "M = M_RB + M_A", "Upsilon", "N = ", "thrusters: 8", "positive definite"):
        assert s in out, s
    assert f"{v.M[0, 0]:g}" in out and f"{v.M[2, 2]:g}" in out  # 2642.66, 5522.77
    assert "W = 18274.8 N" in out and "B = 18538.3 N" in out
