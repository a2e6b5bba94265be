"""The tower top (galloping.tower) against the theory of the damped single-degree-of-freedom
oscillator: rest, step response, free vibration, step-size independence, harmonic
forcing, the acceleration output, the defaults and the parameter checks."""
import math
from dataclasses import fields

import numpy as np
import pytest

from galloping.static import static_configuration
from scipy.linalg import expm

from galloping import LineParameters, ParameterError
from galloping.model import INPUT_NAMES as LINE_INPUT_NAMES
from galloping.tower import (INPUT_NAMES, OUTPUT_NAMES, TowerModel, TowerParameters,
                             step_coefficients)

AXES = ("x", "y", "z")


def closed_form(t, f, xi, mass, load, x0=0.0, v0=0.0):
    """Continuous-time solution of mass x'' + c x' + k x = load (constant), x(0) = x0,
    x'(0) = v0: (x(t), x'(t)) of the underdamped oscillator."""
    w = 2 * math.pi * f
    wd = w * math.sqrt(1 - xi**2)
    xp = load / (mass * w**2)
    a, b = x0 - xp, (v0 + xi * w * (x0 - xp)) / wd
    e, c, s = np.exp(-xi * w * t), np.cos(wd * t), np.sin(wd * t)
    x = xp + e * (a * c + b * s)
    v = e * ((-xi * w * a + wd * b) * c + (-xi * w * b - wd * a) * s)
    return x, v


def scales(p, load):
    """Displacement and velocity scales (3,) of a load (3,): |load|/k and w |load|/k."""
    w = 2 * math.pi * p.modal("f")
    x = np.abs(load) / p.stiffness
    return x, w * x


# -- names and defaults -----------------------------------------------------------------
def test_names_connect_to_the_line():
    assert OUTPUT_NAMES == ("u", "v", "w", "u_dot", "v_dot", "w_dot", "u_ddot", "v_ddot", "w_ddot")
    assert INPUT_NAMES == ("F1_x", "F1_y", "F1_z", "F2_x", "F2_y", "F2_z")
    assert [f.name for f in fields(TowerParameters)] == [
        "mass_x", "mass_y", "mass_z", "f_x", "f_y", "f_z", "xi_x", "xi_y", "xi_z",
        "F1_x_static", "F1_y_static", "F1_z_static", "F2_x_static", "F2_y_static", "F2_z_static",
        "line_stiffness_x", "line_stiffness_y", "line_stiffness_z"]
    # every support input of the line's A end is a tower output of the same name without "A"
    a_end = [n for n in LINE_INPUT_NAMES if n[1:2] == "A"]
    assert len(a_end) == 7
    for name in a_end:
        assert name[0] + name[2:] in OUTPUT_NAMES


def test_default_static_forces_are_those_of_a_default_span():
    """F1 = B-end force (-H, -H sinh(m g l/2H), 0), F2 = A-end force (H, -H sinh(..), 0):
    together they carry the weight of one span, m g S = 2 H sinh(m g l/2H)."""
    line = LineParameters()
    t = TowerParameters()
    sh = math.sinh(line.m * line.g * line.l / (2 * line.H))
    assert (t.F1_x_static, t.F1_z_static, t.F2_x_static, t.F2_z_static) == (-line.H, 0.0, line.H, 0.0)
    assert t.F1_y_static == pytest.approx(-line.H * sh, rel=1e-14)
    assert t.F2_y_static == pytest.approx(-line.H * sh, rel=1e-14)
    assert t.F1_y_static + t.F2_y_static == pytest.approx(-2 * line.H * sh, rel=1e-14)
    assert t.F1_y_static == pytest.approx(-1469.48, abs=0.01)


def test_default_modal_values():
    t = TowerParameters().validate()
    assert (t.f_x, t.f_y, t.f_z) == (2.0, 10.0, 1.8)
    assert t.f_z < t.f_x < t.f_y          # transverse first, vertical much stiffer
    assert (t.xi_x, t.xi_y, t.xi_z) == (0.02, 0.02, 0.02)
    w = 2 * math.pi * t.modal("f")
    np.testing.assert_allclose(t.stiffness, t.modal("mass") * w**2, rtol=1e-15)
    np.testing.assert_allclose(t.damping, 2 * t.modal("xi") * t.modal("mass") * w, rtol=1e-15)


def test_for_spans():
    short = LineParameters(l=100.0)
    t = TowerParameters.for_spans(before=None, after=short, f_x=1.5)
    assert t.f_x == 1.5
    assert (t.F1_x_static, t.F1_y_static, t.F1_z_static) == (0.0, 0.0, 0.0)
    sh = math.sinh(short.m * short.g * short.l / (2 * short.H))
    assert (t.F2_x_static, t.F2_z_static) == (short.H, 0.0)
    assert t.F2_y_static == pytest.approx(-short.H * sh, rel=1e-14)
    # the static forces of two default spans are the defaults; the line stiffness is theirs
    both = TowerParameters.for_spans()
    assert both.with_changes(line_stiffness_x=0.0, line_stiffness_y=0.0,
                             line_stiffness_z=0.0) == TowerParameters()
    st = static_configuration(LineParameters())
    assert both.line_stiffness_x == pytest.approx(2 * LineParameters().EA / st.effective_length,
                                                  rel=1e-14)
    assert both.line_stiffness_y == pytest.approx(2 * LineParameters().H / LineParameters().l,
                                                  rel=1e-14)
    assert t.line_stiffness_x == pytest.approx(short.EA / static_configuration(short).effective_length)
    end = TowerParameters.for_spans(after=None)
    assert (end.F2_x_static, end.F2_y_static, end.F2_z_static) == (0.0, 0.0, 0.0)


# -- rest -----------------------------------------------------------------------------
@pytest.mark.parametrize("params", [TowerParameters(), TowerParameters.for_spans(before=None)],
                         ids=["two spans", "end tower"])
@pytest.mark.parametrize("dt", [1e-3, 0.01, 0.37])
def test_static_inputs_keep_the_tower_at_rest(params, dt):
    """Inputs equal to their static values (for the end tower: zero on the unused side)."""
    model = TowerModel(params)
    s, F = model.initial_state(), model.inputs()
    if params.F1_x_static == 0.0:
        assert np.all(F[:3] == 0.0)
    for _ in range(1000):
        model.advance(s, F, dt)
    assert np.max(np.abs(s)) <= 1e-12
    assert np.all(s == 0.0)               # in fact exactly: the load is formed as F - F_static
    assert np.all(model.outputs(s, F) == 0.0)


# -- step response ----------------------------------------------------------------------
@pytest.mark.parametrize("xi", [0.0, 0.02, 0.5, 0.95])
def test_step_response_matches_the_closed_form(xi):
    """A force change split over both sides, from a non-zero initial state, against the
    continuous closed-form solution at every step, to 1e-10 of the response's scale."""
    p = TowerParameters(xi_x=xi, xi_y=xi, xi_z=xi)
    model = TowerModel(p)
    dF1 = np.array([40.0, -25.0, 12.0])
    dF2 = np.array([60.0, 75.0, -30.0])
    F = model.static_forces + np.concatenate([dF1, dF2])
    load = dF1 + dF2
    xs, vs = scales(p, load)
    x0, v0 = 0.3 * xs, -0.7 * vs
    s = np.concatenate([x0, v0])
    dt, n = 0.01, 500
    for i in range(1, n + 1):
        model.advance(s, F, dt)
        if i % 25 == 0:
            for d in range(3):
                x, v = closed_form(i * dt, p.modal("f")[d], xi, p.modal("mass")[d], load[d],
                                   x0[d], v0[d])
                assert abs(s[d] - x) <= 1e-10 * xs[d], (AXES[d], i)
                assert abs(s[3 + d] - v) <= 1e-10 * vs[d], (AXES[d], i)
    # and it settles on the static deflection load/k (xi = 0 never settles)
    if xi >= 0.5:
        np.testing.assert_allclose(s[:3], load / p.stiffness, rtol=1e-10)


def test_step_coefficients_match_the_matrix_exponential():
    """The closed form against scipy's expm of the augmented system [A, B; 0, 0] dt
    (docs/MODEL.md s.10.1), normwise (each entry on its own scale)."""
    for f, xi, mass in ((1.8, 0.02, 1500.0), (10.0, 0.02, 3000.0), (2.0, 0.0, 800.0),
                        (0.7, 0.9, 50.0)):
        w = 2 * math.pi * f
        k, c = mass * w**2, 2 * xi * mass * w
        scale = np.array([[1, 1 / w, 1 / k], [w, 1, 1 / (mass * w)]])
        for dt in (1e-6, 1e-3, 0.01, 0.1, 0.5):
            A = np.array([[0, 1, 0], [-k / mass, -c / mass, 1 / mass], [0, 0, 0]]) * dt
            E = expm(A)[:2]
            C = step_coefficients(f, xi, mass, dt)
            assert np.max(np.abs(C - E) / scale) < 1e-13, (f, xi, dt)
            # Gamma keeps its relative precision for small steps: ~ dt^2/(2 mass)
            assert C[0, 2] == pytest.approx(E[0, 2], rel=1e-12)


# -- free vibration --------------------------------------------------------------------
@pytest.mark.parametrize("d", range(3), ids=AXES)
def test_free_vibration_frequency_and_logarithmic_decrement(d):
    """Released from a displacement with static inputs: the damped period from the zero
    crossings and the logarithmic decrement from successive peaks of the time series,
    against f sqrt(1 - xi^2) and xi."""
    p = TowerParameters()
    model = TowerModel(p)
    f, xi = p.modal("f")[d], p.modal("xi")[d]
    dt = 1.0 / (f * 997.3)                 # ~1000 samples per period, not commensurate
    n_periods = 12
    n = int(n_periods / (f * dt))
    s, F = model.initial_state(), model.inputs()
    s[d] = 0.01
    x = np.empty(n + 1)
    x[0] = s[d]
    for i in range(1, n + 1):
        model.advance(s, F, dt)
        x[i] = s[d]
    t = np.arange(n + 1) * dt
    # upward zero crossings, linearly interpolated
    i = np.nonzero((x[:-1] < 0) & (x[1:] >= 0))[0]
    crossings = t[i] - x[i] * dt / (x[i + 1] - x[i])
    period = (crossings[-1] - crossings[0]) / (len(crossings) - 1)
    assert len(crossings) >= 10
    assert 1.0 / period == pytest.approx(f * math.sqrt(1 - xi**2), rel=1e-8)
    # maxima, refined by a parabola through the three samples around each
    j = np.nonzero((x[1:-1] > x[:-2]) & (x[1:-1] >= x[2:]))[0] + 1
    y0, y1, y2 = x[j - 1], x[j], x[j + 1]
    peaks = y1 - 0.125 * (y2 - y0) ** 2 / (y2 - 2 * y1 + y0)
    assert len(peaks) >= 10
    delta = np.log(peaks[:-1] / peaks[1:])
    assert np.ptp(delta) < 1e-6 * np.mean(delta)          # constant: exponential decay
    delta = np.mean(delta)
    assert delta / math.sqrt(4 * math.pi**2 + delta**2) == pytest.approx(xi, rel=1e-9)


# -- step-size independence -------------------------------------------------------------
def test_the_state_does_not_depend_on_how_an_interval_is_cut():
    """10 s of constant forcing in 1, 100 or 2000 steps (and unequal steps): the same
    state to 1e-12 of each quantity's scale."""
    model = TowerModel(TowerParameters())
    p = model.params
    F = model.inputs(F1_x=-29900.0, F2_y=-1200.0, F1_z=50.0)
    load = model.load(F)
    xs, vs = scales(p, load)
    start = np.concatenate([-0.5 * xs, 0.8 * vs])
    results = []
    for steps in ([10.0], [0.1] * 100, [0.005] * 2000, [3.0, 0.25, 6.0, 0.75]):
        s = start.copy()
        for dt in steps:
            model.advance(s, F, dt)
        results.append(s)
    scale = np.concatenate([xs, vs])
    for s in results[1:]:
        assert np.max(np.abs(s - results[0]) / scale) < 1e-12
    # and it is the continuous solution at t = 10 s
    for d in range(3):
        x, v = closed_form(10.0, p.modal("f")[d], p.modal("xi")[d], p.modal("mass")[d],
                           load[d], start[d], start[3 + d])
        assert abs(results[0][d] - x) < 1e-12 * xs[d]
        assert abs(results[0][3 + d] - v) < 1e-12 * vs[d]


def test_step_matrix_is_cached_and_dt_checked():
    model = TowerModel(TowerParameters())
    assert model.step_matrix(0.01) is model.step_matrix(0.01)
    s = np.array([1e-3, 0, 0, 0, 0, 0.0])
    model.advance(s, model.inputs(F1_x=0.0), 0.0)
    assert s.tolist() == [1e-3, 0, 0, 0, 0, 0]
    for bad in (-0.01, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="dt"):
            model.advance(s, model.inputs(), bad)
    # a strided state (a column of a record) and a list of forces work too
    record = np.zeros((6, 3))
    record[0, 1] = 1e-3
    model.advance(record[:, 1], list(model.inputs()), 0.01)
    np.testing.assert_array_equal(record[:, 1], model.step(s, model.inputs(), 0.01))


# -- harmonic forcing ------------------------------------------------------------------
@pytest.mark.parametrize("r", [0.5, 1.0, 2.0])
def test_harmonic_forcing_amplitude_matches_the_dynamic_amplification(r):
    """F1_z = F0 sin(W t) sampled at the start of each step (zero-order hold, as a master
    does) with dt = 2e-3 s. The held signal's fundamental is sinc(W dt/2) F0, delayed by
    dt/2, so the steady amplitude is X = (F0/k) / sqrt((1 - r^2)^2 + (2 xi r)^2) times
    sinc(W dt/2) = 1 - (W dt)^2/24 + ...; the held signal's harmonics near multiples of
    1/dt alias onto W in the samples at ~(w dt)^3 ~ 1e-8 of X. So the measured amplitude
    is X to (W dt)^2/24 (2.1e-5 at r = 1, 8.5e-5 at r = 2; asserted with a margin of
    1.5), and X sinc(W dt/2) to 1e-7 (measured: 2e-10, 7e-12, 1.3e-8 at r = 0.5, 1, 2)."""
    p = TowerParameters(xi_z=0.05)
    model = TowerModel(p)
    f, xi, k = p.f_z, p.xi_z, p.stiffness[2]
    W = 2 * math.pi * f * r
    F0, dt = 100.0, 2e-3
    X = (F0 / k) / math.sqrt((1 - r**2) ** 2 + (2 * xi * r) ** 2)
    phase = math.atan2(2 * xi * r, 1 - r**2)
    s = model.initial_state()
    s[2], s[5] = X * math.sin(-phase), X * W * math.cos(-phase)   # start on the steady state
    F = model.inputs()
    transient = 20.0 / (xi * 2 * math.pi * f)     # e^-20 of the start error (~W dt/2)
    period_steps = 2 * math.pi / W / dt
    n_keep = int(round(10 * period_steps))
    n_total = int(transient / dt) + n_keep
    z = np.empty(n_keep)
    for i in range(n_total):
        F[2] = p.F1_z_static + F0 * math.sin(W * i * dt)
        model.advance(s, F, dt)
        if i >= n_total - n_keep:
            z[i - (n_total - n_keep)] = s[2]
    t = (np.arange(n_total - n_keep, n_total) + 1) * dt
    basis = np.column_stack([np.sin(W * t), np.cos(W * t), np.ones_like(t)])
    (a, b, _), *_ = np.linalg.lstsq(basis, z, rcond=None)
    amplitude = math.hypot(a, b)
    zoh = math.sin(W * dt / 2) / (W * dt / 2)
    assert amplitude == pytest.approx(X, rel=(W * dt) ** 2 / 24 * 1.5)
    assert amplitude == pytest.approx(X * zoh, rel=1e-7)


# -- outputs ----------------------------------------------------------------------------
def test_acceleration_output_is_the_derivative_of_the_velocity():
    """Central difference of the velocity over +-h converges to the output acceleration
    like h^2 (constant forces, so the equation of motion holds along the path)."""
    model = TowerModel(TowerParameters())
    p = model.params
    F = model.inputs(F2_x=30250.0, F1_y=-1300.0, F2_z=-80.0)
    xs, vs = scales(p, model.load(F))
    s0 = np.concatenate([0.4 * xs, -0.6 * vs])
    model.advance(s0, F, 0.123)          # some state along the path
    a = model.outputs(s0, F)[6:]
    acc_scale = 2 * math.pi * p.modal("f") * vs
    errors = []
    for h in (1e-3, 1e-4):
        s1 = model.step(s0, F, h)
        s2 = model.step(s1, F, h)
        fd = (s2[3:] - s0[3:]) / (2 * h)
        errors.append(np.abs(fd - model.outputs(s1, F)[6:]) / acc_scale)
    # truncation error h^2 v'''/6 ~ (w h)^2/6 of the acceleration's scale (6.6e-6 for y
    # at h = 1e-4); rounding, eps/(w h) ~ 1e-14, is far below
    for h, e in zip((1e-3, 1e-4), errors):
        assert np.all(e < 2 * (2 * math.pi * p.modal("f") * h) ** 2 / 6)
    assert np.all(errors[1] < errors[0] / 50)     # h^2: a factor ~100 per decade
    # the output is the equation of motion, and rhs agrees
    residual = p.modal("mass") * a + p.damping * s0[3:] + p.stiffness * s0[:3] - model.load(F)
    assert np.all(np.abs(residual) < 1e-12 * np.abs(model.load(F)).max())
    np.testing.assert_array_equal(model.outputs(s0, F)[:6], s0)
    np.testing.assert_allclose(model.rhs(s0, F), np.concatenate([s0[3:], a]), rtol=1e-14)
    out = np.empty(9)
    assert model.outputs(s0, F, out) is out


# -- parameter checks -------------------------------------------------------------------
@pytest.mark.parametrize("name, value, rule", [
    ("mass_x", 0.0, "must be in [1, 1e+09]"),
    ("mass_z", -5.0, "must be in [1, 1e+09]"),
    ("f_y", 0.0, "must be in [0.001, 1000]"),
    ("f_x", float("nan"), "must be finite"),
    ("xi_z", 1.0, "must be in [0, 1)"),
    ("xi_x", -0.01, "must be in [0, 1)"),
    ("xi_y", float("inf"), "must be finite"),
    ("F2_y_static", float("inf"), "must be finite"),
    ("F1_x_static", "30 kN", "must be a real number"),
    ("mass_y", True, "must be a real number"),
])
def test_validation_names_the_variable_and_the_range(name, value, rule):
    params = TowerParameters(**{name: value})
    for check in (params.validate, lambda: TowerModel(params)):
        with pytest.raises(ParameterError) as info:
            check()
        assert info.value.name == name
        assert str(info.value).startswith(f"{name} = {value!r}: {rule}")
        assert "[" in str(info.value)    # the meaning comes with its unit


# -- the line-stiffness predictor (co-simulation coupling aid) ----------------------------
def _lagged_spring(params, K_true, h, T):
    """The tower under a spring to ground K_true whose force is fed as a master feeds the
    line's force: computed from the displacement at the start of each step, held over it."""
    model = TowerModel(params)
    s = model.initial_state()
    s[0] = 1e-3
    F = model.inputs()
    us = []
    for _ in range(int(round(T / h))):
        F[3] = params.F2_x_static - K_true * s[0]
        model.advance(s, F, h)
        us.append(s[0])
    return np.array(us)


def test_line_stiffness_makes_a_self_dependent_force_exact():
    """With K = the true stiffness the predicted force is the true one: the lagged loop
    equals the exact oscillator of stiffness k + K_true at any step."""
    K = 3.2e5
    p = TowerParameters(line_stiffness_x=K)
    h, T = 0.01, 5.0
    got = _lagged_spring(p, K, h, T)
    k, m, c = p.stiffness[0], p.mass_x, p.damping[0]
    w = math.sqrt((k + K) / m)
    xi = c / (2 * m * w)
    wd = w * math.sqrt(1 - xi**2)
    t = h * np.arange(1, len(got) + 1)
    exact = 1e-3 * np.exp(-xi * w * t) * (np.cos(wd * t) + xi * w / wd * np.sin(wd * t))
    assert np.max(np.abs(got - exact)) <= 1e-12


def test_held_line_force_is_unstable_at_10_ms_and_the_predictor_is_not():
    """The negative damping K h/2 of a held force beats the tower's 2 % damping for the
    default spans' K_x = 3.2e5 N/m at h = 10 ms (growth), not with the predictor."""
    K, h, T = 3.2e5, 0.01, 60.0
    held = _lagged_spring(TowerParameters(), K, h, T)
    predicted = _lagged_spring(TowerParameters(line_stiffness_x=K), K, h, T)
    assert np.max(np.abs(held[-500:])) > 2e-3          # grew beyond its start of 1 mm
    assert np.max(np.abs(predicted[-500:])) < 1e-8      # decayed as the damping says
