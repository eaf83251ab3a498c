"""Zero-phase-error tracking controller (ZPETC), Tomizuka 1987.

An approximate stable inverse of a discrete transfer function, used as the
learning filter ``L(z)`` of frequency-domain ILC (Feng et al. 2017, section IV.B:
"L(z) was designed by a ZPETC").

Write the system, in z^-1, as

    P(z) = z^-d B(z^-1) / A(z^-1),   B(z^-1) = B_a(z^-1) B_u(z^-1),

with ``d`` the pure delay (leading zero coefficients of ``b``), ``B_a`` the
*acceptable* zeros (``|z_i| < 1 - margin``, including the leading coefficient)
and ``B_u`` the monic *unacceptable* rest (on or outside the unit circle, or too
close to it). The ZPETC is

    F(z) = z^d A(z^-1) B_u(z) / (B_a(z^-1) B_u(1)^2),

so that ``F(z) P(z) = B_u(z) B_u(z^-1) / B_u(1)^2 = |B_u(e^{j w})|^2 / B_u(1)^2``:
real and non-negative (zero phase) and 1 at zero frequency. Without unacceptable
zeros F is the exact inverse. ``F`` is non-causal: ``B_u(z)`` and ``z^d`` need
preview, which a finite ILC record provides.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Zpetc:
    """A ZPETC ``F(z) = z^d A(z^-1) B_u(z) / (B_a(z^-1) B_u(1)^2)``; see :func:`zpetc`.

    Attributes
    ----------
    delay : int
        ``d``, samples of advance.
    a : ndarray
        ``A(z^-1)``, the system's denominator (FIR numerator of F).
    b_acc : ndarray
        ``B_a(z^-1)``, inverted causally (IIR, stable by construction).
    b_unacc : ndarray
        ``B_u(z^-1)``, monic; applied time-reversed as ``B_u(z)`` (anti-causal FIR).
    zeros_acc, zeros_unacc : ndarray
        The system zeros in each group.
    """

    delay: int
    a: np.ndarray
    b_acc: np.ndarray
    b_unacc: np.ndarray
    zeros_acc: np.ndarray
    zeros_unacc: np.ndarray

    @property
    def gain(self) -> float:
        """``1 / B_u(1)^2``."""
        return 1.0 / float(np.sum(self.b_unacc)) ** 2

    @property
    def preview(self) -> int:
        """Samples of future input F needs: ``d + deg B_u``."""
        return self.delay + len(self.b_unacc) - 1

    def _advance_taps(self):
        """Taps ``g`` with ``y(n) = sum_j g[j] v(n + j)``: ``z^d B_u(z) / B_u(1)^2``."""
        g = np.zeros(self.preview + 1)
        g[self.delay:] = self.b_unacc * self.gain
        return g

    def frequency_response(self, f_cps):
        """``F(e^{j 2 pi f})`` at ``f_cps`` (cycles/sample, any shape)."""
        f = np.asarray(f_cps, dtype=float)
        z = np.exp(2j * np.pi * f)
        zinv = 1.0 / z

        def pz(c, x):
            return np.polyval(np.asarray(c, dtype=float)[::-1], x)

        return z ** self.delay * pz(self.a, zinv) * pz(self.b_unacc, z) * self.gain / pz(self.b_acc, zinv)

    def apply(self, x):
        """Filter a finite record ``x`` (1-D) with F, non-causally, in O(N).

        ``v = lfilter(A, B_a, x)`` from rest, then ``y(n) = sum_j g_j v(n + j)`` with the
        advance taps of ``z^d B_u(z) / B_u(1)^2`` and ``v = 0`` past the end; so the
        last ``preview`` samples of ``y`` lack their future input.
        """
        from scipy.signal import lfilter

        x = np.asarray(x, dtype=float)
        v = lfilter(self.a, self.b_acc, x)
        g = self._advance_taps()
        return np.correlate(np.concatenate([v, np.zeros(len(g) - 1)]), g, mode="valid")

    def apply_adjoint(self, x):
        """The transpose of :meth:`apply` as an N x N matrix, applied without forming it.

        ``apply = U T`` with ``T`` lower-triangular Toeplitz (the IIR) and ``U`` upper
        (the advance). Toeplitz matrices satisfy ``T^T = J T J`` (J the flip), so
        ``apply^T x = J T J (U^T x)`` with ``U^T`` the causal FIR of taps ``g``.
        """
        from scipy.signal import lfilter

        x = np.asarray(x, dtype=float)
        w = lfilter(self._advance_taps(), [1.0], x)
        return lfilter(self.a, self.b_acc, w[::-1])[::-1]

    def to_dict(self) -> dict:
        return {
            "delay": int(self.delay),
            "a": self.a.tolist(),
            "b_acc": self.b_acc.tolist(),
            "b_unacc": self.b_unacc.tolist(),
            "zeros_acc": [[float(z.real), float(z.imag)] for z in self.zeros_acc],
            "zeros_unacc": [[float(z.real), float(z.imag)] for z in self.zeros_unacc],
        }


def zpetc(b, a, margin: float = 0.05) -> Zpetc:
    """ZPETC (Tomizuka 1987) of ``P = b/a`` given in z^-1 (scipy.signal.lfilter convention).

    Parameters
    ----------
    b, a : array_like
        Numerator and denominator of ``P(z)`` in powers of z^-1.
    margin : float
        Zeros with ``|z| < 1 - margin`` are acceptable (cancelled by a causal stable
        IIR); the others are not (their ``B_u`` is made zero-phase instead).

    Raises
    ------
    ValueError
        If ``b`` is all zeros, or ``B_u(1) = 0`` (a zero at z = 1: the DC gain of P is
        zero and no ZPETC exists; e.g. ``S P`` with an integrating feedback controller).
    """
    b = np.atleast_1d(np.asarray(b, dtype=float))
    a = np.atleast_1d(np.asarray(a, dtype=float))
    if not 0 <= margin < 1:
        raise ValueError("margin must lie in [0, 1)")
    nz = np.flatnonzero(b != 0)
    if not nz.size:
        raise ValueError("zpetc: numerator is zero")
    d = int(nz[0])
    bt = np.trim_zeros(b[d:], "b")
    zeros = np.roots(bt) if bt.size > 1 else np.array([], dtype=complex)
    acc = np.abs(zeros) < 1.0 - margin
    z_acc, z_un = zeros[acc], zeros[~acc]
    b_acc = bt[0] * np.real(np.poly(z_acc)) if z_acc.size else np.array([bt[0]])
    b_un = np.real(np.poly(z_un)) if z_un.size else np.array([1.0])
    if abs(np.sum(b_un)) < 1e-12 * np.sum(np.abs(b_un)):
        raise ValueError("zpetc: the system has a zero at z = 1 (zero DC gain); B_u(1) = 0, no ZPETC exists")
    return Zpetc(delay=d, a=a, b_acc=b_acc, b_unacc=b_un, zeros_acc=z_acc, zeros_unacc=z_un)
