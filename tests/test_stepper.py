"""PlantStepper + LawLoop, closed by hand one tick at a time, equal the compiled closed loop with the
discrete integrator (what the ROS 2 nodes do in lockstep, without ROS)."""

import numpy as np
import pytest

import quasivel as qv
from quasivel.ros2.law_loop import LawLoop
from quasivel.sim.simulate import simulate_closed_loop
from quasivel.sim.stepper import PlantStepper


def closed_by_hand(sc, t_final):
    st, loop = PlantStepper.from_scenario(sc), LawLoop(sc)
    rows = []
    for k in range(round(t_final / st.period) + 1):
        eta, nu = st.truth()
        rows.append(np.concatenate([[st.t], eta, nu]))
        if k * st.period >= t_final - 0.5 * st.dt:
            break
        cmd = loop.step(st.t, *st.measurement())
        st.advance(tau=cmd.tau, f_cmd=cmd.f_cmd)
    return np.array(rows), st


@pytest.mark.parametrize("name,t_final", [("bluerov2_current", 20.0), ("case3", 3.0), ("case3_vertical", 3.0),
                                          ("hovercraft", 3.0)])
def test_stepper_and_law_loop_equal_the_kernel(name, t_final):
    sc = qv.load_scenario(name)
    rows, st = closed_by_hand(sc, t_final)
    res = simulate_closed_loop(sc.plant, sc.controller, sc.reference,
                               **{**sc.options, "integrator": "discrete", "t_final": t_final})
    ref = np.column_stack([res.t, res.eta, res.nu])[:: st.hold]
    assert ref.shape == rows.shape
    n = sc.plant.dof  # the scale of eta and that of nu: their largest component over the run
    scale = np.concatenate([[1.0], np.full(n, np.abs(ref[:, 1 : n + 1]).max()), np.full(n, np.abs(ref[:, n + 1 :]).max())])
    err = np.abs(rows - ref) / scale
    assert err.max() < 1e-11, f"largest relative difference {err.max():.3g}"
    assert np.abs(rows[-1, 1:]).max() > 0.1  # the run moved


def test_measurement_has_the_sensor_noise_and_the_truth_does_not():
    sc = qv.load_scenario("bluerov2_current")
    st = PlantStepper.from_scenario(sc)
    (eta, nu), (y_eta, y_nu) = st.truth(), st.measurement()
    assert np.abs(y_nu - nu).max() > 1e-4 and np.abs(y_eta - eta).max() > 1e-4
    with pytest.raises(ValueError, match="8 entries, one per thruster"):
        st.advance(f_cmd=np.zeros(3))
