"""Read-only arrays: values computed once and shared (by the iterations of a run, by caches).

A run stores an array that it records again unchanged only once (see
:meth:`ilcrun.store.RunWriter.write_iteration`), and it can only know "unchanged" for
arrays nothing can write to: :func:`freeze` makes them so, :func:`frozen` tells.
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
