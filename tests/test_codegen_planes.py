"""``quasivel codegen`` in the vertical plane and with the model's extra damping terms, against the Python law.

As tests/test_codegen.py: the generated C is compiled with gcc, loaded with ctypes and stepped on
long random sequences next to two oracles, the controller's NumPy ``__call__`` (the model's own
``coriolis``, ``damping`` and ``restoring`` of :class:`~quasivel.model.vehicle.Vehicle`, which share
no code with the C's generator) and :class:`~quasivel.control.RealTimeLaw` (the compiled kernel's
law, whose ``vert`` switch and ``d_terms`` the C must match). The forms covered:

* the vertical plane (``nu = [u, w, q]``, ``eta = [x, z, theta]``: its own C(nu) and g(eta)), the
  250 kg vehicle of ``case3_vertical``, every law, with and without saturation and the robust term;
* the damping terms ``D(nu)[i, j] += c |nu_k|^p`` of ``cybership2_published`` (3 DOF, the cubic
  surge term and the |v|, |r| cross terms), and of a 6-DOF vehicle written here, in 6 DOF and in
  the vertical plane (whose restriction keeps the terms within u, w, q).
"""

from __future__ import annotations

import re
import subprocess
import zlib
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import quasivel as qv
from quasivel.cli import main
from quasivel.codegen import c_law
from quasivel.sim.scenarios import scenario_from_dict
from test_codegen import KINDS, RTOL, STEPS, CLaw, _build, _compare, _gcc

# cybership2_published's damping is not dissipative everywhere (its file says so); the scenarios' reference stays
# where it is, which the codegen's Theorem 1 check confirms
pytestmark = pytest.mark.filterwarnings("ignore::quasivel.model.dissipativity.DampingWarning")

_TAU_MAX = {"vertical": [150.0, 150.0, 20.0], "cs2": [4.0, 4.0, 1.0], "terms6": [150.0] * 3 + [20.0] * 3}

#: Extra damping terms of the 6-DOF test vehicle, ``(row, column, by, power, value)``: dissipative
#: diagonal terms, cross terms and a negative one; four of them lie within u, w, q (the vertical plane).
_TERMS6 = [("u", "u", "u", 2, 50.0), ("w", "w", "u", 1, 30.0), ("v", "r", "v", 1, 2.0), ("r", "v", "r", 1, -1.0),
           ("q", "q", "w", 2, 5.0), ("p", "p", "q", 1, 1.5), ("u", "w", "q", 1, 0.5)]


def _vehicle_with_terms(tmp_path: Path) -> Path:
    """underwater_250 with [[damping_terms]] (docs/vehicles.md), written as a vehicle file."""
    base = (Path(qv.__file__).parent / "data" / "vehicles" / "underwater_250.toml").read_text()
    base = re.sub(r'(?m)^name = .*$', 'name = "terms6"', base)
    tables = "".join(f'\n[[damping_terms]]\nrow = "{r}"\ncolumn = "{c}"\nby = "{b}"\npower = {p}\nvalue = {v!r}\n'
                     for r, c, b, p, v in _TERMS6)
    path = tmp_path / "terms6.toml"
    path.write_text(base + tables)
    return path


def _scenario(form: str, tmp_path: Path, *, saturate=False, beta=None, phi=None):
    """A scenario of ``form``: "vertical", "cs2" (cybership2_published), "terms6" or "terms6_vertical"."""
    n = 6 if form == "terms6" else 3
    vehicle = {"vertical": "underwater_250", "cs2": "cybership2_published"}.get(form)
    ctrl = {"type": "gvc", "k_D": [10.0] * n, "k_I": [10.0] * n, "Lambda": [1.5] * n}
    if saturate:
        ctrl["tau_max"] = _TAU_MAX["terms6" if n == 6 else ("cs2" if form == "cs2" else "vertical")]
    if beta is not None:
        ctrl["beta"] = [beta] * n
    if phi is not None:
        ctrl["boundary_layer"] = [phi] * n
    data = {"name": form, "vehicle": vehicle or str(_vehicle_with_terms(tmp_path)), "dt": 1e-3, "controller": ctrl,
            "controllers": {"pid": {"K_P": [40.0] * n, "K_I": [20.0] * n, "K_D": [0.05] * n}}}
    if form in ("vertical", "terms6_vertical"):
        data["plane"] = "vertical"
    if form == "cs2":  # the published damping is dissipative where this reference goes (Theorem 1's check)
        data["reference"] = {"type": "sinusoids", "offset": [0.3, 0.0, 0.0],
                             "terms": [[0, 0.1, 0.5, 0.0], [1, 0.05, 0.8, 1.0], [2, 0.05, 0.6, 0.0]]}
    return scenario_from_dict(data, name=form)


CASES = ([(form, kind, sat, None, None) for form in ("vertical", "cs2", "terms6", "terms6_vertical")
          for kind in KINDS for sat in (False, True)]
         + [(form, kind, True, 2.0, 0.05) for form in ("vertical", "cs2", "terms6") for kind in ("gvc", "slotine_li")]
         + [(form, kind, False, 2.0, 0.0) for form in ("vertical", "cs2", "terms6") for kind in ("gvc", "slotine_li")])


@pytest.mark.parametrize("form,kind,saturate,beta,phi", CASES,
                         ids=[f"{f}-{k}-{'sat' if s else 'nosat'}" + (f"-beta-phi{p:g}" if b else "")
                              for f, k, s, b, p in CASES])
def test_c_law_matches_python_step_by_step(tmp_path, form, kind, saturate, beta, phi):
    sc = _scenario(form, tmp_path, saturate=saturate, beta=beta, phi=phi)
    model = sc.controller_for(kind).model
    assert model.plane == ("vertical" if "vertical" in form else (None if form == "terms6" else "horizontal"))
    assert (len(model.damping_terms) > 0) == (form != "vertical")
    gen = c_law(sc, kind)
    assert gen.controller == kind and gen.n == model.dof and gen.saturated == saturate
    assert gen.robust == (beta is not None)
    # the model's terms are in the C (none for a model-free PID, as in the kernel's law)
    assert len(re.findall(r"\* v_c\[\d\];", gen.source)) == (0 if kind == "pid" else len(model.damping_terms))
    assert ("qv_hydro" in gen.source) == (model.dof == 6 or model.plane == "vertical")
    law = _build(tmp_path, sc, kind)
    seed = zlib.crc32(f"{form}-{kind}-{saturate}-{beta}-{phi}".encode())  # the same sequence in every process
    worst, held, saturated = _compare(law, sc, kind, np.random.default_rng(seed))
    print(f"{form} {kind} sat={saturate} beta={beta} phi={phi}: max |tau_C - tau_NumPy| / scale "
          f"{worst['numpy']:.1e}, max |tau_C - tau_RealTimeLaw| / scale {worst['realtime']:.1e}, z {worst['z']:.1e}")
    assert max(worst.values()) <= RTOL
    if saturate:
        assert saturated > STEPS // 10, "the sequence must exercise the saturation"
    if kind == "pid" and saturate:
        assert held > 0, "the sequence must exercise the anti-windup gate"


@pytest.mark.parametrize("form", ["vertical", "terms6_vertical", "cs2", "terms6"])
def test_the_model_terms_matter(tmp_path, form):
    """The oracle sees the terms: the vertical plane's g(eta) and C(nu), and the damping terms, change tau."""
    import dataclasses

    sc = _scenario(form, tmp_path)
    ctrl = sc.controller
    model = ctrl.model
    rng = np.random.default_rng(1)
    n = model.dof
    eta, nu, z, nu_d, nu_d_dot = rng.normal(size=(5, n))
    tau = ctrl(eta, nu, z, nu_d, nu_d_dot).tau
    if model.plane == "vertical":
        flat = dataclasses.replace(model, plane="horizontal", damping_terms=np.zeros((0, 5)))
        without = dataclasses.replace(ctrl, model=flat)
        assert np.max(np.abs(without(eta, nu, z, nu_d, nu_d_dot).tau - tau)) > 1.0  # N, N m: g alone is ~35 N
    if len(model.damping_terms):
        bare = dataclasses.replace(ctrl, model=dataclasses.replace(model, damping_terms=np.zeros((0, 5))))
        assert np.max(np.abs(bare(eta, nu, z, nu_d, nu_d_dot).tau - tau)) > 1e-3


def test_case3_vertical_every_law_and_the_cli(tmp_path):
    """The built-in case3_vertical: `quasivel codegen` writes it, and each law agrees with RealTimeLaw."""
    out = tmp_path / "c"
    r = CliRunner().invoke(main, ["codegen", "case3_vertical", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "3 DOF" in r.output
    assert "the vertical plane" in (out / "qv_law.h").read_text()
    sc = qv.load_scenario("case3_vertical")
    worst, _, _ = _compare(CLaw(out, 3), sc, None, np.random.default_rng(19))
    assert max(worst.values()) <= RTOL
    for kind in KINDS:
        worst, _, _ = _compare(_build(tmp_path / kind, sc, kind), sc, kind, np.random.default_rng(20), steps=500)
        assert max(worst.values()) <= RTOL, (kind, worst)


def test_sources_compile_pedantic(tmp_path):
    """-std=c99 -pedantic -Wall -Wextra -Werror, the vertical plane and the damping terms, plain and tunable."""
    for form in ("vertical", "cs2", "terms6", "terms6_vertical"):
        sc = _scenario(form, tmp_path, saturate=True, beta=1.0, phi=0.1)
        for tunable in (False, True):
            gen = c_law(sc, "gvc", tunable=tunable)
            d = tmp_path / f"{form}-{tunable}"
            d.mkdir()
            (d / "qv_law.h").write_text(gen.header)
            (d / "qv_law.c").write_text(gen.source)
            res = subprocess.run([_gcc(), "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2", "-c",
                                  str(d / "qv_law.c"), "-o", str(d / "qv_law.o")], capture_output=True, text=True)
            assert res.returncode == 0, f"{form} tunable={tunable}: {res.stderr}"
