"""Basis functions of Table 3.1 and section 3.5.2 at non-equidistant angles."""

import numpy as np
import pytest

from ilcrun.bases import (RBF_KINDS, FourierBasis, PolynomialBasis, RBFBasis, gram_matrix, make_basis,
                          rbf_kernel)

ALPHA = np.sort(np.random.default_rng(3).uniform(0, 2 * np.pi, 137))  # non-equidistant


@pytest.mark.parametrize("kind", RBF_KINDS + ("fourier", "polynomial"))
def test_shape_is_samples_by_functions(kind):
    b = make_basis(kind, 31)
    P = b(ALPHA)
    assert P.shape == (ALPHA.size, b.n_basis) == (137, 31)
    assert np.all(np.isfinite(P))


def test_table_3_1_kernels():
    r = np.array([0.0, 0.5])
    eta = 2.0  # eta r = 0, 1
    assert np.allclose(rbf_kernel("gaussian", r, eta), [1.0, np.exp(-1.0)])
    assert np.allclose(rbf_kernel("multiquadric", r, eta), [1.0, np.sqrt(2.0)])
    assert np.allclose(rbf_kernel("inverse_multiquadric", r, eta), [1.0, 1 / np.sqrt(2.0)])
    assert np.allclose(rbf_kernel("inverse_quadratic", r, eta), [1.0, 0.5])
    with pytest.raises(ValueError):
        rbf_kernel("thin_plate", r, eta)


def test_rbf_centres_equidistant_and_value_one_at_centre():
    b = RBFBasis("inverse_quadratic", 30, 1.0)
    c = b.centres
    assert c[0] == 0.0 and np.isclose(c[-1], 2 * np.pi)
    assert np.allclose(np.diff(c), 2 * np.pi / 29)
    assert np.allclose(np.diag(b(c)), 1.0)


def test_fourier_gram_is_diagonal():
    G = gram_matrix(FourierBasis(order=3), 1.0)
    expect = np.diag([2 * np.pi] + [np.pi] * 6)
    assert np.allclose(G, expect, atol=1e-9)


def test_polynomial_basis_represents_cubic_exactly():
    b = PolynomialBasis(n=4)
    y = 0.3 * ALPHA**3 - ALPHA + 2.0
    theta, *_ = np.linalg.lstsq(b(ALPHA), y, rcond=None)
    assert np.allclose(b(ALPHA) @ theta, y, atol=1e-10)


def test_gram_matrix_with_weight_function_matches_scalar():
    b = RBFBasis("gaussian", 8, 1.5)
    assert np.allclose(gram_matrix(b, lambda a: 3.0 * np.ones_like(a)), 3.0 * gram_matrix(b, 1.0))


def test_bad_basis_parameters_raise():
    with pytest.raises(ValueError):
        RBFBasis("gaussian", 0)
    with pytest.raises(ValueError):
        RBFBasis("gaussian", 5, eta=0.0)
    with pytest.raises(ValueError):
        make_basis("fourier", 30)


@pytest.mark.parametrize("kind", ["gaussian", "multiquadric", "inverse_multiquadric", "inverse_quadratic"])
def test_rbf_matrix_is_table_3_1_of_the_distances(kind):
    b = RBFBasis(kind, 30, 1.3)
    a = np.random.default_rng(3).uniform(-1.0, 8.0, 500)
    q = (1.3 * np.abs(a[:, None] - b.centres[None, :])) ** 2
    ref = {"gaussian": np.exp(-q), "multiquadric": np.sqrt(1.0 + q), "inverse_multiquadric": 1.0 / np.sqrt(1.0 + q),
           "inverse_quadratic": 1.0 / (1.0 + q)}[kind]
    assert np.array_equal(b(a), ref)


@pytest.mark.parametrize("kind", ["inverse_quadratic", "multiquadric", "gaussian"])
def test_combine_equals_matrix_times_theta(kind):
    b = RBFBasis(kind, 30, 1.0)
    a = np.random.default_rng(5).uniform(0.0, 2 * np.pi, 3000)
    theta = np.random.default_rng(6).normal(size=30)
    ref = b(a) @ theta
    assert np.allclose(b.combine(a, theta), ref, rtol=1e-13, atol=1e-13 * np.max(np.abs(ref)))
