"""Read-only arrays: values computed once and shared (by the iterations of a run, by caches).

A cache can keep an array as its key without a copy only when nothing can write to it:
:func:`freeze` makes arrays so, :func:`frozen` tells.
"""

import numpy as np


def freeze(x: np.ndarray) -> np.ndarray:
    """``x``, made read-only together with the arrays it views (so the caller must own them)."""
    b = x
    while isinstance(b, np.ndarray):
        b.flags.writeable = False
        b = b.base
    return x


def frozen(a) -> bool:
    """Whether nothing can change ``a``'s numbers through it or the arrays it views: it and every
    array base below it are read-only (a buffer other than ``bytes`` counts as writable)."""
    while a is not None:
        if not isinstance(a, np.ndarray) or a.flags.writeable:
            return isinstance(a, bytes)
        a = a.base
    return True


def bits(a: np.ndarray) -> np.ndarray:
    """The array's elements as unsigned integers of the same size (so -0.0 != 0.0 and NaN == NaN)."""
    return a.reshape(-1).view(f"u{a.dtype.itemsize}") if a.dtype.itemsize in (1, 2, 4, 8) else a.reshape(-1)


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether ``a`` and ``b`` hold the same elements bit for bit (dtype and shape included);
    three samples first, so two different records are told apart without a pass over them."""
    if a.dtype != b.dtype or a.shape != b.shape:
        return False
    va, vb = bits(a), bits(b)
    n = va.size
    if n and (va[0] != vb[0] or va[n // 2] != vb[n // 2] or va[-1] != vb[-1]):
        return False
    return bool(np.array_equal(va, vb))


def shared(x: np.ndarray, pool: list) -> np.ndarray:
    """The array of ``pool`` equal to ``x`` bit for bit, else ``x`` frozen and added to ``pool``:
    equal values computed twice (the sample times of two references) become one object."""
    for y in pool:
        if same_bits(x, y):
            return y
    pool.append(freeze(x))
    return x
