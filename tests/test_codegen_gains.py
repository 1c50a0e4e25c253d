"""The tunable C law (``c_law(..., tunable=True)``, the FMUs' gain parameters): ``qv_law_set_gain``.

Unchanged, the tunable law is the constant law to the bit; with a gain changed by
``qv_law_set_gain`` it is the Python law of the controller rebuilt with that gain (its own
derivation of K_D from k_D), step by step to 1e-12 (tests/test_codegen.py's oracle).
"""

from __future__ import annotations

import ctypes
import dataclasses

import numpy as np
import pytest
from test_codegen import KINDS, CLaw, _compare, _inputs, _scenario

from quasivel.codegen import c_law, write_c_law


def _tunable(tmp_path, sc, kind) -> CLaw:
    law = c_law(sc, kind, tunable=True)
    tmp_path.mkdir(parents=True, exist_ok=True)
    (tmp_path / "qv_law.h").write_text(law.header)
    (tmp_path / "qv_law.c").write_text(law.source)
    lib = CLaw(tmp_path, sc.plant.dof)
    lib.lib.qv_law_set_gain.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int, ctypes.c_double]
    lib.lib.qv_law_set_gain.restype = ctypes.c_int
    lib.gains = law.gains
    return lib


@pytest.mark.parametrize("dof", [6, 3])
@pytest.mark.parametrize("kind", KINDS)
def test_set_gain_is_the_law_with_that_gain(tmp_path, kind, dof):
    sc = _scenario(dof, saturate=True)
    ctrl = sc.controller_for(kind)
    law = _tunable(tmp_path / "t", sc, kind)
    assert law.lib.qv_law_size() > 8 * (3 * dof + 1)
    # unchanged: the constant law to the bit
    write_c_law(sc, tmp_path / "c", kind)
    const = CLaw(tmp_path / "c", dof)
    rng = np.random.default_rng(7)
    for x in zip(*_inputs(rng, dof, 200)):
        assert np.array_equal(law.step(*x)[1], const.step(*x)[1])
    # one value of every gain block changed: the Python law of the controller with those gains
    law.lib.qv_law_init(law.state)
    changes = {}
    for block, (name, values, _) in enumerate(law.gains):
        assert np.array_equal(values, np.asarray(getattr(ctrl, name), dtype=float))
        axis = (block + 1) % dof
        new = values.copy()
        new[axis] *= 1.7
        changes[name] = new
        assert law.lib.qv_law_set_gain(law.state, block, axis, new[axis]) == 0
    changed = dataclasses.replace(ctrl, **changes)
    worst, _, _ = _compare(law, dataclasses.replace(sc, controller=changed), None, np.random.default_rng(8), steps=500)
    assert max(worst.values()) <= 1e-12
    # and the change matters: the two Python laws differ on these inputs
    eta, nu, nu_d, nu_d_dot = (a[0] for a in _inputs(np.random.default_rng(1), dof, 1))
    z = np.full(dof, 0.1)
    assert not np.allclose(changed(eta, nu, z, nu_d, nu_d_dot).tau_cmd, ctrl(eta, nu, z, nu_d, nu_d_dot).tau_cmd)


def test_set_gain_refuses_and_init_restores(tmp_path):
    sc = _scenario(6)
    law = _tunable(tmp_path / "g", sc, "smc")
    before = law.raw()
    for block, axis, value in ((-1, 0, 1.0), (3, 0, 1.0), (0, 6, 1.0), (0, -1, 1.0), (0, 0, np.nan),
                               (1, 0, np.inf), (1, 0, -1.0), (2, 0, 0.0)):  # smc: phi (block 2) > 0
        assert law.lib.qv_law_set_gain(law.state, block, axis, value) == -1, (block, axis, value)
    assert law.raw() == before
    assert law.lib.qv_law_set_gain(law.state, 2, 0, 0.2) == 0 and law.raw() != before
    law.lib.qv_law_init(law.state)
    assert law.raw() == before


@pytest.mark.parametrize("kind", KINDS)
def test_set_gain_applies_the_loaders_rule_of_each_gain(tmp_path, kind):
    """qv_law_set_gain refuses exactly what the gain's rule (quasivel.codegen.checks.GAIN_RULES) refuses:
    the next double outside each bound, NaN and the infinities; it accepts the bounds' values inside."""
    law = _tunable(tmp_path / kind, _scenario(6), kind)
    before = law.raw()
    rules = c_law(_scenario(6), kind, tunable=True).gain_rules
    assert [r.name for r in rules] == [name for name, _, _ in law.gains]
    for block, rule in enumerate(rules):
        low_out = rule.lower if rule.strict else float(np.nextafter(rule.lower, -np.inf))
        low_in = float(np.nextafter(rule.lower, np.inf)) if rule.strict else rule.lower
        for value in (low_out, float(np.nextafter(rule.upper, np.inf)), np.nan, np.inf, -np.inf):
            assert not rule.accepts(value)
            assert law.lib.qv_law_set_gain(law.state, block, 1, value) == -1, (rule.name, value)
            assert law.raw() == before
        for value in (low_in, rule.upper):
            assert rule.accepts(value)
            assert law.lib.qv_law_set_gain(law.state, block, 1, value) == 0, (rule.name, value)
        law.lib.qv_law_init(law.state)
        assert law.raw() == before
