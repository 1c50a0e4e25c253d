"""The bound beta of (37) (quasivel.studies.robust, `quasivel robust-bound`) and the box grammar it reads.

The oracle of the bound is a brute-force loop over plants and states written with the
per-state methods of Vehicle (M, coriolis, damping, restoring, Upsilon), sharing no code
with the vectorized forms of quasivel.studies.robust.
"""

from __future__ import annotations

import itertools
import tomllib
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import quasivel as qv
from quasivel.studies import robust
from quasivel.studies import sweep as sw
from quasivel.studies import sweep_results as swr
from quasivel.model.uncertainty import (MAX_VERTICES, Interval, Range, UncertaintySpec, load_spec, parse_spec,
                                  spec_from_mapping)

from helpers import builtin_dict, write

VEHICLES = ("airship_as500", "underwater_250", "cybership2")


def _cli(*args):
    from quasivel.cli import main

    return CliRunner().invoke(main, [str(a) for a in args])


def _one_line_error(r, *words):
    assert r.exit_code == 2, (r.exit_code, r.output)
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("quasivel: error: ") and "Traceback" not in r.output, r.output
    for w in words:
        assert str(w) in lines[0], (w, lines[0])


def _delta_oracle(model, plant, Lambda, eta, nu, z, nu_d, nu_d_dot):
    """delta of (37) for one state, from the per-state methods of Vehicle."""
    nu_r = nu_d + Lambda * z
    nu_r_dot = nu_d_dot + Lambda * (nu_d - nu)
    r = ((model.M - plant.M) @ nu_r_dot + (model.coriolis(nu) - plant.coriolis(nu)) @ nu_r
         + (model.damping(nu) - plant.damping(nu)) @ nu_r + model.restoring(eta) - plant.restoring(eta))
    return model.Upsilon.T @ r


def _random_states(rng, n, S):
    eta = rng.normal(0, 0.3, (S, n))
    return eta, rng.normal(0, 1, (S, n)), rng.normal(0, 0.5, (S, n)), rng.normal(0, 1, (S, n)), rng.normal(0, 1, (S, n))


# ----------------------------------------------------------------------------- vectorized forms
@pytest.mark.parametrize("name", VEHICLES)
def test_vectorized_model_terms_match_the_per_state_methods(name):
    v = qv.load_vehicle(name)
    plant = v.scaled(mass=0.7, added_mass=1.3, linear_damping=0.6, quadratic_damping=1.4)
    rng = np.random.default_rng(5)
    eta, nu, z, nu_d, nu_d_dot = _random_states(rng, v.dof, 50)
    b = rng.normal(0, 1, nu.shape)
    Lambda = rng.uniform(0.2, 2.0, v.dof)
    Cb = robust.coriolis_times(v.M, nu, b)
    Db = robust.damping_times(v.linear_damping, v.quadratic_damping, nu, b)
    g = robust.restoring_many(v, eta)
    d = robust.delta_terms(v, plant, Lambda, eta, nu, z, nu_d, nu_d_dot)
    for s in range(len(nu)):
        np.testing.assert_allclose(Cb[s], v.coriolis(nu[s]) @ b[s], rtol=1e-12, atol=1e-12 * np.abs(v.M).max())
        np.testing.assert_allclose(Db[s], v.damping(nu[s]) @ b[s], rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(g[s], v.restoring(eta[s]), rtol=1e-12, atol=1e-9)
        want = _delta_oracle(v, plant, Lambda, eta[s], nu[s], z[s], nu_d[s], nu_d_dot[s])
        np.testing.assert_allclose(d[s], want, rtol=1e-10, atol=1e-10 * np.abs(want).max())
    assert np.abs(d).max() > 0  # a different plant gives a non-zero delta
    assert np.abs(robust.delta_terms(v, v, Lambda, eta, nu, z, nu_d, nu_d_dot)).max() == 0.0  # ... the model none


# ----------------------------------------------------------------------------- the bound vs brute force
def test_bound_on_given_plants_and_states_is_the_brute_force_maximum():
    sc = qv.load_scenario("case2")
    model, Lambda = sc.controller.model, sc.controller.Lambda
    plants = [model.scaled(mass=f, inertia=g) for f, g in ((0.5, 0.5), (0.8, 1.1), (1.1, 0.6))]
    plants.append(model.scaled(added_mass=1.2, quadratic_damping=0.7))
    t = np.array([0.0, 12.5, 33.0, 51.0])
    nu_d, nu_d_dot = sc.reference.evaluate_numpy(t)
    grid = list(itertools.product(range(len(t)), (-0.2, 0.0, 0.3), (-0.1, 0.2), (-0.05, 0.0, 0.08)))
    rows = {k: [] for k in ("eta", "nu", "z", "nu_d", "nu_d_dot")}
    for k, e, zz, ang in grid:
        nu_t = e * np.array([1.0, -0.5, 0.3, 0.2, -0.4, 1.0])
        rows["eta"].append([0, 0, 0, ang, -ang / 2, 0])
        rows["nu"].append(nu_d[k] - nu_t)
        rows["z"].append(zz * np.array([1.0, 1, -1, 0.5, 0.5, -2]))
        rows["nu_d"].append(nu_d[k])
        rows["nu_d_dot"].append(nu_d_dot[k])
    rows = {k: np.array(v) for k, v in rows.items()}
    res = robust.robust_bound(sc, plants=plants, states=rows, safety=1.5)
    brute = np.array([[np.abs(_delta_oracle(model, p, Lambda, *(rows[k][s] for k in rows)))
                       for s in range(len(grid))] for p in plants])  # (plant, state, axis)
    want = brute.max(axis=(0, 1))
    np.testing.assert_allclose(res.delta_max, want, rtol=1e-10)
    np.testing.assert_allclose(res.beta, 1.5 * want, rtol=1e-10)
    assert res.n_plants == len(plants) and res.n_states == len(grid) and res.ball is None and res.spec is None
    for i, w in enumerate(res.worst):  # the plant and state reported are where the maximum is
        p, s = np.unravel_index(np.argmax(brute[:, :, i]), brute.shape[:2])
        assert w.plant == f"plant {p}"
        np.testing.assert_array_equal(w.nu, rows["nu"][s])
        np.testing.assert_array_equal(w.z, rows["z"][s])
        assert abs(_delta_oracle(model, plants[p], Lambda, w.eta, w.nu, w.z, w.nu_d, w.nu_d_dot)[i]) == \
            pytest.approx(w.value, rel=1e-12)


def test_bound_over_the_box_dominates_random_states_of_its_ball():
    """No vertex plant at a random state of the reported ball exceeds the bound; refinement only raises it."""
    sc = qv.load_scenario("case2")
    kw = dict(samples=2, candidates=600, dt=0.02, seed=3)
    coarse = robust.robust_bound(sc, "mass=0.4..1.1", refine=0, **kw)
    fine = robust.robust_bound(sc, "mass=0.4..1.1", refine=2, **kw)
    assert np.all(fine.delta_max >= coarse.delta_max) and fine.n_refined > 0 == coarse.n_refined
    assert fine.n_plants == 4 and fine.spec.around == "model"  # 2 vertices + 2 samples, around the model
    b, model, Lambda = fine.ball, sc.controller.model, sc.controller.Lambda
    rng = np.random.default_rng(11)
    brute = np.zeros(6)
    for f in (0.4, 1.1):
        plant = model.scaled(mass=f)  # the vertex: B = W follows the mass (the airship's B is derived)
        for _ in range(300):
            t = rng.uniform(0, 60.0)
            nu_d, nu_d_dot = sc.reference.evaluate_numpy(t)
            nu_t, z = rng.uniform(-1, 1, 6) * b.nu_tilde, rng.uniform(-1, 1, 6) * b.z
            eta = np.array([0, 0, 0, rng.uniform(*b.phi), rng.uniform(*b.theta), 0])
            brute = np.maximum(brute, np.abs(_delta_oracle(model, plant, Lambda, eta, nu_d - nu_t, z, nu_d, nu_d_dot)))
    assert np.all(brute <= fine.delta_max * (1 + 1e-9)), (brute, fine.delta_max)
    assert np.all(brute > 0.3 * fine.delta_max)  # ... and the bound is not wildly above what is visited
    for w in fine.worst:  # every reported state is inside the ball
        assert np.all(np.abs(w.nu_d - w.nu) <= b.nu_tilde * (1 + 1e-12)) and np.all(np.abs(w.z) <= b.z * (1 + 1e-12))
        assert b.phi[0] <= w.eta[3] <= b.phi[1] and b.theta[0] <= w.eta[4] <= b.theta[1] and 0 <= w.t <= 60


def test_the_default_ball_is_the_margin_times_the_nominal_run():
    sc = qv.load_scenario("case3")
    res = sc.simulate(dt=0.02)
    b = robust.robust_bound(sc, "mass=0.1", samples=0, candidates=50, refine=0, dt=0.02, error_ball=3.0).ball
    np.testing.assert_allclose(b.nu_tilde, 3.0 * np.abs(res.error).max(axis=0))
    np.testing.assert_allclose(b.z, 3.0 * np.abs(res.z).max(axis=0))
    lo, hi = res.eta[:, 4].min(), res.eta[:, 4].max()
    assert b.theta == pytest.approx((0.5 * (lo + hi) - 1.5 * (hi - lo), 0.5 * (lo + hi) + 1.5 * (hi - lo)))
    assert "3 x the envelope" in b.describe()
    given = robust.robust_bound(sc, "mass=0.1", samples=0, candidates=50, refine=0, dt=0.02,
                                error_ball={"nu_tilde": 0.1, "z": [0.2] * 6, "phi": (-0.1, 0.1),
                                            "theta": (0, 0.2)}).ball
    assert np.all(given.nu_tilde == 0.1) and given.theta == (0.0, 0.2) and given.how == "given"


@pytest.mark.parametrize("kwargs, key", [
    ({"safety": 0.9}, "safety"), ({"samples": -1}, "samples"), ({"error_ball": 0.5}, "error_ball"),
    ({"error_ball": {"nu": 1}}, "error_ball.nu"), ({"spec": "mass=0.1:normal"}, "mass"), ({"around": "x"}, "around"),
    ({"error_ball": {"nu_tilde": 0.1, "z": 0.1, "phi": (0, 0), "theta": (0, 2.0)}}, "error_ball.theta"),
])
def test_bad_arguments_are_config_errors_naming_the_key(kwargs, key):
    with pytest.raises(qv.ConfigError) as info:
        robust.robust_bound("case3", **{"samples": 0, "candidates": 10, "refine": 0, "dt": 0.05, **kwargs})
    assert info.value.key == key and "\n" not in str(info.value)


def test_slotine_li_is_refused():
    d = builtin_dict("scenarios", "case1")
    d["controller"]["type"] = "slotine_li"
    sc = qv.sim.scenarios.scenario_from_dict(d)
    with pytest.raises(qv.ConfigError, match="GVC law"):
        robust.robust_bound(sc, "mass=0.1")


# ----------------------------------------------------------------------------- the box
def test_vertices_are_every_combination_of_the_bounds():
    s = parse_spec("mass=0.4..1.1,damping=0.2,r_g=0.01,inertia=0")
    v = s.vertices()
    keys = ["mass", "inertia", "r_g", "linear_damping", "quadratic_damping"]
    want = {(m, 1.0, r, dl, dq) for m in (0.4, 1.1) for r in (-0.01, 0.01) for dl in (0.8, 1.2) for dq in (0.8, 1.2)}
    got = [tuple(x[k] for k in keys) for x in v]
    assert len(got) == 16 == len(set(got)) and set(got) == want  # the zero-width inertia is one value
    assert UncertaintySpec().vertices() == [{}]
    full = UncertaintySpec(**{k: Range(0.1) for k in ("mass", "inertia", "r_g", "r_b", "added_mass",
                                                      "linear_damping", "quadratic_damping", "buoyancy")})
    assert len(full.vertices()) == MAX_VERTICES == 256
    with pytest.raises(qv.ConfigError) as info:
        parse_spec("mass=0.1,added_mass=0.2:normal").vertices()
    assert info.value.key == "added_mass" and "normal range has no bounds" in str(info.value)


def test_a_vertex_applies_one_factor_to_every_entry_of_its_key():
    u = qv.load_vehicle("underwater_250")
    p, params, status = parse_spec("added_mass=0.3,r_g=0.02,mass=0.1").at(
        u, {"added_mass": 0.7, "r_g": -0.02, "mass": 1.1})
    assert status == "ok" and params == {"added_mass": 0.7, "r_g": -0.02, "mass": 1.1}
    np.testing.assert_allclose(p.added_mass, 0.7 * u.added_mass, rtol=1e-15)
    np.testing.assert_allclose(p.r_g, u.r_g - 0.02, rtol=1e-15)
    assert p.mass == pytest.approx(1.1 * u.mass) and p.weight == pytest.approx(1.1 * u.weight)
    assert p.buoyancy == u.buoyancy  # a given B = rho g V is kept
    bad, params, status = UncertaintySpec().at(u, {"added_mass": -5.0})
    assert bad is None and status == "invalid" and "added_mass" in params["reason"]


def test_case2_plant_is_a_point_of_the_box_around_the_model():
    """The paper's Case 2 (W and B halved together, I_g halved) is the point mass = inertia = 0.5 of the box."""
    sc = qv.load_scenario("case2")
    spec = parse_spec("mass=0.4..1.1,inertia=0.4..1.1,around=model")
    assert spec.nominal(sc) is sc.controller.model and spec.with_around("plant").nominal(sc) is sc.plant
    p, _, status = spec.at(spec.nominal(sc), {"mass": 0.5, "inertia": 0.5})
    np.testing.assert_allclose(p.M, sc.plant.M, rtol=1e-14)
    assert p.weight == pytest.approx(sc.plant.weight) and p.buoyancy == pytest.approx(sc.plant.buoyancy)
    assert p.weight == p.buoyancy  # neutrally buoyant, as in the paper


@pytest.mark.parametrize("name", ["airship_as500", "underwater_250"])
def test_a_mass_draw_moves_a_derived_buoyancy_with_the_weight(name):
    v = qv.load_vehicle(name)
    for spec in ("mass=0.3", "mass=0.4..1.1"):
        p, params, status = parse_spec(spec).sample(v, np.random.default_rng(3))
        f = params["mass"]
        assert status == "ok" and f != 1.0 and p.weight == pytest.approx(f * v.weight)
        if v.buoyancy_derived:  # airship: B = W in the file, so B follows W (as Vehicle.scaled)
            assert p.buoyancy == p.weight
        else:  # underwater: B given, kept
            assert p.buoyancy == v.buoyancy
    p, params, _ = parse_spec("mass=0.3,buoyancy=0.1").sample(v, np.random.default_rng(3))
    assert p.buoyancy == pytest.approx(v.buoyancy * params["buoyancy"])  # its own factor when it is uncertain


# ----------------------------------------------------------------------------- the grammar
def test_interval_grammar_cli_and_toml_forms(tmp_path):
    s = parse_spec("mass=0.4..1.1, added_mass=40%..120%,r_g=-0.02..0.05,damping=0.3,around=model")
    assert s.mass == Interval(0.4, 1.1) and s.added_mass == Interval(0.4, 1.2) and s.r_g == Interval(-0.02, 0.05)
    assert s.linear_damping == Range(0.3) and s.around == "model"
    assert parse_spec(s.canonical()) == s and spec_from_mapping(s.table()) == s
    assert "around=model" in s.canonical() and "around the controller's model" in s.describe()
    assert parse_spec("mass=0.4..1.1:uniform") == parse_spec("mass=0.4..1.1")
    p = write(tmp_path / "u.toml", '[uncertainty]\nmass = [0.4, 1.1]\ninertia = { uniform = [0.5, 1] }\n'
                                    'added_mass = "0.9..1.1"\naround = "model"\n')
    t = load_spec(p)
    assert t.mass == Interval(0.4, 1.1) and t.inertia == Interval(0.5, 1.0) and t.added_mass == Interval(0.9, 1.1)
    assert t.around == "model"
    assert parse_spec("mass=0.2").around is None and parse_spec("mass=0.2").canonical() == "mass=0.2:uniform"
    # draws: uniform in [lo, hi], a key's draws independent of the other keys
    nominal = qv.load_vehicle("underwater_250")
    f = [parse_spec("mass=0.4..1.1").sample(nominal, np.random.default_rng([1, i]))[1]["mass"] for i in range(400)]
    assert 0.4 <= min(f) < 0.45 and 1.05 < max(f) <= 1.1
    g = [parse_spec("mass=0.4..1.1,damping=0.3").sample(nominal, np.random.default_rng([1, i]))[1]["mass"]
         for i in range(5)]
    assert g == f[:5]


@pytest.mark.parametrize("text, key, words", [
    ("mass=1.1..0.4", "mass", "low <= high"),
    ("mass=0.4..1.1:normal", "mass", "interval lo..hi is uniform"),
    ("mass=-0.1..1", "mass", "factors must be in [0, 11]"),
    ("r_g=-20..0", "r_g", "within +-10 m"),
    ("inertia=0.4..abc", "inertia", "interval end must be a number"),
    ("around=body", "around", '"plant" or "model"'),
    ("mass=0.1,around=model,around=plant", "around", "given twice"),
])
def test_malformed_intervals_name_the_key(text, key, words):
    with pytest.raises(qv.ConfigError) as info:
        parse_spec(text)
    assert info.value.key == key and words in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("table, key, words", [
    ({"mass": [0.4]}, "uncertainty.mass", "[lo, hi]"),
    ({"mass": {"normal": [0.1, 0.2]}}, "uncertainty.mass.normal", "{ uniform = [lo, hi] }"),
    ({"mass": [0.5, "a"]}, "uncertainty.mass", "finite numbers"),
    ({"mass": [2.0, 1.0]}, "uncertainty.mass", "low <= high"),
    ({"around": 3}, "uncertainty.around", "plant"),
])
def test_malformed_toml_intervals_name_the_key(table, key, words):
    with pytest.raises(qv.ConfigError) as info:
        spec_from_mapping(table, source="f.toml", prefix="uncertainty")
    assert info.value.key == key and words in str(info.value) and str(info.value).startswith("f.toml: ")


# ----------------------------------------------------------------------------- the command
@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("rb") / "deep" / "case2_robust.toml"
    r = _cli("robust-bound", "case2", "--uncertainty", "mass=0.4..1.1", "--samples", 2, "--candidates", 400,
             "--refine", 1, "--dt", 0.02, "--safety", 1.3, "--out", out)
    assert r.exit_code == 0, r.output
    return out, r.output


def test_cli_prints_each_axis_and_writes_the_scenario(written):
    out, output = written
    data = tomllib.loads(out.read_text())
    assert data["name"] == "case2_robust" and data["vehicle"] == "airship_as500"
    assert data["uncertainty"] == {"mass": [0.4, 1.1], "around": "model"}
    assert data["plant"] == builtin_dict("scenarios", "case2")["plant"]  # the rest of the scenario is kept
    beta = data["controller"]["beta"]
    lines = {ln.split(":")[0].strip(): ln for ln in output.splitlines() if ln.startswith("  ")}
    assert list(lines) == ["u", "v", "w", "p", "q", "r"] and len(beta) == 6
    for (lab, line), b in zip(lines.items(), beta):
        printed = float(line.split("max |delta| ")[1].split()[0])
        assert printed * 1.3 <= b <= printed * 1.3 * (1 + 1e-3)  # rounded up, never below
        assert f"beta = {b:.6g}" in line and "nu~ = [" in line
        assert any(w in line for w in ("vertex", "sample", "box corner (mass 0.4)"))
    assert "4 plants" in output and "|nu~| <= [" in output and f"wrote {out}" in output


def test_written_scenario_loads_and_sweeps_over_the_same_box(written, tmp_path):
    out, _ = written
    sc = qv.load_scenario(out)
    np.testing.assert_array_equal(sc.controller.beta, tomllib.loads(out.read_text())["controller"]["beta"])
    assert np.all(sc.controller.beta > 0) and sc.uncertainty.around == "model"
    assert sc.uncertainty == parse_spec("mass=0.4..1.1,around=model")
    s = sw.run_sweep(out, 2, 0, None, tmp_path / "cert.sqlite", dt=0.05, t_final=2.0, progress=False)
    assert "around=model" in swr.read_sweep(s.path).meta["spec"]


def test_cli_rewrites_a_vehicle_path_for_the_new_folder(tmp_path):
    veh = write(tmp_path / "v" / "air.toml", (Path(qv.__file__).parent / "data/vehicles/airship_as500.toml")
                .read_text())
    d = builtin_dict("scenarios", "case2")
    d["vehicle"] = "../v/air.toml"
    src = write(tmp_path / "s" / "sc.toml", d)
    out = tmp_path / "o" / "x" / "out.toml"
    r = _cli("robust-bound", src, "--uncertainty", "mass=0.9..1.1", "--samples", 0, "--candidates", 50,
             "--refine", 0, "--dt", 0.05, "--out", out)
    assert r.exit_code == 0, r.output
    rel = tomllib.loads(out.read_text())["vehicle"]
    assert (out.parent / rel).resolve() == veh.resolve()


def test_cli_errors_are_one_line(tmp_path):
    out = tmp_path / "o.toml"
    base = ("robust-bound", "case3", "--samples", 0, "--candidates", 10, "--dt", 0.05, "--out", out)
    _one_line_error(_cli(*base, "--uncertainty", "mass=0.1:normal"), "--uncertainty: key 'mass'", "no bounds")
    spec = write(tmp_path / "n.toml", "[uncertainty]\nmass = { normal = 0.1 }\n")
    _one_line_error(_cli(*base, "--uncertainty", spec), f"{spec}: key 'uncertainty.mass'", "no bounds")
    d = builtin_dict("scenarios", "case3")
    d["uncertainty"] = {"added_mass": {"normal": 0.1}}
    sc = write(tmp_path / "sc.toml", d)
    _one_line_error(_cli("robust-bound", sc, "--out", out), f"{sc}: key 'uncertainty.added_mass'", "no bounds")
    _one_line_error(_cli(*base, "--uncertainty", "mass=2..1"), "'mass'", "low <= high")
    _one_line_error(_cli(*base, "--error-ball", "nu=abc"), "--error-ball", "'nu'")
    _one_line_error(_cli(*base, "--error-ball", "0.5"), "--error-ball", ">= 1")
    _one_line_error(_cli(*base, "--error-ball", "nu=1,2"), "--error-ball", "1 or 6 numbers")
    _one_line_error(_cli("robust-bound", "case3", "--out", tmp_path), "robust scenario", "is a directory")
    assert not out.exists()


def test_explicit_error_ball_on_the_command_line(tmp_path):
    out = tmp_path / "o.toml"
    r = _cli("robust-bound", "case3", "--uncertainty", "mass=0.1", "--samples", 0, "--candidates", 100,
             "--refine", 0, "--error-ball", "nu=0.1;z=0.2,0.2,0.2,0.1,0.1,0.1;phi=-0.1..0.1;theta=0..0.05",
             "--out", out)
    assert r.exit_code == 0, r.output
    assert "|nu~| <= [0.1, 0.1, 0.1, 0.1, 0.1, 0.1], |z| <= [0.2, 0.2, 0.2, 0.1, 0.1, 0.1]" in r.output
    assert "theta in [0, 0.05] rad (given)" in r.output


# ----------------------------------------------------------------------------- around in the sweep
def test_sweep_around_the_model_draws_around_the_controllers_model(tmp_path):
    sc = qv.load_scenario("case2")
    kw = dict(dt=0.05, t_final=2.0, progress=False)
    plant = sw.run_sweep("case2", 2, 4, "mass=0.1", tmp_path / "p.sqlite", **kw)
    explicit = sw.run_sweep("case2", 2, 4, "mass=0.1", tmp_path / "pe.sqlite", around="plant", **kw)
    model = sw.run_sweep("case2", 2, 4, "mass=0.1", tmp_path / "m.sqlite", around="model", **kw)
    tp, te, tm = (swr.read_sweep(s.path) for s in (plant, explicit, model))
    assert tp.meta["spec"] == te.meta["spec"] == "mass=0.1:uniform"  # the default is stored as before
    assert tm.meta["spec"] == "mass=0.1:uniform,around=model"
    np.testing.assert_array_equal(tp.metrics["final_error"], te.metrics["final_error"])
    assert tp.params == tm.params  # the same draws (factors) ...
    assert not np.array_equal(tp.metrics["final_error"], tm.metrics["final_error"])  # ... of other plants
    # the sweep's run 0 is the model scaled by the drawn factor, as the report re-simulates it
    f = tm.params[0]["mass"]
    want = qv.simulate_closed_loop(sc.controller.model.scaled(mass=f), sc.controller, sc.reference, dt=0.05,
                                   t_final=2.0)
    rerun = swr.rerun(model.path, 0)
    np.testing.assert_allclose(rerun.nu, want.nu, rtol=1e-12, atol=1e-12)
    # the sweep's vectorized batch against a single run: within 1e-11 of the scale (bit for bit on the scalar engine)
    stored = tm.metrics["final_error"][0]
    np.testing.assert_allclose(rerun.error[-1], stored, rtol=1e-11, atol=1e-11 * np.max(np.abs(stored)))
    # the box in a scenario's [uncertainty] table, and --around on the command line
    r = _cli("sweep", "case2", "--samples", "2", "--seed", "4", "--uncertainty",
             "mass=0.1", "--around", "model", "--dt", "0.05", "--t-final", "2",
             "--out", tmp_path / "c.sqlite")
    assert r.exit_code == 0, r.output
    np.testing.assert_array_equal(swr.read_sweep(tmp_path / "c.sqlite").metrics["final_error"],
                                  tm.metrics["final_error"])
    # a file of one box is not resumed around the other vehicle
    with pytest.raises(qv.ConfigError, match="uncertainty SPEC"):
        sw.run_sweep("case2", 2, 4, "mass=0.1", model.path, around="plant", **kw)
    with pytest.raises(qv.ConfigError, match="uncertainty SPEC"):
        sw.run_sweep("case2", 2, 4, "mass=0.1", plant.path, around="model", **kw)
    with pytest.raises(qv.ConfigError) as info:
        sw.run_sweep("case2", 2, 4, "mass=0.1", tmp_path / "x.sqlite", around="body", **kw)
    assert info.value.key == "around"


# ----------------------------------------------------------------------------- the entry-wise box
def _factor_vector(box, params):
    """The factors of a sample (UncertaintySpec.sample's params) in the order of an EntryBox."""
    out = []
    for key, ij in zip(box.keys, box.entries):
        v = params[key]
        if ij is None:
            out.append(v)
        elif isinstance(v[0], list):  # full symmetric matrix of factors, None where the entry is zero
            i, j = ij
            out.append(v[i][j] if v[i][j] is not None else v[j][i])
        else:  # the diagonal of a diagonal matrix
            assert ij[0] == ij[1]
            out.append(v[ij[0]])
    return np.array(out)


@pytest.mark.parametrize("name, text", [
    ("airship_as500", "mass=0.4..1.1,inertia=0.3,added_mass=0.2,quadratic_damping=0.5"),
    ("underwater_250", "mass=0.1,inertia=0.2,added_mass=0.3,damping=0.5,buoyancy=0.05"),
    ("cybership2", "mass=0.2,inertia=0.3,added_mass=0.9..1.2,damping=0.4"),
])
def test_delta_is_affine_in_the_entry_factors_of_the_sampled_plants(name, text):
    """delta of each sampled plant (built by UncertaintySpec.sample) = delta(1) + sum_e G_e (f_e - 1)."""
    from quasivel.studies import robust_terms as rt

    model = qv.load_vehicle(name)
    nominal = model.scaled(added_mass=1.1, linear_damping=0.9) if model.linear_damping.any() else model.scaled(
        added_mass=1.1)
    spec = parse_spec(text)
    box = rt.entry_partials(spec, nominal)
    rows = _random_states(np.random.default_rng(2), model.dof, 20)
    Lambda = np.linspace(0.3, 1.0, model.dof)
    base = rt.delta_terms(model, nominal, Lambda, *rows)
    G = rt._gradients(model, box, Lambda, rows)
    checked = 0
    for i in range(10):
        plant, params, status = spec.sample(nominal, np.random.default_rng([9, i]))
        if plant is None:
            continue
        f = _factor_vector(box, params)
        assert np.all((f >= box.lo - 1e-12) & (f <= box.hi + 1e-12))
        want = rt.delta_terms(model, plant, Lambda, *rows)
        got = base + np.tensordot(f - 1.0, G, axes=1)
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())
        checked += 1
    assert checked >= 5
    assert rt.entry_partials(parse_spec("mass=0.1,r_g=0.01"), nominal) is None  # r_g x mass: not affine


def test_box_maximum_is_the_maximum_over_every_corner():
    """On a box small enough to list its 2^E corners (built as Vehicles), the closed form is their maximum."""
    from quasivel.studies import robust_terms as rt

    model = qv.load_vehicle("cybership2")
    spec = parse_spec("mass=0.8..1.2,inertia=0.1,added_mass=0.3")
    box = rt.entry_partials(spec, model)
    E = len(box.keys)
    assert 4 <= E <= 8
    rows = _random_states(np.random.default_rng(4), 3, 15)
    Lambda = np.array([0.5, 0.5, 1.0])
    value, upper = rt.box_maximum(model, box, Lambda, rows)
    brute = np.zeros((15, 3))
    corners = []
    for pick in itertools.product((0, 1), repeat=E):
        f = np.where(np.array(pick) == 1, box.hi, box.lo)
        F = np.ones((3, 3))
        new = {}
        for key, ij, fe in zip(box.keys, box.entries, f):
            if key == "mass":
                new.update(mass=model.mass * fe, weight=model.weight * fe)
            elif key == "inertia":
                new["inertia"] = model.inertia * fe
            else:
                F[ij[0], ij[1]] = F[ij[1], ij[0]] = fe
        plant = model.replace(added_mass=model.added_mass * F, **new)
        d = np.abs(_delta_oracle(model, plant, Lambda, *(r[0] for r in rows)))  # a spot check of one state
        corners.append((f, plant))
        brute = np.maximum(brute, np.abs(robust.delta_terms(model, plant, Lambda, *rows)))
        assert np.all(d <= value[0] * (1 + 1e-12))
    np.testing.assert_allclose(value, brute, rtol=1e-10)
    # the corner named for a state and axis reaches the maximum there
    one = tuple(r[3:4] for r in rows)
    for axis in range(3):
        named = rt.corner_factors(model, box, Lambda, one, axis, upper[3, axis])
        f = np.array([named[k] if ij is None else named[k][f"{ij[0]},{ij[1]}"] for k, ij in zip(box.keys, box.entries)])
        plant = next(p for fc, p in corners if np.array_equal(fc, f))
        assert abs(robust.delta_terms(model, plant, Lambda, *one)[0, axis]) == pytest.approx(value[3, axis], rel=1e-10)


def test_the_entrywise_box_only_raises_the_bound_and_names_its_corner():
    sc = qv.load_scenario("case3")
    kw = dict(samples=3, candidates=300, refine=1, dt=0.05, seed=1)
    without = robust.robust_bound(sc, "inertia=0.3,added_mass=0.3", entrywise=False, **kw)
    with_box = robust.robust_bound(sc, "inertia=0.3,added_mass=0.3", **kw)
    assert with_box.entrywise and not without.entrywise
    assert np.all(with_box.delta_max >= without.delta_max * (1 - 1e-12))
    corners = [w for w in with_box.worst if w.plant == robust.ENTRYWISE]
    assert corners and all(set(w.factors) == {"inertia", "added_mass"} for w in corners)
    assert not robust.robust_bound(sc, "r_g=0.01", **kw).entrywise  # not affine: vertices and samples only


def test_a_diverging_nominal_run_says_how_to_skip_it(tmp_path):
    from helpers import diverging_scenario

    sc = diverging_scenario(tmp_path)
    r = _cli("robust-bound", sc, "--uncertainty", "mass=0.1", "--samples", 0, "--candidates", 20, "--out",
             tmp_path / "o.toml")
    assert r.exit_code == 3 and len(r.output.strip().splitlines()) == 1, r.output
    assert "sizes the error ball" in r.output and "--error-ball" in r.output
    r = _cli("robust-bound", sc, "--uncertainty", "mass=0.1", "--samples", 0, "--candidates", 20, "--refine", 0,
             "--error-ball", "nu=0.1;z=0.1;phi=-0.1..0.1;theta=-0.1..0.1", "--out", tmp_path / "o.toml")
    assert r.exit_code == 0, r.output
