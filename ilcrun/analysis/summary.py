"""What a run file holds, as ``ilcrun inspect`` shows it: :func:`inspect_run`."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ilcrun.errors import RunFileError

__all__ = ["InspectReport", "inspect_run", "state_text", "state_json"]


@dataclass
class InspectReport:
    """What :func:`inspect_run` gives.

    Attributes
    ----------
    data : dict
        ``path``, ``status``, ``attrs``, ``summary`` (per-iteration lists), ``damaged``
        (``[{iteration, reason}]``), ``channels`` of the last whole iteration
        (``{name: {samples, min, max}}``), and on request ``state`` and ``config``;
        what ``ilcrun inspect --json`` prints.
    text : str
        The table ``ilcrun inspect`` prints.
    damaged : list of (int, str)
        Missing or damaged iteration files: iteration and reason.
    """

    data: dict
    text: str
    damaged: list = field(default_factory=list)

    @property
    def damaged_message(self) -> str | None:
        """One line naming the first damaged iteration file and how many more there are; None when all are whole."""
        from ilcrun.reader import damage_line

        return damage_line(self.damaged)


def state_text(v) -> str:
    """A law-state value in one short cell: text, a number, up to 12 values, or shape and range."""
    a = np.asarray(v)
    if a.dtype.kind in "SUO":
        return str(v.decode() if isinstance(v, bytes) else v)
    if a.size == 1:
        return f"{a.ravel()[0]:.6g}"
    if a.size <= 12:
        return "[" + " ".join(f"{x:.6g}" for x in a.ravel()) + "]"
    return f"{a.shape} {np.min(a):.6g} .. {np.max(a):.6g}"


def state_json(v):
    """A law-state value as JSON: text, a number, a list of up to 12 values, or ``{shape, min, max}``."""
    a = np.asarray(v)
    if a.dtype.kind in "SUO":
        return str(v.decode() if isinstance(v, bytes) else v)
    if a.size == 1:
        return a.ravel()[0].item()
    if a.size <= 12:
        return a.tolist()
    return {"shape": list(a.shape), "min": float(np.min(a)), "max": float(np.max(a))}


def _data(r, s, damaged, config, state) -> dict:
    out = {"path": str(r.path), "status": r.status, "attrs": dict(r.attrs),
           "summary": {k: v.tolist() for k, v in s.items()},
           "damaged": [{"iteration": i, "reason": why} for i, why in damaged]}
    good = [i for i in range(len(s["iteration"])) if i not in {d for d, _ in damaged}]
    if good:
        last = r.iterations[good[-1]]
        out["channels"] = {k: {"samples": int(np.size(v)), "min": float(np.min(v)), "max": float(np.max(v))}
                           for k, v in last.channels.items()}
    if state:
        out["state"] = [{"iteration": i, "state": {k: state_json(v) for k, v in r.state(i).items()}} for i in good]
    if config:
        try:
            out["config"] = r.config
        except Exception:
            raise RunFileError(f"{r.path}: the stored config cannot be parsed") from None
    return out


def _text(r, s, damaged, config, state) -> str:
    from ilcrun.runfile import extra_metric_keys

    a = r.attrs
    n = len(s["iteration"])
    lines = [f"run        {r.path}",
             f"name       {a.get('name')}   status {r.status}" + (f" ({a['stop_reason']})" if a.get("stop_reason") else ""),
             f"rig        {a.get('rig_name')}   law {a.get('law')}   seed {a.get('seed')}   fs {a.get('fs_hz')} Hz",
             f"started    {a.get('started_utc')}   ended {a.get('ended_utc', '-')}",
             f"format     {a.get('format')} v{a.get('format_version')}   ilcrun {a.get('versions.ilcrun')}  "
             f"numpy {a.get('versions.numpy')}  scipy {a.get('versions.scipy')}  h5py {a.get('versions.h5py')}",
             f"iterations {n} of {a.get('iterations_planned')}   "
             f"noise floor {a.get('noise_floor_um', float('nan')):.4f} um ({a.get('noise_floor_pct', float('nan')):.3f} %)"]
    if n:
        lines.append("  iter      RMS um   RMS %      MAX um   MAX %  clipped  ref")
        for k in range(n):
            lines.append(f"  {s['iteration'][k]:4d}  {s['rms_um'][k]:10.4f}  {s['rms_pct'][k]:6.3f}  "
                         f"{s['max_um'][k]:10.4f}  {s['max_pct'][k]:6.3f}  {s['clipped'][k]:7d}  {s['reference_id'][k]:3d}")
    extra = extra_metric_keys([dict.fromkeys(s, 0.0)])
    if extra and n:
        lines.append("  extra metrics (law and driver):")
        lines.append("  iter  " + "  ".join(f"{k:>14s}" for k in extra))
        for k in range(n):
            lines.append(f"  {s['iteration'][k]:4d}  " + "  ".join(f"{s[x][k]:14.6g}" for x in extra))
    if n:
        last = r.iterations[n - 1]
        if last.channels:
            lines.append(f"channels   (iteration {last.index}, units: V for voltages, rad, Hz)")
            for name, v in last.channels.items():
                v = np.asarray(v, dtype=float)
                lines.append(f"  {name:10s} {v.size:8d} samples  min {np.min(v):12.6g}  max {np.max(v):12.6g}")
    if state and n:
        bad = {d for d, _ in damaged}
        lines.append("state      (law state after each iteration; arrays of more than 12 values: shape and range)")
        for i in range(n):
            if i in bad:
                continue
            st = r.state(i)
            lines.append(f"  {i:4d}  " + ("  ".join(f"{k} {state_text(v)}" for k, v in st.items()) or "-"))
    if config:
        lines += ["config:", r.config_text]
    return "\n".join(lines)


def inspect_run(run, config: bool = False, state: bool = False, as_json: bool = False) -> InspectReport:
    """What the run file holds: status, metadata, per-iteration RMS and MAX, channels, law state, config.

    Works on a run still being written (the iterations completed so far). Every
    iteration file is checked for its presence, HDF5 signature and length
    (``Run.damaged(read=False)``), not read whole.

    Parameters
    ----------
    run : Run or path
        The run (:func:`ilcrun.open_run`).
    config : bool
        Also give the resolved config.
    state : bool
        Also give each iteration's law state (what the law kept and chose after it).
    as_json : bool
        Build ``data`` only (``text`` is empty), or ``text`` only (``data`` is empty).

    Returns
    -------
    InspectReport
        Damaged files are listed in ``damaged``, not raised.
    """
    import os

    from ilcrun.reader import open_run

    r = open_run(run) if isinstance(run, (str, os.PathLike)) else run
    s = r.summary
    damaged = r.damaged(read=False)     # structural: microseconds per file, not a read of each
    if as_json:
        return InspectReport(_data(r, s, damaged, config, state), "", damaged)
    return InspectReport({}, _text(r, s, damaged, config, state), damaged)
