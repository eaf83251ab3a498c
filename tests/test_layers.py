"""The import-linter contracts of pyproject.toml: layers, drivers vs controllers, reader vs writer, no cycles."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def lint_imports(root: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(root))
    code = "import sys; from importlinter.cli import lint_imports_command; sys.exit(lint_imports_command())"
    return subprocess.run([sys.executable, "-c", code, str(root / "pyproject.toml"), "--no-cache"],
                          cwd=root, env=env, capture_output=True, text=True)


def test_contracts_kept():
    res = lint_imports(ROOT)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "0 broken" in res.stdout


@pytest.mark.parametrize("module, line, broken", [
    ("ilcrun/errors.py", "import ilcrun.cli", "layers"),
    ("ilcrun/drivers/base.py", "import ilcrun.controllers.lee2008", "independent"),
    ("ilcrun/reader.py", "import ilcrun._via", "the reader does not import the writer"),   # through a module
    ("ilcrun/analysis/run.py", "import ilcrun.analysis.report", "no import cycles"),        # report imports run
])
def test_a_violation_breaks_a_contract(tmp_path, module, line, broken):
    shutil.copytree(ROOT / "ilcrun", tmp_path / "ilcrun", ignore=shutil.ignore_patterns("__pycache__", "*.so"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    path = tmp_path / module
    path.write_text(path.read_text() + f"\n{line}\n")
    (tmp_path / "ilcrun" / "_via.py").write_text("import ilcrun.store\n")
    res = lint_imports(tmp_path)
    assert res.returncode != 0
    assert broken in res.stdout.split("Broken contracts")[-1]
