"""The README shows what the code does: its example outputs, Python snippets and command table.

Every fenced ``text`` block that starts with ``$ ilcrun ...`` is run and its output
compared line by line (a README line ``...`` stands for any number of lines; the
``wall s`` column of a sweep table is left out). Every ``python`` block runs. Every
option the command table lists appears in that command's ``--help``.
"""

from __future__ import annotations

import re
import shlex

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


def _matches(shown: list[str], got: list[str]) -> bool:
    """Whether ``got`` matches ``shown``, a README line '...' matching any number of lines."""
    if not shown:
        return not got
    if shown[0].strip() == "...":
        return any(_matches(shown[1:], got[k:]) for k in range(len(got) + 1))
    return bool(got) and shown[0].rstrip() == got[0].rstrip() and _matches(shown[1:], got[1:])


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


def test_every_example_command_is_checked():
    assert len(COMMAND_BLOCKS) >= 5


@pytest.mark.parametrize("line,body", COMMAND_BLOCKS, ids=[f"README:{ln}" for ln, _ in COMMAND_BLOCKS])
def test_example_output_is_what_the_command_prints(line, body, workdir, cli):
    command, *shown = body.rstrip("\n").split("\n")
    args = shlex.split(command)[2:]
    code, out, err = cli(*args)
    assert code == 0, f"README:{line}: {command} -> exit {code}: {err}"
    got = _without_wall_column(out.rstrip("\n").split("\n"))
    shown = _without_wall_column(shown)
    assert _matches(shown, got), f"README:{line}: {command} printed\n" + "\n".join(got)


def test_python_snippets_run(workdir, cli):
    # The analysis snippet reads runs/lee.h5, which the quick start's command writes.
    code, _, err = cli("experiment", "configs/lee2008-scilc-bsn.yaml", "--out", "runs/lee.h5", "-q")
    assert code == 0, err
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
            assert re.search(rf"(?<![\w-]){re.escape(flag)}\b", out), \
                f"README command table: 'ilcrun {' '.join(words)}' lists {flag}, its --help does not"


def test_readme_test_command_is_what_ci_runs():
    ci = (ROOT / ".ci" / "run").read_text()
    shown = re.search(r"^```sh\n(python -m pip install \"\.\[test\]\" && python -m pytest)\n```$", README, flags=re.M)
    assert shown, "the README's test command block is missing"
    assert shown.group(1) in ci

