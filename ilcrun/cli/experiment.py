"""ilcrun experiment / validate / schema / drivers."""

from __future__ import annotations

import json
from pathlib import Path

import click
import numpy as np

DEFAULT_EXPERIMENT = "lee2008-scilc-bsn"


def _progress_line(quiet: bool):
    """The progress line of a run on a terminal (stderr), and its ``progress`` callback (None off a terminal)."""
    from ilcrun.cli._progress import ProgressLine

    line = ProgressLine("experiment", unit="it", quiet=quiet)

    def show(i, n, m):
        line.update(i + 1, n, f"RMS {m['rms_pct']:.3f} %  MAX {m['max_pct']:.3f} %", start=i)

    return line, (show if line.enabled else None)


def _series(result, key) -> np.ndarray:
    return np.array([float(r.get(key, np.nan)) for r in result.rows])


def _summary_lines(result) -> list[str]:
    """The summary of a run, from its :class:`~ilcrun.runner.RunResult` (the file is not re-read)."""
    from ilcrun.runfile import extra_metric_keys

    meta = result.meta
    lines = [f"run      {result.path}", f"status   {result.status}" + (f" ({result.stop_reason})"
                                                                    if result.stop_reason else ""),
             f"rig      {meta.get('rig_name', '?')}  law {meta.get('law', '?')}",
             f"iterations {len(result.rows)} of {meta.get('iterations_planned', '?')}"]
    if result.rows:
        s = {k: _series(result, k) for k in ("rms_um", "rms_pct", "max_um", "max_pct")}
        nf = meta.get("noise_floor_pct")
        k = int(s["rms_pct"].argmin())
        lines += [f"RMS      initial {s['rms_um'][0]:.4f} um ({s['rms_pct'][0]:.3f} %)  "
                  f"final {s['rms_um'][-1]:.4f} um ({s['rms_pct'][-1]:.3f} %)  "
                  f"best {s['rms_pct'][k]:.3f} % at iteration {k}",
                  f"MAX      initial {s['max_um'][0]:.4f} um  final {s['max_um'][-1]:.4f} um "
                  f"({s['max_pct'][-1]:.3f} %)"]
        if nf == nf and nf is not None:
            lines.append(f"noise floor {meta.get('noise_floor_um'):.4f} um ({nf:.3f} % of stroke); "
                         f"final/floor = {s['rms_pct'][-1] / nf:.2f}")
        for k in extra_metric_keys(result.rows):
            x = _series(result, k)
            lines.append(f"{k:<8s} initial {x[0]:.6g}  final {x[-1]:.6g}  "
                         f"min {np.nanmin(x) if np.isfinite(x).any() else float('nan'):.6g}")
    return lines


@click.command()
@click.argument("config", required=False, metavar="CONFIG")
@click.option("--out", "-o", type=click.Path(dir_okay=False), help="Run file to write (default runs/NAME.h5).")
@click.option("--set", "overrides", multiple=True, metavar="KEY.PATH=VALUE",
              help="Override a config value, e.g. --set controller.learning_gain=-4 (repeatable).")
@click.option("--force", is_flag=True, help="Overwrite an existing run file.")
@click.option("--resume", type=click.Path(dir_okay=False), metavar="RUN",
              help="Continue an interrupted or aborted run from its last complete iteration.")
@click.option("--quiet", "-q", is_flag=True, help="No progress line (the summary only).")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@click.option("--sync", type=click.Choice(["auto", "iteration", "end", "none"]), default="auto", show_default=True,
              help="When the run's files are flushed to disk: after every iteration (nothing committed is "
                   "lost on a power cut), once at the end, or left to the OS. auto: 'iteration' on hardware, "
                   "'none' on simulated rigs (their runs repeat exactly). A killed process loses at most the "
                   "iteration in flight.")
def experiment(config, out, overrides, force, resume, quiet, as_json, sync):
    """Run the experiment CONFIG and record every iteration in one run file.

    CONFIG is a YAML file or the name of a ready experiment (see 'ilcrun drivers');
    without it the default experiment, lee2008-scilc-bsn, runs. On a terminal one
    progress line (stderr) shows the iterations done, their rate, the time left and
    the last RMS; off a terminal and with --quiet only the summary is printed.
    One Ctrl-C finishes the current iteration and stops with status 'aborted';
    a second stops at once. Either way the run file stays consistent and
    '--resume RUN' continues it.

    \b
    Examples:
      ilcrun experiment configs/lee2008-scilc-bsn.yaml --out runs/scilc.h5
      ilcrun experiment configs/lee2008-scilc-bsn.yaml --set controller.filter.half_width=5
      ilcrun experiment --resume runs/scilc.h5
    """
    from threadpoolctl import threadpool_limits

    from ilcrun.config import load_config
    from ilcrun.errors import IlcrunError
    from ilcrun.experiment import resume_experiment, run_experiment

    threadpool_limits(1, user_api="blas")   # BLAS sums in an order set by its threads: one, on every machine
    line, show = _progress_line(quiet)
    with line:
        if resume:
            if config or overrides:
                raise IlcrunError("--resume takes the run file only (its config is inside it)")
            result = resume_experiment(resume, progress=show, sync=sync)
        else:
            cfg = load_config(config or DEFAULT_EXPERIMENT, overrides)
            out = out or str(Path("runs") / f"{cfg['name']}.h5")
            result = run_experiment(cfg, out, force=force, progress=show, sync=sync)
    if as_json:
        from ilcrun.runfile import extra_metric_keys

        click.echo(json.dumps({"path": str(result.path), "status": result.status, "stop_reason": result.stop_reason,
                               "iterations": len(result.rows),
                               "rms_pct": [float(v) for v in _series(result, "rms_pct")],
                               "max_pct": [float(v) for v in _series(result, "max_pct")],
                               "noise_floor_pct": result.meta.get("noise_floor_pct"),
                               "extra_metrics": {k: [float(v) for v in _series(result, k)]
                                                 for k in extra_metric_keys(result.rows)}},
                              indent=2))
    else:
        click.echo("\n".join(_summary_lines(result)))
    return result.exit_code


@click.command()
@click.argument("config", metavar="CONFIG")
@click.option("--set", "overrides", multiple=True, metavar="KEY.PATH=VALUE", help="Override a config value.")
@click.option("--print", "show", is_flag=True, help="Print the resolved config (all defaults filled).")
def validate(config, overrides, show):
    """Check CONFIG (and its rig profile) without running it. Exit 0 when valid, 2 otherwise."""
    import yaml

    from ilcrun.config import load_config

    from ilcrun.runner import check_experiment

    cfg = load_config(config, overrides)
    check_experiment(cfg)
    if show:
        click.echo(yaml.safe_dump({k: v for k, v in cfg.items() if not k.startswith("_")}, sort_keys=False))
    else:
        click.echo(f"{config}: valid ({cfg['controller']['law']} on {cfg['rig']}, {cfg['iterations'] + 1} iterations)")
    return 0


@click.command()
def schema():
    """Print the JSON Schema of experiment configs (for editor completion).

    \b
    Example (VS Code with the YAML extension): save it and add
      # yaml-language-server: $schema=ilcrun-config.schema.json
    at the top of a config.
    """
    from ilcrun.config import json_schema

    click.echo(json.dumps(json_schema(), indent=2))
    return 0


@click.command()
@click.option("--json", "as_json", is_flag=True, help="Machine-readable output.")
@click.option("--probe", is_flag=True, help="Ask each hardware driver what it finds on this machine (its "
              "devices, or one line saying its runtime is missing); exit 0 either way.")
def drivers(as_json, probe):
    """List registered drivers, built-in rig profiles and ready experiments."""
    if probe:
        from ilcrun.drivers import probe_drivers

        lines = probe_drivers()
        click.echo(json.dumps({"probe": lines}, indent=2) if as_json else "\n".join(lines))
        return 0
    from ilcrun.config import catalog, catalog_text

    cat = catalog()
    click.echo(json.dumps(cat, indent=2) if as_json else catalog_text(cat))
    return 0
