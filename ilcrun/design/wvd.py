"""Signal and disturbance bands of a recorded tracking error, for the BSN choice (Lee 2008 section 7.1.3).

Lee reads Fig. 8 (WVD analysis of one iteration's error): the error energy sits in a
low band (below about 0.08 cycles/sample, reference-driven, learnable) and a high
band (above about 0.15, disturbances). :func:`bands_from_run` does that reading on a
run file: smoothed pseudo WVD of ``e`` of one iteration (:func:`ilcrun.analysis.wigner_ville`),
its energy density spectrum (eq. 38), :func:`ilcrun.analysis.energy_bands`, and then

* ``band_low``  = upper edge of the lowest band (the signal band),
* ``band_high`` = lower edge of the next band (the disturbance band),

both in cycles/sample, for :func:`ilcrun.design.select_half_width`.
"""

from __future__ import annotations

from ilcrun.errors import ConfigError


def bands_from_run(path, iteration: int, threshold: float = 0.02):
    """The bands of iteration ``iteration`` of the run file ``path``, from :func:`ilcrun.analysis.wvd_report`.

    ``(band_low_cps, band_high_cps, bands_hz, lines)``: ``bands_hz`` the list of
    ``(f_lo_hz, f_hi_hz, share)`` of the report's bands, ``band_high_cps`` None when the
    error shows a single band (no separate disturbance band). The SPWVD of the mean-removed error
    (``remove_mean=True``: a DC offset would otherwise show as a spurious band just
    below fs/2, see ``wvd_report``). Each reasoning line also gives the band's share
    of the record's periodogram energy, the report's cross-check.
    """
    from ilcrun.analysis import wvd_report
    from ilcrun.reader import open_run

    run = open_run(path)
    n = len(run.iterations)
    if not 0 <= int(iteration) < n:
        raise ConfigError(f"--iteration {iteration} is not in the run (it holds iterations 0 ... {n - 1})",
                          where=str(path))
    rep = wvd_report(run, int(iteration), kind="spwvd", threshold=threshold, remove_mean=True)
    fs = float(rep["fs_hz"])
    bands = [(b["f_lo_hz"], b["f_hi_hz"], b["share"]) for b in rep["bands"]]
    if not bands:
        raise ConfigError(f"iteration {iteration}: the error's energy density shows no band", where=str(path))
    lines = [f"WVD energy band {k + 1}: {b['f_lo_fs']:.4f} ... {b['f_hi_fs']:.4f} cycles/sample "
             f"({b['f_lo_hz']:.1f} ... {b['f_hi_hz']:.1f} Hz), {100 * b['share']:.1f} % of the error energy "
             f"({100 * b['periodogram_share']:.1f} % of the periodogram)" for k, b in enumerate(rep["bands"])]
    low = bands[0][1] / fs
    high = bands[1][0] / fs if len(bands) > 1 else None
    return low, high, bands, lines
