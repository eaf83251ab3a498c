"""Learning laws: small objects with explicit state (see :mod:`ilcrun.controllers.base`).

Laws are found through the ``ilcrun.laws`` entry-point group (:mod:`ilcrun.plugins`), the
built-in ones registered the same way. Each class carries its config schema (``CONFIG``)
and a ``from_config(cfg, problem)`` constructor (:class:`~ilcrun.controllers.base.Problem`).
"""

from __future__ import annotations

from ilcrun.controllers.base import LearningLaw, Problem, Record, Task
from ilcrun.errors import ConfigError

GROUP = "ilcrun.laws"
#: the built-in laws, config name -> "module:class" (also registered as ``ilcrun.laws`` entry points)
BUILTIN_LAWS = {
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
    "norm_optimal": "ilcrun.controllers.norm_optimal:NormOptimal",
}


def available_laws() -> dict:
    """Name -> "module:class" of every registered law: the built-ins and the entry points
    (a package's entry point named like a built-in is ignored)."""
    from ilcrun.plugins import available

    return available(GROUP, BUILTIN_LAWS)


def law_class(name: str):
    """The class registered as law ``name``."""
    from ilcrun.plugins import load

    laws = BUILTIN_LAWS if name in BUILTIN_LAWS else available_laws()
    if name not in laws:
        raise ConfigError(f"unknown law '{name}' (available: {', '.join(sorted(laws))})", key=("controller", "law"))
    try:
        return load(laws[name])
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"law '{name}' could not be loaded: {exc}", key=("controller", "law")) from None


def make_law(cfg: dict, problem: Problem) -> LearningLaw:
    """The learning law a resolved ``controller`` config section names, for a problem."""
    return law_class(cfg["law"]).from_config(cfg, problem)


__all__ = ["BUILTIN_LAWS", "LearningLaw", "Problem", "Record", "Task", "available_laws", "law_class", "make_law"]
