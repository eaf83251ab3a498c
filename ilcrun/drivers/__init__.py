"""Drivers: hardware (and its simulation) behind one small protocol (:mod:`ilcrun.drivers.base`).

Drivers are found through the ``ilcrun.drivers`` entry-point group (:mod:`ilcrun.plugins`);
the built-in ones register themselves the same way (``sim = ilcrun.drivers.sim:SimulatedRig``,
``stepper = ilcrun.drivers.stepper_rig:StepperRig``, ``pi =
ilcrun.drivers.pi_gcs:PIController``: PI digital controllers, ``pip install "ilcrun[pi]"``). A rig profile names its driver
(``driver: mydaq``). The runner wraps every driver in the limit check
(:func:`ilcrun.drivers.limits.limited`).
"""

from __future__ import annotations

from ilcrun.drivers.base import Driver, DriverInfo, DriverProtocol, FeedbackLaw, Task, Trial, iteration_rng
from ilcrun.errors import ConfigError

GROUP = "ilcrun.drivers"
_BUILTIN = {"sim": "ilcrun.drivers.sim:SimulatedRig", "stepper": "ilcrun.drivers.stepper_rig:StepperRig",
            "nidaqmx": "ilcrun.drivers.daqmx:NiDaqmx",
            "pi": "ilcrun.drivers.pi_gcs:PIController"}


def available_drivers() -> dict:
    """Name -> "module:attr" of every registered driver: the built-ins and the entry points
    (a package's entry point named like a built-in is ignored)."""
    from ilcrun.plugins import available

    return available(GROUP, _BUILTIN)


def driver_class(name: str, *, where: str | None = None):
    """The class registered as driver ``name``."""
    from ilcrun.plugins import load

    # a built-in needs no scan of the installed packages' metadata
    drivers = _BUILTIN if name in _BUILTIN else available_drivers()
    if name not in drivers:
        raise ConfigError(f"unknown driver '{name}' (available: {', '.join(sorted(drivers))})", where=where)
    try:
        return load(drivers[name])
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"driver '{name}' could not be loaded: {exc}", where=where) from None


def driver_info(profile: dict) -> DriverInfo:
    """What the driver of a validated profile declares, from the profile alone (nothing is opened)."""
    return driver_class(profile["driver"]).describe(profile)


def make_driver(profile: dict, *, seed: int = 0):
    """The driver of a validated rig profile, not yet opened (``with driver:`` opens it).

    A simulating driver (``describe(profile).simulated``) is given the run's ``seed``; a
    hardware driver only its profile.
    """
    cls = driver_class(profile["driver"])
    return cls(profile, seed=seed) if cls.describe(profile).simulated else cls(profile)


def probe_drivers() -> list[str]:
    """What each registered driver finds on this machine: the lines of its ``probe()`` classmethod
    (a hardware driver lists its devices, or says in one line that its runtime is missing).
    Drivers without ``probe`` are left out; one that cannot be loaded or whose probe fails gives
    one line saying so. Nothing here raises."""
    lines = []
    for name in sorted(available_drivers()):
        try:
            cls = driver_class(name)
        except ConfigError as exc:
            lines.append(f"{name}: {exc.message}")
            continue
        probe = getattr(cls, "probe", None)
        if probe is None:
            continue
        try:
            found = list(probe())
        except Exception as exc:  # a third-party probe must not break the listing
            found = [f"{name}: probe failed: {type(exc).__name__}: {exc}"]
        lines += [" ".join(str(x).split()) for x in found]
    return lines


__all__ = ["Driver", "DriverInfo", "DriverProtocol", "FeedbackLaw", "Task", "Trial", "available_drivers",
           "driver_class", "driver_info", "iteration_rng", "make_driver", "probe_drivers"]
