"""The vehicles of issue 8 (docs/vehicles.md §3.7, §4, §5): every derived number recomputed.

Each test rebuilds a number of ``bluerov2_heavy.toml``, ``hovercraft.toml`` or
``cybership2_published.toml`` from the primary numbers cited in docs/vehicles.md with
formulas written out here (numpy and scipy only, independent of quasivel), and compares
it with the file (read with tomllib) and with the page. The last tests load the files
with ``quasivel.load_vehicle`` and compare its thruster matrix and damping with these
independent forms.
"""

from __future__ import annotations

import re
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "src" / "quasivel" / "data" / "vehicles"
DOC = ROOT / "docs" / "vehicles.md"
G = 9.81
KGF = 9.80665  # N per kgf
RTOL = 1e-5  # files carry 6 significant digits


def load(name: str) -> dict:
    with open(DATA / f"{name}.toml", "rb") as f:
        return tomllib.load(f)


def close(actual, expected, rtol=RTOL, atol=0.0):
    np.testing.assert_allclose(np.asarray(actual, dtype=float), np.asarray(expected, dtype=float),
                               rtol=rtol, atol=atol)


def doc_section(title: str) -> str:
    """The text of the docs/vehicles.md section whose heading starts with ``title``."""
    text = DOC.read_text()
    start = text.index(title)
    nxt = re.search(r"\n## ", text[start + 1:])
    return text[start: start + 1 + nxt.start()] if nxt else text[start:]


def config_matrix(positions, directions, dof=6):
    """Columns [d; r x d] (6 DOF) or [d_x, d_y, x d_y - y d_x] (3 DOF horizontal), written out."""
    cols = []
    for (x, y, z), (dx, dy, dz) in zip(positions, directions):
        if dof == 6:
            cols.append([dx, dy, dz, y * dz - z * dy, z * dx - x * dz, x * dy - y * dx])
        else:
            cols.append([dx, dy, x * dy - y * dx])
    return np.array(cols, dtype=float).T


def pure_axis_limits(T, f_min, f_max):
    """Largest +tau_i and -tau_i with T f = tau_i e_i, f_min <= f <= f_max (LP per axis and sign)."""
    n, k = T.shape
    out = np.zeros((n, 2))
    for i in range(n):
        others = np.delete(T, i, axis=0)
        for s, sign in enumerate((1.0, -1.0)):
            r = linprog(-sign * T[i], A_eq=others, b_eq=np.zeros(n - 1),
                        bounds=list(zip(f_min, f_max)), method="highs")
            assert r.status == 0
            out[i, s] = sign * T[i] @ r.x
    return out


@pytest.mark.parametrize("name", ["bluerov2_heavy", "hovercraft", "cybership2_published", "rexrov"])
def test_every_number_has_a_source_comment(name):
    """Each assignment carries '# unit; source' (or a comment line above it), as the older files."""
    lines = (DATA / f"{name}.toml").read_text().splitlines()
    for i, line in enumerate(lines):
        s = line.strip()
        if not s or s.startswith("#") or s.startswith("[") or "=" not in s:
            continue
        key = s.split("=")[0].strip()
        if key in ("name", "description"):
            continue
        has_trailing = "#" in s and ";" in s.split("#", 1)[1]
        above = lines[i - 1].strip() if i else ""
        assert has_trailing or above.startswith("#"), f"{name}.toml line {i + 1} lacks a source: {line}"


# =============================================================== bluerov2_heavy (doc §4)
# von Benzon et al. (2022), J. Mar. Sci. Eng. 10(12):1898, as transcribed (doc §4.1)
VB22 = {
    "m": 13.5, "V": 0.0134, "I": [0.26, 0.23, 0.37], "r_b": [0.0, 0.0, -0.01],
    "added": [6.36, 7.12, 18.68, 0.189, 0.135, 0.222],
    "lin": [13.7, 0.0, 33.0, 0.0, 0.8, 0.0],
    "quad": [141.0, 217.0, 190.0, 1.19, 0.47, 1.50],
}
# the four-digit transcription (AndreasKing-Goks/0_THESIS BlueROV2_param.m)
VB22_4DIGIT_ADDED = [6.3567, 7.1206, 18.6863, 0.1858, 0.1348, 0.2215]
RHO_FRESH = 1000.0
# Wu (2018) p. 39, rows X, Y, Z, K, M, N; columns thrusters 1-8, as printed
WU_T = np.array([
    [.707, .707, -.707, -.707, 0, 0, 0, 0],
    [-.707, .707, -.707, .707, 0, 0, 0, 0],
    [0, 0, 0, 0, -1, -1, -1, -1],
    [.06, -.06, .06, -.06, -.218, -.218, .218, .218],
    [.06, .06, -.06, -.06, .12, -.12, .12, -.12],
    [-.1888, .1888, .1888, -.1888, 0, 0, 0, 0],
])
T200_FORWARD_KGF, T200_REVERSE_KGF = 5.25, 4.1  # at 16 V, Blue Robotics T200 technical details


def test_bluerov2_rigid_body_added_mass_damping():
    d = load("bluerov2_heavy")
    assert d["dof"] == 6 and d["mass"] == VB22["m"]
    assert d["inertia"] == VB22["I"] and d["r_g"] == [0.0, 0.0, 0.0] and d["r_b"] == VB22["r_b"]
    assert d["added_mass"] == VB22["added"]
    assert d["linear_damping"] == VB22["lin"] and d["quadratic_damping"] == VB22["quad"]
    # the two transcriptions agree within 1.7 % (K_pdot) (doc §4.1)
    rel = np.abs(np.array(VB22["added"]) / np.array(VB22_4DIGIT_ADDED) - 1)
    assert rel.max() == pytest.approx(0.189 / 0.1858 - 1) and 0.017 < rel.max() < 0.018
    assert np.argmax(rel) == 3


def test_bluerov2_weight_and_buoyancy():
    d = load("bluerov2_heavy")
    assert "weight" not in d  # W = m g is derived
    B = RHO_FRESH * G * VB22["V"]
    W = VB22["m"] * G
    close(d["buoyancy"], B)
    close([W, B, B - W], [132.435, 131.454, -0.981])  # doc §4.3
    close(VB22["m"] / VB22["V"], 1007.46)  # the density at which B = W
    close(1025 * G * VB22["V"], 134.740)
    close(1025 * G * VB22["V"] - W, 2.3053, rtol=1e-4)
    close(999.7 * G * VB22["V"], 131.414, rtol=1e-5)
    close(-VB22["r_b"][2] * B, 1.31454)  # restoring moment -z_b B (N m/rad)


def bluerov2_thrusters(d):
    th = d["thrusters"]
    return (np.array([t["position"] for t in th]), np.array([t["direction"] for t in th]),
            np.array([t["f_min"] for t in th]), np.array([t["f_max"] for t in th]))


def test_bluerov2_thruster_layout_reproduces_the_published_matrix():
    d = load("bluerov2_heavy")
    pos, dirs, f_min, f_max = bluerov2_thrusters(d)
    assert len(pos) == 8 and [t["name"] for t in d["thrusters"]] == [f"T{i}" for i in range(1, 9)]
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0, rtol=0, atol=1e-12)
    # the layout of doc §4.6: horizontal at (+-0.156, +-0.111, 0.085) at 45 deg, vertical at (+-0.12, +-0.218, 0)
    np.testing.assert_array_equal(np.abs(pos[:4]), [[0.156, 0.111, 0.085]] * 4)
    np.testing.assert_array_equal(np.abs(pos[4:]), [[0.12, 0.218, 0.0]] * 4)
    np.testing.assert_allclose(np.abs(dirs[:4, :2]), np.sqrt(0.5), rtol=1e-15)
    np.testing.assert_array_equal(dirs[4:], [[0.0, 0.0, -1.0]] * 4)
    T = config_matrix(pos, dirs)
    assert np.linalg.matrix_rank(T) == 6
    # equal to the printed matrix within its rounding (.707 for 1/sqrt(2), .06, .1888)
    diff = np.abs(T - WU_T)
    assert diff.max() < 1.1e-4
    close(diff.max(), np.sqrt(0.5) - 0.707, rtol=1e-6)
    np.testing.assert_array_equal(np.sign(np.round(T, 3)), np.sign(WU_T))  # every sign convention
    close(T[3:, 0], [0.085 * np.sqrt(0.5), 0.085 * np.sqrt(0.5), -0.267 * np.sqrt(0.5)])  # doc §4.6, T1
    close(T[[3, 5], 0], [0.0601, -0.18880], rtol=2e-3)
    # limits from the T200 at 16 V
    close(f_max, T200_FORWARD_KGF * KGF)
    close(f_min, -T200_REVERSE_KGF * KGF)
    close([f_max[0], f_min[0]], [51.4849, -40.2073])
    assert all(t["time_constant"] == 0.05 for t in d["thrusters"])  # the stated assumption
    assert all("rate_limit" not in t for t in d["thrusters"])


def test_bluerov2_tau_max_from_the_thrusters():
    d = load("bluerov2_heavy")
    pos, dirs, f_min, f_max = bluerov2_thrusters(d)
    T = config_matrix(pos, dirs)
    lim = pure_axis_limits(T, f_min, f_max)
    close(lim[:, 0], [129.672, 129.672, 160.829, 35.0607, 19.2995, 34.6225])
    close(lim[:, 1], [129.672, 129.672, 205.940, 35.0607, 19.2995, 34.6225])
    close(d["tau_max"], lim.min(axis=1))
    # the closed forms of doc §4.7
    fm, fM = -f_min[0], f_max[0]
    close(d["tau_max"], [np.sqrt(2) * (fM + fm)] * 2 + [4 * fm, 4 * 0.218 * fm, 4 * 0.12 * fm,
                                                           4 * 0.267 * np.sqrt(0.5) * (fM + fm) / 2])
    # box bounds (other axes free) of the same table
    box_hi = np.sum(np.maximum(T * f_max, T * f_min), axis=1)
    box_lo = np.sum(np.minimum(T * f_max, T * f_min), axis=1)
    close(box_hi, [129.672, 129.672, 160.829, 51.0000, 33.0283, 34.6225])
    close(-box_lo, [129.672, 129.672, 205.940, 51.0000, 33.0283, 34.6225])
    # and every pure wrench at tau_max is attainable (the LP solution satisfies T f = tau)
    for i in range(6):
        r = linprog(np.zeros(8), A_eq=T, b_eq=d["tau_max"][i] * np.eye(6)[i], bounds=list(zip(f_min, f_max)),
                    method="highs")
        assert r.status == 0
        r = linprog(np.zeros(8), A_eq=T, b_eq=1.001 * lim[i, 0] * np.eye(6)[i], bounds=list(zip(f_min, f_max)),
                    method="highs")
        assert r.status == 2  # infeasible beyond it


def test_bluerov2_mass_matrix_doc():
    d = load("bluerov2_heavy")
    M = np.diag([d["mass"]] * 3 + d["inertia"]) + np.diag(d["added_mass"])
    close(np.diag(M), [19.86, 20.62, 32.18, 0.449, 0.365, 0.592], rtol=1e-12)
    close(np.linalg.cond(M), 88.2, rtol=1e-3)
    text = doc_section("## §4")
    for s in ("19.86, 20.62, 32.18, 0.449, 0.365, 0.592", "129.672", "160.829", "35.0607", "19.2995",
              "34.6225", "131.454 N", "132.435 N", "−0.981 N", "51.4849 N", "−40.2073 N", "could not be read"):
        assert s in text, s


# =============================================================== hovercraft (doc §5)
# YingZhaoleo/effinhover simulation/main.m, case 'MVWT'
MVWT = {"m": 5.15, "Iz": 0.047, "Xu": 4.5, "Nr": 0.41, "k_th": 1.0, "l": 0.123, "u_max": 4.5}


def test_hovercraft_parameters():
    d = load("hovercraft")
    p = MVWT
    assert d["dof"] == 3 and d.get("plane", "horizontal") == "horizontal"
    assert d["mass"] == p["m"] and d["inertia"] == p["Iz"] and d["r_g"] == [0.0, 0.0, 0.0]
    assert d["added_mass"] == [0.0, 0.0, 0.0]  # rides on air
    assert d["linear_damping"] == [p["Xu"], p["Xu"], p["Nr"]]  # Y_v = X_u in dynamics.m
    assert "quadratic_damping" not in d and "tau_max" not in d
    close([p["m"] / p["Xu"], p["Iz"] / p["Nr"]], [1.14444, 0.114634])  # doc §5.2


def test_hovercraft_thrusters_and_the_assumed_lateral_one():
    d = load("hovercraft")
    p = MVWT
    th = d["thrusters"]
    assert len(th) == 3
    pos = np.array([t["position"] for t in th])
    dirs = np.array([t["direction"] for t in th])
    T = config_matrix(pos, dirs, dof=3)
    # effinhover's B = k_th [[1, 1], [0, 0], [l, -l]] (left, right) is the fans' part
    close(T[:, :2], p["k_th"] * np.array([[1, 1], [0, 0], [p["l"], -p["l"]]]), rtol=1e-15)
    assert np.linalg.matrix_rank(T[:, :2]) == 2  # underactuated without the assumption
    assert np.linalg.matrix_rank(T) == 3
    np.testing.assert_array_equal(T[:, 2], [0.0, 1.0, 0.0])  # lateral, through the CG
    assert [t["f_min"] for t in th] == [0.0, 0.0, -p["u_max"]]
    assert [t["f_max"] for t in th] == [p["u_max"]] * 3
    assert "ASSUMPTION" in (DATA / "hovercraft.toml").read_text()
    # attainable: surge [0, 9] N, sway +-4.5 N, pure yaw 0 (doc §5.4)
    lim = pure_axis_limits(T, [t["f_min"] for t in th], [t["f_max"] for t in th])
    close(lim, [[9.0, 0.0], [4.5, 4.5], [0.0, 0.0]], atol=1e-9)
    # |N| <= l X: the largest yaw moment with X = 9 N - a, a the other fan
    r = linprog([0, 0, 0, -1], A_eq=[[1, 1, 0, 0], [0, 0, 1, 0], [p["l"], -p["l"], 0, -1]], b_eq=[4.5, 0, 0],
                bounds=[(0, 4.5), (0, 4.5), (-4.5, 4.5), (None, None)], method="highs")
    close(-r.fun, p["l"] * 4.5, rtol=1e-9)
    text = doc_section("## §5")
    for s in ("5.15 kg", "0.047 kg m²", "4.5 N s/m", "0.41 N m s/rad", "0.123", "ASSUMPTION", "1.14444"):
        assert s in text, s


# =============================================================== cybership2_published (doc §3.7)
# Skjetne, Smogeli & Fossen (2004); Fossen (2011) Table 9.2
CS2 = {
    "X_u": -0.72253, "X_uu": -1.32742, "X_uuu": -5.86643,
    "Y_v": -0.88965, "Y_vv": -36.47287, "Y_rv": -0.805, "Y_r": -7.250, "Y_vr": -0.845, "Y_rr": -3.450,
    "N_v": 0.03130, "N_vv": 3.95645, "N_rv": 0.130, "N_r": -1.900, "N_vr": 0.080, "N_rr": -0.750,
}
IDX = {"u": 0, "v": 1, "r": 2}


def skjetne_D(nu):
    """Skjetne et al. (2004) D(nu) in the positive sense, written out entry by entry."""
    u, v, r = np.abs(nu)
    p = CS2
    return -np.array([
        [p["X_u"] + p["X_uu"] * u + p["X_uuu"] * u * u, 0.0, 0.0],
        [0.0, p["Y_v"] + p["Y_vv"] * v + p["Y_rv"] * r, p["Y_r"] + p["Y_vr"] * v + p["Y_rr"] * r],
        [0.0, p["N_v"] + p["N_vv"] * v + p["N_rv"] * r, p["N_r"] + p["N_vr"] * v + p["N_rr"] * r],
    ])


def file_D(d, nu):
    """D(nu) from the file's three parts: D_lin + D_quad[i,j] |nu_j| + value |nu_by|^power."""
    D = np.asarray(d["linear_damping"], dtype=float) + np.asarray(d["quadratic_damping"], dtype=float) * np.abs(nu)
    for t in d["damping_terms"]:
        D[IDX[t["row"]], IDX[t["column"]]] += t["value"] * abs(nu[IDX[t["by"]]]) ** t["power"]
    return D


def test_cybership2_published_is_skjetne_exactly():
    d = load("cybership2_published")
    ref = load("cybership2")
    for key in ("mass", "inertia", "r_g", "added_mass", "dof"):
        assert d[key] == ref[key]  # the same vehicle; only the damping differs
    assert len(d["damping_terms"]) == 5
    rng = np.random.default_rng(3)
    for nu in [np.zeros(3), np.array([1.0, 0.0, 0.0]), *rng.normal(size=(50, 3))]:
        close(file_D(d, nu), skjetne_D(nu), rtol=1e-12, atol=1e-12)
    # every published coefficient appears
    close(np.asarray(d["linear_damping"])[1, 2], -CS2["Y_r"], rtol=1e-15)


def min_sym_eig(D):
    return np.linalg.eigvalsh(0.5 * (D + D.T))[0]


def test_cybership2_published_non_dissipative_region():
    """The numbers of doc §3.7."""
    from scipy.optimize import brentq
    close(min_sym_eig(skjetne_D(np.zeros(3))), -2.24971)
    close(min_sym_eig(skjetne_D(np.array([0.0, 0.0, 1.0]))), -3.11863)
    for r, v_star in [(0.0, 0.142250), (0.5, 0.175124), (1.0, 0.208183)]:
        root = brentq(lambda v: min_sym_eig(skjetne_D(np.array([0.0, v, r]))), 0.0, 1.0)
        close(root, v_star)
        assert min_sym_eig(skjetne_D(np.array([0.0, 1.01 * root, r]))) > 0
        assert min_sym_eig(skjetne_D(np.array([0.0, 0.99 * root, r]))) < 0
    g = np.linspace(-1, 1, 41)
    grid = np.array(np.meshgrid(2 * g, g, g, indexing="ij")).reshape(3, -1).T
    Ds = np.array([skjetne_D(nu) for nu in grid])
    eigs = np.linalg.eigvalsh(0.5 * (Ds + Ds.transpose(0, 2, 1)))[:, 0]
    close(np.mean(eigs < 0), 0.172, rtol=3e-3)
    # with Upsilon of M (doc §3.6): M = Upsilon^-T N Upsilon^-1, Upsilon[v, r] = -M_vr / M_vv
    M = np.array([[25.8, 0, 0], [0, 33.8, 1.0948], [0, 1.0948, 2.76]])
    U = np.eye(3)
    U[1, 2] = -M[1, 2] / M[1, 1]
    close(U[1, 2], -0.03239, rtol=1e-3)
    close(min_sym_eig(U.T @ skjetne_D(np.zeros(3)) @ U), -2.32319)
    UDU = U.T @ Ds @ U
    worst = np.linalg.eigvalsh(0.5 * (UDU + UDU.transpose(0, 2, 1)))[:, 0].min()
    close(worst, -3.22100)
    assert "3.221" in doc_section("### §3.7")


# =============================================================== loaded by quasivel
qv = __import__("quasivel")


def _load(name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a vehicle whose damping is not dissipative everywhere warns
        return qv.load_vehicle(name)


def test_loaded_bluerov2_matches_the_independent_forms():
    d = load("bluerov2_heavy")
    v = _load("bluerov2_heavy")
    pos, dirs, f_min, f_max = bluerov2_thrusters(d)
    close(v.thruster_matrix, config_matrix(pos, dirs), rtol=1e-12, atol=1e-15)
    assert len(v.thrusters) == 8
    close([t.f_max for t in v.thrusters], f_max, rtol=1e-15)
    close(v.weight, VB22["m"] * G)
    close(v.buoyancy, RHO_FRESH * G * VB22["V"])
    close(v.M, np.diag([13.5] * 3 + VB22["I"]) + np.diag(VB22["added"]), rtol=1e-12)
    close(v.N, np.diag(v.M), rtol=1e-12)


def test_loaded_hovercraft():
    v = _load("hovercraft")
    assert v.dof == 3
    close(v.M, np.diag([5.15, 5.15, 0.047]), rtol=1e-12, atol=1e-15)
    close(v.thruster_matrix, [[1, 1, 0], [0, 0, 1], [0.123, -0.123, 0]], rtol=1e-12, atol=1e-15)


def test_loaded_cybership2_published_damping_terms():
    from quasivel.model.dissipativity import DampingWarning

    d = load("cybership2_published")
    with pytest.warns(DampingWarning, match="not dissipative"):  # loaded with a warning, not refused
        v = qv.load_vehicle("cybership2_published")
    rows = sorted(map(tuple, np.asarray(v.damping_terms).tolist()))
    expected = sorted((IDX[t["row"]], IDX[t["column"]], IDX[t["by"]], t["power"], t["value"])
                      for t in d["damping_terms"])
    close(rows, expected, rtol=1e-15)
    close(v.M, _load("cybership2").M, rtol=1e-15)
    rng = np.random.default_rng(5)
    for nu in [np.zeros(3), *rng.normal(size=(20, 3))]:
        close(v.damping(nu), skjetne_D(nu), rtol=1e-12, atol=1e-12)  # the model's D(nu) is Skjetne's
