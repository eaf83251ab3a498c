"""Writing a run: :class:`RunWriter`. The layout it writes is :mod:`ilcrun.runfile`'s.

Crash safety (a run killed at any moment stays readable):

* every file is written complete under a temporary name (``.NAME.tmp``) and renamed into
  place (an atomic replace on POSIX); a reader sees the old file or the new one, never a
  partial one. Left-over ``.tmp`` files are ignored (and removed on resume);
* iteration i is committed by its own file ``NAME.h5.d/0000i.h5``, written before the next
  iteration starts. The index that lists it follows at the end of the run, at a status
  change, and at most once every ``INDEX_INTERVAL_S`` seconds while the run goes on. So the
  index of a live or killed run may lag the folder; :func:`ilcrun.open_run` adds the
  committed iteration files beyond it, and ``--resume`` works from the files
  (:func:`ilcrun.reader.complete_iterations`);
* each iteration file holds everything resume needs: the learning law's state for the next
  iteration (``state/``) and the run's outcome after it (attrs ``outcome`` and
  ``outcome_reason``); noise of iteration i comes from ``(seed, i)``, the schedule from i.
  So a killed process loses at most the iteration in flight, and a resumed run equals an
  uninterrupted one;
* what a power loss or an OS crash can take depends on the run's ``sync`` mode
  (:data:`SYNC_MODES`): with ``iteration`` (the default on hardware) every file is
  ``fsync``-ed before its rename and the folder after it (not after interim "running" index
  renames: after a power loss the index may list one iteration fewer than the folder
  holds), so nothing committed is lost; ``end`` flushes all the run's files once, before the
  final index; ``none`` (the default on simulated rigs, whose runs are repeatable from their
  config) leaves the flushing to the OS;
* while a run is written its folder holds a ``lock`` file flock-ed by the writer; a reader
  that finds status ``running`` and no live lock reports the run as ``interrupted``. The
  folder is made under a temporary name, locked, then renamed into place, and the final
  index is written before the lock is let go, so readers decide from the lock with no
  window (:mod:`ilcrun.runfile`). The index is never opened for writing in place, so
  readers can open it at any time.
* each file is built in memory and written with plain ``os.write``: a full disk or quota
  (ENOSPC, EDQUOT) at any write - lock file, first index, iteration file, index rewrite -
  raises :class:`DiskFull` (exit 3), removes the temporary file and leaves every committed
  file as it was, so ``--resume`` continues once there is space;
* ``--force`` removes an existing run only while holding its lock, so a live run is refused;
  a writer checks before each write that the lock file is still its own, so a writer whose
  run was removed (or replaced) stops with :class:`RunRemoved` instead of writing on.

Plain h5py reads a run naturally: ``h5py.File("NAME.h5")["iterations/00007/e"][:]``, and an
iteration file on its own: ``h5py.File("NAME.h5.d/00007.h5")["e"][:]``.
"""

from __future__ import annotations

import errno
import fcntl
import glob
import os
import platform
import secrets
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from ilcrun import runfile as rf
from ilcrun.errors import EnvironmentProblem, IlcrunError
from ilcrun.runfile import extra_metric_keys, iteration_dir, writer_alive

#: When a run's committed files are flushed to disk (``fsync``): after every commit, once at
#: the end of the run, or never (left to the OS). See :meth:`RunWriter.create`.
SYNC_MODES = ("iteration", "end", "none")
#: While a run goes on, its index is rewritten at most this often (seconds).
INDEX_INTERVAL_S = 1.0
#: Attempts, 1 ms apart, to take a run's lock that a reader may be testing at that instant.
LOCK_TRIES = 20


def _utc_now() -> str:
    return datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


def _fsync_path(d: Path):
    """fsync a file or a folder by name: a best effort, but for a full disk or quota, which
    raises :class:`DiskFull` (the data written before may then never reach the disk)."""
    try:
        fd = os.open(d, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError as exc:
        if _disk_full(exc):
            raise _write_error(exc, str(d), "flush") from None
    finally:
        os.close(fd)


def _atomic_h5(final: Path, fill, *, sync_dir: bool = True, sync: bool = True):
    """Write an HDF5 file through ``fill(h5file)`` under a temporary name, then rename it into place.

    The file is built in memory (h5py's ``core`` driver without a backing store) and its
    image (``FileID.get_file_image``) written out with plain ``os.write``: HDF5 itself never
    writes to the disk, so a full disk fails in that write, not inside an HDF5 file the
    library would go on flushing (and could crash on). Any failure removes the temporary file.

    With ``sync`` the file's data is flushed to disk before the rename, so whichever version
    the name points to after a power loss is complete. ``sync_dir`` also flushes the folder,
    which makes the rename itself durable at once (otherwise the journal commits it shortly
    after). Without ``sync`` the rename is still atomic for every process (a killed writer
    leaves the old file or the new one) but the OS decides when the data reaches the disk.
    """
    import h5py

    with h5py.File(final, "w", driver="core", backing_store=False, track_order=True) as f:
        fill(f)
        f.flush()                       # the image is taken from what is flushed
        image = f.id.get_file_image()
    tmp = rf.temp_path(final)
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
        try:
            view = memoryview(image)
            while view:
                view = view[os.write(fd, view):]
            if sync:
                os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, final)
        if sync and sync_dir:
            _fsync_path(final.parent)
    except BaseException as exc:        # no partial file left behind, whatever stopped the write
        try:
            tmp.unlink()
        except OSError:
            pass
        if not isinstance(exc, OSError):
            raise
        raise _write_error(exc, str(final)) from None


def _disk_full(exc: OSError) -> bool:
    return exc.errno in (errno.ENOSPC, errno.EDQUOT)


def _write_error(exc: OSError, target: str, verb: str = "write") -> EnvironmentProblem:
    """The one-line error for ``exc`` met when trying to ``verb`` ``target``: :class:`DiskFull`
    when the disk or the quota is full (ENOSPC, EDQUOT), else :class:`EnvironmentProblem`."""
    why = exc.strerror or str(exc)
    if _disk_full(exc):
        return DiskFull(f"disk full: cannot {verb} {target} ({why})")
    return EnvironmentProblem(f"cannot {verb} {target}: {why}")


class DiskFull(EnvironmentProblem):
    """The disk (or quota) filled up while a run was written."""


class RunRemoved(EnvironmentProblem):
    """Files of a run were removed (or the run replaced) while its writer was writing it."""


def _format_attrs(f):
    """The attributes that say what a file is (the index and every iteration file carry them)."""
    f.attrs["format"] = rf.FORMAT
    f.attrs["format_version"] = rf.FORMAT_VERSION


def _nx_group(parent, name: str, nx_class: str, **attrs):
    """A NeXus group ``name`` of class ``nx_class`` in ``parent``, with the attributes ``attrs``."""
    g = parent.create_group(name, track_order=True)
    g.attrs[rf.NX_CLASS_ATTR] = nx_class
    for k, v in attrs.items():
        g.attrs[k] = v
    return g


def _labelled(ds, units: str, long_name: str | None = None):
    """Give the dataset ``ds`` its ``units`` (and ``long_name`` when there is one)."""
    ds.attrs[rf.UNITS_ATTR] = units
    if long_name:
        ds.attrs[rf.LONG_NAME_ATTR] = long_name
    return ds


def _nx_link(group, name: str, ds, target: str):
    """A hard link ``group/name`` (whose path in the file is ``target``) to the dataset ``ds`` of
    the same file, marked the NeXus way: the dataset's ``target`` attribute names the entry's
    path, so NeXus readers show the field in the entry, with its units and values, and the
    dataset's ilcrun path as the link to it (for HDF5 both paths are the same object)."""
    ds.attrs[rf.TARGET_ATTR] = target
    group[name] = ds


def _versions() -> dict:
    import h5py
    import scipy

    from ilcrun import __version__

    return {"ilcrun": __version__, "numpy": np.__version__, "scipy": scipy.__version__,
            "h5py": h5py.__version__, "python": platform.python_version()}


class RunWriter:
    """Writes one run: index + iteration files, each committed atomically."""

    def __init__(self, path, meta: dict, config_text: str, rig_text: str, *, resume_rows=None,
                 law_units: dict | None = None, channel_units: dict | None = None):
        self.path = Path(path)
        self.dir = iteration_dir(self.path)
        self.meta = dict(meta)
        self.config_text = config_text
        self.rig_text = rig_text
        self.rows: list[dict] = list(resume_rows or [])
        #: units of the law's state entries and extra metrics, and of the driver's extra channels:
        #: name -> units or (units, long_name) (see :func:`ilcrun.runfile.declared_units`)
        self.law_units = dict(law_units or {})
        self.channel_units = dict(channel_units or {})
        self._lock_fh = None
        self._lock_id = None                  # (st_dev, st_ino) of the lock file this writer holds
        self.index_interval_s = INDEX_INTERVAL_S
        #: when committed files are flushed to disk: "iteration", "end" or "none" (see SYNC_MODES)
        self.sync = "iteration"
        self._unsynced: list[Path] = []       # files written since the last flush (sync "end")
        self._index_written = -float("inf")   # time.monotonic() of the last index write

    # -- creation ---------------------------------------------------------------------------------
    @classmethod
    def create(cls, path, meta, config_text, rig_text, *, force=False, sync="iteration", law_units=None,
               channel_units=None) -> "RunWriter":
        """Start a run file; ``sync`` says when committed files are flushed to disk
        (:data:`SYNC_MODES`). Every commit is atomic whatever ``sync`` is: a killed process
        loses at most the iteration in flight. ``sync`` only decides what a power loss or an
        OS crash can take: with "iteration" nothing committed; with "end" an unfinished run's
        last iterations (the final index follows a flush of all the run's files); with
        "none" anything the OS had not yet written back (a few seconds' worth).
        ``law_units``, ``channel_units``: see :attr:`law_units`, :attr:`channel_units`.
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
        # The folder appears with its lock held (made under a temporary name, locked, renamed
        # into place), so a reader never sees a run folder whose writer is alive but unlocked.
        tmp = parent / f".{d.name}.{os.getpid()}-{secrets.token_hex(4)}.tmp"
        try:
            parent.mkdir(parents=True, exist_ok=True)
            for old in parent.glob(f".{glob.escape(d.name)}.*.tmp"):     # left by a start killed here
                if old.is_dir() and not _process_alive(old.name) and not rf.lock_held(old / rf.LOCK_NAME):
                    _remove_folder(old)
            tmp.mkdir()
        except OSError as exc:
            raise _write_error(exc, f"the run at {path}", "create") from None
        if not os.access(parent, os.W_OK):
            _remove_folder(tmp)
            raise EnvironmentProblem(f"output folder is not writable: {parent}")
        w = cls(path, {**meta, rf.RUN_ID_ATTR: rf.new_run_id(), "started_utc": _utc_now(), "versions": _versions()},
                config_text, rig_text, law_units=law_units, channel_units=channel_units)
        w.sync = sync
        try:
            w._lock(tmp / rf.LOCK_NAME)
            os.rename(tmp, d)
        except BaseException as exc:
            w.close()
            _remove_folder(tmp)
            if isinstance(exc, OSError) and (path.exists() or d.exists()):
                raise IlcrunError(f"{path} already exists (use --force to overwrite it, or --resume to continue it)") from None
            if isinstance(exc, OSError):
                raise EnvironmentProblem(f"cannot create the run at {path}: {exc.strerror or exc}") from None
            raise
        try:
            w.write_index("running")
        except BaseException:
            w.close()
            _remove_run(path)
            raise
        return w

    @classmethod
    def reopen(cls, path, meta, config_text, rig_text, rows, *, law_units=None, channel_units=None) -> "RunWriter":
        w = cls(path, meta, config_text, rig_text, resume_rows=rows, law_units=law_units,
                channel_units=channel_units)
        w._lock()
        for tmp in w.dir.glob(rf.TEMP_GLOB):
            try:
                tmp.unlink()
            except OSError:
                pass
        return w

    def _lock(self, where: Path | None = None):
        """Take the run's lock (the file ``where``, by default the run's ``lock``; held until
        :meth:`close`) and write this process's id into it."""
        lock = where or rf.lock_path(self.path)
        try:
            fh = os.fdopen(os.open(lock, os.O_RDWR | os.O_CREAT, 0o666), "r+")   # not O_APPEND: see below
        except OSError as exc:
            raise _write_error(exc, f"the lock file of {self.path}") from None
        if not _take_lock(fh):
            fh.close()
            raise IlcrunError(f"{self.path} is being written by {_writer_name(self.path)}") from None
        try:
            # the id over the old one, then cut: the file keeps its block (no space needed on resume)
            fh.seek(0)
            fh.write(f"{os.getpid()}\n")
            fh.truncate()
            fh.flush()
        except OSError as exc:
            fcntl.flock(fh, fcntl.LOCK_UN)
            try:
                fh.close()
            except OSError:
                pass
            raise _write_error(exc, f"the lock file of {self.path}") from None
        self._lock_fh = fh
        st = os.fstat(fh.fileno())
        self._lock_id = (st.st_dev, st.st_ino)

    def _check_own(self):
        """Raise :class:`RunRemoved` unless the run's lock file is still the one this writer holds:
        a writer whose run was removed (or replaced by another) stops instead of writing on."""
        lock = rf.lock_path(self.path)
        try:
            st = os.stat(lock)
            ours = (st.st_dev, st.st_ino) == self._lock_id
        except OSError:
            ours = False
        if not ours:
            raise RunRemoved(f"{self.path} was removed or replaced while this process was writing it "
                             f"(its lock file {lock} is gone or another's); the run is incomplete")

    def close(self):
        if self._lock_fh is not None:
            fcntl.flock(self._lock_fh, fcntl.LOCK_UN)
            self._lock_fh.close()
            self._lock_fh = None

    # -- writing ----------------------------------------------------------------------------------
    def write_iteration(self, i: int, arrays: dict, metrics: dict, state: dict | None, channels: dict | None = None,
                        outcome: tuple = ("running", "")):
        """Commit iteration i: its file holds all of its arrays. ``outcome`` is (status, reason) of
        the run after it, without Ctrl-C: ``running`` when the run goes on, else the final status
        the run reached by itself."""
        units = rf.signal_units(self.meta.get("sensor_units") or "V")
        run_id = self.meta.get(rf.RUN_ID_ATTR)
        law_units, channel_units = self.law_units, self.channel_units

        def fill(f):
            _format_attrs(f)
            f.attrs[rf.NX_CLASS_ATTR] = "NXroot"
            f.attrs[rf.DEFAULT_ATTR] = rf.ENTRY
            if run_id is not None:          # runs recorded before run_id existed resume without one
                f.attrs[rf.RUN_ID_ATTR] = run_id
            f.attrs[rf.ITERATION_ATTR] = i
            for k, v in metrics.items():
                f.attrs[k] = v
            f.attrs[rf.OUTCOME_ATTR] = outcome[0]
            f.attrs[rf.OUTCOME_REASON_ATTR] = outcome[1]
            signals = {}
            for k, v in arrays.items():
                signals[k] = _labelled(f.create_dataset(k, data=np.asarray(v, dtype=float)),
                                       *(units[k] if k in units else rf.declared_units(k)))
            if state is not None:
                g = f.create_group(rf.STATE, track_order=True)     # no NeXus class: NXroot holds entries only
                for k, v in state.items():
                    _labelled(g.create_dataset(k, data=np.asarray(v)), *rf.declared_units(k, law_units))
            if channels:
                g = f.create_group(rf.CHANNELS, track_order=True)
                for k, v in channels.items():
                    _labelled(g.create_dataset(k, data=np.asarray(v)), *rf.declared_units(k, channel_units))
            # the default plot: e against t, with y, r and u beside it
            entry = _nx_group(f, rf.ENTRY, "NXentry", default=rf.DATA)
            data = _nx_group(entry, rf.DATA, "NXdata")
            if rf.DATA_SIGNAL in signals and rf.DATA_AXIS in signals:
                data.attrs["signal"] = rf.DATA_SIGNAL
                data.attrs["axes"] = rf.DATA_AXIS
                data.attrs[f"{rf.DATA_AXIS}_indices"] = 0
                aux = [k for k in rf.DATA_AUXILIARY if k in signals]
                data.attrs["auxiliary_signals"] = aux
                for k in (rf.DATA_SIGNAL, rf.DATA_AXIS, *aux):
                    _nx_link(data, k, signals[k], f"/{rf.ENTRY}/{rf.DATA}/{k}")

        final = rf.iteration_path(self.path, i)
        self._write(final, fill, sync=self.sync == "iteration")
        if self.sync == "end":
            self._unsynced.append(final)
        if self.rows and self.rows[-1]["iteration"] >= i:      # a resumed run writes over later rows
            self.rows = [r for r in self.rows if r["iteration"] < i]
        self.rows.append({"iteration": i, **metrics})

    def write_index(self, status: str, *, stop_reason: str = "", ended: bool = False):
        interim = status == "running" and not ended and bool(self.rows)
        if interim and time.monotonic() - self._index_written < self.index_interval_s:
            return                      # readers find the newer iteration files themselves
        self.meta["status"] = status
        self.meta["stop_reason"] = stop_reason
        self.meta["updated_utc"] = _utc_now()
        if ended:
            self.meta["ended_utc"] = self.meta["updated_utc"]
        import h5py

        units = rf.summary_units(self.meta.get("sensor_units") or "V")

        def fill(f):
            _format_attrs(f)
            f.attrs[rf.NX_CLASS_ATTR] = "NXroot"
            f.attrs[rf.DEFAULT_ATTR] = rf.ENTRY
            for k, v in self.meta.items():
                if isinstance(v, dict):
                    for kk, vv in v.items():
                        f.attrs[f"{k}.{kk}"] = vv
                elif v is not None:
                    f.attrs[k] = v
            f.attrs["iterations_completed"] = len(self.rows)
            f[rf.CONFIG] = self.config_text
            f[rf.RIG] = self.rig_text
            s = f.create_group(rf.SUMMARY, track_order=True)   # no NeXus class: NXroot holds entries only
            for k in rf.SUMMARY_KEYS:
                dt = int if k in rf.INT_SUMMARY_KEYS else float
                s[k] = np.array([r.get(k, 0) for r in self.rows], dtype=dt)
                _labelled(s[k], *units[k])
            for k in extra_metric_keys(self.rows):
                s[k] = np.array([r.get(k, np.nan) for r in self.rows], dtype=float)
                _labelled(s[k], *rf.declared_units(k, self.law_units))
            g = f.create_group(rf.ITERATIONS, track_order=True)
            for r in self.rows:
                name = rf.iteration_name(r["iteration"])
                g[name] = h5py.ExternalLink(f"{self.dir.name}/{name}.h5", "/")
            self._nexus_entry(f)

        # The iteration file's rename was made durable (folder flushed) before this rename, so
        # the index never links a file that a power loss could take away. A "running" index
        # after the first iteration skips the folder flush: after a power loss it may show
        # the previous iteration's index - still consistent, and the newer iteration file is
        # on disk for resume. The first index and the final one are flushed with the folder.
        final = status != "running" or ended
        if final:
            self._check_files()
        if final and self._unsynced:
            self._flush_unsynced()      # every iteration file on disk before the index says the run ended
        self._write(self.path, fill, sync_dir=not interim,
                    sync=self.sync == "iteration" or (final and self.sync == "end"))
        self._index_written = time.monotonic()

    def _nexus_entry(self, f):
        """The index's NXentry: the convergence curve as its default plot, the config as an NXnote,
        the rig as an NXinstrument with its profile as an NXnote (hard links to the datasets)."""
        entry = _nx_group(f, rf.ENTRY, "NXentry", default=rf.CONVERGENCE)
        entry["title"] = str(self.meta.get("name", self.path.stem))
        for field, key in (("start_time", "started_utc"), ("end_time", "ended_utc")):
            if self.meta.get(key):
                entry[field] = str(self.meta[key])
        s = f[rf.SUMMARY]
        conv = _nx_group(entry, rf.CONVERGENCE, "NXdata", signal=rf.CONVERGENCE_SIGNAL, axes=rf.CONVERGENCE_AXIS,
                         auxiliary_signals=["max_um"], **{f"{rf.CONVERGENCE_AXIS}_indices": 0})
        for k in (rf.CONVERGENCE_SIGNAL, rf.CONVERGENCE_AXIS, "max_um"):
            _nx_link(conv, k, s[k], f"/{rf.ENTRY}/{rf.CONVERGENCE}/{k}")
        note = _nx_group(entry, rf.CONFIG_NOTE, "NXnote")
        note["type"] = rf.YAML_TYPE
        note["description"] = "the resolved config of the run"
        _nx_link(note, "data", f[rf.CONFIG], f"/{rf.ENTRY}/{rf.CONFIG_NOTE}/data")
        inst = _nx_group(entry, rf.INSTRUMENT, "NXinstrument")
        inst["name"] = str(self.meta.get("rig_name", ""))
        prof = _nx_group(inst, rf.PROFILE_NOTE, "NXnote")
        prof["type"] = rf.YAML_TYPE
        prof["description"] = "the rig profile"
        _nx_link(prof, "data", f[rf.RIG], f"/{rf.ENTRY}/{rf.INSTRUMENT}/{rf.PROFILE_NOTE}/data")

    def _write(self, final: Path, fill, **kw):
        """:func:`_atomic_h5` into this writer's own run only (see :meth:`_check_own`)."""
        self._check_own()
        try:
            _atomic_h5(final, fill, **kw)
        except EnvironmentProblem:
            self._check_own()           # a write that failed because the run was removed says so
            raise

    def _check_files(self):
        """Raise :class:`RunRemoved` when iteration files this writer committed are gone."""
        gone = [r["iteration"] for r in self.rows if not rf.iteration_path(self.path, r["iteration"]).exists()]
        if gone:
            raise RunRemoved(f"{len(gone)} iteration files of {self.path} were removed while this process "
                             f"was writing it ({rf.iteration_name(gone[0])}.h5 first); the run is incomplete")

    def _flush_unsynced(self):
        for p in self._unsynced:
            _fsync_path(p)
        _fsync_path(self.dir)
        self._unsynced = []


def _remove_run(path: Path):
    """Remove the run ``path`` (index and folder), holding its lock meanwhile: a run whose
    writer is alive is refused (:class:`IlcrunError`, naming the writer's process id)."""
    import shutil

    d = iteration_dir(path)
    try:
        fh = open(rf.lock_path(path), "r")
    except FileNotFoundError:
        fh = None                       # no lock file: no writer ever held this folder
    except OSError as exc:
        if d.is_dir():
            raise EnvironmentProblem(f"cannot remove the existing run {path}: {exc.strerror or exc}") from None
        fh = None                       # no folder (or not a folder): nothing to lock
    try:
        if fh is not None:
            if not _take_lock(fh):
                raise IlcrunError(f"{path} is being written by {_writer_name(path)}: "
                                  f"--force overwrites only a run whose writer has stopped") from None
        if path.exists():
            path.unlink()
        if d.is_dir():
            shutil.rmtree(d)
        elif d.exists():
            d.unlink()
    except OSError as exc:
        raise EnvironmentProblem(f"cannot remove the existing run {path}: {exc.strerror or exc}") from None
    finally:
        if fh is not None:
            fh.close()


def _take_lock(fh) -> bool:
    """Take the exclusive lock of the open lock file ``fh``; False when a writer holds it.

    A reader holds the lock shared for the instant it tests it (:func:`ilcrun.runfile.lock_held`),
    so a refusal is retried :data:`LOCK_TRIES` times, 1 ms apart; a writer holds it for its
    whole run, so it still holds it after these tries."""
    for attempt in range(LOCK_TRIES):
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return True
        except BlockingIOError:
            if attempt + 1 < LOCK_TRIES:
                time.sleep(0.001)
        except OSError:
            return False
    return False


def _writer_name(path) -> str:
    """'process 1234' from the run's lock file, or 'another process' when it names none."""
    pid = rf.lock_pid(path)
    return f"process {pid}" if pid is not None else "another process"


def _process_alive(temp_name: str) -> bool:
    """Whether the process that made the temporary run folder ``.NAME.h5.d.PID-XXXX.tmp`` still runs
    (it may be about to lock it); a name without a PID: no."""
    pid = temp_name[:-len(".tmp")].rpartition(".")[2].partition("-")[0]
    if not pid.isdigit():
        return False
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except OSError:                 # exists, owned by someone else
        return True
    return True


def _remove_folder(d: Path):
    """Remove a folder this process made (best effort: it holds nothing of value)."""
    import shutil

    shutil.rmtree(d, ignore_errors=True)


def _never_started(d: Path) -> bool:
    """A run folder holding nothing but its lock (and temporary files), whose writer is gone."""
    try:
        names = [n for n in os.listdir(d) if n != rf.LOCK_NAME and not n.endswith(".tmp")]
    except OSError:
        return False
    return not names and not writer_alive(d.with_name(d.name[:-2]))
