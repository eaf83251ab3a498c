"""Basis functions on the commutation-angle domain, shared by the learning laws.

Aarnoudse (2019), ch. 3: the compensating input and the sampled error of one
step are parameterised as ``u(alpha) = psi(alpha)^T theta`` (eq. 3.4-3.7).
Section 3.5 compares

* radial basis functions (Table 3.1), ``r = |alpha - c_k|``, shape factor ``eta``:

  ====================  ==============================
  Gaussian              ``exp(-(eta r)^2)``
  multiquadric          ``sqrt(1 + (eta r)^2)``
  inverse multiquadric  ``1 / sqrt(1 + (eta r)^2)``
  inverse quadratic     ``1 / (1 + (eta r)^2)``        (eq. 3.48, the thesis' choice)
  ====================  ==============================

  with equidistant centres ``c_k`` on ``[0, 2 pi]`` (section 3.5.3);
* a Fourier series (offset, ``order`` cosines and sines, section 3.5.2) with a
  fixed base period;
* polynomials (section 3.5.2). They are evaluated as Legendre polynomials of
  ``x = 2 (alpha - a) / (b - a) - 1``: the same function space as powers of alpha,
  but far better conditioned for 30 functions.

Every basis is evaluated at arbitrary, possibly non-equidistant alpha samples
(eq. 1.2) and returns a matrix of shape ``(n_samples, n_basis)``; that matrix is
the transpose ``psi_bar_j^T`` of eq. 3.42.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

TWO_PI = 2.0 * np.pi

RBF_KINDS = ("gaussian", "multiquadric", "inverse_multiquadric", "inverse_quadratic")


def rbf_kernel(kind: str, r, eta: float):
    """Radial kernel ``psi(r)`` of Table 3.1 for distance ``r`` and shape ``eta``.

    Formed in one new array (``(n, M)`` distance matrices of long records are large).
    """
    if kind not in RBF_KINDS:
        raise ValueError(f"unknown radial basis kind {kind!r}; expected one of {RBF_KINDS}")
    q = np.asarray(eta * np.asarray(r, dtype=float))
    np.square(q, out=q)
    if kind == "gaussian":
        return np.exp(np.negative(q, out=q), out=q)
    q += 1.0
    if kind == "multiquadric":
        return np.sqrt(q, out=q)
    if kind == "inverse_multiquadric":
        np.sqrt(q, out=q)
    return np.divide(1.0, q, out=q)


@dataclass(frozen=True)
class RBFBasis:
    """``n`` radial basis functions of Table 3.1 with equidistant centres.

    Centres: ``numpy.linspace(lo, hi, n)`` on ``domain = (lo, hi)`` (default
    ``[0, 2 pi]``, section 3.5.3). ``eta`` is the shape factor (1/rad);
    the thesis uses 30 inverse quadratic functions with ``eta = 1``.
    """

    kind: str = "inverse_quadratic"
    n: int = 30
    eta: float = 1.0
    domain: tuple = (0.0, TWO_PI)

    def __post_init__(self):
        if self.kind not in RBF_KINDS:
            raise ValueError(f"unknown radial basis kind {self.kind!r}; expected one of {RBF_KINDS}")
        if int(self.n) < 1:
            raise ValueError(f"need at least one basis function, got n={self.n}")
        if not self.eta > 0:
            raise ValueError(f"shape factor eta must be positive, got {self.eta}")

    @property
    def n_basis(self) -> int:
        return int(self.n)

    @functools.cached_property
    def centres(self):
        """The equidistant centres ``c_k`` (section 3.5.3), computed once per basis (read-only)."""
        lo, hi = self.domain
        c = np.linspace(lo, hi, self.n_basis)
        c.flags.writeable = False
        return c

    def __call__(self, alpha):
        a = np.asarray(alpha, dtype=float).reshape(-1)
        r = np.subtract(a[:, None], self.centres[None, :])
        return rbf_kernel(self.kind, np.abs(r, out=r), self.eta)

    def combine(self, alpha, theta):
        """``psi(alpha)^T theta`` (eq. 3.4), equal to ``self(alpha) @ theta`` up to rounding.

        Summed over the functions in order, vectorised over the samples, without the
        ``(n, M)`` matrix.
        """
        a = np.asarray(alpha, dtype=float).reshape(-1)
        theta = np.asarray(theta, dtype=float).reshape(-1)
        if theta.size != self.n_basis:
            return self(a) @ theta
        out = np.zeros(a.size)
        for ck, tk in zip(self.centres, theta):
            out += tk * rbf_kernel(self.kind, np.abs(a - ck), self.eta)
        return out


@dataclass(frozen=True)
class FourierBasis:
    """Offset plus ``order`` cosine/sine pairs with base period ``period`` (rad).

    ``n_basis = 2 order + 1`` (the thesis' 15th-order series has 31 functions).
    Columns: ``1, cos(w a), sin(w a), cos(2 w a), sin(2 w a), ...``, ``w = 2 pi / period``.
    """

    order: int = 15
    period: float = TWO_PI

    @property
    def n_basis(self) -> int:
        return 2 * int(self.order) + 1

    def __call__(self, alpha):
        a = np.asarray(alpha, dtype=float).reshape(-1)
        w = TWO_PI / self.period
        k = np.arange(1, int(self.order) + 1)
        ph = np.outer(a, k * w)
        out = np.empty((a.size, self.n_basis))
        out[:, 0] = 1.0
        out[:, 1::2] = np.cos(ph)
        out[:, 2::2] = np.sin(ph)
        return out


@dataclass(frozen=True)
class PolynomialBasis:
    """Polynomials of degree ``0 .. n-1`` on ``domain`` (Legendre form, see module doc)."""

    n: int = 30
    domain: tuple = (0.0, TWO_PI)

    @property
    def n_basis(self) -> int:
        return int(self.n)

    def __call__(self, alpha):
        lo, hi = self.domain
        x = 2.0 * (np.asarray(alpha, dtype=float).reshape(-1) - lo) / (hi - lo) - 1.0
        return np.polynomial.legendre.legvander(x, self.n_basis - 1)


def make_basis(kind: str, n: int = 30, eta: float = 1.0, period: float = TWO_PI):
    """Build a basis by name: one of :data:`RBF_KINDS`, ``"fourier"`` or ``"polynomial"``.

    For ``"fourier"`` ``n`` must be odd (``order = (n - 1) / 2``).
    """
    if kind in RBF_KINDS:
        return RBFBasis(kind=kind, n=n, eta=eta)
    if kind == "fourier":
        if n % 2 != 1:
            raise ValueError(f"a Fourier basis has an odd number of functions (2*order+1), got {n}")
        return FourierBasis(order=(n - 1) // 2, period=period)
    if kind == "polynomial":
        return PolynomialBasis(n=n)
    raise ValueError(f"unknown basis kind {kind!r}")


def gram_matrix(basis, weight=1.0, n_quad: int = 4001, domain=(0.0, TWO_PI)):
    """``int W(alpha) psi(alpha) psi(alpha)^T d alpha`` over ``domain`` (eq. 3.27).

    ``weight`` is a scalar or a callable of alpha; integrated with the composite
    Simpson rule on ``n_quad`` (odd) points.
    """
    n_quad = int(n_quad) | 1
    a = np.linspace(domain[0], domain[1], n_quad)
    w = np.full(n_quad, float(weight)) if np.isscalar(weight) else np.asarray(weight(a), dtype=float)
    c = np.ones(n_quad)
    c[1:-1:2] = 4.0
    c[2:-1:2] = 2.0
    c *= (a[1] - a[0]) / 3.0
    p = basis(a)
    return p.T @ (p * (w * c)[:, None])
