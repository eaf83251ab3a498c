"""The README shows what the code does: its example outputs, Python snippets and command table.

Every fenced ``text`` block that starts with ``$ ilcrun ...`` is run and its output
compared line by line (a README line ``...`` stands for any number of lines; the
``wall s`` column of a sweep table is left out). Words and whole numbers must be the
same; a decimal number may differ by up to 10 %: another CPU or numpy/scipy build
changes the last bits of a long simulation, and on the piezo-stepper's 1 nm sensor a
run's MAX error then lands one count apart (19 against 20 nm). Every ``python`` block runs. Every
option the command table lists appears in that command's ``--help``.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys

import pytest

from conftest import ROOT

README = (ROOT / "README.md").read_text()


def _blocks(lang: str) -> list[tuple[int, str]]:
    """(line number, body) of every fenced block of ``lang`` in the README."""
    out = []
    for m in re.finditer(rf"^```{lang}\n(.*?)^```$", README, flags=re.S | re.M):
        out.append((README.count("\n", 0, m.start()) + 1, m.group(1)))
    return out


COMMAND_BLOCKS = [(line, body) for line, body in _blocks("text") if body.startswith("$ ilcrun ")]


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    """An empty folder with the repository's configs/, as a new user's checkout has."""
    (tmp_path / "configs").symlink_to(ROOT / "configs")
    monkeypatch.chdir(tmp_path)
    return tmp_path


DECIMAL = re.compile(r"([-+]?(?:\d+\.\d*|\.\d+)(?:[eE][-+]?\d+)?|[-+]?\d+[eE][-+]?\d+)")
REL_TOL = 0.10


def _same_line(shown: str, got: str) -> bool:
    """Equal text and whole numbers; decimal numbers within ``REL_TOL`` of each other."""
    a, b = DECIMAL.split(shown.rstrip()), DECIMAL.split(got.rstrip())
    if len(a) != len(b):
        return False
    for k, (x, y) in enumerate(zip(a, b)):
        if k % 2 == 0:                                    # text between the decimals
            if x != y:
                return False
        elif x != y and abs(float(x) - float(y)) > REL_TOL * max(abs(float(x)), abs(float(y))):
            return False
    return True


def _matches(shown: list[str], got: list[str]) -> bool:
    """Whether ``got`` matches ``shown``, a README line '...' matching any number of lines."""
    if not shown:
        return not got
    if shown[0].strip() == "...":
        return any(_matches(shown[1:], got[k:]) for k in range(len(got) + 1))
    return bool(got) and _same_line(shown[0], got[0]) and _matches(shown[1:], got[1:])


def _without_wall_column(lines: list[str]) -> list[str]:
    out, table = [], False
    for ln in lines:
        if ln.rstrip().endswith("wall s"):
            table = True
            ln = ln.rstrip()[: -len("wall s")]
        elif table and re.match(r"^\d+\s", ln):
            ln = ln.rstrip().rsplit(None, 1)[0]
        else:
            table = False
        out.append(ln.rstrip())
    return out


def test_a_line_matches_within_the_decimal_tolerance_only():
    shown = "MAX      initial 0.3020 um  final 0.0200 um (1.061 %)  best at iteration 14"
    assert _same_line(shown, "MAX      initial 0.3020 um  final 0.0190 um (1.008 %)  best at iteration 14")
    assert not _same_line(shown, "MAX      initial 0.3020 um  final 0.0170 um (1.008 %)  best at iteration 14")
    assert not _same_line(shown, "MAX      initial 0.3020 um  final 0.0200 um (1.061 %)  best at iteration 15")
    assert not _same_line(shown, "MAX      initial 0.3020 mm  final 0.0200 um (1.061 %)  best at iteration 14")
    assert not _same_line("iterations 16 of 16", "iterations 16 of 16 extra")


def test_every_example_command_is_checked():
    assert len(COMMAND_BLOCKS) >= 5


@pytest.mark.parametrize("line,body", COMMAND_BLOCKS, ids=[f"README:{ln}" for ln, _ in COMMAND_BLOCKS])
def test_example_output_is_what_the_command_prints(line, body, workdir):
    # A process of its own, as the user's: the command's one-BLAS-thread setting (see
    # ilcrun/_blas.py) cannot take hold in a test process that has numpy loaded already.
    command, *shown = body.rstrip("\n").split("\n")
    args = shlex.split(command)[2:]
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run([sys.executable, "-m", "ilcrun", *args], cwd=workdir, env=env,
                          capture_output=True, text=True)
    code, out, err = proc.returncode, proc.stdout, proc.stderr
    assert code == 0, f"README:{line}: {command} -> exit {code}: {err}"
    got = _without_wall_column(out.rstrip("\n").split("\n"))
    shown = _without_wall_column(shown)
    assert _matches(shown, got), f"README:{line}: {command} printed\n" + "\n".join(got)


def test_python_snippets_run(workdir, cli):
    # The analysis snippet reads runs/lee.h5 (the quick start's command writes it), a CITE
    # run and a sweep folder.
    for want, args in ((0, ("experiment", "configs/lee2008-scilc-bsn.yaml", "--out", "runs/lee.h5", "-q")),
                       (1, ("experiment", "configs/lee2008-cite-bsn.yaml", "--out", "runs/cite.h5", "-q")),  # diverges
                       (0, ("sweep", "scilc-gain-robustness", "--out", "runs/sweeps/gains", "-q"))):
        code, _, err = cli(*args)
        assert code == want, (args, err)
    snippets = _blocks("python")
    assert len(snippets) >= 3
    for line, body in snippets:
        try:
            exec(compile(body, f"README.md:{line}", "exec"), {"__name__": "readme"})
        except Exception as exc:  # the snippet's line is in the traceback; say which block
            raise AssertionError(f"README:{line}: the Python snippet fails: {exc!r}") from exc


def _command_rows() -> list[tuple[list[str], str]]:
    """(command words, row text) of the README's command table."""
    section = README.split("## Commands", 1)[1].split("\n## ", 1)[0]
    rows = []
    for m in re.finditer(r"^\| `ilcrun ([a-z]+(?: [a-z][a-z-]*)?)(.*?)` \|", section, flags=re.M):
        words = m.group(1).split()
        rows.append((words, m.group(0)))
    return rows


def test_command_table_options_are_in_the_commands_help(cli):
    rows = _command_rows()
    assert len(rows) >= 10
    for words, row in rows:
        code, out, err = cli(*words, "--help")
        assert code == 0, (words, err)
        for flag in sorted(set(re.findall(r"(?<![\w-])(--[a-z][a-z-]*|-[A-Za-z])\b", row))):
            assert re.search(rf"(?<![\w-]){re.escape(flag)}(?![\w-])", out), \
                f"README command table: 'ilcrun {' '.join(words)}' lists {flag}, its --help does not"


def test_readme_test_command_is_what_ci_runs():
    ci = (ROOT / ".ci" / "run").read_text()
    shown = re.search(r"^```sh\n(python -m pip install \"\.\[test\]\" && python -m pytest)\n```$", README, flags=re.M)
    assert shown, "the README's test command block is missing"
    assert shown.group(1) in ci



# -- the YAML the README shows ------------------------------------------------------------------

def _yaml_block(first_line: str) -> str:
    body = [b for _, b in _blocks("yaml") if b.startswith(first_line)]
    assert len(body) == 1, f"README: no single yaml block starting with {first_line!r}"
    return body[0]


def _leaves(x, path=()):
    if isinstance(x, dict):
        for k, v in x.items():
            yield from _leaves(v, path + (k,))
    else:
        yield path, x


def _shown_values_are_defaults(tmp_path, raw: dict, section: str | None = None, skip=()):
    """``raw`` loads; each key (of ``section``) left out either is required or defaults to the value shown."""
    import copy

    import yaml

    from ilcrun import load_config
    from ilcrun.errors import ConfigError

    def load(d):
        p = tmp_path / "c.yaml"
        p.write_text(yaml.safe_dump(d))
        return load_config(p)

    load(raw)
    checked = 0
    for path, shown in (_leaves(raw[section], (section,)) if section else _leaves(raw)):
        if path in skip:
            continue
        r = copy.deepcopy(raw)
        parent = r
        for k in path[:-1]:
            parent = parent[k]
        del parent[path[-1]]
        try:
            cfg = load(r)
        except ConfigError as exc:
            assert "required key is missing" in str(exc) or "give exactly one of" in str(exc), (path, exc)
            continue
        for k in path:
            cfg = cfg[k]
        assert cfg == shown, f"README shows {'.'.join(path)}: {shown!r}, its default is {cfg!r}"
        checked += 1
    return checked


def test_config_keys_shown_are_valid_and_their_defaults(tmp_path):
    import yaml

    raw = yaml.safe_load(_yaml_block("name: my-experiment"))
    assert _shown_values_are_defaults(tmp_path, raw, skip={("name",)}) >= 15


def test_feng_and_drive_keys_shown_are_valid_and_their_defaults(tmp_path):
    import yaml

    feng = yaml.safe_load((ROOT / "configs" / "feng2017-c4.yaml").read_text())
    feng["controller"] = yaml.safe_load(_yaml_block("controller:\n  law: wavelet_projection_ilc"))["controller"]
    assert _shown_values_are_defaults(tmp_path, feng, "controller") >= 14
    stepper = yaml.safe_load((ROOT / "configs" / "aarnoudse2019-walking-basis.yaml").read_text())
    stepper["drive"] = yaml.safe_load(_yaml_block("drive:"))["drive"]
    assert _shown_values_are_defaults(tmp_path, stepper, "drive") >= 3


def test_sweep_spec_and_model_shown_load(tmp_path):
    from ilcrun.design import load_model
    from ilcrun.sweep import expand, load_sweep

    (tmp_path / "sweeps").mkdir()
    (tmp_path / "lee2008-scilc-bsn.yaml").symlink_to(ROOT / "configs" / "lee2008-scilc-bsn.yaml")
    spec = tmp_path / "sweeps" / "s.yaml"
    spec.write_text(_yaml_block("name: scilc-gain-robustness"))
    assert len(expand(load_sweep(spec))) == 4 * 5 * 3      # grid x zip x seeds
    model = tmp_path / "m.yaml"
    model.write_text(_yaml_block("name: lee2008-12bit-arx-oe-3-1"))
    m = load_model(model)
    assert m.fs_hz == 1000.0 and len(m.b) == 4


def test_run_file_layout_shown_is_what_a_run_holds(lee_runs):
    import h5py

    layout = [b for _, b in _blocks("text") if b.startswith("NAME.h5 ")]
    assert len(layout) == 1
    text = " ".join(layout[0].split())

    def names(start, end):
        part = text.split(start, 1)[1].split(end, 1)[0]
        part = re.sub(r"\[[^]]*\]|\([^)]*\)", " ", part)         # units and remarks
        out = set()
        for word in re.findall(r"[\w.]+(?:\{[\w,]+\})?", part):
            m = re.fullmatch(r"([\w.]+)\{([\w,]+)\}", word)
            out |= {m.group(1) + x for x in m.group(2).split(",")} if m else {word}
        return out

    path = lee_runs["lee2008-scilc-bsn"]
    with h5py.File(path, "r") as f:
        assert names("NAME.h5 index", "config") - {"attrs", "replaced", "atomically", "index"} == set(f.attrs)
        assert {"config", "rig", "summary", "iterations"} == set(f)
        assert names("summary/", "then the extra") == set(f["summary"])
    with h5py.File(path.parent / (path.name + ".d") / "00003.h5", "r") as f:
        shown = names("one iteration", "each dataset")
        assert shown == {k for k in f if isinstance(f[k], h5py.Dataset)}
        assert all("units" in f[k].attrs for k in shown)
        assert names("attrs iteration", "extra metrics") | {"iteration"} == set(f.attrs)
        assert "state" in f


def test_analyze_usage_shown_lists_real_options(cli):
    usage = [b for _, b in _blocks("sh") if b.startswith("ilcrun analyze RUN")]
    assert len(usage) == 1
    lines = usage[0].replace("\n                       [", " [").splitlines()
    seen = 0
    for ln in lines:
        words = ln.split("#")[0].split()
        sub = [words[3]] if len(words) > 3 and words[3] in ("wvd", "dwt") else []
        # a subcommand's --help needs no run file
        code, out, err = cli("analyze", *sub, "--help")
        assert code == 0, err
        for flag in set(re.findall(r"(?<![\w-])--[a-z][a-z-]*", ln)):
            assert re.search(rf"(?<![\w-]){re.escape(flag)}(?![\w-])", out), f"README: 'ilcrun analyze {' '.join(sub)}' {flag}"
            seen += 1
    assert seen >= 15
