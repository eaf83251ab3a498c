"""Build the learnable-error filter a config names."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ilcrun.filters.bsn import bsn_filter
from ilcrun.filters.butter import zero_phase_butter


@dataclass(frozen=True)
class ErrorFilter:
    """A learnable-error filter: ``kind`` in {"none", "bsn", "butterworth"}.

    ``half_width`` (samples) is used by ``bsn``; ``cutoff_hz`` and ``order`` by
    ``butterworth``. Calling it filters one trial's signal.
    """

    kind: str = "none"
    half_width: int = 4
    cutoff_hz: float = 100.0
    order: int = 4
    fs_hz: float = 1000.0

    def __call__(self, x):
        x = np.asarray(x, dtype=float)
        if self.kind == "none":
            return x.copy()
        if self.kind == "bsn":
            return bsn_filter(x, self.half_width)
        if self.kind == "butterworth":
            return zero_phase_butter(x, self.cutoff_hz, self.fs_hz, self.order)
        raise ValueError(f"unknown filter kind {self.kind!r}")


def make_error_filter(spec: dict, fs_hz: float) -> ErrorFilter:
    """An :class:`ErrorFilter` from a resolved ``controller.filter`` config section."""
    spec = dict(spec or {})
    return ErrorFilter(fs_hz=fs_hz, **{k: v for k, v in spec.items() if k in ("kind", "half_width", "cutoff_hz", "order")})
