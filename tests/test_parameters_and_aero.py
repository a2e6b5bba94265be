"""Parameter validation (names, values, ranges in the message) and aero table fitting."""
import math

import numpy as np
import pytest

from galloping import AeroCoefficients, LineParameters, ParameterError
from galloping.aero import fit_coefficients, load_coefficient_table

BAD = [
    ("l", 0.0, "must be in [1, 5000]"), ("H", -1.0, "must be in (0, 1e+07]"),
    ("m", 0.0, "must be in [0.01, 1000]"), ("E", 0.0, "must be in [1e+06, 1e+13]"),
    ("A", -1e-6, "must be in [1e-08, 1]"), ("GJ", 0.0, "must be in (0, 1e+09]"),
    ("I", 0.0, "must be in (0, 100]"), ("D", 0.0, "must be in (0, 1]"), ("g", 0.0, "must be in (0, 100]"),
    ("H", float("nan"), "must be finite"), ("rho_a", float("inf"), "must be finite"),
    ("rho_a", -1.0, "must be in [0, 10]"), ("e_r", 0.02, "must be in [0, "),
    ("theta0", 4.0, "must be in [-pi, pi]"), ("n_quad", 3, "must be in [4, 4096]"),
    ("n_modes", 0, "must be in [1, 64]"), ("x_probe", -1.0, "must be >= 0"),  # its table range first
    ("x_probe", 200.0, "must be in [0, l]"), ("max_internal_step", 0.0, "must be in (0, 10]"),
    ("R_c", -0.01, "must be in [0, 1]"), ("r_y1", float("nan"), "must be finite"),
    # upper bounds (huge but finite values overflowed the model) and non-numbers
    ("H", 1e300, "must be in (0, 1e+07]"), ("r_y3", -2e6, "must be in [-1e+06, 1e+06]"),
    ("n_modes", 2**31 - 1, "must be in [1, 64]"), ("H", "30000", "must be a real number"),
    ("xi_v", 0.02, "must be a sequence of damping ratios"),
]


@pytest.mark.parametrize("name,value,rule", BAD, ids=[f"{n}={v}" for n, v, _ in BAD])
def test_bad_parameter_is_named_with_value_and_range(name, value, rule):
    with pytest.raises(ParameterError) as err:
        LineParameters().with_changes(**{name: value}).validate()
    text = str(err.value)
    assert text.startswith(f"{name} = {value!r}: ")
    assert rule in text


@pytest.mark.parametrize("field", ["xi_v", "xi_w", "xi_theta"])
def test_negative_damping_names_the_mode(field):
    with pytest.raises(ParameterError, match=rf"^{field}2 = -0.1: must be in \[0, 10\]"):
        LineParameters().with_changes(**{field: (0.01, -0.1)}).validate()


def test_defaults_are_valid_and_documented_values():
    p = LineParameters().validate()
    assert (p.H, p.l, p.m, p.E, p.A, p.GJ, p.I) == (30000.0, 125.88, 2.379, 4.78e10, 423.24e-6, 101.0, 0.3344e-3)
    assert math.degrees(p.theta0) == pytest.approx(40.0)
    assert p.R_c_effective == pytest.approx(p.D / 2)
    assert p.damping_ratio("v", 5) == 0.012      # last given value repeats for k > 2
    a = p.aero
    assert (a.r_y1, a.r_y3, a.r_z1, a.r_M1, p.e_r, p.D) == (-6.0, 40.0, -3.0, -6.0, 0.0075, 0.02682)


def test_fit_recovers_a_known_cubic_and_reports_quality(tmp_path):
    rng = np.random.default_rng(7)
    alpha = np.linspace(-0.4, 0.4, 41)
    true = AeroCoefficients(0.1, -5.0, 2.0, 30.0, 1.2, -2.0, 0.5, 0.0, 0.01, -4.0, 0.0, 3.0)
    rows = true.as_rows()
    poly = lambda r: r[0] + r[1] * alpha + r[2] * alpha**2 + r[3] * alpha**3
    noise = 1e-3
    data = [poly(r) + noise * rng.standard_normal(alpha.size) for r in rows]
    path = tmp_path / "table.csv"
    with open(path, "w") as fh:
        fh.write("alpha_deg,C_y,C_z,C_M\n")
        for i in range(alpha.size):
            fh.write(f"{math.degrees(alpha[i])},{data[0][i]},{data[1][i]},{data[2][i]}\n")
    fitted, report = load_coefficient_table(path)
    np.testing.assert_allclose(np.array(fitted.as_rows()), np.array(rows), atol=0.05)
    assert all(abs(report.rms[k] - noise) < 0.5 * noise for k in report.rms)
    assert report.n_points == 41 and "R^2" in str(report)
    # forcing the constant to zero leaves a visible misfit of C_z (true constant 1.2)
    no_const, rep0 = fit_coefficients(alpha, *data, fit_constant=False)
    assert no_const.r_z0 == 0.0 and rep0.rms["C_z"] > 0.3


def test_table_without_angle_column_is_rejected(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("angle,C_y,C_z,C_M\n0,0,0,0\n")
    with pytest.raises(ParameterError, match="alpha"):
        load_coefficient_table(path)
