"""The ilcrun command line: a thin shell over the public Python API.

Commands are imported only when they run, so ``ilcrun --help`` answers fast.
"""

from __future__ import annotations

import errno
import importlib
import sys

import click

from ilcrun import __version__

EXIT_CODES_HELP = """\b
Exit codes:
  0  completed or converged
  1  stopped: diverged, aborted, failed, or a --check that failed
  2  bad input (config, rig profile, run file, arguments), with one line saying what and where
  3  environment: output not writable, disk full"""

COMMANDS = {
    "experiment": ("ilcrun.cli.experiment:experiment", "Run an experiment config; record every iteration."),
    "validate": ("ilcrun.cli.experiment:validate", "Check a config without running it."),
    "schema": ("ilcrun.cli.experiment:schema", "Print the JSON Schema of experiment configs."),
    "drivers": ("ilcrun.cli.experiment:drivers", "List drivers, rig profiles and ready experiments."),
    "inspect": ("ilcrun.cli.inspect:inspect_cmd", "Show what a run file holds."),
    "design": ("ilcrun.cli.design:design", "Design learning filters: BSN half width, Q-filter conditions."),
    "identify": ("ilcrun.cli.design:identify_cmd", "Identify a rig's model from one recorded excitation run."),
    "analyze": ("ilcrun.cli.analyze:analyze", "Convergence, WVD and DWT of errors; compare runs, sweep points."),
    "sweep": ("ilcrun.cli.sweep:sweep", "Run a sweep spec: one run per point, a summary table."),
    "report": ("ilcrun.cli.report:report", "One self-contained HTML page of runs or sweep folders."),
}


class LazyGroup(click.Group):
    def list_commands(self, ctx):
        return list(COMMANDS)

    def get_command(self, ctx, name):
        if name not in COMMANDS:
            return None
        mod, _, attr = COMMANDS[name][0].partition(":")
        return getattr(importlib.import_module(mod), attr)

    def format_commands(self, ctx, formatter):
        rows = [(name, help_) for name, (_, help_) in COMMANDS.items()]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


@click.group(cls=LazyGroup, epilog=EXIT_CODES_HELP, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="ilcrun")
def cli():
    """Iterative learning control experiments on precision-motion rigs.

    \b
    Quick start (simulated 12-bit rig of Lee et al. 2008, no hardware needed):
      ilcrun experiment configs/lee2008-scilc-bsn.yaml --out runs/lee.h5
      ilcrun inspect runs/lee.h5
    """


def main(argv=None):
    """Entry point: runs the CLI, turns user errors into one line and an exit code."""
    from ilcrun.errors import EXIT_ENVIRONMENT, IlcrunError

    try:
        rv = cli.main(args=argv, prog_name="ilcrun", standalone_mode=False)
    except IlcrunError as exc:
        for line in exc.lines():          # one line per mistake (validation reports them all)
            click.echo(f"ilcrun: error: {line}", err=True)
        sys.exit(exc.exit_code)
    except click.exceptions.Abort:
        click.echo("ilcrun: aborted", err=True)
        sys.exit(1)
    except click.UsageError as exc:
        # bad arguments: one line, like every other bad input
        hint = f" (see '{exc.ctx.command_path} --help')" if exc.ctx is not None else ""
        click.echo(f"ilcrun: error: {exc.format_message()}{hint}", err=True)
        sys.exit(exc.exit_code)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except KeyboardInterrupt:
        click.echo("ilcrun: interrupted", err=True)
        sys.exit(1)
    except BrokenPipeError:
        sys.exit(0)
    except OSError as exc:
        if exc.errno not in (errno.ENOSPC, errno.EDQUOT):
            raise
        # a full disk met by a write no command maps itself (an output file, the terminal's redirect)
        where = f" ({exc.filename})" if exc.filename else ""
        click.echo(f"ilcrun: error: disk full: {exc.strerror}{where}", err=True)
        sys.exit(EXIT_ENVIRONMENT)
    sys.exit(rv if isinstance(rv, int) else 0)
