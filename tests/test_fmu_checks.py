"""The FMUs check their parameters with the scenario loader's rules, from one table (quasivel.codegen.checks).

For every rule of the table (each gain of each law, ``eta0``, ``nu0``, the limits) a value just
outside its bounds is refused, and a value just inside accepted, by the scenario loader, by the
controller that ``RealTimeLaw`` runs and by the FMU (``fmi2SetReal``: fmi2Error and one logged
line, the Python text of the rule; the old value stays). The condition on several gains, Theorem
1's dissipation on ``k_D``, is checked at ``fmi2ExitInitializationMode`` and never accepts what
the loader refuses.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

import quasivel as qv
from quasivel.codegen import c_law
from quasivel.codegen.checks import GAIN_RULES, LIMIT_RULES, format_value, initial_state_rule
from quasivel.codegen.c_gains import kind_name
from quasivel.codegen.fmu import build_fmu
from quasivel.control import RealTimeLaw
from quasivel.engine import layout
from quasivel.sim.scenario_tables import check_dissipativity
from quasivel.sim.scenarios import scenario_from_dict

import fmpy  # noqa: E402  (the test extra installs it)
from fmpy import read_model_description, simulate_fmu  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,  # noqa: E402
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None,
                                reason="gcc not found on PATH: the FMUs are compiled here (apt-get install gcc)")

KINDS = ("gvc", "slotine_li", "pid", "computed_torque", "smc")
BASE = {"name": "checks", "vehicle": "underwater_250", "dt": 0.01, "t_final": 2.0,
        "eta0": [0.0, 0.0, 1.0, 0.0, 0.1, 0.0], "nu0": [0.1, 0.0, 0.0, 0.0, 0.0, 0.0]}


def _gains(kind) -> dict:
    """The gains of law ``kind`` on case3's vehicle, as a [controller] table (matched to case3's GVC law)."""
    ctrl = qv.load_scenario("case3").controller_for(kind)
    return {g: [float(x) for x in v] for g, v in ctrl.gains.items()}


def _load(kind, gains=None, **options):
    return scenario_from_dict({**BASE, **options, "controller": {"type": kind, **(gains or _gains(kind))}})


class Slave:
    """An FMU instantiated with FMPy's FMU2Slave in initialization mode, its log captured."""

    def __init__(self, path: Path, tmp: Path, name: str):
        md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.start = {v.name: float(v.start) for v in md.modelVariables if v.start is not None}
        self.log: list[str] = []
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg: self.log.append(msg.decode()))
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        self._cb = cb
        self.s = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(path), unzipdir=str(tmp / name)),
                           modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.s.instantiate(callbacks=cb)
        self.s.setupExperiment(startTime=0.0)
        self.s.enterInitializationMode()

    def set(self, values: dict) -> bool:
        """``fmi2SetReal`` of ``{name: value}``: True if accepted, False if refused (fmi2Error)."""
        try:
            self.s.setReal([self.vr[k] for k in values], [float(v) for v in values.values()])
        except FMICallException as exc:
            assert "status 3" in str(exc), exc
            return False
        return True

    def get(self, *names):
        return self.s.getReal([self.vr[k] for k in names])


def _probes(rule):
    """(value, accepted) pairs just around the bounds of ``rule``, and the non-finite values."""
    inf = math.inf
    low_out = rule.lower if rule.strict else float(np.nextafter(rule.lower, -inf))
    low_in = float(np.nextafter(rule.lower, inf)) if rule.strict else rule.lower
    return [(low_out, False), (low_in, True), (rule.upper, True), (float(np.nextafter(rule.upper, inf)), False),
            (math.nan, False), (inf, False), (-inf, False)]


@pytest.fixture(scope="module")
def controllers(tmp_path_factory):
    """The controller FMU of each law kind, built from a loaded scenario."""
    d = tmp_path_factory.mktemp("checks")
    return {kind: build_fmu(_load(kind), "controller", d / f"{kind}.fmu") for kind in KINDS}


def test_the_table_names_the_gains_of_every_law():
    """GAIN_RULES has a rule for each gain the C law tunes, and the gains are the controllers' own."""
    for kind in KINDS:
        sc = _load(kind)
        law = c_law(sc, tunable=True)
        table = GAIN_RULES[kind_name(int(sc.controller.kernel_arrays()[layout.law_fields(6)["kind"]][0]))]
        assert [g for g, _, _ in law.gains] == list(table), kind
        assert [r.name for r in law.gain_rules] == list(table)
        assert set(table) <= set(sc.controller.gains)


@pytest.mark.parametrize("kind", KINDS)
def test_each_gain_rule_is_the_loaders_realtimelaws_and_the_fmus(controllers, kind, tmp_path):
    """Just outside a bound: refused by all three, with the same reason; just inside: accepted by all three."""
    gains = _gains(kind)
    sc = _load(kind, gains)
    fmu = Slave(controllers[kind].path, tmp_path, kind)
    table = {r.name: r for r in c_law(sc, tunable=True).gain_rules}
    checked = 0
    for name, rule in table.items():
        axis = 2
        var = f"{name}_{axis + 1}"
        start = fmu.start[var]
        assert start == gains[name][axis]
        for value, accepted in _probes(rule):
            changed = dict(gains, **{name: [value if i == axis else g for i, g in enumerate(gains[name])]})
            # the scenario loader
            try:
                loaded = _load(kind, changed)
                loader = True
            except qv.ConfigError as exc:
                loader = False
                assert (rule.above if value > rule.upper and math.isfinite(value) else rule.below) in str(exc), exc
            # the controller RealTimeLaw runs (its gains are checked when it is built)
            try:
                ctrl = dataclasses.replace(sc.controller, **{name: np.array(changed[name])})
                RealTimeLaw(ctrl, period=sc.control_period)
                realtime = True
            except qv.QuasivelError as exc:
                realtime = False
                assert rule.below in str(exc) or rule.above in str(exc), exc
            # the FMU
            n_log = len(fmu.log)
            ok = fmu.set({var: value})
            assert (loader, realtime, ok, rule.accepts(value)) == (accepted,) * 4, (kind, var, value)
            if ok:
                assert fmu.log[n_log:] == [] and fmu.get(var) == [value]
                assert loaded.controller.gains[name][axis] == value
                assert fmu.set({var: start})
            else:
                assert fmu.log[n_log:] == [f"{rule.refusal(value, var)}; {var} stays {format_value(start)}"]
                assert fmu.get(var) == [start]  # the old value stays, the instance is usable
            checked += 1
    fmu.s.exitInitializationMode()  # after every refusal, the instance initializes with its gains
    fmu.s.terminate()
    fmu.s.freeInstance()
    assert checked == 7 * len(table)


def test_the_limit_rules_are_the_loaders():
    """tau_max, beta and boundary_layer (compiled into the C, checked by codegen): the loader's rules."""
    gains = _gains("gvc")
    for name, rule in LIMIT_RULES.items():
        for value, accepted in _probes(rule):
            extra = {name: [value] * 6}
            if name == "boundary_layer":
                extra["beta"] = [1.0] * 6
            try:
                _load("gvc", {**gains, **extra})
                loader = True
            except qv.ConfigError as exc:
                loader = False
                assert rule.below in str(exc) or rule.above in str(exc), exc
            assert loader == accepted == rule.accepts(value), (name, value)


@pytest.mark.parametrize("block", ["eta0", "nu0"])
def test_initial_state_rules_are_the_loaders_and_the_plant_fmus(block, tmp_path):
    rule = initial_state_rule(block)
    sc = _load("gvc")
    fmus = {part: Slave(build_fmu(sc, part, tmp_path / f"{part}.fmu").path, tmp_path, part)
            for part in ("plant", "closed-loop")}
    var = f"{block}_1"
    for value, accepted in _probes(rule):
        try:
            _load("gvc", **{block: [value] + BASE[block][1:]})
            loader = True
        except qv.ConfigError as exc:
            loader = False
            assert block in str(exc), exc
        for fmu in fmus.values():
            start = fmu.start[var]
            ok = fmu.set({var: value})
            assert (loader, ok, rule.accepts(value)) == (accepted,) * 3, (block, value)
            if ok:
                assert fmu.set({var: start})
            else:
                assert fmu.log[-1] == f"{rule.refusal(value, var)}; {var} stays {format_value(start)}"
    for fmu in fmus.values():
        fmu.s.freeInstance()


@pytest.mark.parametrize("part", ["controller", "closed-loop"])
def test_the_issue_values_are_refused_and_a_valid_one_changes_the_law(part, tmp_path):
    """Lambda_1 = 0, -1, 1e300, NaN and k_D_1 = 0 (issue 18): fmi2Error and the logged reason, in FMPy too."""
    sc = qv.load_scenario("case3")
    path = build_fmu(sc, part, tmp_path / f"{part}.fmu").path
    fmu = Slave(path, tmp_path, "s")
    for var, value, words in (("Lambda_1", 0.0, "Lambda_1 = 0: must be finite and > 0 (Theorem 1 needs Lambda > 0)"),
                              ("Lambda_1", -1.0, "Lambda_1 = -1: must be finite and > 0"),
                              ("Lambda_1", 1e300, "Lambda_1 = 1e+300: larger than any physical gain (at most 1e+12)"),
                              ("Lambda_1", math.nan, "Lambda_1 = nan: must be finite"),
                              ("k_D_1", 0.0, "k_D_1 = 0: must be finite and > 0 (Theorem 1 needs k_D > 0)")):
        assert not fmu.set({var: value})
        assert fmu.log[-1].startswith(words) and fmu.log[-1].count("\n") == 0, fmu.log[-1]
        with pytest.raises(FMICallException, match="status 3"):  # FMPy's simulate_fmu stops at the refusal
            simulate_fmu(str(path), stop_time=0.01, start_values={var: value})
    # one call with a good value and a bad one changes neither
    before = fmu.get("Lambda_1", "Lambda_2")
    assert not fmu.set({"Lambda_1": 2.0, "Lambda_2": 0.0}) and fmu.get("Lambda_1", "Lambda_2") == before
    # a valid value is accepted and gives the law with that gain
    assert fmu.set({"Lambda_1": 2.0, "k_D_1": 25.0})
    fmu.s.exitInitializationMode()
    changed = dataclasses.replace(sc.controller, Lambda=np.r_[2.0, sc.controller.Lambda[1:]],
                                  k_D=np.r_[25.0, sc.controller.k_D[1:]])
    n = 6
    if part == "controller":
        rng = np.random.default_rng(3)
        eta, nu, nu_d, nu_d_dot = (rng.normal(size=n) * 0.3 for _ in range(4))
        names = {b: [f"{b}_{i + 1}" for i in range(n)] for b in ("eta", "nu", "nu_d", "nu_d_dot", "tau")}
        for b, v in (("eta", eta), ("nu", nu), ("nu_d", nu_d), ("nu_d_dot", nu_d_dot)):
            assert fmu.set(dict(zip(names[b], v)))
        tau = np.array(fmu.get(*names["tau"]))
        want, old = (c(eta, nu, np.zeros(n), nu_d, nu_d_dot).tau for c in (changed, sc.controller))
    else:  # the closed loop's first force: the law at the initial state and nu_d(0)
        tau = np.array(fmu.get(*[f"tau_{i + 1}" for i in range(n)]))
        x0 = np.r_[sc.options["eta0"] or np.zeros(n), sc.options["nu0"] or np.zeros(n)]
        nu_d, nu_d_dot = sc.reference.evaluate(0.0)
        want, old = (c(x0[:n], x0[n:], np.zeros(n), nu_d, nu_d_dot).tau for c in (changed, sc.controller))
    scale = np.max(np.abs(want))
    assert np.max(np.abs(tau - want)) <= 1e-12 * scale and np.max(np.abs(old - want)) > 1e-6 * scale
    fmu.s.terminate()
    fmu.s.freeInstance()


def _indefinite(k_D, coupled=False):
    """Cybership II with a linear damping whose symmetric part is indefinite (v-r coupling 30): Theorem 1
    then needs k_D large enough on the reference's range (the scenario's reference, nu_d = 0.2 m/s).
    ``coupled``: also a quadratic coupling D[r, v] += 3 |v|, so that the FMU cannot take the loader's grid
    for one point and checks Weyl's bound instead."""
    sc = scenario_from_dict({"name": "indefinite", "vehicle": "cybership2", "dt": 0.01, "t_final": 2.0,
                             "reference": {"type": "constant", "values": [0.2, 0.0, 0.0]},
                             "controller": {"type": "gvc", "k_D": [40.0] * 3, "k_I": [5.0] * 3,
                                            "Lambda": [1.5] * 3}})
    D, Dq = sc.plant.linear_damping.copy(), sc.plant.quadratic_damping.copy()
    D[1, 2] = D[2, 1] = 30.0
    if coupled:
        Dq[2, 1] = 3.0
    v = sc.plant.replace(linear_damping=D, quadratic_damping=Dq)
    return dataclasses.replace(sc, plant=v, controller=dataclasses.replace(sc.controller, model=v, k_D=k_D))


def _loader_accepts(sc, k):
    try:
        check_dissipativity(dataclasses.replace(sc.controller, k_D=np.asarray(k, dtype=float)), sc.reference,
                            sc.options["t_final"], None)
        return True
    except qv.ConfigError:
        return False


@pytest.mark.parametrize("coupled", [False, True])
def test_dissipation_is_checked_at_exit_initialization(tmp_path, coupled):
    """Theorem 1's condition on the whole k_D vector: the loader's exactly where its grid is one point;
    else (Weyl's bound) the FMU never accepts what the loader refuses."""
    sc = _indefinite([40.0] * 3, coupled)
    law = c_law(sc, tunable=True)
    rule = law.dissipation
    assert rule.margin0 < 0 < rule.margin and (rule.S is None) == coupled
    # codegen and the FMU generator refuse the scenario's own k_D where the loader does
    with pytest.raises(qv.ConfigError, match="Theorem 1 needs Upsilon"):
        c_law(_indefinite([1.0] * 3, coupled))
    with pytest.raises(qv.ConfigError, match="Theorem 1 needs Upsilon"):
        build_fmu(_indefinite([1.0] * 3, coupled), "controller", tmp_path / "bad.fmu")
    path = build_fmu(sc, "controller", tmp_path / "c.fmu").path
    rng = np.random.default_rng(5)
    cases = [[40.0] * 3, [50.0, 41.0, 45.0], [40.0, 40.0, 1.0], [1.0] * 3, [31.0] * 3, [100.0, 1e-3, 100.0]]
    cases += [list(rng.uniform(0.5, 60.0, 3)) for _ in range(40)]
    counts = {"both": 0, "neither": 0, "loader only": 0}
    for i, k in enumerate(cases):
        fmu = Slave(path, tmp_path, f"d{i}")
        assert fmu.set({f"k_D_{j + 1}": k[j] for j in range(3)})  # one value at a time passes its rule
        try:
            fmu.s.exitInitializationMode()
            ok = True
        except FMICallException:
            ok = False
            assert fmu.log[-1] == f"k_D = ({', '.join(format_value(x) for x in k)}): {rule.why}", fmu.log
        loader = _loader_accepts(sc, k)
        assert ok == rule.accepts(k) and (loader or not ok), (k, ok, loader)
        counts["both" if ok else "loader only" if loader else "neither"] += 1
        fmu.s.freeInstance()
    assert counts["both"] >= 3 and counts["neither"] >= 5, counts
    assert (counts["loader only"] == 0) != coupled, counts  # exact on one point; Weyl's bound refuses more
    print(f"dissipation on an indefinite damping ({'Weyl bound' if coupled else 'one point, exact'}; margin0 = "
          f"{rule.margin0:.4g}, margin = {rule.margin:.4g}): {counts} of {len(cases)} k_D vectors")


def test_dissipation_for_a_dissipative_damping_is_every_positive_k_D(tmp_path):
    """case3's damping dissipates on its reference's range: every k_D > 0 passes, in the loader and the FMU."""
    sc = qv.load_scenario("case3")
    assert c_law(sc, tunable=True).dissipation.margin0 >= 0
    path = build_fmu(sc, "closed-loop", tmp_path / "cl.fmu").path
    for k in ([5e-324] * 6, [1e-3, 1e12, 1.0, 2.0, 3.0, 4.0]):
        fmu = Slave(path, tmp_path, "k")
        assert fmu.set({f"k_D_{j + 1}": k[j] for j in range(6)})
        fmu.s.exitInitializationMode()
        assert fmu.log == [] and _loader_accepts(sc, k)
        fmu.s.freeInstance()


def test_time_checks(tmp_path):
    """A communication step that is not finite and > 0, and a stop time before the start, are refused and logged."""
    path = build_fmu(qv.load_scenario("case3"), "plant", tmp_path / "p.fmu").path
    for h in (math.nan, math.inf, -0.001, 0.0, 1e300):
        fmu = Slave(path, tmp_path, "t")
        fmu.s.exitInitializationMode()
        with pytest.raises(FMICallException, match="status 3"):
            fmu.s.doStep(currentCommunicationPoint=0.0, communicationStepSize=h)
        assert "communication step h = " in fmu.log[-1] and "dt" in fmu.log[-1], fmu.log
        fmu.s.freeInstance()
    md = read_model_description(str(path))
    s = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(path), unzipdir=str(tmp_path / "stop")),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="stop")
    s.instantiate()
    with pytest.raises(FMICallException, match="status 3"):
        s.setupExperiment(startTime=1.0, stopTime=0.5)
    s.freeInstance()
