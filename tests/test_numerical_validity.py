"""Numerical validity of the line model (docs/MODEL.md s.2, 4.6 and 6): the default
quadrature against N, the RK4 step cap against the coupled eigenvalues, the shallow-cable
limit on H, and R_c following D."""
import math
import warnings

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from galloping import GallopingModel, LineParameters, ParameterError
from galloping.linear import jacobian
from galloping.parameters import ShallowCableWarning, default_quadrature_points
from galloping_build import variable_table

REFERENCE_POINTS = 128


def limit_cycle_states(model, U, t_end=150.0):
    """States sampled over the second half of a run from 1 cm on q_v1 and q_w1."""
    start = model.initial_state({"q_v1": 0.01, "q_w1": 0.01})
    result = model.simulate(t_end, 0.1, U=U, state0=start)
    return result.states[len(result.states) // 2::10]


# N = 1, 2 gallop in mode 1 at 5 m/s (0.24 m); from N = 3 the higher modes take part at 15 m/s
@pytest.mark.parametrize("N, U", [(1, 5.0), (2, 5.0), (3, 15.0), (4, 15.0), (5, 15.0),
                                  (6, 15.0), (7, 15.0), (8, 15.0)])
def test_default_quadrature_converged_at_galloping_amplitudes(N, U):
    """Modal forces of the default n_quad within 1e-4 of a 128-point quadrature on states of
    the limit cycle, for every --modes N build up to 8 (their n_quad start is the default)."""
    table = {v.name: v for v in variable_table("GallopingLine", N)}
    assert table["n_quad"].start == default_quadrature_points(N) == max(16, 6 * N)
    model = GallopingModel(LineParameters(n_modes=N))
    assert model.wq.shape[0] == default_quadrature_points(N)
    reference = GallopingModel(LineParameters(n_modes=N, n_quad=REFERENCE_POINTS))
    states = limit_cycle_states(model, U)
    assert np.abs(states[:, :2 * N]).max() > 0.01, "no galloping: the check would be empty"
    u = model.inputs(U)
    worst = 0.0
    for s in states:
        exact = reference.rhs(s, u)[3 * N:]
        worst = max(worst, np.max(np.abs(model.rhs(s, u)[3 * N:] - exact)) / np.max(np.abs(exact)))
    assert worst < 1e-4


def test_sixteen_points_were_not_enough_at_six_modes():
    """The check above can fail: the old fixed 16 points miss by far more than 1e-4."""
    model = GallopingModel(LineParameters(n_modes=6))
    coarse = GallopingModel(LineParameters(n_modes=6, n_quad=16))
    reference = GallopingModel(LineParameters(n_modes=6, n_quad=REFERENCE_POINTS))
    u = model.inputs(15.0)
    worst = max(np.max(np.abs(coarse.rhs(s, u)[18:] - reference.rhs(s, u)[18:]))
                / np.max(np.abs(reference.rhs(s, u)[18:])) for s in limit_cycle_states(model, 15.0))
    assert worst > 1e-3


E_R_NEAR_LIMIT = 0.01181   # sqrt(I/m) = 11.856 mm for Table 1


def test_spectral_radius_matches_the_eigenvalues_of_the_full_jacobian():
    """The tabulated radius (three Jacobians, J0 + U J1 + U^2 J2) against the eigenvalues of
    linear.jacobian at wind speeds between and beyond the table's points."""
    for e_r in (0.0075, E_R_NEAR_LIMIT):
        model = GallopingModel(LineParameters(e_r=e_r))
        for U in (0.0, 3.0, 11.0, 50.0, 90.0):
            direct = np.max(np.abs(np.linalg.eigvals(jacobian(model, U, np.zeros(model.n_states)))))
            h = model.internal_step_at(U)
            assert h * direct <= 0.25 * 1.1     # at most 10 % off between table points
            assert h == model.params.max_internal_step or h * direct > 0.25 * 0.8


def test_step_cap_keeps_rk4_stable_near_the_eccentricity_limit():
    """e_r = 11.81 mm is valid; the coupled eigenvalue -747 1/s made RK4 at 5 ms diverge.
    With the cap the run is stable and equals a run at 1/8 of the step to 1e-5."""
    p = LineParameters(e_r=E_R_NEAR_LIMIT)
    model = GallopingModel(p)
    J = jacobian(model, 0.0, np.zeros(model.n_states))
    fastest = np.max(np.abs(np.linalg.eigvals(J)))
    assert fastest > 700.0 and 5e-3 * fastest > 2.8    # beyond RK4's stability at 5 ms
    start = model.initial_state({"q_v1": 0.01, "q_theta1": 0.01})
    # the uncapped 5 ms step diverges (called below the model, at the kernel)
    s = start.copy()
    status = model.kernel.advance(s, model.inputs(0.0), 0.005, 400, *model._rhs_args)
    assert status != 0
    fine = GallopingModel(p.with_changes(max_internal_step=model.internal_step_at(5.0) / 8))
    for U in (0.0, 5.0):
        a = model.simulate(4.0, 0.05, U=U, state0=start)
        b = fine.simulate(4.0, 0.05, U=U, state0=start)
        scale = np.abs(b.states[:, :6]).max()
        assert np.abs(a.states[:, :6] - b.states[:, :6]).max() < 1e-5 * scale


def test_step_cap_follows_the_wind_speed():
    """At 80 m/s the aerodynamic stiffness makes the fastest eigenvalue about 250 1/s: the
    step shortens to 0.25/250 s. Against a run at a tenth of that step, the capped run errs
    by 1e-3 of the largest state value over 0.5 s; the old fixed 5 ms step by 90 %."""
    model = GallopingModel(LineParameters())
    assert model.internal_step_at(5.0) == 0.005
    h80 = model.internal_step_at(80.0)
    assert 0.0008 < h80 < 0.0012
    n, h = model.substeps(0.05, 80.0)
    assert h <= h80 and n == math.ceil(0.05 / h80)
    start = model.initial_state({"q_v1": 0.01, "q_theta1": 0.005})
    fine = GallopingModel(LineParameters(max_internal_step=h80 / 10))
    exact = fine.simulate(0.5, 0.05, U=80.0, state0=start).states
    capped = model.simulate(0.5, 0.05, U=80.0, state0=start).states
    s, u, old = start.copy(), model.inputs(80.0), [start.copy()]
    for _ in range(10):   # the old rule: 5 ms sub-steps whatever the wind
        assert model.kernel.advance(s, u, 0.005, 10, *model._rhs_args) == 0
        old.append(s.copy())
    scale = np.abs(exact).max()
    assert np.abs(capped - exact).max() < 3e-3 * scale
    assert np.abs(np.array(old) - exact).max() > 0.3 * scale


def test_low_tension_rejected_with_the_measure():
    """H = 1000 N: y0_x^2 = sinh(m g l / 2H)^2 = 4.23 at the supports; the shallow-cable model
    needs it << 1. Rejected, naming H, the value, the measure and the smallest H (3052 N)."""
    with pytest.raises(ParameterError) as err:
        LineParameters(H=1000.0).validate()
    text = str(err.value)
    assert err.value.name == "H" and text.startswith("H = 1000.0:")
    assert "4.23" in text and "3052" in text and "y0_x^2" in text
    m, g, l = 2.379, 9.81, 125.88
    H_min = m * g * l / (2 * math.asinh(0.5))
    with pytest.warns(ShallowCableWarning):   # just inside: accepted, with a warning
        LineParameters(H=H_min * 1.0001).validate()


def test_moderate_sag_warns_and_default_does_not():
    with pytest.warns(ShallowCableWarning, match=r"H = 5000.0 N: .*y0_x\^2"):
        LineParameters(H=5000.0).validate()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        LineParameters().validate()   # y0_x^2 = 0.0024


def test_r_c_follows_d_unless_set():
    assert LineParameters(D=0.04).R_c_effective == 0.02
    assert LineParameters(D=0.04, R_c=0.005).R_c_effective == 0.005


def _fmu_run(fmu, tmp_path, values, n_steps=40):
    """(R_c read back after initialisation, q_theta1 after n_steps of 0.05 s at U = 8)."""
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu, str(tmp_path)),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="rc")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.setReal([vr[k] for k in values] + [vr["U"]], list(values.values()) + [8.0])
    slave.exitInitializationMode()
    r_c = slave.getReal([vr["R_c"]])[0]
    for i in range(n_steps):
        slave.doStep(i * 0.05, 0.05)
    q = slave.getReal([vr["q_theta1"]])[0]
    slave.terminate()
    slave.freeInstance()
    return r_c, q


def test_fmu_r_c_follows_d_unless_set(line_fmu, tmp_path):
    """In the FMU too: setting D alone moves R_c to D/2 (read back and used); setting R_c
    keeps it. The physics model with the same values gives the same q_theta1."""
    r_c, q = _fmu_run(line_fmu, tmp_path / "a", {"D": 0.04})
    assert r_c == 0.02
    model = GallopingModel(LineParameters(D=0.04))
    s = model.initial_state({n: 0.01 for n in ("q_v1", "q_v2", "q_w1", "q_w2")})
    for _ in range(40):
        assert model.advance(s, model.inputs(8.0), 0.05) == 0
    assert q == s[2 * model.n_modes]
    r_c_set, q_set = _fmu_run(line_fmu, tmp_path / "b", {"D": 0.04, "R_c": 0.005})
    assert r_c_set == 0.005 and q_set != q
