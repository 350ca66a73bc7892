"""The workflows on runs of the outside simulator (``tools/outside_sim.py``): machines
unlike the twin.

The default fuse on machine 1's run 2 (moves with random dwells, an anti-alias filter's delay
in the accelerometer, a 28.5 Hz drive, an encoder 1.18 ms late with no latency metadata):
auto's Occam step used to drop the drive and the latency it had tuned (their held-out error
was within its 2.25× margin of the rigid model's), which left 40.6 µm of error and a σ that
held 80.8 % of it. The margin now applies only to collinear motion (one sinusoid), and the
tuned model stays: 9.2 µm, 99.9 % (docs/fusion.md, "An outside simulator").

``tune`` on machine 15's calibration run (2 kHz accelerometer and encoder, 1.41 ms late): one
restart of its reference search lowered the error from 10.48 to 9.38 µm and was still moving
at 605 passes, so ``tune`` refused to write; a second restart settles it (9.37 µm). Its
run 3 has its 0.2 s dropout in a 0.28 m/s move, and the calibrated acceleration state lags
the accelerometer by 18 ms: that coast reached 15 mm with a σ of 2.1 mm (805.6 µm of run
error, 0.8 % coverage), until the filter learned to see the lag in its accelerometer
innovations and follow the samples (docs/fusion.md, "Coasting through a fast move"): 112.4
µm, 80.3 %. The velocity error built before the test fires still coasts 2.2 mm.

``tune`` on machine 18 (14.2 µm of play on the encoder's side, 1 µm of thermal growth): the
play's sign is measured, so the calibration no longer discards it; the held-out run's error
went 7.3 → 5.2 µm and its σ's coverage 81.7 → 93.7 %.

``tune`` on machine 27 (250 Hz encoder, noisy 5 kHz accelerometer): the reference search
used to end at a configuration whose prediction lost definiteness after every fix, so the
filter restarted at each one and 99.98 % of its estimates were uninitialised; the error,
which leaves those out, read 0.51 µm and 100 % coverage for 104 µm against the truth, and the
held-out runs gave 66–81 µm, worse than the paper's filter. Such a pass is no longer scored.
"""

from __future__ import annotations

import functools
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


@functools.cache
def _machine15_calibration() -> strut_kf.ConfigDict:
    """``tune`` on machine 15's calibration run (about 40 s: two tests share it)."""
    return strut_kf.tune(outside_sim.simulate(outside_sim.machine(15), 1501, laser=True))


def test_tune_settles_where_one_restart_of_its_search_is_not_enough() -> None:
    machine = outside_sim.machine(15)
    cfg = _machine15_calibration()
    record = cfg["calibration"]
    assert record["converged"] is True
    assert record["evaluations"] > 605, record["evaluations"]
    assert record["position_std_m"] < 10e-6, record["position_std_m"]
    run = outside_sim.simulate(machine, 1502)
    std_um, covered, n = outside_sim.score(strut_kf.fuse(run, config=cfg), run)
    paper_um, _, _ = outside_sim.score(strut_kf.fuse(run, config="paper"), run)
    assert std_um < 0.5 * paper_um, (std_um, paper_um)
    assert covered / n >= 0.9, covered / n


def test_a_calibrated_coast_through_a_fast_move_stays_covered() -> None:
    machine = outside_sim.machine(15)
    cfg = _machine15_calibration()
    run = outside_sim.simulate(machine, 1503)
    std_um, covered, n = outside_sim.score(strut_kf.fuse(run, config=cfg), run)
    paper_um, _, _ = outside_sim.score(strut_kf.fuse(run, config="paper"), run)
    # 805.6 µm and 0.8 % before the coast test, 112.4 µm and 80.3 % with it; the paper's
    # filter 190.4 µm.
    assert std_um < paper_um, (std_um, paper_um)
    assert std_um < 150.0, std_um
    assert covered / n >= 0.75, covered / n


def test_tune_measures_a_play_on_the_encoders_side_and_the_held_out_run_gains() -> None:
    machine = outside_sim.machine(18)
    play_m = machine["play"]
    cfg = strut_kf.tune(outside_sim.simulate(machine, 1801, laser=True))
    # The encoder trails the strut: a negative backlash_m, within 15 % of the simulated play.
    assert -1.15 * play_m < cfg["backlash_m"] < -0.85 * play_m, (cfg["backlash_m"], play_m)
    run = outside_sim.simulate(machine, 1802)
    std_um, covered, n = outside_sim.score(strut_kf.fuse(run, config=cfg), run)
    without = dict(cfg, backlash_m=0.0)
    std0_um, covered0, _ = outside_sim.score(strut_kf.fuse(run, config=without), run)
    assert std_um < 0.85 * std0_um, (std_um, std0_um)
    assert covered / n >= 0.9, covered / n
    assert covered > covered0, (covered, covered0)


def test_tune_does_not_score_a_filter_that_restarts_at_every_fix() -> None:
    machine = outside_sim.machine(27)
    cal = outside_sim.simulate(machine, 2701, laser=True)
    cfg = strut_kf.tune(cal)
    fused = strut_kf.fuse(cal, config=cfg)
    uninitialised = sum(1 for f in fused.estimates["flags"] if f & 64)
    assert uninitialised < 0.01 * len(fused.estimates["flags"]), uninitialised
    # The error tune reports is the one the truth shows, within 2×.
    cal_um, _, _ = outside_sim.score(fused, cal)
    reported_um = cfg["calibration"]["position_std_m"] * 1e6
    assert 0.5 * cal_um < reported_um < 2.0 * cal_um, (reported_um, cal_um)
    run = outside_sim.simulate(machine, 2702)
    std_um, covered, n = outside_sim.score(strut_kf.fuse(run, config=cfg), run)
    paper_um, _, _ = outside_sim.score(strut_kf.fuse(run, config="paper"), run)
    assert std_um < 0.5 * paper_um, (std_um, paper_um)
    assert covered / n >= 0.9, covered / n
