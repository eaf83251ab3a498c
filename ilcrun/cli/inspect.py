"""ilcrun inspect: prints what ilcrun.analysis.summary.inspect_run returns."""

from __future__ import annotations

import json

import click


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
    from ilcrun.analysis.summary import inspect_run
    from ilcrun.errors import RunFileError

    rep = inspect_run(run, config=show_config, state=show_state, as_json=as_json)
    click.echo(json.dumps(rep.data, indent=2, default=str) if as_json else rep.text)
    if rep.damaged:
        raise RunFileError(rep.damaged_message)
    return 0
