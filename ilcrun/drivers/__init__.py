"""Drivers: hardware (and its simulation) behind one small interface.

Drivers are found through the ``ilcrun.drivers`` entry-point group; the built-in
simulator registers itself the same way (``sim = ilcrun.drivers.sim:SimulatedRig``).
A third-party package adds a driver with, in its pyproject.toml::

    [project.entry-points."ilcrun.drivers"]
    mydaq = "mypkg.driver:MyDaq"

A driver class is constructed with the validated rig profile and implements
:meth:`ilcrun.drivers.base.Driver.trial`.
"""

from __future__ import annotations

from ilcrun.drivers.base import Driver, FeedbackLaw, Trial
from ilcrun.errors import ConfigError

_BUILTIN = {"sim": "ilcrun.drivers.sim:SimulatedRig", "stepper": "ilcrun.drivers.stepper_rig:StepperRig"}


_registered: dict = {}   # tuple(sys.path) -> the entry points found on it


def _entry_points() -> dict:
    # Scanning every installed distribution's metadata costs a few ms, and a run asks
    # several times (validating the config, opening the rig; a sweep once per point):
    # scan once per search path.
    import sys

    key = tuple(sys.path)
    if key not in _registered:
        found = {}
        try:
            from importlib.metadata import entry_points

            for ep in entry_points(group="ilcrun.drivers"):
                found[ep.name] = ep.value
        except Exception:  # a broken third-party distribution must not hide the built-ins
            pass
        _registered.clear()
        _registered[key] = found
    return _registered[key]


def available_drivers() -> dict:
    """Name -> "module:attr" of every registered driver: the built-ins and the entry points.

    The built-in names (``sim``, ``stepper``) always mean the built-in drivers; a
    package's entry point of the same name is ignored. The entry points are read once per
    process (and ``sys.path``): a driver package installed while a Python session runs is
    found after a restart.
    """
    return _entry_points() | dict(_BUILTIN)


def _load(target: str):
    import importlib

    mod, _, attr = target.partition(":")
    return getattr(importlib.import_module(mod), attr)


def driver_class(name: str, *, where: str | None = None):
    """The class registered as driver ``name``."""
    # a built-in needs no scan of the installed packages' metadata (some 20 ms per process)
    drivers = _BUILTIN if name in _BUILTIN else available_drivers()
    if name not in drivers:
        raise ConfigError(f"unknown driver '{name}' (available: {', '.join(sorted(drivers))})", where=where)
    try:
        return _load(drivers[name])
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"driver '{name}' could not be loaded: {exc}", where=where) from None


def open_driver(profile: dict, *, where: str | None = None) -> Driver:
    """Construct the driver a validated rig profile names."""
    return driver_class(profile["driver"], where=where)(profile)


__all__ = ["Driver", "FeedbackLaw", "Trial", "available_drivers", "driver_class", "open_driver"]
