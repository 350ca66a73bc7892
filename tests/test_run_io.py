"""The twin, MCAP I/O and evaluation from Python: simulate, Run, read_run/write_run, fuse(run),
evaluate(estimates, run), paper_table, q_sweep."""

from __future__ import annotations

import numpy as np
import pytest

import strut_kf


@pytest.fixture(scope="module")
def run() -> strut_kf.Run:
    return strut_kf.simulate("gao2007", seed=3)


def bits(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a).tobytes()


STREAMS = (
    "accel_t_ns", "accel_mps2", "accel_valid", "encoder_t_ns", "encoder_position_m",
    "encoder_valid", "reference_t_ns", "reference_position_m", "reference_valid",
    "truth_t_ns", "truth_position_m", "truth_velocity_mps", "truth_accel_mps2",
)


def test_simulate_is_seeded_and_typed(run):
    again = strut_kf.simulate("gao2007", seed=3)
    assert again == run
    assert strut_kf.simulate("gao2007", seed=4) != run
    assert run.strut == "strut"
    assert run.accel_t_ns.dtype == np.int64 and run.accel_valid.dtype == np.bool_
    assert run.accel_mps2.shape == run.accel_t_ns.shape
    assert run.metadata["sim.seed"] == "3"
    assert run.truth_velocity_mps is not None and run.reference_t_ns is not None
    assert "gao2007" in strut_kf.presets()


def test_overrides_change_the_config_and_unknown_keys_raise():
    r = strut_kf.simulate("gao2007", 1, accel_rate_hz=500.0, encoder_latency_s=0.002)
    dt = np.diff(r.accel_t_ns.astype(np.int64))
    assert abs(np.median(dt) - 2_000_000) < 1000
    assert float(r.metadata["encoder.latency_s"]) == 0.002
    with pytest.raises(strut_kf.InvalidParameterError, match="accel_rate_hz"):
        strut_kf.simulate("gao2007", 1, accel_rate=1.0)
    with pytest.raises(strut_kf.InvalidParameterError):
        strut_kf.simulate("no_such_preset")
    with pytest.raises(strut_kf.InvalidParameterError):
        strut_kf.simulate("gao2007", 1, accel_rate_hz=-1.0)


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_mcap_round_trip_is_bit_exact(run, tmp_path, compression):
    path = tmp_path / "run.mcap"
    assert strut_kf.write_run(path, run, compression=compression) > 0
    back = strut_kf.read_run(path)
    assert back == run
    for name in STREAMS:
        assert bits(getattr(back, name)) == bits(getattr(run, name)), name
    assert back.metadata == run.metadata


def test_estimates_are_written(run, tmp_path):
    est = strut_kf.fuse(run)
    path = tmp_path / "est.mcap"
    n_plain = strut_kf.write_run(tmp_path / "plain.mcap", run)
    assert strut_kf.write_run(path, run, estimates=est) == n_plain + est["t_ns"].size
    assert strut_kf.read_run(path) == run


def test_bad_files_raise_strut_errors(tmp_path, run):
    with pytest.raises(strut_kf.RunFileError, match="nope"):
        strut_kf.read_run(tmp_path / "nope.mcap")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all" * 10)
    with pytest.raises(strut_kf.RunFileError):
        strut_kf.read_run(junk)
    (tmp_path / "empty.mcap").write_bytes(b"")
    with pytest.raises(strut_kf.RunFileError):
        strut_kf.read_run(tmp_path / "empty.mcap")
    good = tmp_path / "good.mcap"
    strut_kf.write_run(good, run)
    with pytest.raises(strut_kf.RunFileError, match="strut"):
        strut_kf.read_run(good, strut="leg7")
    truncated = tmp_path / "truncated.mcap"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(strut_kf.StrutError):
        strut_kf.read_run(truncated)
    with pytest.raises(strut_kf.RunFileError):
        strut_kf.write_run(tmp_path / "no_dir" / "x.mcap", run)
    with pytest.raises(strut_kf.InvalidParameterError):
        strut_kf.write_run(good, run, compression="gzip")
    assert issubclass(strut_kf.RunFileError, strut_kf.StrutError)


def test_from_arrays_round_trips(run):
    r = strut_kf.Run.from_arrays(
        run.accel_t_ns, run.accel_mps2, run.encoder_t_ns, run.encoder_position_m,
        accel_valid=run.accel_valid, encoder_valid=run.encoder_valid,
        encoder_count=run.encoder_count,
        reference_t_ns=run.reference_t_ns, reference_position_m=run.reference_position_m,
        reference_valid=run.reference_valid, truth_t_ns=run.truth_t_ns,
        truth_position_m=run.truth_position_m, truth_velocity_mps=run.truth_velocity_mps,
        truth_accel_mps2=run.truth_accel_mps2, metadata=run.metadata,
    )
    assert r == run
    with pytest.raises(strut_kf.ShapeError):
        strut_kf.Run.from_arrays(run.accel_t_ns, run.accel_mps2[:-1], [0], [0.0])
    with pytest.raises(strut_kf.NonMonotonicTimeError):
        strut_kf.Run.from_arrays([0, 2, 1], [0.0] * 3, [0], [0.0])
    with pytest.raises(TypeError):
        strut_kf.Run.from_arrays([0.5], [0.0], [0], [0.0])


def test_fuse_run_equals_the_array_form(run):
    by_run = strut_kf.fuse(run, config="paper", encoder_latency_s=0.0)
    by_arrays = strut_kf.fuse(
        run.accel_t_ns, run.accel_mps2, run.encoder_t_ns, run.encoder_position_m,
        accel_valid=run.accel_valid, encoder_valid=run.encoder_valid, config="paper",
    )
    for k in ("t_ns", "position_m", "velocity_mps", "sigma_position_m"):
        assert bits(by_run[k]) == bits(by_arrays[k]), k
    with pytest.raises(strut_kf.InvalidParameterError):
        strut_kf.fuse(run.accel_t_ns, run.accel_mps2, run.encoder_t_ns,
                      run.encoder_position_m, config="best")
    with pytest.raises(TypeError):
        strut_kf.fuse(run.accel_t_ns, run.accel_mps2)


def test_evaluate_run_reports_position_and_velocity(run):
    est = strut_kf.fuse(run, smooth=True)
    acc = strut_kf.evaluate(est, run)
    # The paper's filter on the twin: tenths of a millimetre against the laser.
    assert 1e-6 < acc["position"]["std"] < 5e-4
    assert acc["velocity"]["n"] == est["t_ns"].size
    sm = strut_kf.evaluate(est, run, smoothed=True)
    assert sm["position"]["std"] != acc["position"]["std"]
    # The array form gives the same position statistics.
    arr = strut_kf.evaluate(est["t_ns"], est["position_m"], run.reference_t_ns,
                            run.reference_position_m, ref_valid=run.reference_valid,
                            max_gap_ns=20_000_000)
    assert arr == acc["position"]
    text = strut_kf.format_table({"paper": acc, "smoothed": sm}, title="t")
    assert "position (mm)" in text and "smoothed" in text and text.startswith("t\n")
    # Without truth: position only.
    no_truth = strut_kf.Run.from_arrays(
        run.accel_t_ns, run.accel_mps2, run.encoder_t_ns, run.encoder_position_m,
        reference_t_ns=run.reference_t_ns, reference_position_m=run.reference_position_m)
    acc2 = strut_kf.evaluate(strut_kf.fuse(no_truth), no_truth)
    assert acc2["velocity"] is None
    assert "velocity" not in strut_kf.format_table(acc2)
    bare = strut_kf.Run.from_arrays(run.accel_t_ns, run.accel_mps2, run.encoder_t_ns,
                                    run.encoder_position_m)
    with pytest.raises(strut_kf.NotFoundError):
        strut_kf.evaluate(strut_kf.fuse(bare), bare)


def test_twin_best_config_beats_the_paper_filter(run):
    pre, (dap, unc) = strut_kf.precorrect(run)
    assert unc > 0 and abs(dap) < 0.1
    paper = strut_kf.evaluate(strut_kf.fuse(pre, config="paper"), run)["position"]["std"]
    best_cfg = strut_kf.twin_best(run)
    assert best_cfg["compliance_s2"] > 0  # every field, the drive's compliance included
    best = strut_kf.evaluate(strut_kf.fuse(pre, config=best_cfg), run)["position"]["std"]
    assert best < paper
    with pytest.raises(strut_kf.InvalidParameterError, match="renamed"):
        strut_kf.fuse(run, config="best")


def test_q_sweep_and_paper_table(run):
    sw = strut_kf.q_sweep(run)
    assert sw["velocity_mps"].shape == (3, sw["t_ns"].size)
    assert list(sw["q0s"]) == [1e4, 1.0, 1e-4]
    table = strut_kf.paper_table("gao2007", 2)
    assert table.seeds == [0, 1] and table.calibration_seed == 1000
    rows = table.rows
    assert len(rows) == 7 and rows[0]["paper_std_mm"] == 40.0
    assert rows[5]["pos_std_mm"]["mean"] < rows[3]["pos_std_mm"]["mean"]
    assert "| method |" in str(table)
    assert table.to_dict()["preset"] == "gao2007"
    with pytest.raises(strut_kf.InvalidParameterError):
        strut_kf.paper_table("nope", 1)
