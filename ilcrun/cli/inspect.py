"""ilcrun inspect."""

from __future__ import annotations

import json

import click
import numpy as np


@click.command("inspect")
@click.argument("run", metavar="RUN", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Machine-readable output.")
@click.option("--config", "show_config", is_flag=True, help="Also print the resolved config.")
@click.option("--state", "show_state", is_flag=True,
              help="Also print each iteration's law state: what the law kept and chose after that iteration "
                   "(e.g. fir_lead, hf_locations); arrays of more than 12 values as their shape and range.")
def inspect_cmd(run, as_json, show_config, show_state):
    """Show what the run file RUN holds: status, metadata, per-iteration RMS and MAX.

    Works on a run that is still being written (it shows the iterations completed so far).
    Every iteration file is checked for its presence, HDF5 signature and length (what
    a crash, a full disk or a bad copy leave); missing or damaged ones are reported in
    one line and the exit code is 2. `ilcrun analyze` reads every file whole.
    """
    from ilcrun.errors import RunFileError
    from ilcrun.reader import open_run

    r = open_run(run)
    s = r.summary
    damaged = r.damaged(read=False)     # structural: microseconds per file, not a read of each
    if as_json:
        out = {"path": str(r.path), "status": r.status,
               "attrs": {k: v for k, v in r.attrs.items()},
               "summary": {k: v.tolist() for k, v in s.items()},
               "damaged": [{"iteration": i, "reason": why} for i, why in damaged]}
        good = [i for i in range(len(s["iteration"])) if i not in {d for d, _ in damaged}]
        if good:
            last = r.iterations[good[-1]]
            out["channels"] = {k: {"samples": int(np.size(v)), "min": float(np.min(v)), "max": float(np.max(v))}
                               for k, v in last.channels.items()}
        if show_state:
            out["state"] = [{"iteration": i, "state": {k: _state_json(v) for k, v in r.state(i).items()}}
                            for i in good]
        if show_config:
            try:
                out["config"] = r.config
            except Exception:
                raise RunFileError(f"{r.path}: the stored config cannot be parsed") from None
        click.echo(json.dumps(out, indent=2, default=str))
        if damaged:
            raise RunFileError(_damaged_line(damaged))
        return 0
    a = r.attrs
    click.echo(f"run        {r.path}")
    click.echo(f"name       {a.get('name')}   status {r.status}" + (f" ({a['stop_reason']})" if a.get("stop_reason") else ""))
    click.echo(f"rig        {a.get('rig_name')}   law {a.get('law')}   seed {a.get('seed')}   fs {a.get('fs_hz')} Hz")
    click.echo(f"started    {a.get('started_utc')}   ended {a.get('ended_utc', '-')}")
    click.echo(f"format     {a.get('format')} v{a.get('format_version')}   ilcrun {a.get('versions.ilcrun')}  "
               f"numpy {a.get('versions.numpy')}  scipy {a.get('versions.scipy')}  h5py {a.get('versions.h5py')}")
    click.echo(f"iterations {len(s['iteration'])} of {a.get('iterations_planned')}   "
               f"noise floor {a.get('noise_floor_um', float('nan')):.4f} um ({a.get('noise_floor_pct', float('nan')):.3f} %)")
    if len(s["iteration"]):
        click.echo("  iter      RMS um   RMS %      MAX um   MAX %  clipped  ref")
        for k in range(len(s["iteration"])):
            click.echo(f"  {s['iteration'][k]:4d}  {s['rms_um'][k]:10.4f}  {s['rms_pct'][k]:6.3f}  "
                       f"{s['max_um'][k]:10.4f}  {s['max_pct'][k]:6.3f}  {s['clipped'][k]:7d}  {s['reference_id'][k]:3d}")
    from ilcrun.runfile import extra_metric_keys

    extra = extra_metric_keys([dict.fromkeys(s, 0.0)])
    if extra and len(s["iteration"]):
        click.echo("  extra metrics (law and driver):")
        click.echo("  iter  " + "  ".join(f"{k:>14s}" for k in extra))
        for k in range(len(s["iteration"])):
            click.echo(f"  {s['iteration'][k]:4d}  " + "  ".join(f"{s[x][k]:14.6g}" for x in extra))
    if len(s["iteration"]):
        last = r.iterations[len(s["iteration"]) - 1]
        if last.channels:
            click.echo(f"channels   (iteration {last.index}, units: V for voltages, rad, Hz)")
            for name, v in last.channels.items():
                v = np.asarray(v, dtype=float)
                click.echo(f"  {name:10s} {v.size:8d} samples  min {np.min(v):12.6g}  max {np.max(v):12.6g}")
    if show_state and len(s["iteration"]):
        bad = {d for d, _ in damaged}
        click.echo("state      (law state after each iteration; arrays of more than 12 values: shape and range)")
        for i in range(len(s["iteration"])):
            if i in bad:
                continue
            st = r.state(i)
            click.echo(f"  {i:4d}  " + ("  ".join(f"{k} {_state_text(v)}" for k, v in st.items()) or "-"))
    if show_config:
        click.echo("config:")
        click.echo(r.config_text)
    if damaged:
        raise RunFileError(_damaged_line(damaged))
    return 0


def _state_text(v) -> str:
    a = np.asarray(v)
    if a.dtype.kind in "SUO":
        return str(v.decode() if isinstance(v, bytes) else v)
    if a.size == 1:
        return f"{a.ravel()[0]:.6g}"
    if a.size <= 12:
        return "[" + " ".join(f"{x:.6g}" for x in a.ravel()) + "]"
    return f"{a.shape} {np.min(a):.6g} .. {np.max(a):.6g}"


def _state_json(v):
    a = np.asarray(v)
    if a.dtype.kind in "SUO":
        return str(v.decode() if isinstance(v, bytes) else v)
    if a.size == 1:
        return a.ravel()[0].item()
    if a.size <= 12:
        return a.tolist()
    return {"shape": list(a.shape), "min": float(np.min(a)), "max": float(np.max(a))}


def _damaged_line(damaged) -> str:
    first = damaged[0][1]
    more = f" (and {len(damaged) - 1} more: {', '.join(str(i) for i, _ in damaged[1:6])}" \
           f"{', ...' if len(damaged) > 6 else ''})" if len(damaged) > 1 else ""
    return first + more
