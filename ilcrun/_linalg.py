"""Small dense linear algebra the learning laws need, without importing scipy.linalg.

Importing scipy.linalg takes 0.15-0.2 s (it pulls in scipy's array-API layer); a basis
fit needs one thing from it, the inverse of a small upper-triangular Cholesky factor.
"""

from __future__ import annotations

import numpy as np

from ilcrun._jit import compiled


def upper_triangular_inverse_kernel(R, X):
    """``X = R^-1`` for upper-triangular ``R`` (``n x n``) by back substitution, column by column;
    returns 0, or ``i + 1`` when ``R[i, i]`` is the first zero on the diagonal (then ``X`` is not set),
    as LAPACK's ``trtrs`` reports it."""
    n = R.shape[0]
    for i in range(n):
        if R[i, i] == 0.0:
            return i + 1
    for j in range(n):
        for i in range(n):
            X[i, j] = 0.0
        for i in range(j, -1, -1):
            s = 1.0 if i == j else 0.0
            for k in range(i + 1, j + 1):
                s -= R[i, k] * X[k, j]
            X[i, j] = s / R[i, i]
    return 0


upper_triangular_inverse_jit = compiled(upper_triangular_inverse_kernel, python_budget=0,
                                        aot=[("f8[:, ::1]", "f8[:, ::1]")])


def upper_triangular_inverse(R):
    """``(R^-1, info)`` of an upper-triangular matrix, as ``scipy.linalg.lapack.dtrtrs(R, I)``
    (``info > 0``: ``R[info - 1, info - 1]`` is zero). Entries below the diagonal are ignored."""
    R = np.ascontiguousarray(R, dtype=float)
    if R.ndim != 2 or R.shape[0] != R.shape[1]:
        raise ValueError("R must be square")
    X = np.zeros_like(R)
    info = int(upper_triangular_inverse_jit(R, X))
    return X, info
