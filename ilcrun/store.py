"""The run file: the contract between running and analysing.

Layout (``format = "ilcrun-run"``, ``format_version = 1``) - a run ``NAME.h5`` is
a small index file plus one HDF5 file per iteration in ``NAME.h5.d/``::

    NAME.h5                         index, replaced atomically (at most once a second while running)
      attrs: format, format_version, name, status, started_utc, updated_utc, ended_utc,
             stop_reason, seed, iterations_planned, iterations_completed, fs_hz,
             stroke_um, sensor_gain_v_per_um, noise_floor_v, noise_floor_um,
             noise_floor_pct, versions (ilcrun, numpy, scipy, h5py, python)
      config                        the resolved config, YAML text
      rig                           the rig profile, YAML text
      summary/                      per-iteration arrays: iteration, rms_v, max_v, rms_um,
                                    max_um, rms_pct, max_pct, clipped, saturated, reference_id,
                                    then the extra metrics of the law and the driver
      iterations/00000 ...          external links to NAME.h5.d/00000.h5 (group "/")
    NAME.h5.d/00007.h5              one iteration, written complete then renamed into place
      t (s), r (V), r_um (um), u (V), u_ff (V), y (V), e (V)   each with a "units" attribute
      attrs: iteration, reference_id, rms_v, max_v, rms_um, max_um, rms_pct, max_pct,
             clipped, saturated, outcome, outcome_reason
      state/                        the learning law's state for the next iteration
      channels/                     extra per-channel records of multi-channel drivers

    A large array the run holds read-only and records again unchanged (``t``; ``r``,
    ``r_um`` while the reference stays the same; a drive profile's angles) is stored by
    the first iteration file that has it; the later ones hold an external link to it
    (``00000.h5``, in the same folder), which h5py follows like a dataset.

Crash safety (a run killed at any moment stays readable):

* every file is written complete under a temporary name (``.NAME.tmp``) and
  renamed into place (an atomic replace on POSIX); a reader sees the old file or
  the new one, never a partial one. Left-over ``.tmp`` files are ignored (and
  removed on resume);
* what a power loss or an OS crash can take depends on the run's ``sync`` mode
  (:data:`SYNC_MODES`): with ``iteration`` (the default on hardware) every file is
  ``fsync``-ed before its rename and the folder after it (not after interim
  "running" index renames: after a power loss the index may list one iteration
  fewer than the folder holds), so nothing committed is lost; ``end`` flushes all
  the run's files once, before the final index; ``none`` (the default on
  simulated rigs, whose runs are repeatable from their config) leaves the flushing
  to the OS;
* iteration files of one layout (all but the first and the last, as a rule) are
  written from a byte image of that layout (:mod:`ilcrun._h5image`): the same
  HDF5 objects h5py would create, for a fraction of the cost, large arrays included
  (one ``writev`` from the arrays themselves);
* iteration i is committed by its own file ``NAME.h5.d/0000i.h5``; the index
  that lists it follows at the end of the run, at a status change, and at most
  once every ``INDEX_INTERVAL_S`` seconds while the run goes on (rebuilding it
  after every iteration would cost more than the iteration itself). So the
  index of a live or killed run may lag the folder; :func:`ilcrun.open_run` (and
  with it ``inspect`` and ``analyze``) adds the committed iteration files beyond
  it, and ``--resume`` works from the files (:func:`complete_iterations`);
* each iteration file holds everything resume needs: the learning law's state
  for the next iteration (``state/``) and the run's outcome after it (attrs
  ``outcome`` and ``outcome_reason``); noise of iteration i comes from
  ``(seed, i)``, the schedule from i. So at most the iteration in flight is lost
  (with ``sync`` "end" or "none" also the one before it: its file is written by a
  thread while the next iteration runs, see :meth:`RunWriter.wait`) and a resumed
  run equals an uninterrupted one;
* while a run is written its folder holds a ``lock`` file flock-ed by the writer;
  a reader that finds status ``running`` and no live lock reports the run as
  ``interrupted``. The index is never opened for writing in place, so readers
  can open it at any time (they see the iterations completed so far).

Plain h5py reads it naturally: ``h5py.File("NAME.h5")["iterations/00007/e"][:]``.
"""

from __future__ import annotations

import errno
import fcntl
import os
import platform
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from ilcrun._arrays import frozen
from ilcrun._h5image import ImageWriter, Plan
from ilcrun._h5read import open_read
from ilcrun.errors import EnvironmentProblem, IlcrunError

FORMAT = "ilcrun-run"
#: When a run's committed files are flushed to disk (``fsync``): after every commit, once at
#: the end of the run, or never (left to the OS). See :meth:`RunWriter.create`.
SYNC_MODES = ("iteration", "end", "none")
#: Without per-iteration flushes, iteration files with at least this many bytes of arrays are
#: committed by a thread while the next iteration runs; smaller ones cost less to write than
#: handing them over (measured: 500-sample iterations ran slower with the thread).
BACKGROUND_MIN_BYTES = 1 << 20
#: Read-only arrays of at least this size that repeat at the same place of the last iteration
#: file are stored once per run (the files after it link to it), see :meth:`RunWriter.write_iteration`.
LINK_MIN_BYTES = 64 << 10
#: While a run goes on, its index is rewritten at most this often (seconds).
INDEX_INTERVAL_S = 1.0
FORMAT_VERSION = 1
STATUSES = ("running", "completed", "converged", "diverged", "aborted", "failed", "interrupted")
UNITS = {"t": "s", "r": "V", "r_um": "um", "u": "V", "u_ff": "V", "y": "V", "e": "V"}
SUMMARY_KEYS = ("iteration", "rms_v", "max_v", "rms_um", "max_um", "rms_pct", "max_pct",
                "clipped", "saturated", "reference_id")


def _utc_now() -> str:
    return datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


def iteration_dir(path) -> Path:
    p = Path(path)
    return p.with_name(p.name + ".d")


def _iter_name(i: int) -> str:
    return f"{i:05d}"


def _fsync_path(d: Path):
    """fsync a file or a folder by name (errors ignored: it is a best effort)."""
    try:
        fd = os.open(d, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _atomic_h5(final: Path, fill, *, sync_dir: bool = True, sync: bool = True):
    """Write an HDF5 file through ``fill(h5file)`` under a temporary name, then rename it into place.

    With ``sync`` the file's data is flushed to disk before the rename, so whichever version
    the name points to after a power loss is complete. ``sync_dir`` also flushes the folder,
    which makes the rename itself durable at once (otherwise the journal commits it shortly
    after). Without ``sync`` the rename is still atomic for every process (a killed writer
    leaves the old file or the new one) but the OS decides when the data reaches the disk.
    """
    import h5py

    def write(tmp: Path):
        with h5py.File(tmp, "w", track_order=True) as f:
            fill(f)

    _atomic_write(final, write, sync_dir=sync_dir, sync=sync)


def _atomic_write(final: Path, write, *, sync_dir: bool = True, sync: bool = True):
    """``write(tmp_path)`` a complete file under a temporary name, then rename it into place (see _atomic_h5)."""
    tmp = final.with_name("." + final.name + ".tmp")
    try:
        write(tmp)
        if sync:
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
        os.replace(tmp, final)
        if sync and sync_dir:
            _fsync_path(final.parent)
    except OSError as exc:
        try:
            tmp.unlink()
        except OSError:
            pass
        if _disk_full(exc):
            raise DiskFull(f"disk full while writing {final}") from None
        raise EnvironmentProblem(f"cannot write {final}: {exc.strerror or exc}") from None


def _disk_full(exc: OSError) -> bool:
    # h5py reports a failed write of the HDF5 library as OSError without errno
    return exc.errno in (errno.ENOSPC, errno.EDQUOT) or "no space left" in str(exc).lower()


class DiskFull(EnvironmentProblem):
    """The disk (or quota) filled up while a run was written."""


def _versions() -> dict:
    import h5py
    import scipy

    from ilcrun import __version__

    return {"ilcrun": __version__, "numpy": np.__version__, "scipy": scipy.__version__,
            "h5py": h5py.__version__, "python": platform.python_version()}


_ATTR_TYPES: dict = {}   # numpy dtype -> (HDF5 file type, memory type) of attributes


def _set_attr(obj, name: str, value):
    """``obj.attrs[name] = value`` for a new attribute, with less work for plain numbers and text.

    An iteration file has some thirty attributes and h5py's general path (type guessing,
    conversion checks, delete-if-present) cost more than HDF5 itself to write them; this
    one writes the same type, dataspace and value. Anything else goes through h5py.
    """
    from h5py import h5a, h5s, h5t, string_dtype

    if isinstance(value, str):
        data = np.array(value, dtype=string_dtype())
    elif isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_)):
        data = np.asarray(value)
        if data.dtype.kind not in "iuf":
            obj.attrs[name] = value
            return
    else:
        obj.attrs[name] = value
        return
    key = name.encode("utf-8")
    if h5a.exists(obj.id, key):
        obj.attrs[name] = value
        return
    types = _ATTR_TYPES.get(data.dtype)
    if types is None:
        types = _ATTR_TYPES[data.dtype] = (h5t.py_create(data.dtype, logical=True), h5t.py_create(data.dtype))
    attr = h5a.create(obj.id, key, types[0], h5s.create(h5s.SCALAR))
    try:
        attr.write(data, mtype=types[1])
    finally:
        attr.close()


_DCPL = {}   # the dataset creation property lists of _new_dataset (made on first use)
#: Numeric arrays of at least this size are written by the caller after HDF5 closes the file when
#: :func:`_new_dataset` is given a ``deferred`` list (see there).
DEFER_MIN_BYTES = 256 << 10


def _dcpl(deferred: bool):
    if deferred not in _DCPL:
        from h5py import h5d, h5p

        dcpl = h5p.create(h5p.DATASET_CREATE)
        dcpl.set_obj_track_times(False)
        if deferred:
            # storage allocated at creation, where the data will go; nothing written there by HDF5
            dcpl.set_alloc_time(h5d.ALLOC_TIME_EARLY)
            dcpl.set_fill_time(h5d.FILL_TIME_NEVER)
        _DCPL[deferred] = dcpl
    return _DCPL[deferred]


def _new_dataset(parent, name: str, data, deferred: list | None = None):
    """``parent.create_dataset(name, data=data)`` for a new dataset, with less work.

    h5py's general path (keyword handling, filter and chunk checks, the high-level object)
    costs about twice what HDF5 takes to create a small dataset; this one makes the same
    calls h5py ends up making - contiguous storage, no timestamps, the same type and
    dataspace - so the file's bytes are the same. Text becomes a scalar variable-length
    UTF-8 string, as in h5py.

    ``deferred``: a numeric array of ``DEFER_MIN_BYTES`` or more gets its contiguous storage
    allocated at creation (no fill value written) and ``(file offset, array)`` is appended
    to the list instead of the data being written; the caller writes the bytes there once
    the file is closed (:func:`write_deferred`). HDF5 took 5-7 ms to put 6.4 MB of
    arrays into a new file, ``os.pwrite`` takes 2.5-3 ms, and HDF5 holds the interpreter
    lock meanwhile. The file differs from h5py's only in the dataset's
    allocation and fill-time properties.
    """
    from h5py import h5d, h5s, h5t, string_dtype

    a = np.array(data, dtype=string_dtype()) if isinstance(data, str) else np.asarray(data)
    if a.dtype.kind not in "iufbO" or (a.dtype.kind == "O" and not isinstance(data, str)):
        parent.create_dataset(name, data=a, track_times=False)
        return
    if not a.flags.c_contiguous:
        a = np.ascontiguousarray(a)
    defer = deferred is not None and a.dtype.kind in "iuf" and a.nbytes >= DEFER_MIN_BYTES
    dset = h5d.create(parent.id, name.encode("utf-8"), h5t.py_create(a.dtype, logical=True),
                      h5s.create_simple(a.shape), dcpl=_dcpl(defer))
    try:
        off = dset.get_offset() if defer else None
        if off is not None:
            deferred.append((int(off), a))
        elif a.size:
            dset.write(h5s.ALL, h5s.ALL, a)
    finally:
        dset.close()


def write_deferred(path, deferred: list):
    """Write the arrays :func:`_new_dataset` left to the caller into the closed file at ``path``,
    in file order, by ``os.pwritev`` (or ``os.pwrite`` where that is missing)."""
    if not deferred:
        return
    fd = os.open(path, os.O_WRONLY)
    try:
        for off, a in sorted(deferred, key=lambda d: d[0]):
            view = memoryview(a).cast("B")
            done = 0
            while done < len(view):     # a write may take less than asked
                done += os.pwrite(fd, view[done:], off + done)
    finally:
        os.close(fd)


def read_state(group) -> dict:
    return {k: (group[k][()] if group[k].shape == () else group[k][:]) for k in group}


class RunWriter:
    """Writes one run: index + iteration files, each committed atomically."""

    def __init__(self, path, meta: dict, config_text: str, rig_text: str, *, resume_rows=None):
        self.path = Path(path)
        self.dir = iteration_dir(self.path)
        self.meta = dict(meta)
        self.config_text = config_text
        self.rig_text = rig_text
        self.rows: list[dict] = list(resume_rows or [])
        self._lock_fh = None
        self.index_interval_s = INDEX_INTERVAL_S
        #: when committed files are flushed to disk: "iteration", "end" or "none" (see SYNC_MODES)
        self.sync = "iteration"
        self._unsynced: list[Path] = []       # files written since the last flush (sync "end")
        self._index_written = -float("inf")   # time.monotonic() of the last index write
        self._images = ImageWriter()          # iteration files of one layout, from a byte image
        self._committer = None                # the thread that commits iteration files (sync end, none)
        self._pending = None                  # (future, iteration, path) of the commit in progress
        #: dataset path -> (array, file name): the read-only arrays of the last iteration file and
        #: the file of this run that stores each (see :func:`ilcrun._arrays.frozen`, :meth:`write_iteration`)
        self._stored: dict = {}

    # -- creation ---------------------------------------------------------------------------------
    @classmethod
    def create(cls, path, meta, config_text, rig_text, *, force=False, sync="iteration") -> "RunWriter":
        """Start a run file; ``sync`` says when committed files are flushed to disk
        (:data:`SYNC_MODES`). Every commit is atomic whatever ``sync`` is: a killed process
        loses at most the iteration in flight (with "end" or "none" also the one before it,
        committed by a thread while the next runs: :meth:`wait`). ``sync`` only decides what
        a power loss or an OS crash can take: with "iteration" nothing committed; with "end" an unfinished run's
        last iterations (the final index follows a flush of all the run's files); with
        "none" anything the OS had not yet written back (a few seconds' worth).
        """
        if sync not in SYNC_MODES:
            raise ValueError(f"sync must be one of {', '.join(SYNC_MODES)}, not {sync!r}")
        path = Path(path)
        d = iteration_dir(path)
        if not path.exists() and d.is_dir() and _never_started(d):
            _remove_run(path)           # left by a start killed before its first index was written
        if path.exists() or d.exists():
            if not force:
                raise IlcrunError(f"{path} already exists (use --force to overwrite it, or --resume to continue it)")
            _remove_run(path)
        parent = path.parent if str(path.parent) else Path(".")
        try:
            parent.mkdir(parents=True, exist_ok=True)
            d.mkdir()
        except OSError as exc:
            raise EnvironmentProblem(f"cannot create the run at {path}: {exc.strerror or exc}") from None
        if not os.access(parent, os.W_OK):
            raise EnvironmentProblem(f"output folder is not writable: {parent}")
        w = cls(path, {**meta, "started_utc": _utc_now(), "versions": _versions()}, config_text, rig_text)
        w.sync = sync
        w._lock()
        try:
            w.write_index("running")
        except BaseException:
            w.close()
            _remove_run(path)
            raise
        return w

    @classmethod
    def reopen(cls, path, meta, config_text, rig_text, rows) -> "RunWriter":
        w = cls(path, meta, config_text, rig_text, resume_rows=rows)
        w._lock()
        for tmp in w.dir.glob(".*.tmp"):
            try:
                tmp.unlink()
            except OSError:
                pass
        return w

    def _lock(self):
        try:
            self._lock_fh = open(self.dir / "lock", "a+")
        except OSError as exc:
            raise EnvironmentProblem(f"cannot write the lock file of {self.path}: {exc.strerror or exc}") from None
        try:
            fcntl.flock(self._lock_fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._lock_fh.close()
            self._lock_fh = None
            raise IlcrunError(f"{self.path} is being written by another process") from None
        self._lock_fh.seek(0)
        self._lock_fh.truncate()
        self._lock_fh.write(f"{os.getpid()}\n")
        self._lock_fh.flush()

    def close(self):
        try:
            self.wait()
        except Exception:   # already reported by the caller's error path; the lock goes regardless
            pass
        if self._committer is not None:
            self._committer.shutdown(wait=True)
            self._committer = None
        if self._lock_fh is not None:
            fcntl.flock(self._lock_fh, fcntl.LOCK_UN)
            self._lock_fh.close()
            self._lock_fh = None

    # -- writing ----------------------------------------------------------------------------------
    def write_iteration(self, i: int, arrays: dict, metrics: dict, state: dict | None, channels: dict | None = None,
                        outcome: tuple = ("running", "")):
        """Commit iteration i. ``outcome`` is (status, reason) of the run after it, without Ctrl-C:
        ``running`` when the run goes on, else the final status the run reached by itself."""
        units = dict(UNITS)
        if self.meta.get("sensor_units"):
            units.update({k: self.meta["sensor_units"] for k in ("r", "y", "e")})
        self.wait()      # the previous iteration's file first: one commit in progress at most, in order
        name = f"{_iter_name(i)}.h5"
        stored, self._stored = self._stored, {}

        def add(path, v, dtype=None):
            # An array the run holds read-only and passed again at the same place (the same
            # object: t, r, r_um while the reference stays, a drive profile's angles) is stored
            # once per run; later files link to the file that has it.
            a = np.asarray(v, dtype=dtype)
            if a.nbytes < LINK_MIN_BYTES or not frozen(a):
                plan.dataset(path, a)
                return
            prev = stored.get(path)
            where = prev[1] if prev is not None and prev[0] is a else None
            plan.dataset(path, a, external=None if where is None else (where, "/" + path))
            self._stored[path] = (a, where or name)

        plan = Plan()
        for k, v in arrays.items():
            add(k, v, float)
        if state is not None:
            plan.groups.append("state")
            for k, v in state.items():
                add(f"state/{k}", v)
        if channels:
            plan.groups.append("channels")
            for k, v in channels.items():
                add(f"channels/{k}", v)
        for k in arrays:
            plan.attr(k, "units", units.get(k, ""))
        plan.attr("", "iteration", i)
        for k, v in metrics.items():
            plan.attr("", k, v)
        plan.attr("", "outcome", outcome[0])
        plan.attr("", "outcome_reason", outcome[1])
        final = self.dir / f"{_iter_name(i)}.h5"
        sync = self.sync == "iteration"

        def commit():
            _atomic_write(final, lambda tmp: self._images.write(tmp, plan), sync=sync)

        if sync or sum(a.nbytes for _, a in plan.datasets) < BACKGROUND_MIN_BYTES:
            try:
                commit()
            except BaseException:
                self._stored = {}   # nothing may link to the file that is not there
                raise
        else:
            # Committed by a thread while the next iteration runs: the file's data are copied
            # into the page cache there (the GIL is released while writev and h5py write).
            if self._committer is None:
                from concurrent.futures import ThreadPoolExecutor

                self._committer = ThreadPoolExecutor(1, thread_name_prefix="ilcrun-commit")
            self._pending = (self._committer.submit(commit), i, final)
        if self.sync == "end":
            self._unsynced.append(final)
        if self.rows and self.rows[-1]["iteration"] >= i:      # a resumed run writes over later rows
            self.rows = [r for r in self.rows if r["iteration"] < i]
        self.rows.append({"iteration": i, **metrics})

    def wait(self):
        """Wait until the iteration file being committed in the background is in place.

        Its error (a full disk, say) is raised here, and that iteration leaves the rows the
        index lists. Every index write waits first, so an index never lists an iteration
        whose file is not committed; the loop waits at every iteration for the one before.
        """
        if self._pending is None:
            return
        fut, i, final = self._pending
        try:
            fut.result()
        except BaseException as exc:
            if isinstance(exc, KeyboardInterrupt):
                raise               # still being committed: the next wait() finds it
            self._pending = None
            self._stored = {}       # nothing may link to the file that is not there
            self.rows = [r for r in self.rows if r["iteration"] != i]
            self._unsynced = [p for p in self._unsynced if p != final]
            raise
        self._pending = None

    def write_index(self, status: str, *, stop_reason: str = "", ended: bool = False):
        interim = status == "running" and not ended and bool(self.rows)
        if interim and time.monotonic() - self._index_written < self.index_interval_s:
            return                      # readers find the newer iteration files themselves
        self.wait()
        self.meta["status"] = status
        self.meta["stop_reason"] = stop_reason
        self.meta["updated_utc"] = _utc_now()
        if ended:
            self.meta["ended_utc"] = self.meta["updated_utc"]
        rel = self.dir.name

        def fill(f):
            _set_attr(f, "format", FORMAT)
            _set_attr(f, "format_version", FORMAT_VERSION)
            for k, v in self.meta.items():
                if isinstance(v, dict):
                    for kk, vv in v.items():
                        _set_attr(f, f"{k}.{kk}", vv)
                elif v is not None:
                    _set_attr(f, k, v)
            _set_attr(f, "iterations_completed", len(self.rows))
            _new_dataset(f, "config", self.config_text)
            _new_dataset(f, "rig", self.rig_text)
            s = f.create_group("summary", track_order=True)
            for k in SUMMARY_KEYS:
                dt = int if k in ("iteration", "clipped", "saturated", "reference_id") else float
                _new_dataset(s, k, np.array([r.get(k, 0) for r in self.rows], dtype=dt))
            for k in extra_metric_keys(self.rows):
                _new_dataset(s, k, np.array([r.get(k, np.nan) for r in self.rows], dtype=float))
            g = f.create_group("iterations", track_order=True)
            links = g.id.links
            for r in self.rows:
                name = _iter_name(r["iteration"])
                # h5py.ExternalLink(f"{rel}/{name}.h5", "/"), made directly
                links.create_external(name.encode(), f"{rel}/{name}.h5".encode(), b"/")

        # The iteration file's rename was made durable (folder flushed) before this rename, so
        # the index never links a file that a power loss could take away. A "running" index
        # after the first iteration skips the folder flush: after a power loss it may show
        # the previous iteration's index - still consistent, and the newer iteration file is
        # on disk for resume. The first index and the final one are flushed with the folder.
        final = status != "running" or ended
        if final and self._unsynced:
            self._flush_unsynced()      # every iteration file on disk before the index says the run ended
        _atomic_h5(self.path, fill, sync_dir=not interim,
                   sync=self.sync == "iteration" or (final and self.sync == "end"))
        self._index_written = time.monotonic()

    def _flush_unsynced(self):
        for p in self._unsynced:
            _fsync_path(p)
        _fsync_path(self.dir)
        self._unsynced = []


def extra_metric_keys(rows) -> list:
    """Per-iteration numbers beyond SUMMARY_KEYS that laws or drivers recorded, in first-seen order."""
    keys = {}
    for r in rows:
        for k, v in r.items():
            if k not in SUMMARY_KEYS and isinstance(v, (int, float, np.integer, np.floating)) \
                    and not isinstance(v, bool):
                keys.setdefault(k, None)
    return list(keys)


def _remove_run(path: Path):
    import shutil

    d = iteration_dir(path)
    try:
        if path.exists():
            path.unlink()
        if d.exists():
            shutil.rmtree(d)
    except OSError as exc:
        raise EnvironmentProblem(f"cannot remove the existing run {path}: {exc.strerror or exc}") from None


def _never_started(d: Path) -> bool:
    """A run folder holding nothing but its lock (and temporary files), whose writer is gone."""
    try:
        names = [n for n in os.listdir(d) if n != "lock" and not n.endswith(".tmp")]
    except OSError:
        return False
    return not names and not writer_alive(d.with_name(d.name[:-2]))


def writer_alive(path) -> bool:
    """True when a process holds the run's lock (the run is being written now)."""
    lock = iteration_dir(path) / "lock"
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


def complete_iterations(path) -> list[int]:
    """Indices 0..k of the contiguous, readable iteration files of a run (for resume)."""

    d = iteration_dir(path)
    out = []
    i = 0
    while True:
        p = d / f"{_iter_name(i)}.h5"
        if not p.exists():
            break
        try:
            with open_read(p) as f:
                if "e" not in f or "state" not in f:
                    break
        except OSError:
            break
        out.append(i)
        i += 1
    return out
