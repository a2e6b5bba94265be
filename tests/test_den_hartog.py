"""Den Hartog galloping onset: eigen-analysis and time domain against theory (docs/MODEL.md s.6)."""
import math

import numpy as np
import pytest

from galloping import AeroCoefficients, GallopingModel, LineParameters
from galloping.linear import aeroelastic_eigenvalues, den_hartog_onset, onset_speeds

# in-plane Den Hartog only: r_y1 < 0, no eccentricity, no other coefficient
PARAMS = LineParameters(e_r=0.0, aero=AeroCoefficients.zero(r_y1=-6.0))


@pytest.fixture(scope="module")
def model():
    return GallopingModel(PARAMS)


@pytest.fixture(scope="module")
def onsets(model):
    return onset_speeds(model, U_max=8.0, n_grid=17)


def test_eigen_onset_matches_den_hartog(model, onsets):
    for k, xi in ((1, 0.01), (2, 0.012)):
        f = model.omega_v[k - 1] / (2 * math.pi)
        expected = 8 * math.pi * PARAMS.m * f * xi / (PARAMS.rho_a * PARAMS.D * 6.0)
        assert expected == pytest.approx(den_hartog_onset(PARAMS, f, xi), rel=1e-12)
        # README: the eigen-analysis onset equals the formula to 1e-9. onset_speeds refines
        # the crossing by Brent's method with xtol = 1e-6 m/s (6e-7 of 1.59 m/s); for a pure
        # r_y1 line the growth rate is linear in U, so Brent's secant step lands on the root
        # to round-off (measured: 2e-13 and 5e-14 relative)
        assert onsets[f"v{k}"] == pytest.approx(expected, rel=1e-9)
    # no out-of-plane or torsional galloping without r_z, r_M
    assert all(onsets[lab] is None for lab in ("w1", "w2", "theta1", "theta2"))


def _time_domain_growth(model, U, omega_d, t_end=300.0, dt=0.05):
    s0 = model.initial_state({"q_v1": 1e-3})
    r = model.simulate(t_end, dt, U=U, state0=s0)
    q, qd = r["q_v1"], r.states[:, 3 * model.n_modes]
    envelope = np.sqrt(q**2 + (qd / omega_d) ** 2)
    keep = r.time > 20.0
    slope, _ = np.polyfit(r.time[keep], np.log(envelope[keep]), 1)
    return slope


@pytest.mark.parametrize("factor", [0.9, 1.1])
def test_time_domain_growth_rate_matches_eigenvalue(model, onsets, factor):
    U = factor * onsets["v1"]
    mode = next(m for m in aeroelastic_eigenvalues(model, U) if m.label == "v1")
    assert (mode.growth_rate > 0) == (factor > 1)
    measured = _time_domain_growth(model, U, mode.eigenvalue.imag)
    assert measured == pytest.approx(mode.growth_rate, rel=0.02)
