"""Property tests: bad configs never give a traceback, only a ConfigError naming the key.

The generator works on any validator of nested mappings: :func:`bad_documents`
takes a valid document and yields (document, key path, mutation) with one key
changed to a value of a random type, removed, or joined by an unknown key; a
test then asserts the validator either accepts the document or raises
:class:`ConfigError` whose one-line message holds that key path. Sweep specs get
the same test by passing a valid spec and the sweep validator (below).
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from ilcrun.config import resolve
from ilcrun.errors import ConfigError

VALID = {
    "name": "prop",
    "seed": 3,
    "rig": "lee2008-12bit",
    "trajectory": {"kind": "multisine", "frequency_hz": 10.0, "stroke_um": 32.0, "offset_um": 0.0,
                   "cycles": 5, "harmonics": [1.0, 0.5]},
    "schedule": [{"iteration": 2, "delay_s": 0.01, "scale": 0.5,
                  "trajectory": {"kind": "sine", "frequency_hz": 5.0, "stroke_um": 10.0}}],
    "iterations": 4,
    "controller": {"law": "scilc", "learning_gain": -5.0, "feedback_gain": -5.0,
                   "filter": {"kind": "bsn", "half_width": 4}},
    "convergence": {"noise_floor_factor": 2.0, "rms_pct_below": None, "patience": 3, "stop": False},
    "watchdog": {"rise_over_best": 3.0, "rise_over_initial": 2.0, "saturation_share": 0.2,
                 "grace_iterations": 2, "abort_on_clip": False},
}
TAGS = {"kind", "law"}   # a tag selects a variant: a new tag may reject a sibling key instead


def path_str(path) -> str:
    """A key path as error messages spell it: a.b[0].c (keys that are not printable in quotes)."""
    out = ""
    for p in path:
        if not isinstance(p, int) and not str(p).isprintable():
            p = repr(str(p))
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


def key_paths(doc, prefix=()):
    """Every key path of a nested document (mappings and lists)."""
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    for k, v in items:
        yield prefix + (k,)
        yield from key_paths(v, prefix + (k,))


def mapping_paths(doc, prefix=()):
    if isinstance(doc, dict):
        yield prefix
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    for k, v in items:
        yield from mapping_paths(v, prefix + (k,))


scalars = st.one_of(
    st.none(), st.booleans(), st.integers(min_value=-10**30, max_value=10**30),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
    st.sampled_from(["", "sine", "bsn", "scilc", "lee2008-12bit", "x.yaml", "1e3", "null", "-1", "\x00",
                     "/", "../", "nan", "[1, 2]", "true"]),
)
junk = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4),
    st.dictionaries(st.text(min_size=1, max_size=6), inner, max_size=3)), max_leaves=8)
# Key names that survive the YAML round trip: PyYAML writes the line breaks NEL, LS and PS
# raw inside quotes and reads them back folded into spaces, so such a key is not the key
# the file then holds.
_yaml_text = st.text(alphabet=st.characters(blacklist_characters="\x85\u2028\u2029"), min_size=1, max_size=8)
key_names = st.one_of(st.from_regex(r"[a-z_]{1,12}", fullmatch=True), _yaml_text)


def _get(doc, path):
    for k in path:
        doc = doc[k]
    return doc


def _copy(x):
    return copy.deepcopy(x)


@st.composite
def bad_documents(draw, valid):
    """(document, key path, mutation): ``valid`` with one key replaced, removed or added."""
    doc = _copy(valid)
    kind = draw(st.sampled_from(["replace", "replace", "replace", "remove", "add"]))
    if kind == "add":
        parent = draw(st.sampled_from(list(mapping_paths(doc))))
        node = _get(doc, parent)
        key = draw(key_names.filter(lambda k: k not in node))
        node[key] = draw(junk)
        return doc, parent + (key,), kind
    path = draw(st.sampled_from(list(key_paths(doc))))
    node = _get(doc, path[:-1])
    if kind == "remove":
        del node[path[-1]]
    else:
        node[path[-1]] = draw(junk)
    return doc, path, kind


def check_rejection(validate, doc, path, kind):
    """The validator accepts ``doc`` or raises one ConfigError line naming ``path``; nothing else.

    Returns True when the document was rejected.
    """
    try:
        validate(doc)
        return False
    except ConfigError as exc:
        msg = str(exc)
        assert "\n" not in msg, msg
        names = {path_str(path)}
        if path[-1] in TAGS or kind == "remove":
            names.add(path_str(path[:-1]))          # a sibling of a changed tag; a whole removed section
        if kind == "remove" and isinstance(path[-1], int):
            names.add(path_str(path[:-1]))
        if path[0] in ("grid", "set", "zip") and len(path) > 1:   # a value of a swept config key
            names.add(str(path[1]))
        if path[0] == "base" and len(path) > 1:       # a sweep's base config: its own key path, file:line
            names |= {path_str(path[1:]), path_str(path[1:-1]) if len(path) > 2 else ""}
        assert any(n and n in msg for n in names), (msg, path_str(path))
        return True


def validate_config(doc):
    return resolve(doc, {}, "<property>")


def test_the_valid_document_is_valid():
    cfg = validate_config(_copy(VALID))
    assert cfg["schedule"][0]["trajectory"]["cycles"] == 5


@settings(max_examples=500, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(bad_documents(VALID))
def test_bad_configs_only_raise_config_errors_naming_the_key(case):
    """500 rejected configs (mutations that happen to stay valid do not count)."""
    doc, path, kind = case
    assume(check_rejection(validate_config, doc, path, kind))


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.sampled_from([path_str(p) for p in key_paths(VALID) if not isinstance(p[-1], int)]
                                          + ["controller.nope", "a.b.c", "schedule"]),
                          st.text(max_size=10)), min_size=1, max_size=3))
def test_bad_overrides_only_raise_config_errors_naming_the_key(sets):
    overrides = [f"{k}={v}" for k, v in sets]
    try:
        resolve(_copy(VALID), {}, "<property>", overrides)
    except ConfigError as exc:
        msg = str(exc)
        assert "\n" not in msg
        assert any(k.split(".")[0] in msg for k, _ in sets), msg


@settings(max_examples=60, deadline=None)
@given(junk)
def test_any_document_is_accepted_or_a_config_error(doc):
    try:
        validate_config(doc)
    except ConfigError as exc:
        assert "\n" not in str(exc)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_numbers_are_rejected_by_name(value):
    doc = _copy(VALID)
    doc["trajectory"]["stroke_um"] = value
    with pytest.raises(ConfigError, match=r"trajectory\.stroke_um"):
        validate_config(doc)


# -- sweep specs: the same generator, pointed at the sweep validator ------------------------------------

SWEEP = {
    "name": "prop-sweep",
    "base": {k: v for k, v in VALID.items() if k not in ("schedule",)},
    "grid": {"controller.filter.half_width": [3, 4]},
    "set": {"iterations": 2},
    "check": ["final_rms_pct < 0.5"],
}


def validate_sweep(doc, _dir=[]):
    """load_sweep + expand (every point's config resolved); nothing runs."""
    import atexit
    import shutil
    import tempfile

    import yaml

    from ilcrun.sweep.spec import expand, load_sweep

    if not _dir:
        _dir.append(tempfile.mkdtemp(prefix="ilcrun-sweep-prop-"))
        atexit.register(shutil.rmtree, _dir[0], True)
    p = Path(_dir[0]) / "s.yaml"
    p.write_text(yaml.safe_dump(doc, allow_unicode=True), encoding="utf-8")
    return expand(load_sweep(p))


def test_the_valid_sweep_is_valid():
    assert len(validate_sweep(copy.deepcopy(SWEEP))) == 2


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(bad_documents(SWEEP))
def test_bad_sweep_specs_only_raise_config_errors_naming_the_key(case):
    doc, path, kind = case
    assume(check_rejection(validate_sweep, doc, path, kind))
