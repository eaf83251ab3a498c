"""The figure functions return their figure and write readable files in the format the extension asks for."""

import subprocess
import sys

import numpy as np
import pytest

from ilcrun.analysis import (
    dwt_details,
    energy_density,
    high_frequency_locations,
    instantaneous_frequency,
    modulus_maximum_curve,
    wigner_ville,
)
from ilcrun.analysis.plots import plot_dwt, plot_modulus_maxima, plot_wvd

FS = 1000.0


def _error(n=512, seed=0):
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    return np.sin(2 * np.pi * 0.02 * k) + 0.2 * np.sin(2 * np.pi * 0.25 * k) + 0.02 * rng.standard_normal(n)


def _wvd_args():
    e = _error()
    tfr, t_s, f_hz = wigner_ville(e, FS, kind="spwvd", time_window=31, freq_window=127,
                                  n_freq=256, times=np.arange(0, e.size, 2))
    return e, tfr, t_s, f_hz, instantaneous_frequency(tfr, f_hz), energy_density(tfr, f_hz)


def test_plot_wvd_png(tmp_path):
    e, tfr, t_s, f_hz, if_hz, eds = _wvd_args()
    out = tmp_path / "wvd.png"
    fig = plot_wvd(e, FS, tfr, t_s, f_hz, if_hz, eds, out, "Error WVD")
    assert fig.get_suptitle() == "Error WVD"
    data = open(out, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


@pytest.mark.parametrize("ext,magic", [("svg", b"<?xml"), ("pdf", b"%PDF")])
def test_format_follows_extension(tmp_path, ext, magic):
    details, _, ranges = dwt_details(_error(), FS, level=4)
    out = tmp_path / f"dwt.{ext}"
    plot_dwt(details, ranges, out, "DWT")
    assert open(out, "rb").read()[: len(magic)] == magic


def test_no_extension_writes_png(tmp_path):
    e = _error()
    curve = modulus_maximum_curve(e, FS)
    loc = high_frequency_locations(e, FS, count=3)
    out = tmp_path / "mm"
    plot_modulus_maxima(curve, loc, out, "MM")
    assert open(out, "rb").read()[:4] == b"\x89PNG"


def test_unknown_extension_raises(tmp_path):
    with pytest.raises(ValueError):
        plot_modulus_maxima(np.ones(10), [], tmp_path / "x.nope")


def test_dwt_panel_labels_carry_sub_bands(tmp_path):
    details, _, ranges = dwt_details(_error(), FS, level=3)
    out = tmp_path / "d.svg"
    plot_dwt(details, ranges, out, "DWT")
    svg = open(out).read()
    assert "62.5-125 Hz" in svg and "250-500 Hz" in svg  # eq. (18) for cD3, cD1


def test_analysis_import_does_not_import_matplotlib():
    code = ("import sys, ilcrun.analysis, ilcrun.analysis.plots; "
            "sys.exit(1 if 'matplotlib' in sys.modules else 0)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0
