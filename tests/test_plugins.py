"""Drivers and learning laws plug in through entry-point groups; the built-ins are registered the same way."""

from __future__ import annotations

import tomllib

import pytest

from conftest import ROOT


def _entry_points(group: str) -> dict:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    return dict(project["entry-points"][group])


def test_pyproject_registers_exactly_the_built_in_drivers_and_laws():
    from ilcrun.controllers import BUILTIN_LAWS
    from ilcrun.drivers import _BUILTIN

    assert _entry_points("ilcrun.laws") == BUILTIN_LAWS
    assert _entry_points("ilcrun.drivers") == _BUILTIN


def test_a_law_entry_point_plugs_in_and_cannot_take_a_built_in_name(monkeypatch):
    import ilcrun.plugins as P
    from ilcrun.controllers import available_laws, law_class

    fake = {"mine": "ilcrun.controllers.lee2008:PType", "scilc": "somewhere.else:Nothing"}
    monkeypatch.setattr(P, "entry_points", lambda group: fake if group == "ilcrun.laws" else {})
    laws = available_laws()
    assert laws["mine"] == "ilcrun.controllers.lee2008:PType"
    assert laws["scilc"] == "ilcrun.controllers.lee2008:Scilc"
    assert law_class("mine").name == "p"


def test_an_unknown_or_broken_law_is_a_config_error(monkeypatch):
    import ilcrun.plugins as P
    from ilcrun.controllers import law_class
    from ilcrun.errors import ConfigError

    monkeypatch.setattr(P, "entry_points", lambda group: {"broken": "no_such_module_here:Law"})
    with pytest.raises(ConfigError, match="unknown law 'nope'"):
        law_class("nope")
    with pytest.raises(ConfigError, match="could not be loaded"):
        law_class("broken")
