"""Opening run files for reading.

ilcrun reads without HDF5's file locking, so that a run can be read on file systems
without locks and while its experiment still writes (every file is complete when it
appears: iteration files and the index are renamed into place). HDF5 opens a file only
once per process, though, and refuses a second handle whose locking differs: a user who
has the run open through plain ``h5py.File(path)`` (locking on) would otherwise get
"file locking flag values don't match" from ilcrun. :func:`open_read` then takes the
locking that handle has.
"""

from __future__ import annotations

_MISMATCH = "file locking flag values don't match"


def open_read(path):
    """``h5py.File(path, "r")``: without file locking, else with that of a handle this process has open."""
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
