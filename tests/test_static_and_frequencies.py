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
    assert f["v1"] == pytest.approx(0.552, abs=0.0005)   # S1
    assert f["v2"] == pytest.approx(0.892, abs=0.0005)   # A1
    assert f["w2"] == pytest.approx(0.892, abs=0.0005)   # O2
    assert f["w1"] == pytest.approx(0.446, abs=0.0005)   # O1
    assert f["theta1"] == pytest.approx(2.183, abs=0.0005)
    assert f["theta2"] == pytest.approx(4.366, abs=0.0005)
    # taut-string theory for the out-of-plane and torsional modes
    assert f["w1"] == pytest.approx(math.sqrt(TABLE1.H / TABLE1.m) / (2 * TABLE1.l), rel=1e-6)
    assert f["theta1"] == pytest.approx(math.sqrt(TABLE1.GJ / TABLE1.I) / (2 * TABLE1.l), rel=1e-6)


def irvine_first_symmetric(p: LineParameters) -> float:
    """Irvine: tan(wb/2) = wb/2 - (4/lambda^2)(wb/2)^3, first root above pi [Hz]."""
    lam2 = static_configuration(p).irvine_lambda2
    g = lambda y: math.tan(y) - y + (4.0 / lam2) * y**3   # y = wb/2
    y = brentq(g, math.pi / 2 + 1e-9, 3 * math.pi / 2 - 1e-9)
    return 2 * y * math.sqrt(p.H / p.m) / p.l / (2 * math.pi)


@pytest.mark.parametrize("n_modes", [5, 7])
def test_symmetric_in_plane_converges_to_irvine(n_modes):
    exact = irvine_first_symmetric(TABLE1)
    assert exact == pytest.approx(0.5509, abs=0.00005)
    f = _by_label(natural_frequencies(TABLE1.with_changes(n_modes=n_modes)))
    assert abs(f["v1"] / exact - 1) < 1e-3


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
