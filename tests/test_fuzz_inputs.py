"""Hostile input through the CLI: configs, rig profiles and sweep specs drawn by hypothesis.

Each example takes a ready file (a config, a rig profile, a sweep spec) and breaks it in one
of the ways a user or a damaged file can: YAML that does not parse or never ends, numbers
that are NaN, infinite, huge or out of range, names that are paths, values of the wrong
type, keys that are missing. It then runs ``ilcrun validate`` / ``experiment`` / ``sweep``
(the CLI's ``main``, in a forked child of the test process: modules loaded, memory bounded,
killed at the deadline) and asserts what the CLI promises for any input:

* no traceback: the command ends with ``SystemExit`` and a documented exit code
  (:mod:`ilcrun.errors`: 0, 1, 2, 3), a refusal as one 'ilcrun: error:' line per mistake on stderr;
* no hang: each command ends within ``DEADLINE_S``;
* what ``validate`` accepts, ``experiment`` does not refuse as bad input, and what it
  refuses, ``experiment`` refuses too, before any run file exists;
* nothing is written outside the run's ``--out`` (or ``runs/`` without it); bad input
  leaves no file at all.

The reproductions of the hostile-input list run every time (:data:`REPRODUCTIONS`).
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import re
import signal
import traceback
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, note, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from conftest import CONFIGS, ROOT  # noqa: E402

#: seconds a single command may take on any input (a ready config's iteration 0 and 1 take < 1 s)
DEADLINE_S = 10.0
EXIT_CODES = {0, 1, 2, 3}

CONFIG_BASES = ("lee2008-scilc-bsn", "feng2017-c1", "aarnoudse2019-clamping-basis")
RIG_BASES = ("lee2008-12bit", "feng2017-p561-pci6289", "piezo-stepper")
#: the rig profile's ready config, to run it with
RIG_CONFIG = {"lee2008-12bit": "lee2008-scilc-bsn", "feng2017-p561-pci6289": "feng2017-c1",
              "piezo-stepper": "aarnoudse2019-clamping-basis"}

NAME_KEYS = {
    "config": [("name",), ("rig",), ("controller", "law"), ("trajectory", "kind"), ("controller", "filter", "kind"),
               ("drive", "sequence"), ("drive", "experiment")],
    "rig": [("name",), ("driver",), ("plant", "hysteresis", "kind")],
    "sweep": [("name",), ("base",)],
}
BAD_NAMES = ["../escape", "x/../../../y", "{tmp}/abs/escaped", "", ".", "..", "a\nb", "a\x00b", "~", "-",
             "runs", "x" * 300, "a/b", "\u202e", " ", "C:\\x", "name with spaces", "*", "$HOME"]
BAD_NUMBERS = [math.nan, math.inf, -math.inf, 1e308, -1e308, 2 ** 64, 2 ** 63, -(2 ** 63), 10 ** 30, -1, 0, -0.0,
               1e-320, 1e6, 10 ** 6, 2.5, True]
#: values of ``--set KEY=VALUE`` (parsed as YAML)
BAD_OVERRIDES = ["&a [*a]", ".nan", "-.inf", "1e308", "18446744073709551616", "../x", "{", "[", "[" * 3000,
                 "!!python/object/apply:os.system ['echo pwned']", "", "null", "[]", "{a: 1}", "'a\nb'", "=", "~"]
WRONG_TYPES = [None, [], {}, "text", [1, "a"], {"a": 1}, True, "1e3", [[1.0]], "nan"]


@dataclass
class Example:
    kind: str                 # config | rig | sweep
    base: str
    mutation: str             # yaml:<how> | number | name | type | missing
    key: tuple = ()
    value: object = None
    text: bytes = b""
    #: a path to give the command instead of the file written from ``text`` (e.g. /dev/zero)
    path: str | None = None
    #: bytes of one long line appended when the file is written (a huge config, not held in memory before)
    big: int = 0
    #: ``--set KEY=VALUE`` arguments given to validate and experiment
    overrides: tuple = ()

    def describe(self) -> str:
        return f"{self.kind} {self.base}: {self.mutation} {'.'.join(map(str, self.key))} = {self.value!r}"


# -- drawing inputs ---------------------------------------------------------------------------------

def _base_text(kind: str, base: str) -> str:
    if kind == "config":      # one iteration after the initial one, so that a valid config runs in a moment
        return re.sub(r"^iterations: \d+", "iterations: 1", (CONFIGS / f"{base}.yaml").read_text(), flags=re.M)
    if kind == "rig":
        return (ROOT / "drivers" / f"{base}.yaml").read_text()
    return _SWEEP_BASES[base]


#: cheap sweeps (two points of one iteration), so that a valid spec runs for real
_SWEEP_BASES = {
    "lee-grid": "name: fuzz-sweep\nbase: lee2008-scilc-bsn.yaml\nset: {iterations: 1}\n"
                "grid:\n  controller.filter.half_width: {start: 3, stop: 4, step: 1}\n"
                "check:\n  - status in (converged, completed)\n",
    "lee-zip": "name: fuzz-zip\nbase: lee2008-scilc-bsn.yaml\nset: {iterations: 1}\n"
               "zip:\n  controller.learning_gain: [-3.0, -4.0]\n  controller.feedback_gain: [-3.0, -4.0]\n"
               "seeds: [0]\n",
}


def _paths(x, prefix=()):
    """Every key path of a parsed YAML document: (path, value), sections included."""
    out = []
    if isinstance(x, dict):
        for k, v in x.items():
            out.append((prefix + (k,), v))
            out.extend(_paths(v, prefix + (k,)))
    elif isinstance(x, list):
        for i, v in enumerate(x):
            out.append((prefix + (i,), v))
            out.extend(_paths(v, prefix + (i,)))
    return out


def _set(doc, path, value):
    node = doc
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value


def _delete(doc, path):
    node = doc
    for k in path[:-1]:
        node = node[k]
    del node[path[-1]]


def _set_creating(doc, path, value):
    node = doc
    for k in path[:-1]:
        if not isinstance(node.get(k), dict):
            node[k] = {}
        node = node[k]
    node[path[-1]] = value


def _dump(doc) -> bytes:
    return yaml.safe_dump(doc, sort_keys=False, allow_unicode=True).encode()


_DELETE = object()


def repro(kind: str, base: str, *edits, mutation: str = "repro", text: str | None = None, path=None) -> Example:
    """An input of the list of reproductions: ``base`` with ``edits`` ((key path, value or _DELETE)),
    or ``text`` appended to it."""
    src = _base_text(kind, base)
    if text is not None:
        return Example(kind, base, mutation, text=(src + text).encode(), path=path)
    doc = yaml.safe_load(src)
    for key, value in edits:
        if value is _DELETE:
            _delete(doc, key)
        else:
            _set_creating(doc, key, value)
    key, value = edits[0] if edits else ((), None)
    return Example(kind, base, mutation, key, value, text=_dump(doc), path=path)


#: the reproductions of the list of hostile-input classes, and a few neighbours: run every time
REPRODUCTIONS = {
    "alias-bomb": repro("config", "lee2008-scilc-bsn", mutation="yaml:alias_bomb",
                        text="\nbomb: &a9 [" + ", ".join(["x"] * 9) + "]\n" + "".join(
                            f"b{j}: &b{j} [" + ", ".join([f"*{'a9' if j == 0 else f'b{j - 1}'}"] * 9) + "]\n"
                            for j in range(8))),
    "self-alias": repro("config", "lee2008-scilc-bsn", mutation="yaml:self_alias", text="\nx: &r [*r]\n"),
    "deep-nesting": repro("config", "lee2008-scilc-bsn", mutation="yaml:deep_nesting",
                          text="\nx: " + "[" * 3000 + "]" * 3000 + "\n"),
    "dev-zero": repro("config", "lee2008-scilc-bsn", mutation="yaml:dev_zero", path="/dev/zero"),
    "100MB-config": Example("config", "lee2008-scilc-bsn", "yaml:huge_line", big=100 << 20,
                            text=_base_text("config", "lee2008-scilc-bsn").encode()),
    "rig-self-alias": repro("rig", "lee2008-12bit", mutation="yaml:self_alias", text="\nx: &r [*r]\n"),
    "sweep-deep-nesting": repro("sweep", "lee-grid", mutation="yaml:deep_nesting",
                                text="\nx: " + "[" * 3000 + "]" * 3000 + "\n"),
    "set-self-alias": Example("config", "lee2008-scilc-bsn", "override", ("seed",), "&a [*a]",
                              text=_base_text("config", "lee2008-scilc-bsn").encode(), overrides=("--set", "seed=&a [*a]")),
    "set-deep-nesting": Example("config", "lee2008-scilc-bsn", "override", ("seed",), "[" * 3000,
                                text=_base_text("config", "lee2008-scilc-bsn").encode(),
                                overrides=("--set", "seed=" + "[" * 3000)),
    "plant-b-nan": repro("rig", "feng2017-p561-pci6289", (("model", "plant", "b", 1), math.nan), mutation="number"),
    "feedback-a-nan": repro("rig", "feng2017-p561-pci6289", (("model", "feedback", "a", 1), math.nan),
                            mutation="number"),
    "hysteresis-w0-1e308": repro("rig", "piezo-stepper", (("actuator", "hysteresis_w0"), 1e308), mutation="number"),
    "fs-1e308": repro("rig", "lee2008-12bit", (("fs_hz",), 1e308), mutation="number"),
    "drive-frequency-1e308": repro("config", "aarnoudse2019-clamping-basis", (("drive", "frequencies_hz"), [20, 1e308]),
                                   (("drive", "sequence"), _DELETE), mutation="number"),
    "seed-2**64": repro("config", "lee2008-scilc-bsn", (("seed",), 2 ** 64), mutation="number"),
    "half-width-1e6": repro("config", "lee2008-scilc-bsn", (("controller", "filter", "half_width"), 1000000),
                            mutation="number"),
    "cycles-1e7": repro("config", "lee2008-scilc-bsn", (("trajectory", "cycles"), 10 ** 7), mutation="number"),
    "frequency-1e-300": repro("config", "lee2008-scilc-bsn", (("trajectory", "frequency_hz"), 1e-300),
                              mutation="number"),
    **{f"name-{n!r}": repro("config", "lee2008-scilc-bsn", (("name",), n), mutation="name")
       for n in ("../escape", "x/../../../y", "{tmp}/abs/escaped", "", ".", "..", "a\nb")},
    "config-path-too-long": repro("config", "lee2008-scilc-bsn", mutation="name", path="x" * 300 + ".yaml"),
    "config-path-newline": repro("config", "lee2008-scilc-bsn", mutation="name", path="no\nsuch.yaml"),
    "config-name-too-long": repro("config", "lee2008-scilc-bsn", mutation="name", path="x" * 300),
    "sweep-base-too-long": repro("sweep", "lee-grid", (("base",), "x" * 300), mutation="name"),
    "sweep-base-nul": repro("sweep", "lee-grid", (("base",), "a\x00b.yaml"), mutation="name"),
    "rig-path-too-long": repro("config", "lee2008-scilc-bsn", (("rig",), "x" * 300 + ".yaml"), mutation="name"),
    "sweep-name-escapes": repro("sweep", "lee-grid", (("name",), "../../../X"), mutation="name"),
    "sweep-name-dotdot": repro("sweep", "lee-grid", (("name",), ".."), mutation="name"),
}


YAML_BREAKS = ("truncate", "garbage", "alias_bomb", "self_alias", "deep_nesting", "not_utf8", "tab", "scalar_doc",
               "empty", "duplicate_key", "python_tag", "huge_line")


@st.composite
def broken_yaml(draw, text: str):
    how = draw(st.sampled_from(YAML_BREAKS))
    k = draw(st.integers(0, max(len(text) - 1, 0)))
    if how == "truncate":
        out = text[:k]
    elif how == "garbage":
        out = text[:k] + draw(st.sampled_from([": :", "[", "{", "]", "&a", "*a", "!!", "%", "\"", "'", "- - -",
                                               "? ", "|\n", "\t", "@", "`", "!<tag:x>"])) + text[k:]
    elif how == "alias_bomb":
        depth = draw(st.integers(4, 9))
        lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
        lines += [f"a{j}: &a{j} [" + ", ".join([f"*a{j - 1}"] * 9) + "]" for j in range(1, depth)]
        out = text + "\n" + "\n".join(lines) + "\n"
    elif how == "self_alias":
        out = text + "\nx: &r [*r]\n"
    elif how == "deep_nesting":
        d = draw(st.sampled_from([200, 1000, 3000]))
        out = text + "\nx: " + "[" * d + "]" * d + "\n"
    elif how == "not_utf8":
        return text[:k].encode() + b"\xff\xfe\x80" + text[k:].encode(), how
    elif how == "tab":
        out = text.replace("\n  ", "\n\t", 1)
    elif how == "scalar_doc":
        out = draw(st.sampled_from(["42\n", "[1, 2]\n", "null\n", "'text'\n", "-\n", "~\n"]))
    elif how == "empty":
        out = ""
    elif how == "duplicate_key":
        first = next((ln for ln in text.splitlines() if ln and not ln[0].isspace() and ":" in ln
                      and not ln.startswith("#")), "name: x")
        out = text + "\n" + first + "\n"
    elif how == "python_tag":
        out = text + "\nx: !!python/object/apply:os.system ['echo pwned > pwned.txt']\n"
    else:  # huge_line
        out = text + "\ndescription: '" + "x" * draw(st.sampled_from([10 ** 5, 10 ** 6])) + "'\n"
    return out.encode(), how


@st.composite
def examples(draw, kind: str):
    bases = {"config": CONFIG_BASES, "rig": RIG_BASES, "sweep": tuple(_SWEEP_BASES)}[kind]
    base = draw(st.sampled_from(bases))
    text = _base_text(kind, base)
    mutations = ["yaml", "number", "number", "name", "type", "missing"] + (["override"] if kind == "config" else [])
    mutation = draw(st.sampled_from(mutations))
    if mutation == "override":
        doc = yaml.safe_load(text)
        key = draw(st.sampled_from([p for p, _ in _paths(doc) if all(isinstance(k, str) for k in p)]
                                   + [("no", "such", "key"), ("controller", "x"), ("",), ("a..b",)]))
        value = draw(st.sampled_from(BAD_OVERRIDES))
        return Example(kind, base, mutation, key, value, text=text.encode(),
                       overrides=("--set", ".".join(key) + "=" + value))
    if mutation == "yaml":
        data, how = draw(broken_yaml(text))
        return Example(kind, base, f"yaml:{how}", text=data)
    doc = yaml.safe_load(text)
    paths = _paths(doc)
    if mutation == "number":
        nums = [p for p, v in paths if isinstance(v, (int, float)) and not isinstance(v, bool)]
        key = draw(st.sampled_from(nums))
        value = draw(st.sampled_from(BAD_NUMBERS))
        _set(doc, key, value)
    elif mutation == "name":
        key = draw(st.sampled_from(NAME_KEYS[kind]))
        value = draw(st.sampled_from(BAD_NAMES))
        _set_creating(doc, key, value)
    elif mutation == "type":
        key, _ = draw(st.sampled_from(paths))
        value = draw(st.sampled_from(WRONG_TYPES))
        _set(doc, key, value)
    else:
        key, value = draw(st.sampled_from(paths)), None
        key = key[0]
        _delete(doc, key)
    return Example(kind, base, mutation, key, value, text=_dump(doc))


# -- running the CLI ----------------------------------------------------------------------------------

class Hang(BaseException):
    """The deadline passed (a BaseException, so that no ``except Exception`` swallows it)."""


_ARMED = [False]


def _on_alarm(signum, frame):
    if not _ARMED[0]:
        return
    # raised again every 0.2 s until it is caught: once may land where Python only reports it
    # ("Exception ignored in" a garbage-collector callback or a __del__)
    signal.setitimer(signal.ITIMER_REAL, 0.2)
    raise Hang()


#: address space a command may add to what the test process holds when it starts it
CHILD_MEMORY = 3 << 30


def _limit_memory():
    import resource

    pages = int(open("/proc/self/statm").read().split()[0])
    limit = pages * os.sysconf("SC_PAGE_SIZE") + CHILD_MEMORY
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


def run_isolated(*args, deadline_s: float = DEADLINE_S):
    """:func:`run_cli` in a forked child with bounded memory, killed after the deadline.

    A reader that allocates without end gets MemoryError (a traceback, reported) instead of
    the machine's memory, and a computation stuck in one long C call (which no signal
    handler interrupts) is stopped all the same. The child has every module already loaded,
    so it starts in milliseconds."""
    import json
    import select
    import time

    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:                                   # the child: run, report, exit without cleanup
        try:
            os.close(r)
            _limit_memory()
            res = run_cli(*args, deadline_s=deadline_s)
            data = json.dumps(res).encode()
            view = memoryview(data)
            while view:
                view = view[os.write(w, view):]
        finally:
            os._exit(0)
    os.close(w)
    chunks, end = [], time.monotonic() + deadline_s + 3.0
    try:
        while True:
            left = end - time.monotonic()
            if left <= 0 or not select.select([r], [], [], left)[0]:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                return "hang", "", ""
            chunk = os.read(r, 1 << 16)
            if not chunk:
                break
            chunks.append(chunk)
    finally:
        os.close(r)
    _, status = os.waitpid(pid, 0)
    if not chunks:
        return "traceback", "", f"the command's process died (wait status {status})"
    code, out, err = json.loads(b"".join(chunks))
    return code, out, err


def run_cli(*args, deadline_s: float = DEADLINE_S):
    """``ilcrun ARGS`` in this process: (exit code or "traceback"/"hang", stdout, stderr)."""
    from ilcrun.cli import main

    out, err = io.StringIO(), io.StringIO()
    old = signal.signal(signal.SIGALRM, _on_alarm)
    code = None
    try:
        _ARMED[0] = True
        signal.setitimer(signal.ITIMER_REAL, deadline_s)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            main([str(a) for a in args])
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except Hang:
        code = "hang"
    except BaseException:  # noqa: BLE001 - any other exception is a traceback the user would see
        code = "traceback"
        err.write(traceback.format_exc())
    finally:
        _ARMED[0] = False
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    return code, out.getvalue(), err.getvalue()


def _tree(root: Path) -> set:
    out = set()
    for dirpath, dirnames, filenames in os.walk(root):
        for n in dirnames + filenames:
            out.add(Path(dirpath, n))
    return out


def _problems(step: str, code, out: str, err: str, allowed) -> list:
    p = []
    if code == "hang":
        p.append(f"{step}: no answer within {DEADLINE_S:g} s")
    elif code == "traceback":
        p.append(f"{step}: traceback: {err.strip().splitlines()[-1] if err.strip() else '?'}")
    elif code not in allowed:
        p.append(f"{step}: exit code {code} (documented here: {sorted(allowed)})")
    if "Traceback" in out + err and code != "traceback":
        p.append(f"{step}: a traceback is printed")
    if code in (2, 3):
        lines = [ln for ln in err.splitlines() if ln.strip()]
        # one line per mistake (validation reports every mistake at once), each its own 'ilcrun: error:'
        if not lines or not all(ln.startswith("ilcrun: error: ") for ln in lines):
            p.append(f"{step}: refusal is not 'ilcrun: error:' lines: {err[:300]!r}")
    return p


def _run_config(ex: Example, cfg_path: Path, out: Path, work: Path, allowed_dirs: list) -> list:
    """``validate`` then ``experiment --out OUT/run.h5`` of a config (and without --out for a bad name)."""
    v = run_isolated("validate", cfg_path, *ex.overrides)
    problems = _problems("validate", *v, allowed={0, 2})
    if v[0] == "hang":          # the same reading hangs the experiment: no second wait
        return problems
    e = run_isolated("experiment", cfg_path, *ex.overrides, "--out", out / "run.h5", "--quiet")
    problems += _problems("experiment", *e, allowed=EXIT_CODES)
    if v[0] == 2 and e[0] != 2:
        problems.append(f"validate refused it ({v[2].strip()[:200]}) but experiment exit {e[0]}")
    if v[0] == 0 and e[0] == 2:
        problems.append(f"validate accepted it but experiment refused it: {e[2].strip()[:200]}")
    if e[0] == 2 and _tree(out):
        problems.append(f"bad input left files: {sorted(p.name for p in _tree(out))}")
    if v[0] == 0 and ex.mutation == "name" and ex.key == ("name",):
        # without --out the run goes to runs/NAME.h5: a name may not take it elsewhere
        allowed_dirs.append(work / "runs")
        e2 = run_isolated("experiment", cfg_path, *ex.overrides, "--quiet")
        problems += _problems("experiment (no --out)", *e2, allowed=EXIT_CODES)
    return problems


def check_example(ex: Example, tmp: Path) -> list:
    """Run ``ex`` through the CLI in a fresh folder; the list of broken promises (empty: none)."""
    work, inp, out = tmp / "work", tmp / "in", tmp / "out"
    for d in (work, inp, out):
        d.mkdir(parents=True)
    text = ex.text.replace(b"{tmp}", str(tmp).encode())
    if ex.kind == "config":
        cfg_path = Path(ex.path) if ex.path else inp / "config.yaml"
        if not ex.path:
            cfg_path.write_bytes(text)
        if ex.big:
            with open(cfg_path, "ab") as fh:
                fh.write(b"\ndescription: '" + b"x" * ex.big + b"'\n")
        # the ready config's rig is found by name; keep it so (a 'rig' key mutation stays as drawn)
    elif ex.kind == "rig":
        (inp / "rig.yaml").write_bytes(text)
        cfg_path = inp / "config.yaml"
        cfg = yaml.safe_load((CONFIGS / f"{RIG_CONFIG[ex.base]}.yaml").read_text())
        cfg["rig"] = "rig.yaml"
        cfg["iterations"] = 1
        cfg_path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    else:
        cfg_path = inp / "sweep.yaml"
        cfg_path.write_bytes(text)
        (inp / "lee2008-scilc-bsn.yaml").write_text((CONFIGS / "lee2008-scilc-bsn.yaml").read_text())
    before = _tree(tmp)
    problems = []
    cwd = os.getcwd()
    os.chdir(work)
    try:
        if ex.kind in ("config", "rig"):
            allowed_dirs = [out]
            problems += _run_config(ex, cfg_path, out, work, allowed_dirs)
        else:
            d = run_isolated("sweep", cfg_path, "--dry-run", "--out", out / "sw")
            problems += _problems("sweep --dry-run", *d, allowed={0, 2})
            allowed_dirs = [out, work / "runs" / "sweeps"]
            if d[0] == 0:
                doc = yaml.safe_load(text)
                cheap = isinstance(doc, dict) and doc.get("set") == {"iterations": 1} and d[1].count("\n") <= 4
                if cheap:
                    s = run_isolated("sweep", cfg_path, "--jobs", "1", "--quiet")       # to runs/sweeps/NAME
                    problems += _problems("sweep", *s, allowed=EXIT_CODES)
                    if s[0] == 2:
                        problems.append(f"sweep --dry-run accepted it but the sweep refused it: {s[2].strip()[:200]}")
    finally:
        os.chdir(cwd)
    new = _tree(tmp) - before
    outside = sorted(str(p.relative_to(tmp)) for p in new
                     if not any(p == a or a in p.parents for a in allowed_dirs)
                     and not any(a == p or p in a.parents for a in allowed_dirs))
    if outside:
        problems.append(f"written outside the out folder: {outside[:5]}")
    return problems


@pytest.mark.parametrize("name", list(REPRODUCTIONS))
def test_reproductions(name, tmp_path):
    ex = REPRODUCTIONS[name]
    problems = check_example(ex, tmp_path)
    assert not problems, ex.describe() + "\n" + "\n".join(problems)


def _fuzz(ex: Example, tmp_path_factory):
    note(ex.describe())
    tmp = tmp_path_factory.mktemp("fuzz")
    problems = check_example(ex, tmp)
    assert not problems, ex.describe() + "\n" + "\n".join(problems)


FUZZ = settings(max_examples=12, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                       HealthCheck.data_too_large])


@FUZZ
@given(ex=examples("config"))
def test_fuzzed_configs(ex, tmp_path_factory):
    _fuzz(ex, tmp_path_factory)


@FUZZ
@given(ex=examples("rig"))
def test_fuzzed_rig_profiles(ex, tmp_path_factory):
    _fuzz(ex, tmp_path_factory)


@FUZZ
@given(ex=examples("sweep"))
def test_fuzzed_sweep_specs(ex, tmp_path_factory):
    _fuzz(ex, tmp_path_factory)
