"""Values a rig or the machine cannot carry out are refused before any run file exists, and
validation reports every mistake of a config in one pass.

* reproductions: non-finite or unstable rig models, drive frequencies and hysteresis weights
  out of range, a seed beyond 64 bits, a filter wider than the record, a reference the rig
  cannot reach - each exit 2, one line with key path and file:line, no file written;
* ranges: every numeric key of the experiment config and of the rig profiles states its
  range in the JSON Schema, and values just outside it are refused by name (hypothesis);
* several mistakes: one ``validate`` reports each of them on its own line.
"""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ilcrun.config import resolve
from ilcrun.config.experiment import experiment_schema, json_schema
from ilcrun.config.schema import Context, Field, ListOf, Optional, Section, Tagged
from ilcrun.drivers.profile import RIG_SCHEMA, load_profile, profile_from_text
from ilcrun.drivers.stepper_rig import PROFILE_SCHEMA as STEPPER_SCHEMA
from ilcrun.errors import ConfigError, ConfigErrors
from test_config_properties import bad_documents, check_rejection   # the mutation generator of configs

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
FENG = ROOT / "drivers" / "feng2017-p561-pci6289.yaml"
STEPPER = ROOT / "drivers" / "piezo-stepper.yaml"


def _one_error(cli, *args):
    code, out, err = cli(*args)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, (code, out, err)
    return lines[0]


def _model_text(replace_in_model: tuple[str, str]) -> str:
    """The Feng profile with one replacement inside its ``model`` section."""
    text = FENG.read_text()
    i = text.index("\nmodel:")
    old, new = replace_in_model
    assert old in text[i:]
    return text[:i] + text[i:].replace(old, new, 1)


def _line_of(text: str, needle: str, after: str = "") -> int:
    start = text.index(after) if after else 0
    return text[:text.index(needle, start)].count("\n") + 1


# -- the reproductions ----------------------------------------------------------------------------

@pytest.mark.parametrize("old, new, key", [
    ("b: [0.0, 0.0128", "b: [0.0, .nan", "model.plant.b[1]"),
    ("a: [1.0, -2.355", "a: [1.0, .nan", "model.feedback.a[1]"),
    ("a: [1.0, -2.355", "a: [1.0, .inf", "model.feedback.a[1]"),
])
def test_non_finite_model_coefficients_are_refused_by_key_and_line(cli, tmp_path, old, new, key):
    text = _model_text((old, new))
    rig = tmp_path / "rig.yaml"
    rig.write_text(text)
    line = _one_error(cli, "validate", CONFIGS / "feng2017-c1.yaml", "--set", f"rig={rig}")
    assert f"rig.yaml:{_line_of(text, new.split(',')[1].strip(), after=chr(10) + 'model:')}: {key}" in line, line
    assert "finite" in line


def test_a_model_or_plant_with_a_pole_outside_the_unit_circle_is_refused(tmp_path):
    # model.plant: 1 / (1 - 1.5 z^-1), pole at z = 1.5; the plant itself likewise
    with pytest.raises(ConfigError, match=r"model\.plant\.a: model\.plant has a pole at \|z\| = 1\.5"):
        profile_from_text(_model_text(("a: [1.0, -4.11, 7.09, -6.382, 2.983, -0.5796]", "a: [1.0, -1.5]")), "r.yaml")
    _, lee = load_profile("lee2008-12bit")
    with pytest.raises(ConfigError, match=r"plant\.a: the plant has a pole at \|z\| = 1\.1"):
        profile_from_text(lee.replace("a: [1.0, -0.873]", "a: [1.0, -1.1]"), "r.yaml")
    # an integrator (a pole on the circle, the rig's C_fb of Feng eq. 29) is a valid controller
    profile_from_text(FENG.read_text(), "r.yaml")


def test_a_model_whose_controller_does_not_stabilise_it_is_refused():
    """The model's loop P / (1 + C P): stable with eq. (28)-(29) (|z| = 0.99627), unstable with C's
    leading coefficient negated."""
    with pytest.raises(ConfigError, match=r"model\.feedback: the modelled closed loop P / \(1 \+ C P\) has a pole "
                                          r"at \|z\| = 1\.247"):
        profile_from_text(_model_text(("b: [0.05239", "b: [-0.5239")), "r.yaml")


def test_drive_frequencies_beyond_any_clock_are_refused(cli):
    line = _one_error(cli, "validate", CONFIGS / "aarnoudse2019-walking-grid.yaml", "--set", "drive.sequence=null",
                      "--set", "drive.frequencies_hz=[20, 1e308]")
    assert "drive.frequencies_hz[1]: 1e+308 is out of range" in line and "--set" in line
    # within the schema's range but above half the rig's 10 kHz clock: fewer than two samples a step
    line = _one_error(cli, "validate", CONFIGS / "aarnoudse2019-walking-grid.yaml", "--set", "drive.sequence=null",
                      "--set", "drive.frequencies_hz=[20, 6000]")
    assert "drive.frequencies_hz: a drive frequency of 6000 Hz is above half the sample rate" in line


def test_stepper_hysteresis_weight_out_of_range_is_refused(cli, tmp_path):
    text = STEPPER.read_text().replace("hysteresis_w0: 0.70", "hysteresis_w0: 1e308")
    rig = tmp_path / "stepper.yaml"
    rig.write_text(text)
    line = _one_error(cli, "validate", CONFIGS / "aarnoudse2019-walking-grid.yaml", "--set", f"rig={rig}")
    assert f"stepper.yaml:{_line_of(text, 'hysteresis_w0')}: actuator.hysteresis_w0: 1e+308 is out of range" in line
    # in range each, but more than the whole response together
    rig.write_text(STEPPER.read_text().replace("hysteresis_w0: 0.70", "hysteresis_w0: 0.9"))
    line = _one_error(cli, "validate", CONFIGS / "aarnoudse2019-walking-grid.yaml", "--set", f"rig={rig}")
    assert "actuator.hysteresis_w0: w0 + sum of hysteresis_weights must be at most 1" in line


@pytest.mark.parametrize("sets, says", [
    (["seed=18446744073709551616"], "seed: 18446744073709551616 is out of range (must be >= 0 and <= "
                                    "9223372036854775807)"),
    (["controller.filter.half_width=1000000"], "controller.filter.half_width: 1000000 samples: the BSN support"),
    (["trajectory.stroke_um=1000"], "trajectory.stroke_um: the reference spans 0 to 1000 um, beyond what the rig can reach"),
    (["trajectory.offset_um=-20"], "trajectory.offset_um: the reference spans -20 to 12 um"),
    (["schedule=[{iteration: 2, scale: 1.5}]"], "schedule[0].scale: the reference spans 0 to 48 um"),
    (["trajectory.frequency_hz=600"], "trajectory: 600 Hz is above half the sample rate (500 Hz)"),
    (["trajectory.kind=multisine", "trajectory.frequency_hz=200", "trajectory.harmonics=[1, 0.5, 0.2]"],
     "the highest harmonic (3 x 200 Hz) is above half the sample rate"),
    (["schedule=[{iteration: 2, delay_s: 1e300}]"], "schedule[0].delay_s: 1e+300 is out of range"),
])
def test_experiments_the_rig_cannot_carry_out_leave_no_file(cli, tmp_path, sets, says):
    """``experiment`` refuses them before the run file (or its temporary file) is created."""
    out = tmp_path / "runs" / "r.h5"
    args = ["experiment", CONFIGS / "lee2008-scilc-bsn.yaml", "--out", out]
    for s in sets:
        args += ["--set", s]
    line = _one_error(cli, *args)
    assert says in line, line
    assert not out.parent.exists() or not any(out.parent.iterdir())


# -- every numeric key has its range, in the schema and in validation ----------------------------

def _fields(node, path=()):
    """(path, Field) of every field of a schema, through sections, variants, lists and optionals."""
    if isinstance(node, Field):
        yield path, node
    elif isinstance(node, Section):
        for k, sub in node.fields.items():
            yield from _fields(sub, path + (k,))
    elif isinstance(node, Tagged):
        for name, sec in node.variants.items():
            yield from _fields(sec, path + (f"<{node.tag}={name}>",))
    elif isinstance(node, ListOf):
        yield from _fields(node.item, path + (0,))
    elif isinstance(node, Optional):
        yield from _fields(node.node, path)


SCHEMAS = {"experiment": experiment_schema(), "sim rig": RIG_SCHEMA, "stepper rig": STEPPER_SCHEMA}
NUMERIC = [(f"{name}: {'.'.join(map(str, p))}", f) for name, s in SCHEMAS.items() for p, f in _fields(s)
           if f.type in ("float", "int", "floats")]


@pytest.mark.parametrize("where, field", NUMERIC, ids=[w for w, _ in NUMERIC])
def test_every_numeric_key_has_a_finite_range(where, field):
    """Both ends bounded: nothing a float64 (or the run file's int64) cannot carry reaches a run."""
    assert field.min is not None and field.max is not None, where
    assert math.isfinite(field.min) and math.isfinite(field.max) and field.min < field.max, where
    if field.type == "int":
        assert -2**63 <= field.min and field.max <= 2**63 - 1, where


def _json_bounds(s: dict) -> dict:
    if s.get("type") == "array" or s.get("type") == ["array", "null"]:
        s = s["items"]
    return {k: s[k] for k in ("minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum") if k in s}


@pytest.mark.parametrize("where, field", NUMERIC, ids=[w for w, _ in NUMERIC])
def test_the_json_schema_states_each_range(where, field):
    b = _json_bounds(field.json_schema())
    assert b.get("exclusiveMinimum" if field.exclusive_min else "minimum") == field.min, (where, b)
    assert b.get("exclusiveMaximum" if field.exclusive_max else "maximum") == field.max, (where, b)


def test_ilcrun_schema_shows_the_ranges(cli):
    import json

    code, out, _ = cli("schema")
    s = json.loads(out)
    assert code == 0 and s == json.loads(json.dumps(json_schema()))
    assert s["properties"]["seed"]["maximum"] == 2**63 - 1
    traj = s["properties"]["trajectory"]["anyOf"][0]["oneOf"][0]["properties"]
    assert traj["frequency_hz"]["exclusiveMinimum"] == 0 and traj["cycles"]["maximum"] > 0


def _outside(field: Field):
    """A strategy of values just outside the field's range, and far outside it."""
    lo, hi = field.min, field.max
    below = st.floats(max_value=lo, exclude_max=not field.exclusive_min, allow_nan=False, allow_infinity=False,
                      min_value=-1e308)
    above = st.floats(min_value=hi, exclude_min=not field.exclusive_max, allow_nan=False, allow_infinity=False,
                      max_value=1e308)
    vals = st.one_of(below, above)
    if field.type == "int":
        vals = st.one_of(st.integers(max_value=math.ceil(lo) - 1, min_value=-2**80),
                         st.integers(min_value=math.floor(hi) + 1, max_value=2**80))
    return vals


def _inside(field: Field):
    if field.type == "int":
        return st.integers(min_value=math.ceil(field.min), max_value=math.floor(field.max))
    return st.floats(min_value=field.min, max_value=field.max, exclude_min=field.exclusive_min,
                     exclude_max=field.exclusive_max, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(st.data())
def test_values_outside_a_range_are_refused_by_key_and_inside_accepted(data):
    where, field = data.draw(st.sampled_from(NUMERIC))
    bad = data.draw(_outside(field))
    good = data.draw(_inside(field))
    n = field.length or field.min_length or 1
    wrap = (lambda v: [v] * n) if field.type == "floats" else (lambda v: v)
    path = ("x",)
    with pytest.raises(ConfigError, match=r"^src:1: x(\[0\])?: .* is out of range \(must be") as exc:
        field.validate(wrap(bad), path, Context({path: "src:1"}, "src"))
    assert "\n" not in str(exc.value)
    assert field.validate(wrap(good), path, Context()) == wrap(float(good) if field.type != "int" else good)


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(["plant.b", "plant.a", "feedback.b", "feedback.a", "model.plant.b", "model.plant.a",
                        "model.feedback.a", "plant.extra_modes.0.a"]),
       st.sampled_from([math.nan, math.inf, -math.inf]), st.integers(min_value=1, max_value=2))
def test_non_finite_coefficients_anywhere_in_a_profile_are_refused(key, value, k):
    import yaml

    prof = yaml.safe_load(FENG.read_text())
    node = prof
    parts = [int(p) if p.isdigit() else p for p in key.split(".")]
    for p in parts:
        node = node[p]
    node[k] = value
    pattern = re.escape(".".join(map(str, parts)).replace(".0.", "[0].") + f"[{k}]") + ": expected a finite number"
    with pytest.raises(ConfigError, match=pattern):
        profile_from_text(yaml.safe_dump(prof), "r.yaml")


# -- every mistake at once -------------------------------------------------------------------------

THREE = """\
rig: lee2008-12bit
seed: -1
iteratons: 5
trajectory:
  kind: sine
  frequency_hz: -2
  stroke_um: 10
controller:
  law: scilc
  learning_gain: "x"
  feedback_gain: -5
"""


def test_validate_reports_every_mistake_each_on_its_line(cli, tmp_path):
    cfg = tmp_path / "three.yaml"
    cfg.write_text(THREE)
    code, out, err = cli("validate", cfg)
    lines = err.strip().splitlines()
    assert code == 2 and not out and "Traceback" not in err
    expect = [("3", "iteratons: unknown key 'iteratons' (did you mean 'iterations'?)"),
              ("2", "seed: -1 is out of range"),
              ("6", "trajectory.frequency_hz: -2 is out of range"),
              ("10", "controller.learning_gain: expected a number, got 'x'")]
    assert len(lines) == len(expect), lines
    for (line, says), got in zip(expect, lines):
        assert got.startswith(f"ilcrun: error: {cfg}:{line}: {says}"), got


def test_mistakes_of_the_config_and_of_its_rig_profile_come_together(cli, tmp_path):
    _, text = load_profile("lee2008-12bit")
    rig = tmp_path / "rig.yaml"
    rig.write_text(text.replace("fs_hz: 1000.0", "fs_hz: 0").replace("noise_v_rms: 0.001192", "noise_v_rms: -1"))
    cfg = tmp_path / "c.yaml"
    cfg.write_text(THREE.replace("rig: lee2008-12bit", f"rig: {rig}").replace("seed: -1", "seed: 1"))
    code, _, err = cli("experiment", cfg, "--out", tmp_path / "r.h5")
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 5, lines
    assert sum("rig.yaml:" in x for x in lines) == 2 and sum("c.yaml:" in x for x in lines) == 3
    assert any("fs_hz: 0 is out of range" in x for x in lines) and any("noise_v_rms" in x for x in lines)
    assert not (tmp_path / "r.h5").exists()


BAD_VALUES = [  # (key path, a value of the right type out of its range or choices)
    (("seed",), -3), (("iterations",), 10**9), (("trajectory", "cycles"), 0),
    (("trajectory", "stroke_um"), -1.0), (("trajectory", "frequency_hz"), 0.0),
    (("controller", "filter", "half_width"), 0), (("convergence", "patience"), 0),
    (("watchdog", "rise_over_best"), 0.5), (("watchdog", "saturation_share"), 2.0),
    (("watchdog", "grace_iterations"), -1), (("controller", "learning_gain"), "fast"),
    (("convergence", "stop"), "yes"), (("unknown_key",), 1),
]
VALID = {"rig": "lee2008-12bit", "seed": 1, "iterations": 3,
         "trajectory": {"kind": "sine", "frequency_hz": 1.0, "stroke_um": 32.0, "cycles": 5},
         "controller": {"law": "scilc", "learning_gain": -5.0, "feedback_gain": -5.0,
                        "filter": {"kind": "bsn", "half_width": 4}},
         "convergence": {"patience": 3, "stop": False},
         "watchdog": {"rise_over_best": 3.0, "saturation_share": 0.2, "grace_iterations": 2}}


@settings(max_examples=60, deadline=None)
@given(st.lists(st.sampled_from(range(len(BAD_VALUES))), min_size=1, max_size=6, unique=True))
def test_each_of_several_mistakes_is_reported_once(picks):
    doc = copy.deepcopy(VALID)
    lines = {}
    for k in picks:
        path, value = BAD_VALUES[k]
        node = doc
        for p in path[:-1]:
            node = node[p]
        node[path[-1]] = value
        lines[path] = f"c.yaml:{10 + k}"
    with pytest.raises(ConfigError) as exc:
        resolve(doc, lines, "c.yaml")
    err = exc.value
    got = err.lines()
    assert len(got) == len(picks), got
    assert isinstance(err, ConfigErrors) == (len(picks) > 1)
    for k in picks:
        path, _ = BAD_VALUES[k]
        assert sum(g.startswith(f"c.yaml:{10 + k}: {'.'.join(path)}: ") for g in got) == 1, (path, got)


def test_a_list_of_many_bad_values_reports_them_in_bounded_lines(cli, tmp_path):
    cfg = tmp_path / "many.yaml"
    cfg.write_text(THREE.replace("kind: sine", "kind: multisine\n  harmonics: [" + ", ".join(["x"] * 80) + "]"))
    code, _, err = cli("validate", cfg)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == ConfigErrors.MAX_LINES
    assert "trajectory.harmonics[0]: expected a number" in err and lines[-1].endswith("more errors")


# -- rig profiles: mutated ones are refused by key, or carried out -----------------------------------

def _profile_doc(path: Path) -> dict:
    import yaml

    return yaml.safe_load(path.read_text())


SIM_PROFILE = _profile_doc(FENG)
STEPPER_PROFILE = _profile_doc(STEPPER)


def _validate_profile(doc):
    import yaml

    return profile_from_text(yaml.safe_dump(doc, allow_unicode=True), "<property>")


@settings(max_examples=int(__import__("os").environ.get("ILCRUN_FUZZ_EXAMPLES", 60)), deadline=None)
@given(st.data())
def test_bad_rig_profiles_are_refused_by_key_or_run(data):
    """A mutated profile is refused with one ConfigError line naming the key, or it describes
    itself and runs a short open-loop trial with finite output (the simulated chain)."""
    import numpy as np
    from hypothesis import assume

    from conftest import run_trial
    from ilcrun.drivers import make_driver

    valid = data.draw(st.sampled_from([SIM_PROFILE, STEPPER_PROFILE]))
    doc, path, kind = data.draw(bad_documents(valid))
    assume(path[0] not in ("name", "description"))       # free text, any value of it is fine
    # a new key such as 0E0: written plain by PyYAML, read back as a number by ilcrun's YAML 1.2 floats
    assume(not re.fullmatch(r"[-+]?[0-9._]*[eE][-+]?[0-9]+", str(path[-1])))
    if isinstance(path[-1], int):        # an item of a list (coefficients, a range): the list may be named
        path = path[:-1]
    try:
        rejected = check_rejection(_validate_profile, doc, path, kind)
    except ConfigError as exc:      # refused by the driver key itself (an unknown driver)
        assert path[0] == "driver" and "\n" not in str(exc)
        return
    if rejected or doc.get("driver", "sim") != "sim":
        return
    rig = make_driver(_validate_profile(doc), seed=1)
    y = run_trial(rig, np.full(64, 0.01)).y
    assert y.shape == (64,) and np.all(np.isfinite(y))


# -- in-range values: accepted configs are checked before the run without anything but ConfigError -----

def _law_fields(law: str) -> dict:
    from ilcrun.controllers import law_class

    return {k: f for k, f in law_class(law).CONFIG.fields.items() if isinstance(f, Field)
            and f.type in ("float", "int")}


def _in_range_or_edge(field: Field):
    """Values inside a field's range, its edges included, favouring small and large magnitudes."""
    edges = [x for x in (field.min, field.max) if x is not None]
    if field.exclusive_min:
        edges = [x for x in edges if x != field.min]
    if field.exclusive_max:
        edges = [x for x in edges if x != field.max]
    if not edges:
        return _inside(field)
    return st.one_of(_inside(field), st.sampled_from([int(x) if field.type == "int" else float(x) for x in edges]))


@settings(max_examples=int(__import__("os").environ.get("ILCRUN_FUZZ_EXAMPLES", 40)), deadline=None)
@given(st.data())
def test_in_range_law_values_are_run_or_refused_before_the_run(data):
    """Any values within the laws' ranges either pass every check before a run or are refused with
    a ConfigError naming a key (never another exception) - the rig's limits and the record length
    included."""
    from ilcrun.runner import check_experiment

    base, law = data.draw(st.sampled_from([("lee2008-scilc-bsn", "scilc"), ("feng2017-c4", "wavelet_projection_ilc"),
                                           ("feng2017-c2", "projection_ilc"), ("feng2017-c1", "freq_ilc")]))
    fields = _law_fields(law)
    keys = data.draw(st.lists(st.sampled_from(sorted(fields)), min_size=1, max_size=4, unique=True))
    sets = [f"controller.{k}={data.draw(_in_range_or_edge(fields[k]))!r}" for k in keys]
    try:
        from ilcrun.config import load_config

        check_experiment(load_config(CONFIGS / f"{base}.yaml", sets))
    except ConfigError as exc:
        assert "\n" not in str(exc) and "controller" in str(exc), (sets, str(exc))
