"""The engine's thrust allocation in C (quasivel.model.allocation_c) against its numba and NumPy forms."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

import quasivel as qv
from quasivel import _cache, _cbuild
from quasivel.engine import structures
from quasivel.engine._kernel_blocks import allocate_into
from quasivel.errors import ConfigError, QuasivelError
from quasivel.model import allocation_c
from quasivel.model.allocation import allocate
from quasivel.model.allocation_kernel import allocate_pinv, allocate_qp


def test_the_engine_allocates_in_c_where_there_is_a_compiler():
    # the machine the tests run on has gcc (the FMUs need it): the engine users get here is the C build
    assert _cache.c_compiler() is not None
    assert allocation_c.ENABLED
    lib = allocation_c.library()
    assert lib.is_file() and lib.parent == _cbuild.cache_dir()


@pytest.mark.parametrize("method", ["qp", "pinv"])
def test_c_build_is_the_numba_form_to_the_bit_and_the_numpy_form(method):
    sc = qv.load_scenario("bluerov2_current")
    act = structures.act_structure(sc.plant, dataclasses.replace(sc.options["actuators"], method=method), 0.01)
    kernel = allocate_qp if method == "qp" else allocate_pinv
    rng = np.random.default_rng(7)
    worst_numpy = 0.0
    differ = 0
    attained = {0: 0, 1: 0}
    for _ in range(400):
        tau = rng.normal(size=6) * rng.choice([1.0, 30.0, 300.0])  # inside the box, at its edge, far out
        f_c, f_nb = np.zeros(act.T.shape[1]), np.zeros(act.T.shape[1])
        allocate_into(act, tau, f_c)
        code = kernel(act.T, tau, act.f_min, act.f_max, act.weights, f_nb)
        attained[code] += 1
        scale = max(np.max(np.abs(f_nb)), 1.0)
        differ += not np.array_equal(f_c, f_nb)  # the same operations in the same order, no contraction
        assert np.all(f_c >= act.f_min) and np.all(f_c <= act.f_max)
        if method == "qp":
            f_np = allocate(act.T, tau, act.f_min, act.f_max, act.weights)
            worst_numpy = max(worst_numpy, np.max(np.abs(f_c - f_np)) / scale)
    print(f"{method}: C differs from numba in {differ} of 400, from NumPy by {worst_numpy:.1e}, codes {attained}")
    assert attained[0] > 50 and attained[1] > 50  # both attainable and unattainable forces were drawn
    assert differ == 0
    assert worst_numpy <= 1e-10


def test_without_a_compiler_the_engine_compiles_the_numba_form_in_a_cache_of_its_own():
    code = ("import quasivel._cache as c, quasivel.model.allocation_c as a; "
            "print(a.ENABLED, c.c_allocation(), c.kernel_key())")
    env = dict(os.environ)
    keys = {}
    for value in ("0", "1"):
        env[_cache.C_ALLOCATION_ENV] = value
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stderr
        keys[value] = out.stdout.split()
    assert keys["0"][:2] == ["False", "None"] and keys["1"][0] == "True"
    assert keys["0"][2] != keys["1"][2]  # the two builds of the engine never share compiled code


def test_a_failing_compiler_is_one_line_naming_the_way_out(tmp_path, monkeypatch):
    monkeypatch.setenv(_cache.ENV, str(tmp_path))  # a cache directory with no build yet
    with pytest.raises(QuasivelError) as err:
        allocation_c.library(cc="false")
    msg = str(err.value)
    assert "\n" not in msg and "false" in msg and f"{_cache.C_ALLOCATION_ENV}=0" in msg
    assert list(tmp_path.iterdir()) == []  # nothing half-written is left


def test_more_thrusters_than_the_allocation_takes_is_refused():
    k = allocation_c.K_MAX + 1
    thruster = SimpleNamespace(f_min=-1.0, f_max=1.0, time_constant=0.0, rate_limit=float("inf"))
    plant = SimpleNamespace(dof=6, name="many", thrusters=(thruster,) * k, thruster_matrix=np.ones((6, k)))
    with pytest.raises(ConfigError, match=f"has {k} thrusters; the allocation takes at most {allocation_c.K_MAX}"):
        structures.act_structure(plant, SimpleNamespace(allocation=True, weights=None, method="qp"), 0.01)
