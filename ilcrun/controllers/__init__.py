"""Learning laws: small objects with explicit state (see :mod:`ilcrun.controllers.base`).

``LAWS`` maps the config name of a law to "module:class"; each class carries its
config schema (``CONFIG``) and a ``from_config(cfg, rig)`` constructor.
"""

from __future__ import annotations

import importlib

from ilcrun.controllers.base import LearningLaw, Record, Task

LAWS = {
    "p": "ilcrun.controllers.lee2008:PType",
    "cite": "ilcrun.controllers.lee2008:CiteIlc",
    "scilc": "ilcrun.controllers.lee2008:Scilc",
    "excitation": "ilcrun.controllers.excitation:Excitation",
    "freq_ilc": "ilcrun.controllers.feng2017:FrequencyIlc",
    "projection_ilc": "ilcrun.controllers.feng2017:ProjectionIlc",
    "wavelet_projection_ilc": "ilcrun.controllers.feng2017:WaveletProjectionIlc",
    "static": "ilcrun.controllers.feng2017:StaticFeedforward",
    "alpha_grid": "ilcrun.controllers.alpha_grid:AlphaGridILC",
    "alpha_basis": "ilcrun.controllers.alpha_basis:AlphaBasisILC",
}


def law_class(name: str):
    mod, _, attr = LAWS[name].partition(":")
    return getattr(importlib.import_module(mod), attr)


def make_law(cfg: dict, rig) -> LearningLaw:
    """The learning law a resolved ``controller`` config section names, for a rig."""
    return law_class(cfg["law"]).from_config(cfg, rig)


__all__ = ["LAWS", "LearningLaw", "Record", "Task", "law_class", "make_law"]
