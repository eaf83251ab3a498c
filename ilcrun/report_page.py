"""``ilcrun report``: one self-contained HTML page of one or more runs or sweep folders.

:func:`lab_report` puts on one page what a lab mails or files in its lab book:

* per run: its status and stop reason, the rig (profile name, description, limits),
  the config text, the convergence figure and table (:func:`ilcrun.analyze`), the WVD
  and DWT of the error at the first, best and last iteration (:func:`ilcrun.analyze_wvd`,
  :func:`ilcrun.analyze_dwt`), the law's state after the last iteration, and the design
  checks that apply to its law: for a BSN-filtered SCILC / CITE-ILC the convergence
  bandwidth f_b(a), the cutoff f_c(a) and eq. (35) of Lee et al. 2008
  (:func:`ilcrun.design_bsn`); for an ILC with a zero-phase Q-filter the condition
  ``||Q (1 - L S P)||_inf < 1`` of Feng et al. 2017 eq. (5), and for its LTV Q
  ``sigma_max(Q_LTV (I - L S P)) < 1`` (eq. 27) (:func:`ilcrun.design_q_filter`);
* several runs: a table of the runs side by side and their convergence in one figure
  (:func:`ilcrun.analyze_compare`);
* a sweep folder: the sweep's table and figure (:func:`ilcrun.analyze_sweep`).

The figures are the ones ``ilcrun analyze`` and ``ilcrun design`` draw, written to a
temporary folder and embedded as base64 PNG, so the page needs no other file and no
JavaScript.
"""

from __future__ import annotations

import base64
import html
import math
import os
import tempfile
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from ilcrun.errors import EnvironmentProblem, IlcrunError, RunFileError

__all__ = ["ReportPage", "lab_report", "SECTIONS"]

#: the sections of a run, a comparison and a sweep, by the class their ``<section>`` carries
SECTIONS = {
    "status": "Status",
    "rig": "Rig",
    "config": "Config",
    "convergence": "Convergence",
    "errors": "Error analysis: WVD and DWT",
    "state": "Law state",
    "design": "Design checks",
    "comparison": "Comparison",
    "sweep": "Sweep",
}


@dataclass
class ReportPage:
    """What :func:`lab_report` gives.

    Attributes
    ----------
    path : Path or None
        The HTML file written (None when ``out`` was None).
    html : str
        The page.
    sections : list of (str, str)
        ``(id, title)`` of every section, in page order.
    notes : list of str
        What the page leaves out and why (e.g. a run without completed iterations).
    seconds : float
        Wall time to build the page.
    """

    path: Path | None
    html: str
    sections: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    seconds: float = 0.0


# -- small HTML helpers ---------------------------------------------------------------------------

def _e(x) -> str:
    return html.escape("" if x is None else str(x))


def _num(v, spec=".4g") -> str:
    if v is None:
        return "-"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    try:
        f = float(v)
    except (TypeError, ValueError):
        return str(v)
    return "-" if not math.isfinite(f) else format(f, spec)


def _table(head, rows, cls="") -> str:
    out = [f'<table class="{cls}">' if cls else "<table>", "<thead><tr>"]
    out += [f"<th>{_e(h)}</th>" for h in head]
    out.append("</tr></thead><tbody>")
    for r in rows:
        out.append("<tr>" + "".join(f"<td>{_e(c)}</td>" for c in r) + "</tr>")
    out.append("</tbody></table>")
    return "".join(out)


def _kv(pairs) -> str:
    return ('<table class="kv"><tbody>'
            + "".join(f"<tr><th>{_e(k)}</th><td>{_e('none' if v is None else v)}</td></tr>" for k, v in pairs)
            + "</tbody></table>")


def _pre(text) -> str:
    return f"<pre>{_e(text)}</pre>"


def _img(path, alt) -> str:
    """The PNG at ``path`` as an ``<img>`` with a base64 data URI (nothing for a missing file)."""
    p = Path(path)
    if p.suffix.lower() != ".png" or not p.is_file():
        return ""
    data = base64.b64encode(p.read_bytes()).decode("ascii")
    return f'<figure><img alt="{_e(alt)}" src="data:image/png;base64,{data}"><figcaption>{_e(alt)}</figcaption></figure>'


def _pngs(files) -> list:
    return [Path(f) for f in files if Path(f).suffix.lower() == ".png"]


CSS = """
body { font-family: system-ui, sans-serif; max-width: 72em; margin: 1em auto; padding: 0 1em; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.3em; border-bottom: 1px solid #999; margin-top: 2em; }
h3 { font-size: 1.1em; margin-top: 1.5em; } h4 { font-size: 1em; }
table { border-collapse: collapse; margin: 0.5em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.15em 0.5em; text-align: right; }
table.kv th { text-align: left; background: #f4f4f4; } table.kv td { text-align: left; }
thead th { background: #eee; }
pre { background: #f7f7f7; border: 1px solid #ddd; padding: 0.5em; overflow-x: auto; font-size: 0.85em; }
figure { margin: 0.5em 0; } img { max-width: 100%; height: auto; }
figcaption { font-size: 0.85em; color: #555; }
.note { color: #7a4b00; }
.status-converged, .status-completed { color: #176b17; font-weight: bold; }
.status-diverged, .status-aborted, .status-failed, .status-interrupted { color: #a00; font-weight: bold; }
"""


# -- what the page is made of -------------------------------------------------------------------

class _Page:
    def __init__(self, tmp: Path, wvd_times: int):
        self.tmp = tmp
        self.wvd_times = wvd_times
        self.body: list[str] = []
        self.sections: list[tuple[str, str]] = []
        self.notes: list[str] = []
        self._n = 0

    def fig(self, name: str) -> Path:
        self._n += 1
        return self.tmp / f"{self._n:03d}-{name}.png"

    def section(self, sid: str, kind: str, title: str, content: str, level: int = 3):
        self.sections.append((sid, title))
        self.body.append(f'<section id="{_e(sid)}" class="{_e(kind)}"><h{level}>{_e(title)}</h{level}>'
                         f"{content}</section>")

    def note(self, text: str) -> str:
        self.notes.append(text)
        return f'<p class="note">{_e(text)}</p>'


def _classify(item):
    """``("run", Run)`` or ``("sweep", Path)``; anything else is a one-line :class:`RunFileError`."""
    from ilcrun.reader import Run, open_run

    if isinstance(item, Run):
        return "run", item
    p = Path(item)
    if p.is_dir():
        if not (p / "summary.json").is_file():
            raise RunFileError(f"{p} is a folder without summary.json: neither a run file nor a sweep folder "
                               f"(ilcrun sweep --out writes one)")
        return "sweep", p
    if not p.exists():
        raise RunFileError(f"no run file or sweep folder at {p}")
    return "run", open_run(p)


def _status_html(run) -> str:
    a = run.attrs
    n = len(run.iterations)
    st = run.status
    pairs = [("status", st), ("stop reason", a.get("stop_reason") or "-"),
             ("iterations", f"{n} of {a.get('iterations_planned', '-')} (0 = the initial iteration)"),
             ("law", a.get("law")), ("seed", a.get("seed")),
             ("started (UTC)", a.get("started_utc")), ("ended (UTC)", a.get("ended_utc", "-")),
             ("run file", str(run.path)),
             ("versions", "  ".join(f"{k.split('.', 1)[1]} {v}" for k, v in a.items() if k.startswith("versions.")))]
    return (f'<p>Status: <span class="status-{_e(st)}">{_e(st)}</span>'
            + (f" ({_e(a['stop_reason'])})" if a.get("stop_reason") else "") + "</p>" + _kv(pairs))


def _flatten(d, prefix=""):
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            yield from _flatten(v, key + ".")
        else:
            yield key, v


def _rig_html(run) -> str:
    rig = run.rig or {}
    a = run.attrs
    pairs = [("profile", rig.get("name", a.get("rig_name"))), ("description", rig.get("description", "-")),
             ("driver", rig.get("driver", "-")), ("fs", f"{_num(a.get('fs_hz', rig.get('fs_hz')), 'g')} Hz"),
             ("stroke", f"{_num(a.get('stroke_um', rig.get('stroke_um')), 'g')} um"),
             ("sensor gain", f"{_num(a.get('sensor_gain_v_per_um'), 'g')} {a.get('sensor_units', 'V')} per um"),
             ("noise floor", f"{_num(a.get('noise_floor_um'), '.4g')} um "
                             f"({_num(a.get('noise_floor_pct'), '.3g')} % of stroke)")]
    # the limits section, and the converters' and amplifier's ranges, bits and limits
    limits = [(k, v) for k, v in _flatten(rig) if "limit" in k.split(".")[0]
              or k.rsplit(".", 1)[-1] in ("bits", "range_v", "limits_v", "counts_per_rev")]
    out = _kv(pairs)
    if limits:
        out += "<h4>Limits</h4>" + _kv((k, v if not isinstance(v, list) else " ".join(map(str, v)))
                                       for k, v in limits)
    out += "<details><summary>rig profile as recorded</summary>" + _pre(run.rig_text) + "</details>"
    return out


_CONV_COLS = (("iteration", "iter", "d"), ("rms_um", "RMS um", ".5g"), ("rms_pct", "RMS %", ".4f"),
              ("max_um", "MAX um", ".5g"), ("max_pct", "MAX %", ".4f"), ("clipped", "clipped", "d"),
              ("saturated", "saturated", "d"), ("reference_id", "ref", "d"),
              ("drive_frequency_hz", "drive Hz", "g"))


def _convergence_html(page, run):
    """The convergence figure and table; returns (html, conv dict or None)."""
    from ilcrun.analysis.report import analyze

    rep = analyze(run, figure=page.fig("convergence"))
    conv = rep.numbers
    n = len(conv["iteration"])
    if not n:
        return page.note(f"{run.name}: no completed iteration yet"), None
    best = int(np.nanargmin(conv["rms_pct"])) if np.isfinite(conv["rms_pct"]).any() else n - 1
    out = [f"<p>RMS error: initial {_num(conv['rms_pct'][0], '.4f')} %, final {_num(conv['rms_pct'][-1], '.4f')} %, "
           f"best {_num(conv['rms_pct'][best], '.4f')} % at iteration {int(conv['iteration'][best])} "
           f"(% of the stroke of {_num(conv['stroke_um'], 'g')} um).</p>"]
    out += [_img(p, f"{run.name}: RMS tracking error vs iteration") for p in _pngs(rep.files)]
    rows = [[format(conv[k][i], "d") if spec == "d" else _num(conv[k][i], spec) for k, _, spec in _CONV_COLS]
            for i in range(n)]
    table = _table([h for _, h, _ in _CONV_COLS], rows, "convergence")
    out.append(f"<details{' open' if n <= 60 else ''}><summary>per-iteration table ({n} iterations)</summary>"
               f"{table}</details>")
    return "".join(out), conv


def _picks(run) -> dict:
    """``{iteration: ["first", "best", "last"]}`` of a run with completed iterations (best: least RMS)."""
    s = run.summary
    its = [int(i) for i in s["iteration"]]
    rms = np.asarray(s["rms_pct"], dtype=float)
    best = its[int(np.nanargmin(rms))] if np.isfinite(rms).any() else its[-1]
    picks: dict[int, list] = {}
    for label, k in (("first", its[0]), ("best", best), ("last", its[-1])):
        picks.setdefault(k, []).append(label)
    return picks


def _iteration_figures(page, run) -> dict:
    """The WVD and DWT of the first, best and last iteration: ``{k: (labels, [(name, files, text, error), ...])}``."""
    from ilcrun.analysis.report import analyze_dwt, analyze_wvd

    out = {}
    for k, labels in _picks(run).items():
        figs = []
        for name, call in (("wvd", lambda: analyze_wvd(run, k, max_times=page.wvd_times, figure=page.fig(f"wvd-{k}"))),
                           ("dwt", lambda: analyze_dwt(run, k, figure=page.fig(f"dwt-{k}")))):
            try:
                rep = call()
            except IlcrunError as exc:
                figs.append((name, [], "", str(exc)))
                continue
            figs.append((name, [str(p) for p in rep.files], rep.text, None))
        out[k] = (labels, figs)
    return out


def _errors_html(page, run, figures: dict, sid) -> str:
    out = []
    for k, (labels, figs) in figures.items():
        out.append(f'<div class="iteration" id="{_e(sid)}-it{k}">'
                   f"<h4>Iteration {k} ({' and '.join(labels)})</h4>")
        for name, files, text, error in figs:
            if error:
                out.append(page.note(f"{run.name} iteration {k}: no {name.upper()}: {error}"))
                continue
            out += [_img(p, f"{run.name} iteration {k}: {name.upper()}"
                            + (" modulus maxima" if Path(p).stem.endswith("-maxima") else "")) for p in _pngs(files)]
            out.append(f"<details><summary>{name.upper()} numbers</summary>{_pre(text)}</details>")
        out.append("</div>")
    return "".join(out)


def _state_html(page, run, conv) -> str:
    from ilcrun.analysis.summary import state_text

    k = int(conv["iteration"][-1])
    try:
        st = run.state(k)
    except RunFileError as exc:
        return page.note(str(exc))
    if not st:
        return f"<p>The law {_e(run.attrs.get('law'))} keeps no state.</p>"
    return (f"<p>The state of the law {_e(run.attrs.get('law'))} after iteration {k} "
            "(arrays of more than 12 values: shape and range).</p>"
            + _table(["key", "value"], [[key, state_text(v)] for key, v in st.items()], "state"))


def _design_html(page, run, conv) -> str:
    """The design checks that apply to the run's law, on the rig profile the run recorded."""
    from ilcrun.design import bsn_design, design_model
    from ilcrun.design.plots import plot_convergence_bandwidth, plot_cutoff
    from ilcrun.design.report import design_bsn, design_q_filter

    ctl = (run.config or {}).get("controller") or {}
    law = ctl.get("law")
    filt = ctl.get("filter") or {}
    rig = page.tmp / f"rig-{page._n}.yaml"
    rig.write_text(run.rig_text, encoding="utf-8")
    out, checks = [], 0
    try:
        if law in ("scilc", "cite") and filt.get("kind") == "bsn" and "half_width" in filt:
            checks += 1
            d = page.tmp / f"bsn-{page._n}"
            page._n += 1
            gains, b = (float(ctl["learning_gain"]), float(ctl["feedback_gain"])), int(filt["half_width"])
            # the numbers and their summary; of the plots only f_b(a) and f_c(a) (Lee Figs. 7, 11):
            # the rho(a, f) and H(a, f) panels of every a take longer than the rest of the page
            rep = design_bsn(rig=str(rig), learning_gain=gains[0], feedback_gain=gains[1], half_width=[b],
                             law=law, out_dir=d, no_plots=True)
            design = bsn_design(design_model(rig=str(rig)).tf, *gains, [b],
                                a_grid=np.asarray(rep.data["a_grid"]), law=law,
                                threshold_db=float(rep.data["threshold_db"]))
            out.append("<h4>BSN filter: convergence bandwidth f_b(a), cutoff f_c(a), eq. (35) "
                       "(Lee et al. 2008)</h4>" + _pre(_without_wrote(rep.text)))
            plot_convergence_bandwidth(design, d / "bsn-fb.png")
            plot_cutoff(design, d / "bsn-fc.png")
            out.append(_img(d / "bsn-fb.png", f"BSN B = {b}: convergence bandwidth f_b(a) (eq. 34)"))
            out.append(_img(d / "bsn-fc.png", f"BSN B = {b}: cutoff f_c(a)"))
        if ctl.get("q_cutoff_hz") is not None:
            checks += 1
            d = page.tmp / f"q-{page._n}"
            page._n += 1
            rep = design_q_filter(rig=str(rig), order=int(ctl.get("q_order", 4)),
                                  cutoff_hz=[float(ctl["q_cutoff_hz"])],
                                  no_feedback=not ctl.get("rig_feedback", True), out_dir=d)
            out.append("<h4>Q-filter: ||Q (1 - L S P)||_inf &lt; 1, eq. (5) (Feng et al. 2017)</h4>"
                       + _pre(_without_wrote(rep.text)))
            out += [_img(p, f"Q-filter condition at {ctl['q_cutoff_hz']:g} Hz") for p in _pngs(rep.files)]
        if "omega_l_hz" in ctl and "omega_h_hz" in ctl:
            checks += 1
            st = run.state(int(conv["iteration"][-1]))
            prof = st.get("bandwidth_hz")
            if prof is None or np.size(prof) == 0:
                out.append(page.note(f"{run.name}: the law records no bandwidth profile; no eq. (27) check"))
            else:
                d = page.tmp / f"ltv-{page._n}"
                page._n += 1
                d.mkdir()
                np.save(d / "profile.npy", np.asarray(prof, dtype=float))
                out.append(f"<h4>LTV Q-filter: sigma_max(Q_LTV (I - L S P)) &lt; 1, eq. (27) (Feng et al. 2017), "
                           f"on the bandwidth profile after iteration {int(conv['iteration'][-1])}</h4>"
                           "<p>Over the whole record, then without the first and last samples: at the record "
                           "ends the zero-padded Q cannot cancel the high-frequency gain of the ZPETC, which "
                           "can dominate the whole-record value (see ilcrun.design.ltv_condition).</p>")
                trim = LTV_TRIM if np.size(prof) > 4 * LTV_TRIM else 0
                for t in sorted({0, trim}):
                    sub = d / f"trim{t}"
                    rep = design_q_filter(rig=str(rig), order=int(ctl.get("q_order", 4)),
                                          profile_from=str(d / "profile.npy"), trim=t,
                                          no_feedback=not ctl.get("rig_feedback", True), out_dir=sub)
                    out.append(_pre(("whole record" if t == 0 else f"{t} samples at each end left out") + "\n"
                                    + _without_wrote(rep.text)))
                    out += [_img(p, f"LTV Q-filter condition, trim {t}") for p in _pngs(rep.files)]
    except IlcrunError as exc:
        out.append(page.note(f"{run.name}: design check not made: {exc}"))
    if not checks:
        out.append(f"<p>No design check of this tool applies to the law {_e(law)} "
                   "(BSN design: scilc / cite with a bsn filter; Q-filter conditions: laws with a Q-filter).</p>")
    return "".join(out)


#: samples left out at each record end in the second eq. (27) check of a wavelet LTV Q
LTV_TRIM = 40


def _without_wrote(text: str) -> str:
    """A design summary without its ``wrote ...`` line (the files are temporary)."""
    return "\n".join(line for line in text.splitlines() if not line.startswith("wrote "))


def _run_sections(page, run, k: int):
    sid = f"run{k}"
    page.body.append(f'<article id="{sid}" class="run"><h2>Run {_e(run.name)}</h2>')
    page.sections.append((sid, f"Run {run.name}"))
    page.section(f"{sid}-status", "status", SECTIONS["status"], _status_html(run))
    page.section(f"{sid}-rig", "rig", SECTIONS["rig"], _rig_html(run))
    page.section(f"{sid}-config", "config", SECTIONS["config"],
                 f"<p>The resolved config the run was recorded with.</p>{_pre(run.config_text)}")
    body, conv = _convergence_html(page, run)
    page.section(f"{sid}-convergence", "convergence", SECTIONS["convergence"], body)
    if conv is not None:
        state = _state_html(page, run, conv)
        design = _design_html(page, run, conv)
        page.section(f"{sid}-errors", "errors", SECTIONS["errors"], _errors_html(page, run, _iteration_figures(page, run), sid))
        page.section(f"{sid}-state", "state", SECTIONS["state"], state)
        page.section(f"{sid}-design", "design", SECTIONS["design"], design)
    page.body.append("</article>")


_POINT_COLS = (("status", "status", None), ("iterations", "iters", "d"), ("converged_at", "conv@", "d"),
               ("initial_rms_pct", "initial RMS %", ".4f"), ("best_rms_pct", "best RMS %", ".4f"),
               ("final_rms_pct", "final RMS %", ".4f"), ("final_max_pct", "final MAX %", ".4f"))


def _point_rows(rows, params=()):
    out = []
    for r in rows:
        cells = [str(r["index"]), r["name"]] + [_num((r.get("params") or {}).get(p), "g") for p in params]
        for key, _, spec in _POINT_COLS:
            v = r.get(key)
            cells.append(str(v) if spec is None else ("-" if v is None else _num(v, spec) if spec != "d" else str(v)))
        out.append(cells)
    return out


def _comparison_section(page, runs):
    from ilcrun.analysis.report import analyze_compare

    rep = analyze_compare(runs, figure=page.fig("compare"))
    rows = rep.numbers["rows"]
    head = ["#", "run", *[h for _, h, _ in _POINT_COLS], "stop reason", "law", "rig"]
    body = [cells + [r.attrs.get("stop_reason") or "-", r.attrs.get("law"), r.attrs.get("rig_name")]
            for cells, r in zip(_point_rows(rows), runs)]
    content = (_table(head, body, "comparison")
               + "".join(_img(p, f"{len(runs)} runs: convergence side by side") for p in _pngs(rep.files)))
    page.section("comparison", "comparison", SECTIONS["comparison"], content, level=2)


def _sweep_section(page, d: Path, k: int):
    from ilcrun.analysis.report import analyze_sweep

    rep = analyze_sweep(d, figure=page.fig(f"sweep-{k}"))
    num = rep.numbers
    params = list(num.get("parameters") or [])
    head = ["#", "point", *params, *[h for _, h, _ in _POINT_COLS], "check"]
    body = [cells + [r.get("check") or "-"] for cells, r in zip(_point_rows(num["rows"], params), num["rows"])]
    content = (_kv([("sweep", num.get("name")), ("spec", num.get("spec")), ("folder", str(d)),
                    ("points", len(num["rows"])), ("checks", "; ".join(num.get("checks") or []) or "-")])
               + _table(head, body, "sweep")
               + "".join(_img(p, f"sweep {num.get('name')}") for p in _pngs(rep.files)))
    page.section(f"sweep{k}", "sweep", f"{SECTIONS['sweep']} {num.get('name') or d.name}", content, level=2)


def _check_writable(path: Path) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise EnvironmentProblem(f"cannot write {path}: {exc.strerror or exc}") from None
    if path.is_dir() or not os.access(path.parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise EnvironmentProblem(f"cannot write {path}: " + ("it is a folder" if path.is_dir() else "permission denied"))


def lab_report(runs, out="report.html", title: str | None = None, wvd_times: int = 256) -> ReportPage:
    """One self-contained HTML page of runs and sweep folders (``ilcrun report``).

    Parameters
    ----------
    runs : path, Run, or a sequence of them
        Run files (:func:`ilcrun.open_run`) and sweep folders (what ``ilcrun sweep --out DIR``
        wrote). Each run gets its sections (:data:`SECTIONS`: status, rig, config, convergence,
        errors, state, design); two runs or more also a comparison; each sweep folder its table
        and figure.
    out : path or None
        The HTML file to write (its folder is created); None: write nothing, return the page.
    title : str, optional
        The page title (default: the runs' names).
    wvd_times : int
        Time slices of each time-frequency map (``max_times`` of :func:`ilcrun.analyze_wvd`):
        fewer than ``ilcrun analyze RUN wvd`` computes by default (1024), as many as a page
        figure shows; a record of fewer samples is analysed at every sample.

    Returns
    -------
    ReportPage

    Raises
    ------
    RunFileError
        A path is neither a run file nor a sweep folder, or a run file is damaged (exit 2).
    EnvironmentProblem
        ``out`` cannot be written (exit 3).
    """
    t0 = time.perf_counter()
    items = [runs] if isinstance(runs, (str, os.PathLike)) or not hasattr(runs, "__iter__") else list(runs)
    if not items:
        raise IlcrunError("no run file or sweep folder to report on")
    classified = [_classify(x) for x in items]
    if out is not None:                  # refuse an unwritable page before the work, not after
        _check_writable(Path(out))
    opened = [x for kind, x in classified if kind == "run"]
    sweeps = [x for kind, x in classified if kind == "sweep"]
    names = [r.name for r in opened] + [p.name for p in sweeps]
    title = title or "ilcrun report: " + ", ".join(names)
    with tempfile.TemporaryDirectory(prefix="ilcrun-report-") as tmp:
        page = _Page(Path(tmp), int(wvd_times))
        if len(opened) > 1:
            _comparison_section(page, opened)
        for k, d in enumerate(sweeps):
            _sweep_section(page, d, k)
        for k, run in enumerate(opened):
            _run_sections(page, run, k)
    from ilcrun import __version__

    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")
    toc = "".join(f'<li><a href="#{_e(sid)}">{_e(t)}</a></li>' for sid, t in page.sections
                  if sid == "comparison" or sid.startswith("sweep") or "-" not in sid)
    doc = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
           f"<title>{_e(title)}</title><style>{CSS}</style></head><body>"
           f"<header><h1>{_e(title)}</h1><p>Written {stamp} by ilcrun {_e(__version__)}.</p>"
           f"<nav><ul>{toc}</ul></nav></header><main>{''.join(page.body)}</main></body></html>\n")
    path = None
    if out is not None:
        path = Path(out)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(doc, encoding="utf-8")
        except OSError as exc:
            raise EnvironmentProblem(f"cannot write {path}: {exc.strerror or exc}") from None
    return ReportPage(path, doc, page.sections, page.notes, time.perf_counter() - t0)
