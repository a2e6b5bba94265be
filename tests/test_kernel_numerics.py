"""The kernel's own numerical tools (they compile into the native FMU, so no LAPACK):
spectral radius by Hessenberg reduction and Francis QR, Gauss-Legendre by Newton, the 3x3
inverse, and the set-up they serve, each against numpy's independent implementation."""
import numpy as np
import pytest

from galloping import GallopingModel, LineParameters
from galloping.jit import load_kernel

K = load_kernel()


def radius(a):
    work = np.array(a, dtype=float, order="C")
    return K.spectral_radius(work, work.shape[0])


def test_spectral_radius_of_random_dense_matrices():
    rng = np.random.default_rng(7)
    for _ in range(200):
        n = int(rng.integers(1, 41))
        a = rng.standard_normal((n, n)) * 10.0 ** rng.uniform(-3, 3)
        exact = np.max(np.abs(np.linalg.eigvals(a)))
        assert radius(a) == pytest.approx(exact, rel=1e-10)


@pytest.mark.parametrize("n", [6, 12, 24, 60, 384])
def test_spectral_radius_of_second_order_systems(n):
    """[[0, I], [-K, -C]] with frequencies over six decades (the model's Jacobians)."""
    rng = np.random.default_rng(n)
    half = n // 2
    q, _ = np.linalg.qr(rng.standard_normal((half, half)))
    omega = 10.0 ** rng.uniform(-1.5, 1.5, half)
    stiffness = q @ np.diag(omega**2) @ q.T
    damping = 0.05 * q @ np.diag(omega) @ q.T + 0.01 * rng.standard_normal((half, half))
    a = np.block([[np.zeros((half, half)), np.eye(half)], [-stiffness, -damping]])
    assert radius(a) == pytest.approx(np.max(np.abs(np.linalg.eigvals(a))), rel=1e-10)


@pytest.mark.parametrize("a,expected", [
    (np.zeros((5, 5)), 0.0),
    (np.diag([1.0, -7.0, 3.0]), 7.0),
    (np.triu(np.arange(1.0, 17.0).reshape(4, 4)), 16.0),
    (np.array([[0.0, 4.0], [-4.0, 0.0]]), 4.0),
    (np.array([[-2.5]]), 2.5),
    (np.roll(np.eye(7), 1, axis=1), 1.0),   # a cyclic permutation: needs the exceptional shifts
])
def test_spectral_radius_of_special_matrices(a, expected):
    assert radius(a) == pytest.approx(expected, rel=1e-12, abs=1e-300)


def test_spectral_radius_of_a_matrix_with_nan_is_inf():
    a = np.eye(3)
    a[1, 2] = np.nan
    assert radius(a) == np.inf


@pytest.mark.parametrize("n", [*range(1, 65), 100, 200, 1000, pytest.param(4096, marks=pytest.mark.slow)])
def test_gauss_legendre_equals_numpy(n):
    x, w = np.empty(n), np.empty(n)
    K.gauss_legendre(n, x, w)
    t, v = np.polynomial.legendre.leggauss(n)
    np.testing.assert_allclose(x, 0.5 * (t + 1.0), rtol=0, atol=1e-14)
    if n <= 100:
        # numpy's own weights err by up to 1.2e-12 at n = 41 and 2e-11 at n = 200
        # (against 50-digit mpmath values; the kernel's: 1.6e-14 and 9e-14)
        np.testing.assert_allclose(w, 0.5 * v, rtol=5e-12)
    assert abs(np.sum(w) - 1.0) < 1e-14
    assert abs(np.sum(w * x) - 0.5) < 1e-14
    if n >= 8:   # a smooth integrand: int_0^1 cos(3 x) dx
        assert np.sum(w * np.cos(3.0 * x)) == pytest.approx(np.sin(3.0) / 3.0, rel=1e-13)
    if n <= 30:  # exact for polynomials of degree 2n - 1
        assert np.sum(w * x ** (2 * n - 1)) == pytest.approx(1.0 / (2 * n), rel=1e-13)


def test_inverse_of_the_mass_blocks_and_the_step_table_equal_numpys():
    model = GallopingModel(LineParameters(e_r=0.011, n_modes=3))
    np.testing.assert_allclose(model.minv, np.linalg.inv(model.mass_blocks), rtol=1e-13)
    # the tabulated radius: eigenvalues of the central-difference Jacobian at rest
    n = model.n_states
    for U, r in zip(K.STEP_CAP_WIND_SPEEDS[:6], model.spectral_radius):
        J = np.empty((n, n))
        for i in range(n):
            sp, sm = np.zeros(n), np.zeros(n)
            sp[i], sm[i] = 1e-6, -1e-6
            J[:, i] = (model.rhs(sp, model.inputs(U)) - model.rhs(sm, model.inputs(U))) / 2e-6
        assert r == pytest.approx(np.max(np.abs(np.linalg.eigvals(J))), rel=1e-6)
