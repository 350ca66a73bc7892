"""strut_kf.plot: every figure function returns a Figure and writes a non-empty PNG; the demo."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from matplotlib.figure import Figure

import strut_kf
from strut_kf import plot

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def run() -> strut_kf.Run:
    return strut_kf.simulate("gao2007", seed=2)


def check_png(path) -> None:
    data = path.read_bytes()
    assert len(data) > 1000 and data.startswith(PNG)


def test_fig6(run, tmp_path):
    fig = plot.fig6(run, path=tmp_path / "fig6.png")
    assert isinstance(fig, Figure)
    check_png(tmp_path / "fig6.png")


def test_fig7(run, tmp_path):
    fig = plot.fig7(run, path=tmp_path / "fig7.png")
    assert isinstance(fig, Figure) and len(fig.axes[0].lines) == 4
    check_png(tmp_path / "fig7.png")


def test_allan_of_array_and_run(tmp_path):
    rng = np.random.default_rng(0)
    fig = plot.allan(0.3 * rng.standard_normal(20_000), 1000.0, path=tmp_path / "allan.png")
    assert isinstance(fig, Figure)
    check_png(tmp_path / "allan.png")
    assert isinstance(plot.allan(strut_kf.simulate("gao2007", 0, settle_time_s=20.0)), Figure)
    with pytest.raises(TypeError):
        plot.allan(np.zeros(100))


def test_error_histograms(run, tmp_path):
    fig = plot.error_histograms(run, strut_kf.fuse(run), path=tmp_path / "errors.png")
    assert isinstance(fig, Figure)
    check_png(tmp_path / "errors.png")


def test_demo_writes_the_figures(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "strut_kf", "demo", "--seeds", "2", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert "| method |" in proc.stdout
    for name in ("fig6.png", "fig7.png", "allan.png", "errors.png"):
        check_png(tmp_path / name)
