"""The progress line of long commands, read from a pseudo-terminal as a person would see it.

On a terminal (stderr a TTY) a command draws one line that tqdm redraws in place: carriage
returns, no newline per iteration, a count like 400/400, a rate and elapsed<remaining.
Off a terminal, and with --quiet, nothing but the summary is printed.
"""

import fcntl
import json
import os
import re
import select
import struct
import subprocess
import sys
import termios
import tty

import pytest

from conftest import ROOT

# A cheap 400-iteration run: one 50 ms cycle per trial on Lee's 12-bit rig, no divergence stop
# (the line is the same at 1,500 iterations, only longer to watch).
LONG = ["--set", "iterations=399", "--set", "trajectory.cycles=1", "--set", "trajectory.frequency_hz=20",
        "--set", "watchdog.rise_over_best=null", "--set", "watchdog.rise_over_initial=null"]

TINY_SWEEP = """\
name: tiny
base:
  seed: 3
  rig: lee2008-12bit
  trajectory: {kind: sine, frequency_hz: 20, stroke_um: 32, cycles: 1}
  iterations: 3
  controller: {law: scilc, learning_gain: -5, feedback_gain: -5, filter: {kind: bsn, half_width: 4}}
grid:
  controller.filter.half_width: [3, 4, 5]
"""

RATE = re.compile(r"\d+(\.\d+)?(it|point)/s|\d+(\.\d+)?s/(it|point)")
TIMES = re.compile(r"\[\d\d:\d\d<\d\d:\d\d")      # [elapsed<remaining


def _env():
    return dict(os.environ, PYTHONPATH=str(ROOT), COLUMNS="", LINES="")


def on_terminal(args, cwd, *, stdout_pipe=False, size=(40, 120)):
    """Run ``python -m ilcrun ARGS`` with stderr (and stdout, unless ``stdout_pipe``) on a
    pseudo-terminal of ``size`` (rows, columns; None: a terminal that reports no size).
    Returns (exit code, what the terminal received, stdout if piped)."""
    master, slave = os.openpty()
    tty.setraw(slave)                      # no \n -> \r\n translation: the bytes as the program wrote them
    if size is not None:
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", size[0], size[1], 0, 0))
    proc = subprocess.Popen([sys.executable, "-m", "ilcrun", *map(str, args)], cwd=cwd, env=_env(),
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE if stdout_pipe else slave,
                            stderr=slave, close_fds=True)
    os.close(slave)
    chunks, piped = [], []
    streams = {master: chunks, **({proc.stdout.fileno(): piped} if stdout_pipe else {})}
    try:
        while streams:
            ready, _, _ = select.select(list(streams), [], [], 60)
            if not ready:
                proc.kill()
                pytest.fail("the command wrote nothing for 60 s")
            for fd in ready:
                try:
                    data = os.read(fd, 65536)
                except OSError:              # EIO: every writer of the terminal has closed it
                    data = b""
                if data:
                    streams[fd].append(data)
                else:
                    del streams[fd]
    finally:
        proc.wait(timeout=60)
        os.close(master)
        if stdout_pipe:
            proc.stdout.close()
    return proc.returncode, b"".join(chunks).decode(), b"".join(piped).decode()


def off_terminal(args, cwd):
    """Run ``python -m ilcrun ARGS`` with stdout and stderr on pipes: (exit code, stdout, stderr)."""
    out = subprocess.run([sys.executable, "-m", "ilcrun", *map(str, args)], cwd=cwd, env=_env(),
                         stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=300)
    return out.returncode, out.stdout, out.stderr


def redraws(text):
    """The carriage returns that are not the end of a line: tqdm's redraws of its line."""
    return len(re.findall(r"\r(?!\n)", text))


def progress_part(text, first_summary_line):
    head, sep, _ = text.partition(first_summary_line)
    assert sep, text[-2000:]
    return head


def test_a_400_iteration_experiment_shows_one_updating_line_with_rate_and_eta(tmp_path):
    code, text, _ = on_terminal(["experiment", "lee2008-scilc-bsn", *LONG, "--out", tmp_path / "long.h5"], tmp_path)
    assert code == 0, text[-2000:]
    bar = progress_part(text, "run      ")
    assert bar.count("\n") == 1 and bar.endswith("\n")      # one line, ended once before the summary
    assert 2 <= redraws(bar) < 400                            # redrawn in place, not once per iteration
    last = bar.rstrip("\n").split("\r")[-1]                  # what the line shows at the end
    assert "400/400" in last and "100%" in last
    assert RATE.search(last) and TIMES.search(last)
    assert re.search(r"RMS \d+\.\d{3} %", last)
    assert "iterations 400 of 400" in text                    # the summary follows


def test_off_a_terminal_and_with_quiet_only_the_summary_is_printed(tmp_path):
    args = ["experiment", "lee2008-scilc-bsn", "--set", "iterations=4", "--out", tmp_path / "a.h5"]
    code, out, err = off_terminal(args, tmp_path)
    assert code == 0 and err == ""
    assert out.startswith("run      ") and "iterations 5 of 5" in out
    code, text, _ = on_terminal([*args, "--force", "--quiet"], tmp_path)
    assert code == 0
    assert redraws(text) == 0 and not RATE.search(text)
    # the same summary, nothing else (but a colour reset some libraries write to a terminal at exit)
    assert text.replace("\r\n", "\n").replace("\x1b[0m", "") == out


def test_json_on_a_terminal_keeps_stdout_clean_json(tmp_path):
    args = ["experiment", "lee2008-scilc-bsn", "--set", "iterations=9", "--out", tmp_path / "a.h5", "--json"]
    code, text, out = on_terminal(args, tmp_path, stdout_pipe=True)
    assert code == 0
    assert json.loads(out)["iterations"] == 10
    assert "10/10" in text and RATE.search(text)   # the line went to the terminal (stderr)


def test_a_terminal_that_reports_no_size_still_gets_the_line(tmp_path):
    args = ["experiment", "lee2008-scilc-bsn", "--set", "iterations=9", "--out", tmp_path / "a.h5"]
    code, text, _ = on_terminal(args, tmp_path, size=None)
    assert code == 0
    assert "10/10" in progress_part(text, "run      ")


def test_a_sweep_shows_one_line_over_its_points(tmp_path):
    (tmp_path / "tiny.yaml").write_text(TINY_SWEEP)
    args = ["sweep", tmp_path / "tiny.yaml", "--out", tmp_path / "sw"]
    code, text, _ = on_terminal(args, tmp_path)
    assert code == 0, text[-2000:]
    bar = progress_part(text, "#  half_width")          # the table starts with its header
    assert bar.count("\n") == 1
    last = bar.rstrip("\n").split("\r")[-1]
    assert "3/3" in last and RATE.search(last) and TIMES.search(last)
    assert "completed 3" in last              # the statuses so far
    # run again: every point is complete, the line starts (and stays) at 3/3
    code, text, _ = on_terminal(args, tmp_path)
    assert code == 0 and "3/3" in progress_part(text, "#  half_width") and "0/3" not in text


def test_a_sweep_off_a_terminal_prints_no_bar(tmp_path):
    (tmp_path / "tiny.yaml").write_text(TINY_SWEEP)
    code, out, err = off_terminal(["sweep", tmp_path / "tiny.yaml", "--out", tmp_path / "sw"], tmp_path)
    assert code == 0 and err == ""
    assert "\r" not in out and not RATE.search(out)
    assert "points   3 completed" in out


def test_run_sweep_reports_before_the_first_point_then_after_each(tmp_path):
    from ilcrun.sweep import load_sweep, run_sweep

    (tmp_path / "tiny.yaml").write_text(TINY_SWEEP)
    calls = []
    run_sweep(load_sweep(tmp_path / "tiny.yaml"), tmp_path / "sw", progress=lambda d, n, row: calls.append(
        (d, n, None if row is None else row["status"])))
    assert calls == [(0, 3, None), (1, 3, "completed"), (2, 3, "completed"), (3, 3, "completed")]


# -- the hooks of the public functions that do long work --------------------------------------------

def _recorder():
    calls = []
    return calls, lambda *args: calls.append(args)


def test_bsn_design_reports_every_root_search_and_gives_the_same_design():
    import numpy as np

    from ilcrun.design import LEE2008_PLANT, bsn_design

    calls, hook = _recorder()
    a = np.linspace(0, 1, 7)
    d = bsn_design(LEE2008_PLANT, -5, -5, [3, 4], a_grid=a, progress=hook)
    total = 2 * 2 * a.size
    assert calls == [(k, total) for k in range(1, total + 1)]
    plain = bsn_design(LEE2008_PLANT, -5, -5, [3, 4], a_grid=a)
    assert np.array_equal(d.f_b, plain.f_b) and np.array_equal(d.f_c, plain.f_c)


def test_ltv_condition_reports_each_power_iteration_with_its_estimate():
    import numpy as np

    from ilcrun.design import FENG2017_FEEDBACK, FENG2017_FS_HZ, FENG2017_PLANT, ltv_condition

    calls, hook = _recorder()
    res = ltv_condition(FENG2017_PLANT, FENG2017_FEEDBACK, np.full(600, 120.0), FENG2017_FS_HZ, trim=50,
                        n_iter=40, progress=hook)
    assert [c[0] for c in calls] == list(range(1, res.iterations + 1))
    assert all(c[1] == 40 for c in calls)
    assert [c[2] for c in calls] == res.history


def test_wigner_ville_reports_its_columns_and_gives_the_same_distribution():
    import numpy as np

    from ilcrun.analysis import wigner_ville

    x = np.random.default_rng(0).standard_normal(3000)
    times = np.arange(0, 3000, 2)
    calls, hook = _recorder()
    tfr, _, _ = wigner_ville(x, 1000.0, kind="spwvd", n_freq=512, times=times, progress=hook)
    done = [c[0] for c in calls]
    assert done == sorted(set(done)) and done[-1] == times.size and all(c[1] == times.size for c in calls)
    assert np.array_equal(tfr, wigner_ville(x, 1000.0, kind="spwvd", n_freq=512, times=times)[0])


def test_identify_names_its_steps_in_order(tmp_path):
    from ilcrun.design import identify

    calls, hook = _recorder()
    identify("lee2008-12bit", "3,1", refine=True, duration_s=1.0, progress=hook)
    assert calls == [(0, 4, "excitation run"), (1, 4, "ARX fit"), (2, 4, "output-error refinement"),
                     (3, 4, "frequency response"), (4, 4, "done")]


def test_dwt_locations_reports_each_iteration(tmp_path):
    from ilcrun import load_config, run_experiment
    from ilcrun.analysis import dwt_locations

    cfg = load_config("lee2008-scilc-bsn", ["iterations=3"])
    run = run_experiment(cfg, tmp_path / "a.h5").path
    calls, hook = _recorder()
    dwt_locations(run, [0, 1, 2, 3], progress=hook)
    assert calls == [(1, 4), (2, 4), (3, 4), (4, 4)]


def test_a_long_bsn_design_shows_its_line_and_json_stays_clean(tmp_path):
    args = ["design", "bsn", "--rig", "lee2008-12bit", "-L", "-5", "-K", "-5", "--half-width", "3", "4",
            "--a-points", "1001", "--no-plots", "--out", tmp_path / "d", "--json"]
    code, text, out = on_terminal(args, tmp_path, stdout_pipe=True)
    assert code == 0, text[-2000:]
    assert json.loads(out)["half_widths"] == [3, 4]
    last = text.rstrip("\n").split("\r")[-1]
    assert "4004/4004" in last and RATE.search(last.replace("root", "it")) and TIMES.search(last)
    assert text.count("\n") == 1


def test_the_line_waits_for_long_work_and_counts_from_its_start(monkeypatch):
    from ilcrun.cli._progress import ProgressLine

    master, slave = os.openpty()
    tty.setraw(slave)
    term = os.fdopen(slave, "w")
    monkeypatch.setattr(sys, "stderr", term)

    def shown():
        term.flush()
        out = b""
        while select.select([master], [], [], 0.2)[0]:
            out += os.read(master, 65536)
        return out.decode()

    try:
        with ProgressLine("short", delay=60.0, start=0) as line:     # work shorter than the delay
            for k in range(1, 11):
                line.update(k, 10)
        assert shown() == ""
        with ProgressLine("resumed") as line:                         # counts from the first call's start
            for i in range(40, 50):
                line.update(i + 1, 50, f"step {i}", start=i)
        text = shown()
        last = text.rstrip("\n").split("\r")[-1]
        assert text.count("\n") == 1 and "50/50" in last and "step 49" in last
        assert re.search(r"\b40/50", text) and not re.search(r"\b[0-9]/50", text)   # from 40, not from 0
        assert line.enabled and line.bar is None                      # closed
    finally:
        term.close()
        os.close(master)
