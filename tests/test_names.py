"""A name is a name: the ``name`` of an experiment, a sweep or a rig profile never becomes a
path. Names that would leave their folder, make hidden files or put a line break in a file
name are refused (exit 2, key path and file:line) by ``validate`` and before anything is
written; ``--out`` is the only way to choose a path."""

import json
import os
import re
import unicodedata
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from conftest import CONFIGS, ROOT
from ilcrun.config.names import MAX_NAME_CHARS, NAME_PATTERN, name_problem

BAD_NAMES = ["../escape", "x/../../../y", "/tmp/ilcrun-abs", "", ".", "..", ".hidden", "a\nb", "tab\there",
             "nul\x00", "back\\slash", "x" * (MAX_NAME_CHARS + 1), "\u2028"]
GOOD_NAMES = ["lee2008-scilc-bsn", "a..b", "with space", "naïve-Bühne", "x" * MAX_NAME_CHARS, "trailing."]


def _files(root: Path) -> set:
    return {p for p in root.rglob("*")}


def _config(d: Path, name) -> Path:
    text = (CONFIGS / "lee2008-scilc-bsn.yaml").read_text()
    text = "\n".join(ln for ln in text.splitlines() if not ln.startswith("name:"))
    p = d / "c.yaml"
    p.write_text(f"name: {json.dumps(name)}\n" + text + "\n")   # JSON strings are YAML strings
    return p


@pytest.mark.parametrize("name", BAD_NAMES)
def test_a_config_name_that_is_not_a_name_is_refused_and_nothing_is_written(tmp_path, monkeypatch, cli, name):
    work = tmp_path / "lab" / "work"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    cfg = _config(work, name)
    before = _files(tmp_path)
    for args in (("validate", cfg), ("experiment", cfg, "-q")):
        code, out, err = cli(*args)
        assert code == 2, (args, out, err)
        assert f"{cfg}:1: name: " in err and "a name" in err
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert _files(tmp_path) == before
    assert not Path("/tmp/ilcrun-abs.h5").exists()


@pytest.mark.parametrize("name", GOOD_NAMES)
def test_ordinary_names_are_accepted(tmp_path, cli, name):
    code, out, err = cli("validate", _config(tmp_path, name))
    assert code == 0, err


def test_a_name_set_on_the_command_line_is_checked_too(tmp_path, cli):
    code, _, err = cli("validate", CONFIGS / "lee2008-scilc-bsn.yaml", "--set", "name=../x")
    assert code == 2 and "--set name=../x: name: '../x'" in err and "path separator" in err


@pytest.mark.parametrize("stem", [".", "a\nb"])
def test_the_file_name_gives_the_default_name_only_when_it_is_a_name(tmp_path, monkeypatch, cli, stem):
    monkeypatch.chdir(tmp_path)
    cfg = _config(tmp_path, "x")
    text = "\n".join(ln for ln in cfg.read_text().splitlines() if not ln.startswith("name:"))
    p = tmp_path / f"{stem}.yaml"
    p.write_text(text)
    before = _files(tmp_path)
    code, _, err = cli("experiment", p, "-q")
    assert code == 2 and "the file name gives no usable name" in err and "set 'name:'" in err
    assert len(err.strip().splitlines()) == 1
    assert _files(tmp_path) == before


@pytest.mark.parametrize("name", ["../../../X", "/tmp/ilcrun-sweep-abs", "..", ""])
def test_a_sweep_name_that_is_not_a_name_is_refused_and_nothing_is_written(tmp_path, monkeypatch, cli, name):
    work = tmp_path / "a" / "b" / "c" / "work"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    spec = work / "s.yaml"
    spec.write_text(f"name: {json.dumps(name)}\nbase: {CONFIGS / 'lee2008-scilc-bsn.yaml'}\n"
                    "set:\n  iterations: 1\ngrid:\n  seed: [1, 2]\n")
    before = _files(tmp_path)
    for args in (("sweep", spec, "--dry-run"), ("sweep", spec, "-q")):
        code, _, err = cli(*args)
        assert code == 2 and f"{spec}:1: name: " in err and len(err.strip().splitlines()) == 1, err
    assert _files(tmp_path) == before
    assert not Path("/tmp/ilcrun-sweep-abs").exists()


def test_a_rig_profile_name_is_a_name(tmp_path, cli):
    rig = (ROOT / "drivers" / "lee2008-12bit.yaml").read_text()
    assert re.search(r"^name: .*$", rig, flags=re.M)
    (tmp_path / "rig.yaml").write_text(re.sub(r"^name: .*$", "name: ../../models/x", rig, flags=re.M))
    cfg = _config(tmp_path, "ok")
    cfg.write_text(cfg.read_text().replace("rig: lee2008-12bit", "rig: rig.yaml"))
    code, _, err = cli("validate", cfg)
    assert code == 2 and f"{tmp_path / 'rig.yaml'}:" in err and "name: '../../models/x'" in err


def test_the_json_schemas_state_the_rule_as_a_pattern(cli):
    from ilcrun.drivers.profile import RIG_SCHEMA
    from ilcrun.sweep.spec import json_schema as sweep_schema

    code, out, _ = cli("schema")
    assert code == 0
    for node in (json.loads(out)["properties"]["name"], sweep_schema()["properties"]["name"],
                 RIG_SCHEMA.json_schema()["properties"]["name"]):
        assert node["pattern"] == NAME_PATTERN and node["minLength"] == 1 and node["maxLength"] == MAX_NAME_CHARS
    for name in BAD_NAMES + GOOD_NAMES:
        fits = re.fullmatch(NAME_PATTERN, name) is not None and 1 <= len(name) <= MAX_NAME_CHARS
        assert fits == (name_problem(name) is None), name


@given(st.text(max_size=30) | st.sampled_from(BAD_NAMES))
def test_any_accepted_name_is_one_visible_file_name_inside_its_folder(name):
    if name_problem(name) is not None:
        return
    p = Path("runs") / f"{name}.h5"
    assert p.parent == Path("runs") and p.name == f"{name}.h5"
    assert os.path.normpath(p) == str(p) and not p.name.startswith(".")
    assert not any(unicodedata.category(c) == "Cc" for c in name)


@given(st.text(max_size=40))
def test_a_drawn_name_is_accepted_exactly_when_it_is_a_name(name):
    import yaml

    from ilcrun.config import resolve
    from ilcrun.errors import ConfigError

    raw = yaml.safe_load((CONFIGS / "lee2008-scilc-bsn.yaml").read_text())
    raw["name"] = name
    try:
        cfg = resolve(raw, {("name",): "c.yaml:3"}, "c.yaml")
    except ConfigError as exc:
        assert name_problem(name) is not None
        assert str(exc).startswith("c.yaml:3: name: ") and "\n" not in str(exc)
    else:
        assert name_problem(name) is None and cfg["name"] == name
