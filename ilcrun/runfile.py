"""The run-file layout: names, paths and format constants, the format check and the run's lock
file - what both the writer (:mod:`ilcrun.store`) and the reader (:mod:`ilcrun.reader`) need to
find things in a run. Neither imports the other.

Layout (``format = "ilcrun-run"``, ``format_version = 2``) - a run ``NAME.h5`` is a small
index file plus one stand-alone HDF5 file per iteration in the folder ``NAME.h5.d/``::

    NAME.h5                     the index (NeXus: NXroot, default "entry")
      attrs: format, format_version, run_id, name, status, started_utc, updated_utc, ended_utc,
             stop_reason, seed, iterations_planned, iterations_completed, fs_hz, stroke_um,
             sensor_gain_v_per_um, sensor_units, law, rig_name, noise_floor_v,
             noise_floor_um, noise_floor_pct, versions.* (ilcrun, numpy, scipy, h5py, python),
             NX_class, default
      config                    the resolved config, YAML text
      rig                       the rig profile, YAML text
      summary/                  one array per metric, one value per iteration (SUMMARY_KEYS,
                                then the extra metrics of the law and the driver)
      iterations/00000 ...      external links to NAME.h5.d/00000.h5 (its group "/"): a
                                convenience for plain h5py (ilcrun finds the files by name)
      entry/                    NXentry, default "convergence": title, start_time, end_time,
        convergence/            NXdata: rms_um (signal) against iteration, max_um beside it
        config/                 NXnote: type, description, data (= /config)
        instrument/             NXinstrument: name (the rig's), profile/ (NXnote, data = /rig)
    NAME.h5.d/00007.h5          iteration 7, everything in the file itself (NXroot, default "entry")
      t (s), r, r_um (um), u (V), u_ff (V), y, e      1-D float64, each with "units" and (but t)
                                "long_name" (r, y, e in the rig's sensor units: V unless it says otherwise)
      attrs: format, format_version, run_id, iteration, the metrics (SUMMARY_KEYS but "iteration",
             then the extra ones), outcome, outcome_reason, NX_class, default
      state/                    the learning law's state for the next iteration
      channels/                 extra per-channel records of multi-channel drivers
      entry/                    NXentry, default "data"
        data/                   NXdata: e (signal) against t, y r u beside it (= /e, /t, /y, /r, /u)
    NAME.h5.d/lock              flock-ed by the process writing the run
    NAME.h5.d/.00007.h5.tmp     a file being written (renamed into place when complete)

Every numeric dataset has a ``units`` attribute (:data:`DIMENSIONLESS` for counts, indices,
ratios and flags) and a ``long_name`` where the units alone are ambiguous (DAC volts or sensor
volts); the law's state entries and extra metrics take theirs from the law's ``units``, the
driver's channels from its ``channel_units`` (:func:`declared_units`). The NeXus entry holds
hard links to datasets of the same file (their NeXus ``target`` attributes name the entry's
paths); no link in an iteration file leaves it.

``outcome`` / ``outcome_reason`` of an iteration file are the run's status after it
(``running`` while the run goes on). ``run_id`` (random, set when the run is created, kept
by resume) ties every iteration file to its index: a file of another run in the folder is
damage, not an iteration of this run.

A run is live while its lock is held (:func:`writer_alive`). The writer keeps two rules that
let a reader decide from the lock alone, with no window in between:

* the folder ``NAME.h5.d`` appears with its lock already held: the writer makes it under a
  temporary name (``.NAME.h5.d.PID-XXXX.tmp`` beside it), takes the lock inside and renames
  the folder into place. A visible folder whose lock is free was left by a writer that is gone;
* the writer writes its final index before it lets go of the lock. An index that says
  ``running`` read while the lock was free before *and* after the read belongs to an
  interrupted run; one read while the lock was held is a live run's.
"""

from __future__ import annotations

import fcntl
from pathlib import Path

import numpy as np

from ilcrun.errors import RunFileError

FORMAT = "ilcrun-run"
FORMAT_VERSION = 2
#: the attributes that say what a file is (the index and every iteration file have them)
FORMAT_ATTRS = ("format", "format_version")
#: which run a file belongs to (the index and every iteration file of one run hold the same value)
RUN_ID_ATTR = "run_id"
STATUSES = ("running", "completed", "converged", "diverged", "aborted", "failed", "interrupted")

# -- files and folders ------------------------------------------------------------------------------
LOCK_NAME = "lock"
TEMP_GLOB = ".*.tmp"

# -- the index ----------------------------------------------------------------------------------------
CONFIG = "config"
RIG = "rig"
SUMMARY = "summary"
ITERATIONS = "iterations"
#: the per-iteration numbers every run records, in this order (then the extra ones, see
#: :func:`extra_metric_keys`); those of INT_SUMMARY_KEYS are integers, the rest float64
SUMMARY_KEYS = ("iteration", "rms_v", "max_v", "rms_um", "max_um", "rms_pct", "max_pct",
                "clipped", "saturated", "reference_id")
INT_SUMMARY_KEYS = ("iteration", "clipped", "saturated", "reference_id")

#: the index's attributes by kind (``versions.*`` are text too); an attribute of the wrong kind
#: makes the index damaged (:func:`index_problem`). Those not listed are not checked.
INDEX_TEXT_ATTRS = ("name", "status", "stop_reason", "started_utc", "updated_utc", "ended_utc",
                    "sensor_units", "law", "rig_name", "run_id")
INDEX_INT_ATTRS = ("seed", "iterations_planned", "iterations_completed")
INDEX_REAL_ATTRS = ("fs_hz", "stroke_um", "sensor_gain_v_per_um", "noise_floor_v", "noise_floor_um",
                    "noise_floor_pct")

# -- an iteration file ----------------------------------------------------------------------------------
#: the signals of an iteration and their units; r, y and e are in the rig's sensor units
#: (the index's ``sensor_units`` where the rig names them)
SIGNALS = ("t", "r", "r_um", "u", "u_ff", "y", "e")
UNITS = {"t": "s", "r": "V", "r_um": "um", "u": "V", "u_ff": "V", "y": "V", "e": "V"}   # see signal_units
SENSOR_SIGNALS = ("r", "y", "e")
UNITS_ATTR = "units"
STATE = "state"
CHANNELS = "channels"
ITERATION_ATTR = "iteration"
OUTCOME_ATTR = "outcome"
OUTCOME_REASON_ATTR = "outcome_reason"
LONG_NAME_ATTR = "long_name"

# -- NeXus ----------------------------------------------------------------------------------------------
# Both kinds of file are NeXus files (NXroot -> NXentry -> NXdata through ``default``), so that
# NeXus viewers (h5web, silx, nexusformat) plot them by default. The entry's fields are hard
# links to the datasets at their ilcrun paths (HDF5: one object, two paths; the NeXus ``target``
# attribute names the entry's path, so NeXus readers show the field there): the datasets stay
# where readers find them, and no link leaves its file.
NX_CLASS_ATTR = "NX_class"
DEFAULT_ATTR = "default"
TARGET_ATTR = "target"
#: root attributes that belong to NeXus, not to the run or to an iteration's metrics
NEXUS_ATTRS = (NX_CLASS_ATTR, DEFAULT_ATTR)
ENTRY = "entry"
#: the index's default plot: entry/convergence, the RMS error per iteration
CONVERGENCE = "convergence"
CONVERGENCE_SIGNAL = "rms_um"
CONVERGENCE_AXIS = "iteration"
#: an iteration file's default plot: entry/data, the error against time, y, r and u beside it
DATA = "data"
DATA_SIGNAL = "e"
DATA_AXIS = "t"
DATA_AUXILIARY = ("y", "r", "u")
#: the index's NXinstrument (the rig: its name and profile) and its NXnote of the resolved config
INSTRUMENT = "instrument"
PROFILE_NOTE = "profile"
CONFIG_NOTE = "config"
YAML_TYPE = "application/yaml"
#: ``units`` of a number without a unit: a count, an index, a ratio or a flag (NeXus NX_DIMENSIONLESS)
DIMENSIONLESS = ""
#: the ``long_name`` of a law's state entry or metric whose unit neither the law declares nor its name says
UNDECLARED = "{name} (unit not declared)"
#: name endings that say a unit (the project's naming convention: ``fs_hz``, ``stroke_um``, ...)
SUFFIX_UNITS = (("_um", "um"), ("_m", "m"), ("_hz", "Hz"), ("_s", "s"), ("_pct", "%"), ("_rad", "rad"),
                ("_counts", "counts"))


def signal_units(sensor_units: str = "V") -> dict:
    """(units, long_name or None) of each of :data:`SIGNALS`; r, y and e in ``sensor_units``.

    The long names tell the kinds of volts apart: ``u`` and ``u_ff`` are DAC commands, ``r``,
    ``y`` and ``e`` the sensor's reading (volts, counts, ...)."""
    s = sensor_units or "V"
    return {"t": ("s", None), "r_um": ("um", None),
            "u": ("V", "applied command u (DAC V)"), "u_ff": ("V", "feedforward u_ff (DAC V)"),
            "r": (s, f"reference r (sensor {s})"), "y": (s, f"measured output y (sensor {s})"),
            "e": (s, f"error e = r - y (sensor {s})")}


def summary_units(sensor_units: str = "V") -> dict:
    """(units, long_name) of each of :data:`SUMMARY_KEYS` (also an iteration file's metrics)."""
    s = sensor_units or "V"
    return {"iteration": (DIMENSIONLESS, "iteration"),
            "rms_v": (s, f"RMS error (sensor {s})"), "max_v": (s, f"largest |error| (sensor {s})"),
            "rms_um": ("um", "RMS error (um)"), "max_um": ("um", "largest |error| (um)"),
            "rms_pct": ("%", "RMS error (% of stroke)"), "max_pct": ("%", "largest |error| (% of stroke)"),
            "clipped": (DIMENSIONLESS, "samples changed by the rig's limits"),
            "saturated": (DIMENSIONLESS, "samples at an amplifier or converter limit"),
            "reference_id": (DIMENSIONLESS, "reference index")}


def declared_units(name: str, declared: dict | None = None) -> tuple:
    """(units, long_name or None) of a law's state entry, a driver's channel or an extra metric
    ``name``: what ``declared`` (the law's or driver's table: name -> units or (units, long_name))
    says, else the unit its name ends in (:data:`SUFFIX_UNITS`), else :data:`DIMENSIONLESS` with
    the long name :data:`UNDECLARED`."""
    v = (declared or {}).get(name)
    if v is not None:
        return (v, None) if isinstance(v, str) else (str(v[0]), None if v[1] is None else str(v[1]))
    for end, unit in SUFFIX_UNITS:
        if name.endswith(end):
            return unit, None
    return DIMENSIONLESS, UNDECLARED.format(name=name)


def iteration_dir(path) -> Path:
    """The folder ``NAME.h5.d`` of the run ``NAME.h5``."""
    p = Path(path)
    return p.with_name(p.name + ".d")


def iteration_name(i: int) -> str:
    """``00007``: the name of iteration 7's link in the index and (with ``.h5``) of its file."""
    return f"{i:05d}"


def iteration_path(path, i: int) -> Path:
    """The file of iteration ``i`` of the run ``path``."""
    return iteration_dir(path) / f"{iteration_name(i)}.h5"


def temp_path(final: Path) -> Path:
    """The name a file is written under before it is renamed to ``final``."""
    return final.with_name("." + final.name + ".tmp")


def lock_path(path) -> Path:
    return iteration_dir(path) / LOCK_NAME


def lock_pid(path) -> int | None:
    """The process id the run's lock file names (its writer's, while the lock is held), or None."""
    try:
        text = lock_path(path).read_text(errors="replace").strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None


def new_run_id() -> str:
    """A fresh :data:`RUN_ID_ATTR` value (random, 32 hex digits)."""
    import uuid

    return uuid.uuid4().hex


# -- checking --------------------------------------------------------------------------------------------
def format_problem(attrs: dict) -> str | None:
    """Why a file with these attributes is not a run file this ilcrun reads (None if it is)."""
    fmt = attrs.get("format")
    if not isinstance(fmt, str) or fmt != FORMAT:
        return f"not an ilcrun run (no format='{FORMAT}' attribute)"
    ver = attrs.get("format_version")
    if not _is_int(ver) or ver != FORMAT_VERSION:
        older = _is_int(ver) and ver < FORMAT_VERSION
        return (f"run-file format_version {one_value(ver)}; this ilcrun reads version {FORMAT_VERSION} only "
                + ("(run the experiment again to record it in this version)" if older else "(upgrade ilcrun)"))
    return None


def one_value(v, width: int = 40) -> str:
    """``repr(v)`` cut to ``width`` characters, for a message about a damaged value."""
    text = repr(v)
    return text if len(text) <= width else text[:width - 3] + "..."


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_real(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def index_problem(attrs: dict) -> str | None:
    """Why the index attributes ``attrs`` (as Python values) are damaged (None if they are not):
    a status that is not one of STATUSES, an attribute of the wrong kind."""
    status = attrs.get("status")
    if not isinstance(status, str) or status not in STATUSES:
        return f"status {one_value(status)} is not one of {', '.join(STATUSES)}"
    for k, v in attrs.items():
        if (k in INDEX_TEXT_ATTRS or k.startswith("versions.")) and not isinstance(v, str):
            return f"attribute {k} is not text"
        if k in INDEX_INT_ATTRS and not _is_int(v):
            return f"attribute {k} is not an integer"
        if k in INDEX_REAL_ATTRS and not _is_real(v):
            return f"attribute {k} is not a number"
    return None


def iteration_attrs_problem(attrs: dict) -> str | None:
    """Why an iteration file's attributes are damaged (None if they are not): ``outcome`` and
    ``outcome_reason`` are text, the iteration and the metrics of SUMMARY_KEYS are numbers
    (those of INT_SUMMARY_KEYS integers). The extra metrics of laws and drivers are not checked."""
    for k in (RUN_ID_ATTR, OUTCOME_ATTR, OUTCOME_REASON_ATTR):
        if k in attrs and not isinstance(attrs[k], str):
            return f"attribute {k} is not text"
    for k in SUMMARY_KEYS:
        if k in attrs and not (_is_int(attrs[k]) if k in INT_SUMMARY_KEYS else _is_real(attrs[k])):
            return f"attribute {k} is not " + ("an integer" if k in INT_SUMMARY_KEYS else "a number")
    if attrs.get(OUTCOME_ATTR, "running") not in STATUSES:
        return f"outcome {one_value(attrs.get(OUTCOME_ATTR))} is not one of {', '.join(STATUSES)}"
    return None


def check_format(attrs: dict, path) -> None:
    """Raise :class:`RunFileError` unless ``attrs`` are those of a run file of this version."""
    why = format_problem(attrs)
    if why is not None:
        raise RunFileError(f"{path} is an HDF5 file but {why}" if why.startswith("not") else f"{path} has {why}")


def writer_alive(path) -> bool:
    """True when a process holds the run's lock (the run is being written now).

    The answer holds for the moment of the call; see the module's docstring for the order in
    which a reader combines it with what it reads."""
    return lock_held(lock_path(path))


def lock_held(lock: Path) -> bool:
    """True when a process holds the lock file ``lock`` (flock, tested without waiting)."""
    if not lock.exists():
        return False
    try:
        with open(lock, "r") as fh:
            try:
                fcntl.flock(fh, fcntl.LOCK_SH | fcntl.LOCK_NB)
            except OSError:
                return True
            fcntl.flock(fh, fcntl.LOCK_UN)
            return False
    except OSError:
        return False


def extra_metric_keys(rows) -> list:
    """Per-iteration numbers beyond SUMMARY_KEYS that laws or drivers recorded, in first-seen order."""
    keys = {}
    for r in rows:
        for k, v in r.items():
            if k not in SUMMARY_KEYS and isinstance(v, (int, float, np.integer, np.floating)) \
                    and not isinstance(v, bool):
                keys.setdefault(k, None)
    return list(keys)
