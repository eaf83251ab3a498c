import json

import pytest

from ilcrun.config import load_config, resolve
from ilcrun.errors import ConfigError

BASE = """\
seed: 1
rig: lee2008-12bit
trajectory:
  kind: sine
  frequency_hz: 10
  stroke_um: 32
controller:
  law: scilc
  learning_gain: -5
  feedback_gain: -5
  filter: {kind: bsn, half_width: 4}
"""


def write(tmp_path, text, name="c.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_defaults_are_filled(tmp_path):
    cfg = load_config(write(tmp_path, BASE))
    assert cfg["iterations"] == 50
    assert cfg["trajectory"]["cycles"] == 5 and cfg["trajectory"]["offset_um"] == 0.0
    assert cfg["watchdog"]["rise_over_best"] == 3.0
    assert cfg["name"] == "c"


def test_set_override(tmp_path):
    cfg = load_config(write(tmp_path, BASE), ["controller.filter.half_width=6", "iterations=3"])
    assert cfg["controller"]["filter"]["half_width"] == 6
    assert cfg["iterations"] == 3


def test_exponent_numbers_without_dot_or_sign_are_numbers(tmp_path):
    # YAML 1.1 would read 1e1 and 3.2e1 as text
    cfg = load_config(write(tmp_path, BASE.replace("frequency_hz: 10", "frequency_hz: 1e1")
                            .replace("stroke_um: 32", "stroke_um: 3.2e1")), ["controller.learning_gain=-4e0"])
    assert cfg["trajectory"]["frequency_hz"] == 10.0 and cfg["trajectory"]["stroke_um"] == 32.0
    assert cfg["controller"]["learning_gain"] == -4.0
    cfg = load_config(write(tmp_path, BASE.replace("seed: 1", "description: '1e5'")))
    assert cfg["description"] == "1e5"           # quoted stays text


@pytest.mark.parametrize("text, needle, line", [
    (BASE.replace("seed: 1", "sede: 1"), "did you mean 'seed'", 1),
    (BASE.replace("stroke_um: 32", "stroke_um: lots"), "trajectory.stroke_um: expected a number", 6),
    (BASE.replace("stroke_um: 32", "stroke_um: -3"), "out of range", 6),
    (BASE.replace("half_width: 4", "half_width: 0"), "controller.filter.half_width", 11),
    (BASE.replace("law: scilc", "law: sclic"), "did you mean 'scilc'", 8),
    (BASE.replace("rig: lee2008-12bit", "rig: lee2009"), "unknown rig 'lee2009'", 2),
    (BASE.replace("kind: sine", "kind: [sine"), "malformed YAML", 5),
])
def test_bad_input_names_key_and_line(tmp_path, text, needle, line):
    p = write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_config(p)
    msg = str(info.value)
    assert needle in msg
    assert f"{p}:{line}" in msg
    assert "\n" not in msg


@pytest.mark.parametrize("mutation, needle", [
    (lambda t: t.replace("seed: 1", "sede: 1"), "unknown key 'sede'"),
    (lambda t: t.replace("stroke_um: 32", "stroke_um: [1]"), "expected a number"),
    (lambda t: t.replace("frequency_hz: 10", "frequency_hz: 0"), "out of range"),
    (lambda t: t.replace("rig: lee2008-12bit", "rig: nosuchrig"), "unknown rig"),
    (lambda t: t.replace("law: scilc", "law: magic"), "unknown law 'magic'"),
    (lambda t: t + "\n  bad: [\n", "malformed YAML"),
])
def test_cli_bad_input_exit_2_one_line(tmp_path, cli, mutation, needle):
    p = write(tmp_path, mutation(BASE))
    code, out, err = cli("experiment", p, "--out", tmp_path / "r.h5")
    assert code == 2
    assert needle in err
    assert len(err.strip().splitlines()) == 1
    assert "Traceback" not in err
    assert not (tmp_path / "r.h5").exists()


def test_cli_missing_file(tmp_path, cli):
    code, out, err = cli("validate", tmp_path / "nope.yaml")
    assert code == 2 and "file not found" in err and len(err.strip().splitlines()) == 1


def test_a_run_file_or_binary_given_as_config_is_named_as_such(tmp_path, cli):
    import h5py

    run = tmp_path / "r.h5"
    h5py.File(run, "w").close()
    code, out, err = cli("validate", run)
    assert code == 2 and "is an HDF5 run file, not a YAML file" in err and "inspect" in err
    assert len(err.strip().splitlines()) == 1
    binary = tmp_path / "b.yaml"
    binary.write_bytes(b"rig: \xff\xfe")
    code, out, err = cli("experiment", binary)
    assert code == 2 and "not UTF-8 text" in err and "byte 5" in err and len(err.strip().splitlines()) == 1


def test_set_error_names_the_override(tmp_path):
    with pytest.raises(ConfigError, match=r"--set iterations=-1"):
        load_config(write(tmp_path, BASE), ["iterations=-1"])


def test_cli_validate_and_schema(tmp_path, cli):
    code, out, _ = cli("validate", write(tmp_path, BASE))
    assert code == 0 and "valid" in out
    code, out, _ = cli("schema")
    s = json.loads(out)
    assert code == 0
    assert "trajectory" in s["properties"] and "controller" in s["properties"]
    laws = [alt["properties"]["law"]["const"] for alt in s["properties"]["controller"]["oneOf"]]
    assert {"p", "cite", "scilc"} <= set(laws)


def test_non_mapping_config(tmp_path):
    with pytest.raises(ConfigError, match="mapping"):
        resolve([1, 2], {}, "x.yaml")


def test_builtin_configs_all_valid():
    from ilcrun.config import builtin_configs

    names = builtin_configs()
    assert {"lee2008-scilc-bsn", "lee2008-cite-bsn", "lee2008-scilc-bsn-multisine"} <= set(names)
    for name, path in names.items():
        load_config(path)


def test_error_messages_stay_one_line_when_input_holds_line_breaks(tmp_path, cli):
    from ilcrun.errors import ConfigError

    assert str(ConfigError("no config file 'a\nb'", where="s.yaml:1")) == "s.yaml:1: no config file 'a\\nb'"
    code, _, err = cli("experiment", "no\nsuch.yaml", "--out", tmp_path / "r.h5")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "no\\nsuch" in err
