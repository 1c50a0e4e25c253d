"""One contract between Python and the compiled engine (issue 17, section 3): every consumer reads
the same sizes and orders from :mod:`quasivel.engine.layout`."""

from __future__ import annotations

import numpy as np

import quasivel as qv
from quasivel.control.base import pack_law
from quasivel.engine import _kernel, _kernel_law, _kernel_metrics, layout

def test_law_offsets_are_the_kernels():
    for n in (3, 6):
        assert layout.law_offsets(n) == tuple(_kernel_law.law_layout.py_func(n))
        assert layout.law_size(n) == _kernel.law_size(n)
        f = layout.law_fields(n)
        assert f["M"] == slice(0, n * n) and f["D_lin"].start == n * n and f["D_quad"].start == 2 * n * n


def test_packed_law_reads_back_field_by_field():
    """Distinct values in every field of pack_law come back from the slices of layout.law_fields."""
    sc = qv.load_scenario("case3")
    model = sc.controller.model
    n = model.dof
    vals = {name: np.arange(n) + 10.0 * (i + 1) for i, name in
            enumerate(("k_I", "Lambda", "tau_max", "g1", "g2", "g3", "beta", "phi"))}
    K_D = np.arange(n * n, dtype=float).reshape(n, n) + 500.0
    Ui = np.arange(n * n, dtype=float).reshape(n, n) + 900.0
    c = pack_law(model, K_D, vals["k_I"], vals["Lambda"], vals["tau_max"], layout.SMC, g1=vals["g1"], g2=vals["g2"],
                 g3=vals["g3"], beta=vals["beta"], boundary_layer=vals["phi"], Upsilon_inv=Ui)
    f = layout.law_fields(n)
    assert c.size == f["size"]
    for name, v in vals.items():
        np.testing.assert_array_equal(c[f[name]], v, err_msg=name)
    np.testing.assert_array_equal(c[f["K_D"]], K_D.ravel())
    np.testing.assert_array_equal(c[f["Upsilon_inv"]], Ui.ravel())
    np.testing.assert_array_equal(c[f["M"]], model.M.ravel())
    assert c[f["kind"]][0] == layout.SMC and c[f["robust"]][0] == 1.0
    # the compiled kernel's offsets, and the controllers' own packing, read the same array
    KD, H, KI, LAM, TMAX, KIND, G1, G2, G3, ROB, BETA, PHI, UI = _kernel_law.law_layout.py_func(n)
    assert c[KIND] == layout.SMC and c[ROB] == 1.0
    np.testing.assert_array_equal(c[LAM:LAM + n], vals["Lambda"])
    np.testing.assert_array_equal(c[UI:UI + n * n], Ui.ravel())
    packed = sc.controller.kernel_arrays()
    assert packed.size == f["size"] and packed[f["kind"]][0] == layout.LAW28


def test_log_and_metrics_layouts_match_the_kernel():
    for n, ne, k in ((6, 6, 0), (6, 7, 8), (3, 3, 4)):
        assert layout.log_fields(n, ne, k)["size"] == _kernel.log_width(n, ne, k)
    for n in (3, 6):
        m = layout.metrics_fields(n)
        assert m["size"] == _kernel_metrics.metrics_size(n)
        assert m["saturated_fraction"] == slice(9 * n, 10 * n)


def test_log_read_back_through_simulate():
    """A run's Result fields are the layout's slices of the kernel's log (tau_cmd and tau differ)."""
    sc = qv.load_scenario("bluerov2_current")
    r = sc.simulate(t_final=1.0)
    assert r.tau_cmd.shape == r.tau.shape == (len(r.t), 6)
    assert r.thrust.shape[1] == r.thrust_cmd.shape[1] == 8
    assert np.all(np.isfinite(r.lyapunov))
    assert np.any(r.tau_cmd != r.tau)  # the command and the thrusters' applied force are separate columns


def test_each_structure_has_one_numba_type_whatever_the_mix():
    """numba types a read-only array (a frozen parameter object's) apart from a writable one, and
    compiles an entry in full for each new type: a feature on or off, GVC or a PID, the scenario's
    plant or a sweep's scaled one must all give the entries the same types (one compile each)."""
    import numba

    from quasivel.engine import entries, structures

    sc = qv.load_scenario("bluerov2_current")
    o, dt = sc.options, 0.01
    plain = qv.load_scenario("case3")
    pairs = {
        "Env": (structures.env_structure(o["environment"], 5.0), structures.env_structure(None, 5.0)),
        "Act": (structures.act_structure(sc.plant, o["actuators"], dt),
                structures.act_structure(plain.plant, None, dt)),
        "Sens": (structures.sens_structure(o["sensors"], 10, 6, dt), structures.sens_structure(None, 10, 6, dt)),
        "LawX": (structures.law_extras(sc.controller), structures.law_extras(sc.controller_for("pid"))),
        "Plant": (entries.plant_structure(sc.plant), entries.plant_structure(sc.plant.scaled(linear_damping=1.1))),
    }
    for name, (a, b) in pairs.items():
        assert numba.typeof(a) == numba.typeof(b), f"{name}: {numba.typeof(a)} != {numba.typeof(b)}"
        for arr in a:
            if isinstance(arr, np.ndarray):
                assert arr.flags.writeable and arr.flags.c_contiguous, name
