"""Static catenary and natural frequencies against theory (docs/MODEL.md s.2, s.4, Irvine)."""
import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from galloping import GallopingModel, LineParameters, static_configuration
from galloping.linear import natural_frequencies

TABLE1 = LineParameters(e_r=0.0)


def test_catenary_sag_length_and_irvine_parameter():
    p = TABLE1
    st = static_configuration(p)
    a = p.m * p.g / (2 * p.H)
    # closed forms of the catenary: sag and arc length
    assert st.sag == pytest.approx((1 / a) * math.sinh(a * p.l / 2) ** 2, rel=1e-12)
    assert st.arc_length == pytest.approx((2 / (2 * a)) * math.sinh(a * p.l), rel=1e-12)
    # the shallow-cable assumption of docs/MODEL.md s.2 holds for Table 1
    assert st.slope_B**2 < 0.0025
    L_e_ref, _ = quad(lambda x: (1 + math.sinh(a * (p.l - 2 * x)) ** 2) ** 1.5, 0, p.l)
    assert st.effective_length == pytest.approx(L_e_ref, rel=1e-12)
    assert st.irvine_lambda2 == pytest.approx(6.46, abs=0.005)


def test_modal_integrals_c_k_match_parabola():
    p = TABLE1.with_changes(n_modes=4)
    c = static_configuration(p).c
    parabola = [-(p.m * p.g / p.H) * 2 * p.l / (k * math.pi) if k % 2 else 0.0 for k in range(1, 5)]
    np.testing.assert_allclose(c, parabola, rtol=2e-3, atol=1e-12)


def _by_label(modes):
    return {m.label: m.frequency for m in modes}


def test_natural_frequencies_two_modes():
    f = _by_label(natural_frequencies(TABLE1))
    # the README's figures [Hz], to their 4 decimals
    assert f["v1"] == pytest.approx(0.5519, abs=5e-5)   # S1
    assert f["v2"] == pytest.approx(0.8921, abs=5e-5)   # A1
    assert f["w2"] == pytest.approx(0.8921, abs=5e-5)   # O2
    assert f["w1"] == pytest.approx(0.4460, abs=5e-5)   # O1
    assert f["theta1"] == pytest.approx(2.1829, abs=5e-5)   # T1
    assert f["theta2"] == pytest.approx(4.3659, abs=5e-5)   # T2
    # taut-string theory for the out-of-plane and torsional modes
    assert f["w1"] == pytest.approx(math.sqrt(TABLE1.H / TABLE1.m) / (2 * TABLE1.l), rel=1e-6)
    assert f["theta1"] == pytest.approx(math.sqrt(TABLE1.GJ / TABLE1.I) / (2 * TABLE1.l), rel=1e-6)


def irvine_first_symmetric(p: LineParameters) -> float:
    """Irvine: tan(wb/2) = wb/2 - (4/lambda^2)(wb/2)^3, first root above pi [Hz]."""
    lam2 = static_configuration(p).irvine_lambda2
    g = lambda y: math.tan(y) - y + (4.0 / lam2) * y**3   # y = wb/2
    y = brentq(g, math.pi / 2 + 1e-9, 3 * math.pi / 2 - 1e-9)
    return 2 * y * math.sqrt(p.H / p.m) / p.l / (2 * math.pi)


#: the README: S1 above Irvine's exact 0.55094 Hz by +0.17 % at N = 2, +0.014 % at N = 5,
#: +0.009 % at N = 9 (each to its last digit); N = 7 lies between
IRVINE_EXCESS = {2: (0.00165, 0.00175), 5: (0.000135, 0.000145), 7: (0.00009, 0.000135),
                 9: (0.000085, 0.000095)}


@pytest.mark.parametrize("n_modes", sorted(IRVINE_EXCESS))
def test_symmetric_in_plane_converges_to_irvine(n_modes):
    exact = irvine_first_symmetric(TABLE1)
    assert exact == pytest.approx(0.55094, abs=5e-6)
    f = _by_label(natural_frequencies(TABLE1.with_changes(n_modes=n_modes)))
    low, high = IRVINE_EXCESS[n_modes]
    assert low <= f["v1"] / exact - 1 < high   # from above (Galerkin), converging


def test_eccentricity_couples_but_keeps_frequencies_real():
    modes = natural_frequencies(LineParameters())   # e_r = 7.5 mm
    assert len(modes) == 6
    theta1 = next(m for m in modes if m.label == "theta1")
    # the eccentric ice couples torsion to translation
    assert theta1.participation[0] + theta1.participation[1] > 1e-3
    assert all(abs(m.eigenvalue.real) < 1e-6 for m in modes)


@pytest.mark.parametrize("g", [5e-324, 1e-12, 1e-3])
def test_a_vanishing_load_gives_the_parabolas_sag(g):
    """A tiny g (the fuzzer's 5e-324 underflows m g/(2H) to 0) must not divide by zero: the
    catenary tends to the parabola, sag m g l^2/(8H)."""
    p = LineParameters(g=g)
    sag = static_configuration(p).sag
    assert sag == pytest.approx(p.m * g * p.l**2 / (8.0 * p.H), rel=1e-9, abs=1e-300)
    assert GallopingModel(p).internal_step > 0.0
