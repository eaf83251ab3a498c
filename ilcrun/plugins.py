"""Entry-point groups: how drivers (``ilcrun.drivers``) and learning laws (``ilcrun.laws``) plug in.

A package adds one with, in its pyproject.toml::

    [project.entry-points."ilcrun.drivers"]
    mydaq = "mypkg.driver:MyDaq"

    [project.entry-points."ilcrun.laws"]
    mylaw = "mypkg.law:MyLaw"

The built-in names always mean the built-ins; a package's entry point of the same
name is ignored.
"""

from __future__ import annotations

import importlib
import sys

_found: dict = {}   # (group, tuple(sys.path)) -> the entry points found on it


def entry_points(group: str) -> dict:
    """Name -> "module:attr" of the entry points of ``group``, read once per process and ``sys.path``
    (scanning the installed distributions' metadata costs milliseconds; a package installed while
    a Python session runs is found after a restart)."""
    key = (group, tuple(sys.path))
    if key not in _found:
        found = {}
        try:
            from importlib.metadata import entry_points as eps

            for ep in eps(group=group):
                found[ep.name] = ep.value
        except Exception:  # a broken third-party distribution must not hide the built-ins
            pass
        _found[key] = found
    return _found[key]


def available(group: str, builtin: dict) -> dict:
    """The built-ins and the entry points of ``group``, the built-ins winning, sorted by name
    (the same listing whether the package is installed or run from its source tree)."""
    return dict(sorted((entry_points(group) | dict(builtin)).items()))


def load(target: str):
    """The object a "module:attr" target names."""
    mod, _, attr = target.partition(":")
    return getattr(importlib.import_module(mod), attr)
