"""Energy conservation, dynamic tension from support motion, support reactions
(docs/MODEL.md s.3, s.4, s.7), against closed-form theory."""
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from galloping import GallopingModel, LineParameters, static_configuration
from galloping.linear import static_equilibrium

CONSERVATIVE = LineParameters(e_r=0.0, rho_a=0.0, xi_v=(0.0,), xi_w=(0.0,), xi_theta=(0.0,))


def test_energy_conserved_at_finite_amplitude():
    model = GallopingModel(CONSERVATIVE)
    s0 = model.initial_state({"q_v1": 0.8, "q_v2": 0.4, "q_w1": 0.6, "q_w2": 0.3,
                              "q_theta1": 0.05}, rates={"q_w1": 0.5})
    r = model.simulate(100.0, 0.1, state0=s0)
    energy = np.array([model.mechanical_energy(s) for s in r.states])
    tau = r["tau"]
    # finite amplitude: the dynamic tension varies by a sizeable fraction of H
    assert np.ptp(tau) > 0.05 * CONSERVATIVE.H
    assert np.ptp(tau) == pytest.approx(16.5e3, abs=50.0)   # the README: tau varies by 16.5 kN
    # and the tension-energy term matters for the balance
    assert np.max(0.5 * tau**2 * static_configuration(CONSERVATIVE).effective_length
                  / CONSERVATIVE.EA) > 100 * 1e-6 * energy[0]
    drift = np.max(np.abs(energy - energy[0])) / energy[0]
    assert drift < 1e-7   # the README: relative drift 9.5e-8 (RK4 at 5 ms over 100 s)


def test_energy_is_not_conserved_with_damping():
    """The energy check can fail: with Table 1 damping the energy drops."""
    model = GallopingModel(CONSERVATIVE.with_changes(xi_v=(0.01, 0.012)))
    s0 = model.initial_state({"q_v1": 0.5})
    r = model.simulate(20.0, 0.1, state0=s0)
    e = [model.mechanical_energy(s) for s in (r.states[0], r.states[-1])]
    assert e[1] < 0.9 * e[0]


def test_static_support_displacement_changes_tau_by_EA_uB_over_Le():
    model = GallopingModel(CONSERVATIVE)
    uB = 0.02
    u = model.inputs(uB=uB)
    L_e = static_configuration(CONSERVATIVE).effective_length
    assert model.dynamic_tension(model.initial_state(), u) == pytest.approx(
        CONSERVATIVE.EA * uB / L_e, rel=1e-12)
    out = model.outputs(model.initial_state(), u)
    names = model.output_names
    assert out[names.index("tau")] == pytest.approx(CONSERVATIVE.EA * uB / L_e, rel=1e-12)
    assert out[names.index("FA_x")] == pytest.approx(CONSERVATIVE.H + CONSERVATIVE.EA * uB / L_e)


def test_static_equilibrium_after_support_shift_matches_parabolic_cable_equation():
    """Irvine's shallow-cable equation: h L_e/EA = uB - (m g)^2 l^3/24 (1/H^2 - 1/(H+h)^2)."""
    p = CONSERVATIVE.with_changes(n_modes=9)
    model = GallopingModel(p)
    uB = 0.02
    u = model.inputs(uB=uB)
    s = static_equilibrium(model, inputs=u)
    tau = model.dynamic_tension(s, u)
    L_e = static_configuration(p).effective_length
    w = p.m * p.g
    h = brentq(lambda h: h * L_e / p.EA - uB + w**2 * p.l**3 / 24 * (1 / p.H**2 - 1 / (p.H + h) ** 2),
               0.0, p.EA * uB / L_e)
    assert tau == pytest.approx(h, rel=0.01)
    # the stretched span rises: the modal sag change is upward at midspan
    assert model.outputs(s, u)[model.output_names.index("v_l2")] > 0


def _reactions(model, s, u):
    out = model.outputs(s, u)
    get = lambda n: out[model.output_names.index(n)]
    return {n: get(n) for n in ("FA_x", "FA_y", "FA_z", "FB_x", "FB_y", "FB_z", "T_A", "T_B", "tau")}


def test_reactions_balance_weight_at_rest():
    p = LineParameters()
    model = GallopingModel(p)
    F = _reactions(model, model.initial_state(), model.inputs())
    a = p.m * p.g / (2 * p.H)
    weight = 2 * p.H * math.sinh(a * p.l)     # m g * catenary arc length
    assert F["FA_y"] + F["FB_y"] == pytest.approx(-weight, rel=1e-12)
    assert F["FA_y"] == pytest.approx(F["FB_y"], rel=1e-13)   # level supports: half each
    assert F["FA_x"] + F["FB_x"] == 0.0
    assert F["FA_x"] == pytest.approx(p.H)
    assert F["T_A"] == pytest.approx(p.H * math.cosh(a * p.l), rel=1e-12)   # catenary end tension
    assert F["T_B"] == pytest.approx(p.H * math.cosh(a * p.l), rel=1e-12)
    assert F["FA_z"] == F["FB_z"] == 0.0


@pytest.mark.parametrize("N", [2, 15])
def test_reactions_balance_weight_with_dynamic_tension_at_rest(N):
    """uB shifted, at static equilibrium: the supports carry the weight, the horizontal
    forces are H + tau. The reactions come from the equilibrium of the whole span
    (docs/MODEL.md s.7), so this holds to round-off at any N (the old end-slope form of the
    sine series needed N = 15 for 0.5 %); and since (H + tau) v_x + tau y0_x = 0 at this
    equilibrium, each vertical reaction stays the catenary's H y0_x at its end."""
    p = CONSERVATIVE.with_changes(n_modes=N)
    model = GallopingModel(p)
    u = model.inputs(uB=0.02)
    s = static_equilibrium(model, inputs=u)
    F = _reactions(model, s, u)
    st = static_configuration(p)
    assert F["tau"] > 1000.0
    assert F["FA_x"] == pytest.approx(p.H + F["tau"], rel=1e-12)
    assert F["FA_x"] + F["FB_x"] == pytest.approx(0.0, abs=1e-9)
    assert F["FA_y"] + F["FB_y"] == pytest.approx(-st.weight, rel=1e-10)
    assert F["FA_y"] == pytest.approx(p.H * st.slope_A, rel=1e-10)
    assert F["FB_y"] == pytest.approx(-p.H * st.slope_B, rel=1e-10)
    assert F["T_A"] == pytest.approx(math.hypot(p.H + F["tau"], p.H * st.slope_A), rel=1e-12)


def test_lateral_support_offset_swings_reactions():
    p = CONSERVATIVE
    model = GallopingModel(p)
    u = model.inputs(wB=0.5)
    s = static_equilibrium(model, inputs=u)
    F = _reactions(model, s, u)
    # chord rotated toward +z at B: A is pulled toward +z, B toward -z, equal and opposite
    assert F["tau"] > 50.0
    assert F["FA_z"] == pytest.approx((p.H + F["tau"]) * 0.5 / p.l, rel=1e-12)
    assert F["FB_z"] == pytest.approx(-F["FA_z"], rel=1e-12)
    # the stretch of the swung chord only raises tau: the weight is carried as before
    assert F["FA_y"] + F["FB_y"] == pytest.approx(-static_configuration(p).weight, rel=1e-10)
