"""Every YAML ilcrun reads is bounded: size, nesting depth, alias expansion, self-reference.

Each limit ends in exit 2 and one line that names the limit and the file, for configs,
rig profiles, sweep specs, model files and the YAML texts stored in run files, at once
rather than after a hang, a MemoryError or a RecursionError traceback."""

from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from ilcrun.config.yamlsrc import MAX_ALIAS_VALUES, MAX_CHARS, MAX_DEPTH, load_stored, load_text, parse_yaml
from ilcrun.errors import ConfigError, RunFileError

LAUGHS = 'a: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]\n' + "".join(
    f"{b}: &{b} [{', '.join([f'*{a}'] * 9)}]\n" for a, b in zip("abcdefgh", "bcdefghi"))


def _nested_block(levels: int) -> str:
    """``levels`` mappings inside each other, block style (the top-level mapping is level 1)."""
    return "".join(" " * i + f"k{i}:\n" for i in range(levels - 1)) + " " * (levels - 1) + "k: v\n"


def _nested_flow(levels: int) -> str:
    return "x: " + "[" * (levels - 1) + "]" * (levels - 1) + "\n"


#: limit -> (YAML text, what the message says, the line it names)
BAD = {
    "alias bomb": (LAUGHS, "alias limit", None),
    "self-reference": ("seed: 1\nx: &r [*r]\n", "self-referencing alias", 2),
    "self-reference in a mapping": ("x: &r {a: {b: *r}}\n", "self-referencing alias", 1),
    "flow nesting": (_nested_flow(3000), "nesting limit", 1),
    "block nesting": (_nested_block(MAX_DEPTH + 1), "nesting limit", MAX_DEPTH + 1),
    "nesting through aliases": ("a: &a " + _nested_flow(40)[3:] + "b: &b [*a, *a]\nc: " + "[" * 30 + "*b"
                                + "]" * 30 + "\n", "nesting limit", 3),
}


@pytest.mark.parametrize("limit", list(BAD))
def test_each_limit_is_a_one_line_config_error_naming_it(limit):
    text, needle, line = BAD[limit]
    with pytest.raises(ConfigError) as info:
        parse_yaml(text, "spec.yaml")
    msg = str(info.value)
    assert needle in msg and "\n" not in msg
    assert msg.startswith(f"spec.yaml:{line}:" if line else "spec.yaml:")


def test_the_limits_are_boundaries_not_guesses():
    # exactly at each limit the text reads; one past it, it does not
    assert parse_yaml(_nested_block(MAX_DEPTH), "c.yaml")[0]["k0"]
    assert parse_yaml(_nested_flow(MAX_DEPTH), "c.yaml")[0]["x"]
    with pytest.raises(ConfigError, match="nesting limit"):
        parse_yaml(_nested_flow(MAX_DEPTH + 1), "c.yaml")
    with pytest.raises(ConfigError, match="nesting limit"):
        parse_yaml(_nested_block(MAX_DEPTH + 1), "c.yaml")
    def repeats(n):     # an anchored list of 10 values (itself and 9 numbers), repeated n times
        return f"a: &a [{', '.join(['1'] * 9)}]\nb: [{', '.join(['*a'] * n)}]\n"

    assert len(parse_yaml(repeats(MAX_ALIAS_VALUES // 10), "c.yaml")[0]["b"]) == MAX_ALIAS_VALUES // 10
    with pytest.raises(ConfigError, match="alias limit"):
        parse_yaml(repeats(MAX_ALIAS_VALUES // 10 + 1), "c.yaml")
    assert parse_yaml("x: 1\n" + "#" * (MAX_CHARS - 5), "c.yaml")[0] == {"x": 1}
    with pytest.raises(ConfigError, match="size limit"):
        parse_yaml("x: 1\n" + "#" * (MAX_CHARS - 4), "c.yaml")


def test_ordinary_aliases_still_read():
    value, lines = parse_yaml("gain: &g -5\na: &m {x: 1}\nb: *m\nc: [*m, *g]\n", "c.yaml")
    assert value == {"gain": -5, "a": {"x": 1}, "b": {"x": 1}, "c": [{"x": 1}, -5]}
    assert lines[("c", 1)] == "c.yaml:1"


@pytest.mark.parametrize("text, needle", [
    ("seed: " + "7" * 5000 + "\n", "cannot read the value"),       # more digits than int() converts
    ("when: 2024-13-45\n", "month must be in 1..12"),              # a timestamp no calendar has
])
def test_scalars_their_tag_cannot_hold_are_config_errors(text, needle):
    with pytest.raises(ConfigError, match=needle) as info:
        parse_yaml(text, "c.yaml")
    assert str(info.value).startswith("c.yaml:1:")


def _big_file(path: Path, size: int = 100 * 1024 * 1024) -> Path:
    """A file of ``size`` bytes that starts as a config (sparse: written in no time)."""
    with open(path, "w") as fh:
        fh.write("name: big\n")
        fh.truncate(size)
    return path


def _write(d: Path, kind: str, text: str | None) -> tuple:
    """A bad YAML of ``kind`` (config, rig, sweep), and the CLI arguments that read it."""
    bad = d / f"bad-{kind}.yaml"
    if text is None:
        _big_file(bad)
    else:
        bad.write_text(text)
    if kind == "config":
        return bad, ("validate", bad)
    if kind == "rig":
        cfg = d / "c.yaml"
        cfg.write_text(f"rig: {bad.name}\ntrajectory: {{kind: sine, frequency_hz: 10, stroke_um: 32}}\n"
                       "controller: {law: scilc, learning_gain: -5, feedback_gain: -5, "
                       "filter: {kind: bsn, half_width: 4}}\n")
        return bad, ("validate", cfg)
    return bad, ("sweep", bad, "--dry-run", "--out", d / "sweep")


@pytest.mark.parametrize("kind", ["config", "rig", "sweep"])
@pytest.mark.parametrize("limit", ["alias bomb", "self-reference", "flow nesting", "size"])
def test_cli_refuses_bad_yaml_of_every_kind_with_exit_2_and_one_line(tmp_path, cli, kind, limit):
    text, needle = (None, "size limit") if limit == "size" else BAD[limit][:2]
    bad, args = _write(tmp_path, kind, text)
    code, out, err = cli(*args)
    assert code == 2, err
    assert needle in err and str(bad) in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "sweep").exists()


def test_an_endless_file_is_refused_after_reading_the_limit(cli):
    if not Path("/dev/zero").exists():
        pytest.skip("no /dev/zero")
    code, _, err = cli("validate", "/dev/zero")
    assert code == 2 and "/dev/zero" in err and "size limit" in err and len(err.strip().splitlines()) == 1


def test_model_files_are_bounded(tmp_path):
    from ilcrun.design.model import load_model

    for name, (text, needle, _) in BAD.items():
        p = tmp_path / "model.yaml"
        p.write_text(text)
        with pytest.raises(ConfigError, match=needle):
            load_model(p)
    with pytest.raises(ConfigError, match="size limit"):
        load_model(_big_file(tmp_path / "big.yaml"))


@pytest.mark.parametrize("limit", ["alias bomb", "self-reference", "flow nesting"])
def test_yaml_texts_stored_in_a_run_file_are_bounded(tmp_path, limit):
    from ilcrun.reader import Run

    text, needle, _ = BAD[limit]
    for load in (load_stored, load_text):
        with pytest.raises(ConfigError, match=needle):
            load(text, "r.h5:config")
    run = Run(tmp_path / "r.h5", {}, text, text, {})
    with pytest.raises(RunFileError, match=needle):        # a run file holding such a text is damaged
        run.config
    with pytest.raises(RunFileError, match=needle):
        run.rig
    with pytest.raises(ConfigError, match="size limit"):
        load_stored("x: 1\n" * MAX_CHARS, "r.h5:config")


def test_stored_texts_read_back_as_dumped():
    """A config stored in a run file is read with the resolver its dump quoted for: a string
    that looks like an exponent number to the config loader stays a string."""
    import yaml

    cfg = {"description": "1e5", "gain": 1e-5, "half_width": 4}
    assert load_stored(yaml.safe_dump(cfg), "r.h5:config") == cfg


_TOKENS = ["[", "]", "{", "}", ", ", "- ", "? ", ": ", "\n", "  ", "&a ", "&b ", "*a", "*b", "x", "k1", "k2",
           "1", "-5", "1e308", "2024-13-45", "1" * 5000, "!!int ", "!!float ", "!!bool ", "!!timestamp ",
           "!!binary ", "!!set ", "!!python/object/apply:os.system ", '""', "'", '"', "#", "|\n", ">\n",
           "<<: ", "---\n", "...\n", "%YAML 1.1\n", "\t", "~"]


@given(st.lists(st.sampled_from(_TOKENS), max_size=60).map("".join))
def test_any_yaml_text_reads_or_is_a_one_line_config_error(text):
    try:
        parse_yaml(text, "f.yaml")
    except ConfigError as exc:
        assert "\n" not in str(exc) and str(exc).startswith("f.yaml")
