"""README.md and docs/ show what the code does: their example outputs, Python snippets, tables and YAML.

Every fenced ``text`` block whose first line is ``$ ilcrun ...`` is run and its output
compared line by line (a shown line ``...`` stands for any number of lines; the
``wall s`` column of a sweep table is left out). Words and whole numbers must be the
same; a decimal number may differ by up to 10 %: another CPU or numpy/scipy build
changes the last bits of a long simulation, and on the piezo-stepper's 1 nm sensor a
run's MAX error then lands one count apart (19 against 20 nm). A last shown line
``(exit N)`` says the command ends with exit code N (default 0); its stderr is then
part of the output. Every ``python`` block runs; a block whose fence names a file (```` ```yaml my.yaml ````)
is saved under that name, as the reader is told to. The blocks of one page run in order in one
working folder (with the repository's ``configs/`` linked), so a later block can read the
run an earlier one wrote. Blocks meant as illustration use another fence (``sh``, ``yaml``).
Every option the README's command table lists appears in that command's ``--help``, and the
generated reference pages are what ``docs/gen_reference.py`` writes today, and the Lee 2008
reproduction table is what its study script prints (the Feng 2017 table is checked in
``test_feng2017_repro.py``).
"""

from __future__ import annotations

import importlib.util
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT

PAGES = [ROOT / "README.md"] + sorted((ROOT / "docs").rglob("*.md"))


def _rel(page: Path) -> str:
    return page.relative_to(ROOT).as_posix()


def _fenced(page: Path, lang: str) -> list[tuple[int, str, str]]:
    """(line number, file name or '', body) of every fenced block of ``lang`` in ``page``;
    a fence such as ```` ```yaml my-experiment.yaml ```` names the file the page tells the reader to save."""
    text = page.read_text()
    return [(text.count("\n", 0, m.start()) + 1, m.group(1) or "", m.group(2))
            for m in re.finditer(rf"^```{lang}(?: (\S+))?\n(.*?)^```$", text, flags=re.S | re.M)]


def _blocks(page: Path, lang: str) -> list[tuple[int, str]]:
    """(line number, body) of every fenced block of ``lang`` in ``page``."""
    return [(ln, body) for ln, _, body in _fenced(page, lang)]


def _steps(page: Path) -> list[tuple[int, str, str]]:
    """(line, kind, body) of the page's runnable blocks in page order: 'command', 'python', or
    'file:NAME' (a block the reader saves as NAME)."""
    steps = [(ln, "command", b) for ln, name, b in _fenced(page, "text") if b.startswith("$ ilcrun ") and not name]
    steps += [(ln, "python", b) for ln, name, b in _fenced(page, "python") if not name]
    steps += [(ln, f"file:{name}", b) for ln, name, b in _fenced(page, r"\w+") if name]
    return sorted(steps)


STEPS = [(_rel(page), ln, kind, body) for page in PAGES for ln, kind, body in _steps(page)]


def _all_blocks(lang: str) -> list[tuple[str, int, str]]:
    return [(_rel(page), ln, b) for page in PAGES for ln, b in _blocks(page, lang)]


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
    """Whether ``got`` matches ``shown``, a shown line '...' matching any number of lines."""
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
    assert _matches(["a", "...", "d"], ["a", "b", "c", "d"]) and not _matches(["a", "...", "d"], ["a", "b"])


def test_every_page_with_examples_is_checked():
    pages = {page for page, *_ in STEPS}
    assert {"README.md", "docs/tutorial.md"} <= pages
    assert sum(kind == "command" for *_, kind, _ in STEPS) >= 15


# -- running a page's blocks in order ------------------------------------------------------------

class _Page:
    """One working folder per page; ``done`` holds the lines of the blocks already run there."""

    def __init__(self, path: Path):
        self.path = path
        self.done: set[int] = set()


@pytest.fixture(scope="session")
def page_dirs(tmp_path_factory):
    made: dict[str, _Page] = {}

    def get(page: str) -> _Page:
        if page not in made:
            d = tmp_path_factory.mktemp(re.sub(r"\W", "_", page))
            (d / "configs").symlink_to(ROOT / "configs")
            made[page] = _Page(d)
        return made[page]

    return get


#: Pages whose commands talk to hardware: they run against the test doubles of the hardware
#: (tests/nidaqmx_site/sitecustomize.py puts the NI-DAQmx card double under nidaqmx).
HARDWARE_ENV = {"docs/howto/hardware.md": {"ILCRUN_CARD_DOUBLE": "lee2008-12bit",
                                           "PYTHONPATH": str(ROOT / "tests" / "nidaqmx_site")}}


def _run_command(body: str, cwd: Path, page: str = "") -> tuple[str, list[str], list[str], int, int]:
    command, *shown = body.rstrip("\n").split("\n")
    want = 0
    if shown and re.fullmatch(r"\(exit \d+\)", shown[-1].strip()):
        want = int(shown.pop()[6:-1])
    # A process of its own, as the user's.
    extra = dict(HARDWARE_ENV.get(page, {}))
    path = [p for p in (extra.pop("PYTHONPATH", ""), str(ROOT), os.environ.get("PYTHONPATH", "")) if p]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(path), **extra)
    proc = subprocess.run([sys.executable, "-m", "ilcrun", *shlex.split(command)[2:]], cwd=cwd, env=env,
                          capture_output=True, text=True)
    text = proc.stdout + (proc.stderr if want else "")
    got = text.rstrip("\n").split("\n") if text.strip() else []
    return command, shown, got, proc.returncode, want


def _run_python(body: str, where: str, cwd: Path) -> None:
    old = os.getcwd()
    os.chdir(cwd)
    try:
        exec(compile(body, where, "exec"), {"__name__": "docs_example"})
    finally:
        os.chdir(old)


def _run_step(page: str, line: int, kind: str, body: str, state: _Page, check: bool) -> None:
    where = f"{page}:{line}"
    if kind.startswith("file:"):
        (state.path / kind[5:]).write_text(body)
    elif kind == "python":
        try:
            _run_python(body, where, state.path)
        except Exception as exc:
            raise AssertionError(f"{where}: the Python example fails: {exc!r}") from exc
    else:
        command, shown, got, code, want = _run_command(body, state.path, page)
        if check:
            assert code == want, f"{where}: {command} -> exit {code}, shown {want}:\n" + "\n".join(got)
            got, shown = _without_wall_column(got), _without_wall_column(shown)
            assert _matches(shown, got), f"{where}: {command} printed\n" + "\n".join(got)
    state.done.add(line)


@pytest.mark.parametrize("page,line,kind,body", STEPS, ids=[f"{p}:{ln}" for p, ln, _, _ in STEPS])
def test_example_runs_and_prints_what_is_shown(page, line, kind, body, page_dirs):
    state = page_dirs(page)
    for p, ln, k, b in STEPS:                       # the page's earlier blocks, when run alone
        if p == page and ln < line and ln not in state.done:
            _run_step(p, ln, k, b, state, check=False)
    _run_step(page, line, kind, body, state, check=True)


# -- the README's command table and test command -------------------------------------------------

README = (ROOT / "README.md").read_text()


def _command_rows() -> list[tuple[list[str], str]]:
    """(command words, row text) of the README's command table."""
    section = README.split("## Commands", 1)[1].split("\n## ", 1)[0]
    return [(m.group(1).split(), m.group(0))
            for m in re.finditer(r"^\| `ilcrun ([a-z]+(?: [a-z][a-z-]*)?)(.*?)` \|", section, flags=re.M)]


def test_command_table_options_are_in_the_commands_help(cli):
    from ilcrun.cli import COMMANDS

    rows = _command_rows()
    assert {words[0] for words, _ in rows} == set(COMMANDS)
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


def test_readme_is_short():
    assert README.count("\n") <= 250


def test_every_docs_page_is_linked_from_the_index():
    index = (ROOT / "docs" / "index.md").read_text()
    for page in PAGES[1:]:
        rel = page.relative_to(ROOT / "docs").as_posix()
        if rel != "index.md":
            assert f"({rel})" in index, f"docs/index.md does not link {rel}"


def test_relative_links_point_at_files():
    missing = [f"{_rel(page)} -> {target}" for page in PAGES
               for target in re.findall(r"\]\(([^)#:\s]+)(?:#[^)]*)?\)", page.read_text())
               if not (page.parent / target).exists()]
    assert not missing, "links to files that do not exist:\n" + "\n".join(missing)


def test_every_study_script_has_its_line_in_the_studies_page():
    page = (ROOT / "docs" / "studies.md").read_text()
    scripts = sorted(p.name for p in (ROOT / "studies").glob("*.py"))
    assert scripts
    for name in scripts:
        assert re.search(rf"^\| `python studies/{re.escape(name)}\b.*\| .+ \|", page, flags=re.M), \
            f"docs/studies.md has no line for studies/{name}"
    assert not [p.name for p in (ROOT / "tests").glob("*_parts.py")], "study scripts belong in studies/"


def test_lee2008_table_is_what_the_study_script_prints(tmp_path):
    """The Fig. 12-14 table of docs/reproductions/lee2008.md holds what studies/lee2008_figures.py
    prints from fresh runs: the same statuses and iterations, RMS figures within ``REL_TOL``."""
    page = (ROOT / "docs" / "reproductions" / "lee2008.md").read_text()
    head = "| Fig. | run | status | final RMS % of stroke (um) | best % |"
    rows = page[page.index(head):].split("\n\n", 1)[0].splitlines()[2:]
    shown = {}
    for row in rows:
        fig, _, status, final, best = [c.strip() for c in row.strip("|").split("|")]
        m = re.fullmatch(r"(\w+)(?: at iteration (\d+))?(?: \[.*\])?", status)
        nums = [float(x) for x in re.findall(r"\d+\.\d+", final.split("[")[0])] + [float(best)]
        shown[fig] = (m.group(1), int(m.group(2) or 50), nums)
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run([sys.executable, str(ROOT / "studies" / "lee2008_figures.py"), str(tmp_path)],
                         env=env, capture_output=True, text=True, check=True).stdout.splitlines()[1:]
    assert len(out) == len(shown) == 12
    for line in out:
        fig, *_, status, iters, pct, um, best = line.split()
        want_status, want_iters, want = shown[fig]
        assert (status, int(iters)) == (want_status, want_iters), fig
        got = [float(pct), float(um.strip("()")), float(best)]
        if len(want) == 2:                           # a diverged row shows no um
            got = [got[0], got[2]]
        for w, g in zip(want, got, strict=True):
            assert abs(w - g) <= REL_TOL * max(abs(w), abs(g)), (fig, want, got)


# -- the generated reference pages ---------------------------------------------------------------

def _generator():
    spec = importlib.util.spec_from_file_location("gen_reference", ROOT / "docs" / "gen_reference.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("name", ["config.md", "cli.md"])
def test_generated_reference_is_current(name):
    gen = _generator()
    committed = (ROOT / "docs" / "reference" / name).read_text()
    assert committed == gen.PAGES[name](), f"docs/reference/{name} is stale: run python docs/gen_reference.py"


def test_config_reference_lists_every_key_of_the_ready_configs():
    import yaml

    page = (ROOT / "docs" / "reference" / "config.md").read_text()
    listed = set(re.findall(r"^\| `([\w.\[\]]+)`", page, flags=re.M))
    for config in sorted((ROOT / "configs").glob("*.yaml")):
        for path, _ in _leaves(yaml.safe_load(config.read_text())):
            key = ".".join(path)
            if not key.startswith(("schedule", "drive.profiles")):
                assert key in listed, f"{config.name}: {key} is not in docs/reference/config.md"


# -- the YAML the pages show ---------------------------------------------------------------------

def _yaml_block(first_line: str) -> str:
    body = [b for _, _, b in _all_blocks("yaml") if b.startswith(first_line)]
    assert len(body) == 1, f"docs: no single yaml block starting with {first_line!r}"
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
        assert cfg == shown, f"docs show {'.'.join(path)}: {shown!r}, its default is {cfg!r}"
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


def test_analyze_usage_shown_lists_real_options(cli):
    usage = [b for _, _, b in _all_blocks("sh") if b.startswith("ilcrun analyze RUN")]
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
            assert re.search(rf"(?<![\w-]){re.escape(flag)}(?![\w-])", out), f"docs: 'ilcrun analyze {' '.join(sub)}' {flag}"
            seen += 1
    assert seen >= 15
