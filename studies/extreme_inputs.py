"""Run every shipped config with extreme values and print each input that does not end cleanly.

    python studies/extreme_inputs.py [configs|profiles] [--timeout S]

``configs``: each scalar key of a config's controller, drive, trajectory, watchdog and
convergence sections set to 0, -1, 1e9, 0.5, 3, null, [1, 2] and "abc" (``--set``).
``profiles``: each number of the rig profiles set to 0, -1, 1e9 and 1e-9, with the shipped
config of that rig. Every case is one ``ilcrun experiment`` process of one iteration. Clean
means exit 0-3 without a traceback within the timeout (default 60 s); anything else is
printed. Slow (minutes per kind): not part of the test suite.
"""

from __future__ import annotations

import argparse
import copy
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
CONFIG_VALUES = ("0", "-1", "1e9", "0.5", "3", "null", "[1, 2]", "abc")
PROFILE_VALUES = (0, -1, 1e9, 1e-9)
CONFIG_OF_RIG = {"lee2008-12bit": "lee2008-scilc-bsn", "feng2017-p561-pci6289": "feng2017-c4",
                 "piezo-stepper": "aarnoudse2019-walking-basis"}


def run(config: Path, out: Path, sets: list, timeout: float) -> str | None:
    """What is wrong with one case, or None when it ended cleanly."""
    args = [sys.executable, "-m", "ilcrun", "experiment", str(config), "--out", str(out), "--force", "-q"]
    for s in sets + ["iterations=1"]:
        args += ["--set", s]
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    try:
        r = subprocess.run(args, capture_output=True, text=True, env=env, timeout=timeout, cwd=ROOT)
    except subprocess.TimeoutExpired:
        return f"still running after {timeout:g} s"
    if "Traceback" in r.stderr or r.returncode not in (0, 1, 2, 3):
        return f"exit {r.returncode}: " + (r.stderr.strip().splitlines() or [""])[-1][:200]
    return None


def config_cases():
    for config in sorted((ROOT / "configs").glob("*.yaml")):
        doc = yaml.safe_load(config.read_text())
        for section in ("controller", "drive", "trajectory", "watchdog", "convergence"):
            for key, v in (doc.get(section) or {}).items():
                if not isinstance(v, (dict, list)):
                    for value in CONFIG_VALUES:
                        yield config, [f"{section}.{key}={value}"], None


def _numbers(d, path=()):
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _numbers(v, path + (k,))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield from _numbers(v, path + (i,))
    elif isinstance(d, (int, float)) and not isinstance(d, bool):
        yield path


def profile_cases(scratch: Path):
    for profile in sorted((ROOT / "drivers").glob("*.yaml")):
        if profile.stem not in CONFIG_OF_RIG:
            continue
        doc = yaml.safe_load(profile.read_text())
        for path in _numbers(doc):
            for value in PROFILE_VALUES:
                changed = copy.deepcopy(doc)
                node = changed
                for k in path[:-1]:
                    node = node[k]
                node[path[-1]] = value
                yield ROOT / "configs" / f"{CONFIG_OF_RIG[profile.stem]}.yaml", [], (profile.stem, path, changed)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("kind", nargs="?", choices=("configs", "profiles"), default="configs")
    ap.add_argument("--timeout", type=float, default=60.0, help="seconds per case")
    args = ap.parse_args(argv)
    bad = total = 0
    with tempfile.TemporaryDirectory() as d:
        scratch = Path(d)
        cases = config_cases() if args.kind == "configs" else profile_cases(scratch)
        for config, sets, changed in cases:
            label = " ".join(sets)
            if changed is not None:
                name, path, doc = changed
                (scratch / "rig.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
                sets = [f"rig={scratch / 'rig.yaml'}"]
                label = f"{name}: {'.'.join(map(str, path))}={_get(doc, path)}"
            total += 1
            problem = run(config, scratch / "r.h5", sets, args.timeout)
            if problem:
                bad += 1
                print(f"{config.stem} {label}: {problem}", flush=True)
    print(f"{bad} of {total} cases did not end cleanly")
    return 1 if bad else 0


def _get(doc, path):
    for k in path:
        doc = doc[k]
    return doc


if __name__ == "__main__":
    sys.exit(main())
