"""Thrusters (model/thrusters.py): the configuration matrix T, the rank check, thrust dynamics, file keys."""

import math

import numpy as np
import pytest

from quasivel.errors import ConfigError
from quasivel.model.thrusters import Actuators, Thruster, thrust_step, thruster_matrix
from quasivel.model.vehicle import Vehicle
from quasivel.model.vehicle_file import vehicle_from_dict

# BlueROV2 Heavy, vectored-6DOF layout: the published configuration matrix (Wu 2018, Flinders
# University PhD thesis, p. 39; ../shared/sources.md), rows X Y Z K M N, columns thrusters 1-8.
PUBLISHED = np.array([
    [.707, .707, -.707, -.707, 0, 0, 0, 0],
    [-.707, .707, -.707, .707, 0, 0, 0, 0],
    [0, 0, 0, 0, -1, -1, -1, -1],
    [.06, -.06, .06, -.06, -.218, -.218, .218, .218],
    [.06, .06, -.06, -.06, .12, -.12, .12, -.12],
    [-.1888, .1888, .1888, -.1888, 0, 0, 0, 0],
])

# Which position and direction gives each column, signs included (body axes x forward, y starboard,
# z down; s = 1/sqrt(2)). Worked out from [d; r x d]: for a horizontal thruster d = (d_x, d_y, 0) at
# (x, y, z) the column is (d_x, d_y, 0, -z d_y, z d_x, x d_y - y d_x), so K and M fix z = 0.085 and the
# sign of d, N fixes x and y; for a vertical one d = (0, 0, -1) (pushing up) gives (0, 0, -1, -y, x, 0).
#   T1 (0.156, 0.111, 0.085)   d = ( s, -s, 0)   front right, horizontal
#   T2 (0.156, -0.111, 0.085)  d = ( s,  s, 0)   front left, horizontal
#   T3 (-0.156, 0.111, 0.085)  d = (-s, -s, 0)   rear right, horizontal
#   T4 (-0.156, -0.111, 0.085) d = (-s,  s, 0)   rear left, horizontal
#   T5 (0.12, 0.218, 0)        d = (0, 0, -1)    front right, vertical
#   T6 (-0.12, 0.218, 0)       d = (0, 0, -1)    rear right, vertical
#   T7 (0.12, -0.218, 0)       d = (0, 0, -1)    front left, vertical
#   T8 (-0.12, -0.218, 0)      d = (0, 0, -1)    rear left, vertical
S = 1 / math.sqrt(2)
BLUEROV2 = [
    ((0.156, 0.111, 0.085), (S, -S, 0)),
    ((0.156, -0.111, 0.085), (S, S, 0)),
    ((-0.156, 0.111, 0.085), (-S, -S, 0)),
    ((-0.156, -0.111, 0.085), (-S, S, 0)),
    ((0.12, 0.218, 0.0), (0, 0, -1)),
    ((-0.12, 0.218, 0.0), (0, 0, -1)),
    ((0.12, -0.218, 0.0), (0, 0, -1)),
    ((-0.12, -0.218, 0.0), (0, 0, -1)),
]


def _thrusters(layout=BLUEROV2, f_min=-40.2, f_max=51.5):
    return tuple(Thruster(position=p, direction=d, f_min=f_min, f_max=f_max, name=f"T{i + 1}")
                 for i, (p, d) in enumerate(layout))


def _rov(**kw):
    """A BlueROV2-like 6-DOF body (von Benzon et al. 2022 numbers; only the thrusters matter here)."""
    base = dict(dof=6, mass=13.5, inertia=[0.26, 0.23, 0.37], added_mass=[6.36, 7.12, 18.68, 0.189, 0.135, 0.222],
                linear_damping=[13.7, 0, 33.0, 0, 0.8, 0], quadratic_damping=[141, 217, 190, 1.19, 0.47, 1.50],
                r_b=[0, 0, -0.01])
    return Vehicle(**{**base, **kw})


def test_bluerov2_matrix_from_positions_and_directions_is_the_published_one():
    T = thruster_matrix(_thrusters(), 6)
    assert T.shape == (6, 8)
    # the published entries are rounded to 3 significant digits (.707, .06, .1888)
    np.testing.assert_allclose(T, PUBLISHED, atol=6e-4, rtol=0)
    # and exactly the cross product written out for one column (a planted sign error fails here)
    r, d = np.array(BLUEROV2[0][0]), np.array(BLUEROV2[0][1])
    col = [d[0], d[1], d[2], r[1] * d[2] - r[2] * d[1], r[2] * d[0] - r[0] * d[2], r[0] * d[1] - r[1] * d[0]]
    np.testing.assert_allclose(T[:, 0], col, rtol=1e-15)
    v = _rov(thrusters=_thrusters())
    np.testing.assert_array_equal(v.thruster_matrix, T)
    assert np.linalg.matrix_rank(v.thruster_matrix) == 6


def test_planar_columns_are_rows_of_the_6dof_column():
    rng = np.random.default_rng(5)
    ts = []
    for _ in range(5):
        d = rng.normal(size=3)
        ts.append(Thruster(position=rng.normal(size=3), direction=d / np.linalg.norm(d), f_min=-1, f_max=1))
    T6 = thruster_matrix(ts, 6)
    T_h = thruster_matrix(ts, 3, "horizontal")
    T_v = thruster_matrix(ts, 3, "vertical")
    np.testing.assert_array_equal(T_h, T6[[0, 1, 5]])
    np.testing.assert_array_equal(T_v, T6[[0, 2, 4]])
    # the formulas of the contract, written out
    for t, ch, cv in zip(ts, T_h.T, T_v.T):
        (x, y, z), (dx, dy, dz) = t.position, t.direction
        np.testing.assert_allclose(ch, [dx, dy, x * dy - y * dx], rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(cv, [dx, dz, z * dx - x * dz], rtol=1e-14, atol=1e-15)
    assert thruster_matrix((), 3).shape == (3, 0) and thruster_matrix((), 6).shape == (6, 0)
    assert thruster_matrix(ts, 3).shape == (3, 5)  # None: horizontal


def _file(thrusters, **extra):
    d = dict(dof=3, mass=5.15, inertia=0.047, added_mass=[0, 0, 0], linear_damping=[4.5, 4.5, 0.41],
             thrusters=thrusters)
    d.update(extra)
    return d


def test_rank_deficient_thrusters_are_refused_with_the_rank():
    along_x = [dict(position=[0.0, y, 0.0], direction=[1.0, 0.0, 0.0], f_min=-4.5, f_max=4.5)
               for y in (-0.2, -0.1, 0.1, 0.2)]
    with pytest.raises(ConfigError) as e:
        vehicle_from_dict(_file(along_x), source="hover.toml")
    assert str(e.value) == ("hover.toml: key 'thrusters': the 4 thrusters span only rank 2 of the 3 degrees of "
                            "freedom (u, v, r); a fully actuated vehicle needs rank 3")
    lateral = along_x[:2] + [dict(position=[0.1, 0.0, 0.0], direction=[0.0, 1.0, 0.0], f_min=-2.0, f_max=2.0)]
    v = vehicle_from_dict(_file(lateral), source="hover.toml")
    assert [t.name for t in v.thrusters] == ["T1", "T2", "T3"]
    assert v.thrusters[0].rate_limit == math.inf and v.thrusters[0].time_constant == 0.0
    assert np.linalg.matrix_rank(v.thruster_matrix) == 3


@pytest.mark.parametrize("bad, key, words", [
    (dict(direction=[1.0, 0.1, 0.0]), "thrusters[1].direction", "unit vector"),
    (dict(direction=[1.0, 0.0]), "thrusters[1].direction", "3 finite numbers"),
    (dict(f_min=5.0, f_max=5.0), "thrusters[1].f_max", "f_min < f_max"),
    (dict(time_constant=-0.1), "thrusters[1].time_constant", ">= 0"),
    (dict(rate_limit=0.0), "thrusters[1].rate_limit", "> 0"),
    (dict(position=[1e5, 0.0, 0.0]), "thrusters[1].position", "beyond any physical vehicle"),
    (dict(colour="red"), "thrusters[1].colour", "unknown key"),
])
def test_bad_thruster_keys_are_one_line_errors_naming_file_and_key(bad, key, words):
    ts = [dict(position=[0.0, y, 0.0], direction=[1.0, 0.0, 0.0], f_min=-4.5, f_max=4.5) for y in (-0.1, 0.1)]
    ts.append(dict(position=[0.1, 0.0, 0.0], direction=[0.0, 1.0, 0.0], f_min=-2.0, f_max=2.0))
    ts[1].update(bad)
    with pytest.raises(ConfigError) as e:
        vehicle_from_dict(_file(ts), source="hover.toml")
    msg = str(e.value)
    assert msg.startswith(f"hover.toml: key '{key}': ") and words in msg and "\n" not in msg


def test_thrust_step_lag_is_the_exact_solution_of_the_first_order_lag():
    # T_c f_dot = f_cmd - f with f_cmd held: f(t) = f_cmd + (f0 - f_cmd) exp(-t / T_c)
    f0, f_cmd, T_c, dt = np.array([0.0, 10.0]), np.array([20.0, -5.0]), np.array([0.05, 0.2]), 1e-3
    f = f0.copy()
    for _ in range(100):
        f = thrust_step(f, f_cmd, dt, T_c, math.inf, -50.0, 50.0)
    np.testing.assert_allclose(f, f_cmd + (f0 - f_cmd) * np.exp(-0.1 / T_c), rtol=1e-12)
    # no lag: the command at once
    np.testing.assert_array_equal(thrust_step(f0, f_cmd, dt, 0.0, math.inf, -50.0, 50.0), f_cmd)


def test_thrust_step_rate_limit_then_bounds():
    f = np.array([0.0, 0.0, 40.0])
    out = thrust_step(f, np.array([30.0, -30.0, 100.0]), 0.01, 0.0, 500.0, -40.0, 45.0)
    # rate limit: |change| <= 500 N/s * 0.01 s = 5 N; then the bound 45 N
    np.testing.assert_array_equal(out, [5.0, -5.0, 45.0])
    # per-thruster limits as arrays; a change within the limit is the lagged value exactly
    out = thrust_step(f, np.array([1.0, -30.0, 41.0]), 0.01, 0.0, np.array([500.0, 100.0, 500.0]),
                      np.array([-40.0, -40.0, -40.0]), np.array([50.0, 50.0, 40.5]))
    np.testing.assert_array_equal(out, [1.0, -1.0, 40.5])


def test_actuators_validate_their_keys():
    a = Actuators()
    assert a.allocation is True and a.method == "qp" and a.weights is None
    assert Actuators(method="pinv", weights=[1.0, 2.0]).weights.tolist() == [1.0, 2.0]
    for kw, key in ((dict(method="lsq"), "method"), (dict(weights=[1.0, 0.0]), "weights"),
                    (dict(allocation="yes"), "allocation")):
        with pytest.raises(ConfigError) as e:
            Actuators(**kw)
        assert e.value.key == key


def test_thrusters_survive_replace_scaled_and_planar():
    v = _rov(thrusters=_thrusters())
    w = v.scaled(mass=1.1, weight=1.1)
    assert w.thrusters == v.thrusters
    np.testing.assert_array_equal(w.thruster_matrix, v.thruster_matrix)
    for plane, rows in (("horizontal", [0, 1, 5]), ("vertical", [0, 2, 4])):
        p = v.planar(plane)
        np.testing.assert_array_equal(p.thruster_matrix, v.thruster_matrix[rows])
        assert len(p.thrusters) == 8


def test_a_scenario_plant_override_takes_thruster_and_damping_tables():
    from quasivel import _config
    from quasivel.sim.scenarios import scenario_from_dict

    path = _config.builtin_path("scenarios", "case1")  # a 6-DOF vehicle
    d = _config.read_toml(path)
    d.setdefault("plant", {})["thrusters"] = [dict(position=list(p), direction=list(t), f_min=-40.2, f_max=51.5)
                                              for p, t in BLUEROV2]
    d["plant"]["damping_terms"] = [dict(row="v", column="v", by="r", power=1, value=0.8)]
    sc = scenario_from_dict(d, source=str(path))
    np.testing.assert_allclose(sc.plant.thruster_matrix, PUBLISHED, atol=6e-4)
    assert [t.name for t in sc.plant.thrusters] == [f"T{i}" for i in range(1, 9)]
    np.testing.assert_array_equal(sc.plant.damping_terms, [[1, 1, 5, 1, 0.8]])
    d["plant"]["thrusters"] = d["plant"]["thrusters"][:3]
    with pytest.raises(ConfigError) as e:
        scenario_from_dict(d, source="s.toml")
    assert str(e.value).startswith("s.toml: key 'plant.thrusters': the 3 thrusters span only rank 3 of the 6")
    # Vehicle.replace takes the same tables
    v = _rov().replace(thrusters=[dict(position=list(p), direction=list(t), f_min=-1.0, f_max=1.0)
                                  for p, t in BLUEROV2])
    assert len(v.thrusters) == 8 and v.thrusters[7].name == "T8"


def test_the_allocation_residual_is_what_the_allocation_alone_could_not_deliver():
    """Issue 17: thruster saturation has its own figure: the fraction of the time a thruster is at a
    bound and max |tau_cmd - T f_cmd| (the allocation; the lag is not in it), from the vehicle's T."""
    import dataclasses

    import quasivel as qv
    from quasivel.sim.references import constant

    sc = qv.load_scenario("bluerov2_current")
    T = qv.load_vehicle("bluerov2_heavy").thruster_matrix
    easy = sc.simulate(t_final=10.0)
    hard = dataclasses.replace(sc, reference=constant([1.5, 0.0, 0.0, 0.0, 0.0, 0.0])).simulate(t_final=10.0)
    for r in (easy, hard):
        s = r.thruster_summary()
        gap = np.abs(r.tau_cmd - r.thrust_cmd @ T.T).max(axis=0)
        assert list(s["allocation_residual"]) == list(r.tau_labels)
        np.testing.assert_allclose(list(s["allocation_residual"].values()), gap, rtol=0, atol=1e-9)
    assert max(easy.thruster_summary()["allocation_residual"].values()) < 1e-9  # the QP delivers it exactly
    s = hard.thruster_summary()
    assert s["allocation_residual"]["X"] > 1.0 and s["thruster_saturated_fraction"] > 0.1
