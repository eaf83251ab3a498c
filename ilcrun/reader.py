"""Reading run files: :func:`open_run`. The layout is :mod:`ilcrun.runfile`'s.

Works on finished runs and on runs still being written (it sees the iterations
completed so far). Corrupt, truncated or foreign files and other format versions
raise :class:`ilcrun.errors.RunFileError` (exit code 2 on the CLI).

Every reader of a run (``analyze``, ``inspect``, ``--resume``, sweeps, the design commands)
goes through :func:`open_run`, which refuses a damaged run before anything reads it: an
index that is not a run file of this version, a config or rig text that is not plain YAML
(a tag such as ``!!python/object/apply`` is refused, never constructed), a missing iteration
folder (or a file in its place). An iteration file is checked when it is read: the format, its
iteration number and the run it belongs to (``run_id``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ilcrun import runfile as rf
from ilcrun.errors import IlcrunError, RunFileError
from ilcrun.runfile import iteration_dir, iteration_path, writer_alive

# -- opening files and reading values ------------------------------------------------------------
_MISMATCH = "file locking flag values don't match"


def open_read(path):
    """``h5py.File(path, "r")`` without HDF5's file locking, else with that of a handle this process has open.

    Runs are read without locking, so that they can be read on file systems without locks and
    while their experiment still writes (every file is complete when it appears: it is renamed
    into place). HDF5 opens a file only once per process, though, and refuses a second handle
    whose locking differs: a user who has the run open through plain ``h5py.File(path)``
    (locking on) would otherwise get "file locking flag values don't match".
    """
    import h5py

    try:
        return h5py.File(path, "r", locking=False)
    except OSError as exc:
        if _MISMATCH not in str(exc):
            raise
    try:
        return h5py.File(path, "r")             # HDF5's default (HDF5_USE_FILE_LOCKING, else on)
    except OSError as exc:
        if _MISMATCH not in str(exc):
            raise
    return h5py.File(path, "r", locking=True)


def run_yaml(text: str, what: str, path) -> dict:
    """A YAML text stored in the run ``path`` (its ``config`` or ``rig profile``), as a mapping.

    The one place where run files' YAML texts are parsed, by the bounded loader of
    :mod:`ilcrun.config.yamlsrc` (the config with the resolver ``yaml.safe_dump`` wrote it
    for). Only plain YAML is read (no tag constructs an object); text that does not parse,
    passes a limit of the loader or is not a mapping raises :class:`RunFileError` naming
    the run and the problem in one line.
    """
    from ilcrun.config.yamlsrc import load_stored, load_text

    load = load_stored if what == "config" else load_text
    try:
        value = load(text, f"{path}:{'config' if what == 'config' else 'rig'}")
    except IlcrunError as exc:
        raise RunFileError(f"{path}: the {what} stored in the run is not plain YAML: {exc}") from None
    if not isinstance(value, dict):
        raise RunFileError(f"{path}: the {what} stored in the run is not a mapping")
    return value


def py_value(v):
    """An attribute's value as Python: text as ``str``, numpy scalars as ``int``/``float``."""
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.generic):
        return v.item()
    return v


def read_attrs(obj) -> dict:
    """The attributes of an h5py object, as Python values (:func:`py_value`)."""
    return {k: py_value(v) for k, v in obj.attrs.items()}


def read_state(group) -> dict:
    """The learning law's state stored in ``group`` (an iteration file's ``state/``)."""
    return {k: (group[k][()] if group[k].shape == () else group[k][:]) for k in group}


def _state(f) -> dict:
    """The law state of the open iteration file ``f``; its feedforward ``u_ff``, when there, is a
    1-D float record (that of the next iteration's task, whose length may differ from this one's)."""
    state = read_state(f[rf.STATE]) if rf.STATE in f else {}
    u_ff = state.get("u_ff")
    if u_ff is not None and (np.ndim(u_ff) != 1 or np.asarray(u_ff).dtype.kind != "f"):
        raise ValueError("its state/u_ff is not a 1-D float record")
    return state


def complete_iterations(path, run_id: str | None = None) -> list[int]:
    """Indices 0..k of the contiguous, readable iteration files of the run ``path``, found from
    the files alone (the index of a live or killed run may lag them): what ``--resume`` continues.

    A file that does not open ends the list (resume writes that iteration again); one that
    opens but is not iteration i of this run (``run_id``, when given) is damage: RunFileError."""
    out = []
    i = 0
    while True:
        p = iteration_path(path, i)
        if not p.exists():
            break
        try:
            with open_read(p) as f:
                attrs = read_attrs(f)
                whole = "e" in f and rf.STATE in f
        except OSError:
            break
        why = _identity_problem(attrs, i, run_id)
        if why:
            raise RunFileError(f"iteration {i} of {path} cannot be read: {p.name}: {why}")
        if not whole:
            break
        out.append(i)
        i += 1
    return out


@dataclass
class Iteration:
    """One recorded iteration: arrays ``t, r, r_um, u, u_ff, y, e`` and ``metrics``."""

    index: int
    t: np.ndarray
    r: np.ndarray
    r_um: np.ndarray
    u: np.ndarray
    u_ff: np.ndarray
    y: np.ndarray
    e: np.ndarray
    metrics: dict
    state: dict
    channels: dict


class _Iterations:
    def __init__(self, run: "Run"):
        self._run = run

    def __len__(self):
        return len(self._run.summary["iteration"])

    def __iter__(self):
        for i in range(len(self)):
            yield self[i]

    def __getitem__(self, i: int) -> Iteration:
        n = len(self)
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(n))]
        if i < 0:
            i += n
        if not 0 <= i < n:
            raise IndexError(f"iteration {i} is not in this run (it holds 0..{n - 1})")
        return self._run._read_iteration(i)


class Run:
    """A run file opened for reading: what its index said when :func:`open_run` read it."""

    def __init__(self, path: Path, attrs: dict, config_text: str, rig_text: str, summary: dict, *,
                 live: bool = False, config: dict | None = None, rig: dict | None = None):
        self.path = path
        self.attrs = attrs
        self.config_text = config_text
        self.rig_text = rig_text
        self.summary = summary
        self.iterations = _Iterations(self)
        #: the run's writer held its lock while the index was read (see :func:`open_run`)
        self.live = live
        self._config = config
        self._rig = rig

    @property
    def run_id(self) -> str | None:
        """The run's id (every iteration file carries it); None for runs recorded without one."""
        v = self.attrs.get(rf.RUN_ID_ATTR)
        return None if v is None else str(v)

    @property
    def status(self) -> str:
        """completed, converged, diverged, aborted, failed, running, or interrupted (writer gone),
        as of :func:`open_run`: a run that ends after it was opened still shows ``running``
        (open it again to see the end), never ``interrupted``."""
        s = self.attrs.get("status", "unknown")
        if s == "running" and not self.live:
            return "interrupted"
        return s

    @property
    def config(self) -> dict:
        """The resolved config the run was recorded with."""
        if self._config is None:
            self._config = run_yaml(self.config_text, "config", self.path)
        return self._config

    @property
    def rig(self) -> dict:
        """The rig profile the run was recorded with."""
        if self._rig is None:
            self._rig = run_yaml(self.rig_text, "rig profile", self.path)
        return self._rig

    @property
    def name(self) -> str:
        return str(self.attrs.get("name", self.path.stem))

    def _iteration_file(self, i: int) -> Path:
        if not 0 <= i < len(self.summary["iteration"]):
            raise IndexError(f"iteration {i} is not in this run (it holds 0..{len(self.summary['iteration']) - 1})")
        p = iteration_path(self.path, i)
        if not p.is_file():
            raise RunFileError(f"iteration {i} of {self.path} cannot be read: {p.name} is missing")
        return p

    def _read(self, i: int, read):
        """``read(h5file)`` on iteration i's file, its damage and a file of another iteration
        or format reported as :class:`RunFileError`."""
        p = self._iteration_file(i)
        try:
            with open_read(p) as f:
                attrs = read_attrs(f)
                why = _identity_problem(attrs, i, self.run_id)
                out = None if why else read(f)
        except Exception as exc:  # truncated or damaged: h5py raises OSError, KeyError, ValueError, ...
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise RunFileError(f"iteration {i} of {self.path} cannot be read: {p.name}: {msg}") from None
        if why:
            raise RunFileError(f"iteration {i} of {self.path} cannot be read: {p.name}: {why}")
        metrics = {k: v for k, v in attrs.items()
                   if k not in rf.FORMAT_ATTRS and k not in rf.NEXUS_ATTRS and k != rf.RUN_ID_ATTR}
        return metrics, out

    def _read_iteration(self, i: int) -> Iteration:
        def read(f):
            arr = {k: f[k][:] for k in rf.SIGNALS}
            for k, a in arr.items():
                if a.ndim != 1 or a.dtype.kind != "f" or a.shape != arr["t"].shape:
                    raise ValueError(f"its {k} is not a float record of the length of its t")
            channels = {k: f[rf.CHANNELS][k][:] for k in f[rf.CHANNELS]} if rf.CHANNELS in f else {}
            return arr, _state(f), channels

        metrics, (arr, state, channels) = self._read(i, read)
        return Iteration(i, *(arr[k] for k in rf.SIGNALS), metrics=metrics, state=state, channels=channels)

    def state(self, i: int) -> dict:
        """Iteration ``i``'s law state (``NAME.h5.d/NNNNN.h5:/state``) without reading its signals."""
        return self._read(i, _state)[1]

    def metrics(self, i: int) -> dict:
        """Iteration ``i``'s attributes (its metrics, ``outcome`` and ``outcome_reason``) without
        reading its arrays: ``run.iterations[i].metrics``."""
        return self._read(i, lambda f: None)[0]

    def damaged(self, read: bool = True) -> list[tuple[int, str]]:
        """(index, reason) of every listed iteration whose file is missing or cannot be read.

        ``read=True`` reads every file whole. ``read=False`` checks each file's HDF5
        signature and that its length is the end-of-file address its superblock
        records: that finds missing, truncated, extended and foreign files (what a
        crash, a full disk or a copy gone wrong leave) in microseconds per file, but
        not damage inside a file of the right length.
        """
        out = []
        for i in range(len(self.iterations)):
            if not read:
                why = _file_problem(iteration_path(self.path, i))
                if why:
                    out.append((i, f"iteration {i} of {self.path} is damaged: {why}"))
                continue
            try:
                self._read_iteration(i)
            except RunFileError as exc:
                out.append((i, str(exc)))
        return out

    def __repr__(self):
        return f"<Run {self.path} status={self.status} iterations={len(self.iterations)}>"


def damage_line(damaged: list) -> str | None:
    """One line naming the first damaged iteration file of :meth:`Run.damaged` and how many
    more there are; None when all are whole."""
    if not damaged:
        return None
    more = f" (and {len(damaged) - 1} more: {', '.join(str(i) for i, _ in damaged[1:6])}" \
           f"{', ...' if len(damaged) > 6 else ''})" if len(damaged) > 1 else ""
    return damaged[0][1] + more


def _identity_problem(attrs: dict, i: int, run_id: str | None) -> str | None:
    """Why a file with these attributes is not iteration ``i`` of the run ``run_id`` (None if it is)."""
    why = rf.format_problem(attrs)
    it, rid = attrs.get(rf.ITERATION_ATTR), attrs.get(rf.RUN_ID_ATTR)
    if why is None and it is None:
        why = "it is not an iteration file"
    elif why is None and not (isinstance(it, int) and it == i):
        why = f"it holds iteration {rf.one_value(it)}"
    if why is None and run_id is not None and not (isinstance(rid, str) and rid == run_id):
        why = "it belongs to another run (its run_id differs from the index's)"
    return why or rf.iteration_attrs_problem(attrs)


_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def _file_problem(p: Path) -> str | None:
    """Why ``p`` is not a whole HDF5 file (None if it looks whole): the superblock's
    end-of-file address against the file's length (HDF5 file format spec, sec. II.A:
    the superblock at byte 0, 512, 1024, 2048, ... after a user block; versions 0-3).
    """
    import struct

    try:
        with open(p, "rb") as fh:
            size = os.fstat(fh.fileno()).st_size
            at = 0
            while True:
                fh.seek(at)
                head = fh.read(64)
                if head[:8] == _HDF5_SIGNATURE or at >= size:
                    break
                at = 512 if at == 0 else 2 * at
    except FileNotFoundError:
        return f"{p.name} is missing"
    except OSError as exc:
        return f"{p.name}: {exc.strerror or exc}"
    if head[:8] != _HDF5_SIGNATURE:
        return f"{p.name} is not an HDF5 file"
    version = head[8] if len(head) > 8 else -1
    if version in (0, 1):
        width, field = head[13], 24 + 4 * version   # size of offsets; base address after the fixed fields
    elif version in (2, 3):
        width, field = head[9], 12
    else:
        return f"{p.name}: unknown HDF5 superblock version {version}"
    fmt = {2: "<H", 4: "<I", 8: "<Q"}.get(width)
    if fmt is None:
        return f"{p.name}: unsupported HDF5 size of offsets {width}"
    if len(head) < field + 3 * width:
        return f"{p.name} is truncated ({size} bytes)"
    eof = struct.unpack_from(fmt, head, field + 2 * width)[0]   # base, (free space | extension), end of file
    if eof != size:
        return f"{p.name} is {size} bytes, its superblock says {eof}" + (" (truncated)" if size < eof else "")
    return None


def open_run(path) -> Run:
    """Open a run file (the index ``NAME.h5``) for reading.

    Returns a :class:`Run` with ``.status``, ``.config`` (the resolved config),
    ``.rig``, ``.attrs``, ``.summary`` (arrays over iterations) and
    ``.iterations[i]`` (an :class:`Iteration` with its arrays and metrics).

    Whether the run is live is decided from its lock, in an order that leaves no window
    (the writer's rules are in :mod:`ilcrun.runfile`): the lock is tested before the index
    is read and, if the index says ``running`` and the lock was free, once more after it.
    A run whose folder exists with its lock held but whose first index is not written yet
    is "being started"; one whose lock is free, "stopped before it started".
    """

    path = Path(path)
    alive = writer_alive(path)
    if not path.exists():
        # Each test after the one it relies on: a folder seen before its lock was found free was
        # left by a writer that is gone (a folder appears locked); an index missing after the lock
        # was found free was never written (the writer writes it before it lets go).
        d = iteration_dir(path)
        folder = d.is_dir()
        alive = writer_alive(path)
        if not path.exists():
            if alive:
                raise RunFileError(f"no run file at {path} yet: the run is being started by a live process "
                                   f"(open it again in a moment)")
            if folder and not any(d.glob("[0-9]*.h5")):
                raise RunFileError(f"no run file at {path}: the run was stopped before it started "
                                   f"(run the experiment again)")
            raise RunFileError(f"no run file at {path}")
    if path.is_dir():
        raise RunFileError(f"{path} is a folder, not a run file")
    try:
        with open_read(path) as f:
            attrs = read_attrs(f)
            rf.check_format(attrs, path)
            config_text = py_value(f[rf.CONFIG][()])
            rig_text = py_value(f[rf.RIG][()])
            g = f[rf.SUMMARY]
            summary = {k: np.asarray(g[k][:]) for k in rf.SUMMARY_KEYS}
            summary.update({k: np.asarray(g[k][:]) for k in g if k not in summary})
    except RunFileError:
        raise
    except Exception as exc:  # h5py raises many kinds on damaged files; all mean the same here
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise RunFileError(f"{path} is not a readable run file ({msg})") from None
    if not isinstance(config_text, str) or not isinstance(rig_text, str):
        raise RunFileError(f"{path} is not a readable run file (config or rig is not text)")
    lengths = {v.shape for v in summary.values()}
    if len(lengths) != 1 or len(next(iter(lengths))) != 1:
        raise RunFileError(f"{path} is not a readable run file (summary arrays disagree in length)")
    kinds = [k for k, v in summary.items() if v.dtype.kind not in ("iuf" if k not in rf.INT_SUMMARY_KEYS else "iu")]
    if kinds:
        raise RunFileError(f"{path} is damaged: its summary/{kinds[0]} is not "
                           + ("integers" if kinds[0] in rf.INT_SUMMARY_KEYS else "numbers"))
    why = rf.index_problem(attrs)
    if why:
        raise RunFileError(f"{path} is damaged: its {why}")
    d = iteration_dir(path)
    if not d.is_dir():
        raise RunFileError(f"{path} is damaged: its iteration folder {d.name} "
                           + ("is a file, not a folder" if d.exists() else "is missing"))
    config = run_yaml(config_text, "config", path)
    rig = run_yaml(rig_text, "rig profile", path)
    if attrs.get("status") == "running":
        # free before the read and after it: the writer is gone (it writes its last index before
        # it lets go); held at either moment: the index was a live run's
        alive = alive or writer_alive(path)
        run_id = attrs.get(rf.RUN_ID_ATTR)
        summary = _add_unlisted_iterations(path, summary, None if run_id is None else str(run_id))
    return Run(path, attrs, config_text, rig_text, summary, live=alive, config=config, rig=rig)


def _add_unlisted_iterations(path: Path, summary: dict, run_id: str | None) -> dict:
    """A live or killed run's index may lag its folder: add the committed iteration files beyond it.

    An unreadable file ends the list (a copy cut short; resume writes that iteration again);
    a readable file that is not the next iteration of this run is damage: RunFileError."""

    n = len(summary["iteration"])
    rows = []
    while iteration_path(path, n + len(rows)).exists():
        p = iteration_path(path, n + len(rows))
        try:
            with open_read(p) as f:
                attrs = read_attrs(f)
        except Exception:      # damaged: reading that iteration will say so; stop here
            break
        why = _identity_problem(attrs, n + len(rows), run_id)
        if why:
            raise RunFileError(f"iteration {n + len(rows)} of {path} cannot be read: {p.name}: {why}")
        rows.append(attrs)
    if not rows:
        return summary
    out = {}
    for k, v in summary.items():
        fill = 0 if v.dtype.kind in "iu" else np.nan
        # SUMMARY_KEYS were checked (_identity_problem); an extra metric of another kind is not known
        extra = np.array([r[k] if isinstance(r.get(k), (int, float)) else fill for r in rows], dtype=v.dtype)
        out[k] = np.concatenate([v, extra])
    return out
