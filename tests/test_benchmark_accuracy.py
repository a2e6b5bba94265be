"""Accuracy is not traded for speed (issue 3): the FMU and the package agree with an
independent numpy + scipy implementation of the equations (galloping_cosim/reference.py)
integrated by DOP853 at tight tolerance, to 1e-5 of the limit-cycle amplitude."""
import numpy as np
import pytest
from fmpy import simulate_fmu

from galloping_cosim import reference
from galloping import GallopingModel, LineParameters, limit_cycle_amplitude

T_END, DT, U = 60.0, 0.05, 5.0
START = {"q_v1": 0.01, "q_v2": 0.01, "q_w1": 0.01, "q_w2": 0.01}   # the FMU's defaults
NAMES = ["q_v1", "q_v2", "q_w1", "q_w2", "q_theta1", "q_theta2"]
KEEP_FROM = T_END * 2.0 / 3.0


@pytest.fixture(scope="module")
def tight_reference():
    t, q = reference.simulate(LineParameters(), U, T_END, DT, START, rtol=1e-10, atol=1e-12)
    return t, q


def test_reference_equations_equal_the_kernel_right_hand_side():
    p = LineParameters(theta0=0.4, e_r=0.006, n_modes=3, n_quad=12)
    model = GallopingModel(p)
    rng = np.random.default_rng(3)
    for _ in range(5):
        s = rng.normal(scale=[0.05] * 6 + [0.1] * 3 + [0.2] * 6 + [0.5] * 3)
        ours = model.rhs(s, model.inputs(U=7.0))
        theirs = reference.Equations(p, 7.0).rhs(0.0, s)
        np.testing.assert_allclose(ours, theirs, rtol=1e-10, atol=1e-10 * np.max(np.abs(theirs)))


@pytest.mark.slow
def test_fmu_agrees_with_dop853_to_1e5_of_the_amplitude(line_fmu, tight_reference):
    t, q_ref = tight_reference
    r = simulate_fmu(str(line_fmu), stop_time=T_END, output_interval=DT,
                     start_values={"U": U}, output=NAMES)
    assert np.allclose(r["time"], t, rtol=0, atol=1e-9)
    q = np.column_stack([r[n] for n in NAMES])
    check = reference.agreement(t, q, q_ref, NAMES, KEEP_FROM)
    assert limit_cycle_amplitude(t, q_ref[:, 0], KEEP_FROM) > 0.01   # it gallops
    assert check["worst"] <= 1e-5, check              # amplitude and mean
    assert check["worst_history"] <= 1e-5, check      # and the whole time history


@pytest.mark.slow
def test_package_and_its_fine_step_reference_agree_with_dop853(tight_reference):
    t, q_ref = tight_reference
    for max_step, tolerance in ((0.005, 1e-5), (0.0005, 1e-7)):   # default, 10x smaller
        model = GallopingModel(LineParameters(max_internal_step=max_step))
        r = model.simulate(T_END, DT, U=U, state0=model.initial_state(START))
        check = reference.agreement(t, r.states[:, :6], q_ref, NAMES, KEEP_FROM)
        assert max(check["worst"], check["worst_history"]) <= tolerance, (max_step, check)


@pytest.mark.slow
def test_the_user_script_tolerance_is_itself_accurate(tight_reference):
    t, q_ref = tight_reference
    _, q = reference.simulate(LineParameters(), U, T_END, DT, START, rtol=1e-8, atol=1e-10)
    check = reference.agreement(t, q, q_ref, NAMES, KEEP_FROM)
    assert max(check["worst"], check["worst_history"]) <= 1e-5, check
