"""strut_kf.plot: every figure function returns a Figure, draws into the caller's axes with
``ax=``, writes a non-empty PNG, and labels what it draws (methods, configuration, units)."""

from __future__ import annotations

import subprocess
import sys

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

import strut_kf  # noqa: E402
from strut_kf import plot  # noqa: E402

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def run() -> strut_kf.Run:
    return strut_kf.simulate("gao2007", seed=2)


def check_png(path) -> None:
    data = path.read_bytes()
    assert len(data) > 1000 and data.startswith(PNG)


def legend_texts(ax) -> list[str]:
    leg = ax.get_legend()
    return [t.get_text() for t in leg.get_texts()] if leg is not None else []


def test_fig6_labels_the_configuration_and_follows_the_reference(run, tmp_path):
    res = strut_kf.fuse(run, config="paper")
    fig = plot.fig6(run, res, path=tmp_path / "fig6.png")
    assert isinstance(fig, Figure)
    check_png(tmp_path / "fig6.png")
    pos, err = fig.axes[:2]
    assert "KF estimate (paper)" in legend_texts(pos) and "laser reference" in legend_texts(pos)
    assert any("±2σ" in t for t in legend_texts(err))
    assert pos.get_ylabel() == "strut extension (mm)" and err.get_ylabel() == "KF − laser (µm)"
    ref_mm = run.reference_position_m * 1e3
    lo, hi = pos.get_ylim()
    assert lo < ref_mm.min() and hi > ref_mm.max() and hi - lo < 1.5 * np.ptp(ref_mm)
    # The error panel's scale is the errors' (a wide ±2σ band must not flatten them), and the
    # title gives the band's size.
    ok = np.isfinite(err_um := strut_kf.reference_errors(
        res.estimates["t_ns"], res.estimates["position_m"], run.reference_t_ns,
        run.reference_position_m) * 1e6)
    lo, hi = err.get_ylim()
    assert hi - lo < 4 * np.ptp(err_um[ok]) and "median reported 2σ" in err.get_title()
    no_raw = plot.fig6(run, res, raw_inertial=False)
    assert "raw inertial" not in legend_texts(no_raw.axes[0])


def test_fig7_styles_apart_and_q0_with_its_unit(run, tmp_path):
    fig = plot.fig7(run, path=tmp_path / "fig7.png")
    check_png(tmp_path / "fig7.png")
    ax = fig.axes[0]
    assert len(ax.lines) == 4
    styles = {(ln.get_color(), ln.get_linestyle()) for ln in ax.lines}
    assert len(styles) == 4
    labels = legend_texts(ax)
    assert "truth" in labels
    assert sum("m²/s⁴" in t and "Q(0)" in t for t in labels) == 3
    assert ax.get_ylabel() == "velocity (mm/s)"


def test_allan_of_an_array_and_of_a_runs_rest_only(tmp_path):
    rng = np.random.default_rng(0)
    fig = plot.allan(0.3 * rng.standard_normal(20_000), 1000.0, path=tmp_path / "allan.png")
    assert isinstance(fig, Figure)
    check_png(tmp_path / "allan.png")
    ax = fig.axes[0]
    assert ax.get_xscale() == "log" and ax.get_xlabel() == "τ (s)"
    assert ax.containers, "error bars"  # errorbar draws an ErrorbarContainer
    moving = strut_kf.simulate("gao2007", 0, settle_time_s=20.0)
    fig = plot.allan(moving)
    assert "at rest" in fig.axes[0].get_title()
    with pytest.raises(TypeError):
        plot.allan(np.zeros(100))


def test_error_histograms_default_forward_against_smoothed_clipped(run, tmp_path):
    fig = plot.error_histograms(run, path=tmp_path / "errors.png")
    check_png(tmp_path / "errors.png")
    ax_p, ax_v = fig.axes[:2]
    labels = legend_texts(ax_p)
    assert any(t.startswith("forward (auto)") for t in labels)
    assert any(t.startswith("RTS-smoothed (auto)") for t in labels)
    assert ax_p.get_xlabel() == "position error against the laser (µm)"
    assert ax_v.get_xlabel() == "velocity error against the truth (mm/s)"
    # The two histograms differ (they used to be the same curve twice).
    outlines = [p.get_xy() for p in ax_p.patches]  # filled and step polygon of each method
    assert len(outlines) == 4 and not np.array_equal(outlines[1], outlines[3])
    fig = plot.error_histograms(run, strut_kf.fuse(run, config="paper"), compare="paper")
    assert any("paper's filter, pre-corrected" in t for t in legend_texts(fig.axes[0]))
    with pytest.raises(ValueError, match="smooth=True"):
        plot.error_histograms(run, strut_kf.fuse(run, config="paper"))


def test_every_plot_draws_into_the_callers_axes(run):
    outer = Figure(figsize=(12, 8))
    axes = outer.subplots(3, 2)
    res = strut_kf.fuse(run, config="paper", smooth=True)
    assert plot.fig6(run, res, ax=axes[0]) is outer
    assert plot.fig7(run, ax=axes[1][0]) is outer
    assert plot.allan(strut_kf.simulate("gao2007", 0, settle_time_s=20.0), ax=axes[1][1]) is outer
    assert plot.error_histograms(run, res, ax=axes[2]) is outer
    assert len(outer.axes) == 6 and all(a.has_data() for a in outer.axes)


def test_demo_writes_the_figures(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "strut_kf", "demo", "--seeds", "2", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert "| method |" in proc.stdout
    for name in ("fig6.png", "fig7.png", "allan.png", "errors.png"):
        check_png(tmp_path / name)
