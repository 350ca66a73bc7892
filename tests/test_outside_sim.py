"""The default fuse on a run of the outside simulator (``tools/outside_sim.py``): a machine
unlike the twin (moves with random dwells, an anti-alias filter's delay in the accelerometer,
a 28.5 Hz drive, an encoder 1.18 ms late with no latency metadata).

On this run auto's Occam step used to drop the drive and the latency it had tuned (their
held-out error was within its 2.25× margin of the rigid model's), which left 40.6 µm of error
and a σ that held 80.8 % of it; the margin now applies only to collinear motion (one
sinusoid), and the tuned model stays: 9.2 µm, 99.9 % (docs/fusion.md, "An outside
simulator").
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import strut_kf

_SPEC = importlib.util.spec_from_file_location(
    "outside_sim", Path(__file__).resolve().parents[1] / "tools" / "outside_sim.py"
)
assert _SPEC is not None and _SPEC.loader is not None
outside_sim = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(outside_sim)


def test_default_fuse_keeps_the_drive_and_latency_it_tuned_on_an_outside_machine() -> None:
    run = outside_sim.simulate(outside_sim.machine(1), 102)
    std_um, covered, n = outside_sim.score(strut_kf.fuse(run), run)
    paper_um, _, _ = outside_sim.score(strut_kf.fuse(run, config="paper"), run)
    assert std_um < 20.0, std_um
    assert std_um < 0.5 * paper_um, (std_um, paper_um)
    assert covered / n >= 0.95, covered / n
