"""What an analyst in a notebook meets (issue 21): int64 timestamps, the fuse result object and
pandas in and out, timestamps in the wrong unit refused, one NaN policy, truncated files,
round trips that compare equal, runs of a chosen length."""

from __future__ import annotations

import json
import subprocess
import warnings

import numpy as np
import pytest

import strut_kf
from test_parity import strut

MS = 1_000_000

pd = pytest.importorskip("pandas")  # the optional `pandas` extra (requirements-test.txt has it)


@pytest.fixture(scope="module")
def run() -> strut_kf.Run:
    return strut_kf.simulate("gao2007", seed=5)


@pytest.fixture(scope="module")
def result(run) -> strut_kf.FuseResult:
    return strut_kf.fuse(run, config="paper", smooth=True)


# -- timestamps -------------------------------------------------------------------------------

def test_every_timestamp_output_is_int64_so_differences_are_signed(run, result):
    for t in (run.accel_t_ns, run.encoder_t_ns, run.reference_t_ns, run.truth_t_ns,
              result.estimates["t_ns"], strut_kf.inertial_only(run)["t_ns"]):
        assert t is not None and t.dtype == np.int64
    assert run.accel_t_ns[0] - run.accel_t_ns[1] == -MS


# -- the result object ------------------------------------------------------------------------

def test_fuse_returns_a_result_with_estimates_report_and_the_old_dict_access(result):
    assert isinstance(result, strut_kf.FuseResult)
    est = result.estimates
    n = est["t_ns"].size
    assert n > 1000 and all(np.asarray(v).shape == (n,) for v in est.values())
    assert "smoothed_position_m" in est
    # The report: scalars, counters, configuration (as `strut fuse --json`).
    assert result.report["config"] == "paper"
    assert result.report["counters"] == result.counters
    assert result.counters["accel_samples"] == n
    assert result.config["r_encoder_m2"] == 9e-12
    assert np.isfinite(result.mean_nis) and np.isfinite(result.log_likelihood)
    # Dict-style access, kept for one release, gives the same objects.
    assert result["position_m"] is est["position_m"] or np.array_equal(
        result["position_m"], est["position_m"])
    assert result["report"] == result.report and result["mean_nis"] == result.mean_nis
    assert list(result) == [*est, "log_likelihood", "mean_nis", "counters", "config", "report"]
    assert len(result) == len(list(result)) and "nis" in result and "nope" not in result
    assert result.get("nope", 3) == 3
    with pytest.raises(KeyError):
        result["nope"]
    assert set(result.to_dict()) == set(result)
    assert "FuseResult(" in repr(result)


def test_fuse_takes_the_arrays_by_position_or_by_keyword(run):
    arrays = (run.accel_t_ns, run.accel_mps2, run.encoder_t_ns, run.encoder_position_m)
    a = strut_kf.fuse(*arrays, config="paper")
    b = strut_kf.fuse(accel_t_ns=arrays[0], accel_mps2=arrays[1], encoder_t_ns=arrays[2],
                      encoder_pos_m=arrays[3], config="paper")
    assert a.estimates["position_m"].tobytes() == b.estimates["position_m"].tobytes()
    with pytest.raises(TypeError, match="not both"):
        strut_kf.fuse(run, accel_t_ns=arrays[0])
    with pytest.raises(TypeError, match="needs a Run"):
        strut_kf.fuse()


def test_result_and_plain_dict_both_feed_evaluate_and_write_run(run, result, tmp_path):
    a = strut_kf.evaluate(result, run)
    b = strut_kf.evaluate(result.to_dict(), run)
    assert a == b and a["position"]["n"] > 0
    n = strut_kf.write_run(tmp_path / "with_est.mcap", run, estimates=result)
    assert n == strut_kf.write_run(tmp_path / "with_dict.mcap", run,
                                   estimates=result.estimates)


# -- pandas ---------------------------------------------------------------------------------

def test_result_to_pandas_has_a_timedelta_index_from_the_run_start(run, result):
    df = result.to_pandas()
    assert df.index.dtype == "timedelta64[ns]"
    assert df["t_ns"].dtype == np.int64
    assert df.index[0] == pd.Timedelta(int(result.estimates["t_ns"][0] - run.start_ns), "ns")
    assert df.attrs["start_ns"] == run.start_ns and df.attrs["report"]["config"] == "paper"
    assert list(df.columns) == list(result.estimates)
    np.testing.assert_array_equal(df["position_m"].to_numpy(), result.estimates["position_m"])
    absolute = result.to_pandas(absolute=True)
    assert absolute.index.dtype == "datetime64[ns]"
    assert absolute.index[0].value == int(result.estimates["t_ns"][0])


def test_run_to_pandas_and_back_is_the_same_run(run):
    frames = run.to_pandas()
    assert set(frames) == {"accel", "encoder", "reference", "truth"}
    acc = frames["accel"]
    assert acc.index.dtype == "timedelta64[ns]" and acc["t_ns"].dtype == np.int64
    assert acc.attrs["strut"] == run.strut and acc.attrs["metadata"] == run.metadata
    assert strut_kf.Run.from_pandas(frames) == run
    # From the index alone (no t_ns column), with the start in attrs, and absolute.
    no_t = {k: v.drop(columns="t_ns") for k, v in frames.items()}
    for k in no_t:
        no_t[k].attrs = dict(frames[k].attrs)
    assert strut_kf.Run.from_pandas(no_t) == run
    absolute = {k: v.drop(columns="t_ns") for k, v in run.to_pandas(absolute=True).items()}
    back = strut_kf.Run.from_pandas(absolute["accel"], absolute["encoder"],
                                    absolute["reference"], absolute["truth"],
                                    metadata=run.metadata, strut=run.strut)
    assert back == run


def test_pandas_is_imported_lazily():
    code = ("import sys, strut_kf; assert 'pandas' not in sys.modules; "
            "strut_kf.simulate('ideal', 0); assert 'pandas' not in sys.modules")
    subprocess.run([__import__("sys").executable, "-c", code], check=True, timeout=120)


# -- timestamps in the wrong unit --------------------------------------------------------------

@pytest.mark.parametrize("divisor,unit", [(10**6, "milliseconds"), (10**9, "seconds")])
def test_timestamps_in_another_unit_are_refused_naming_the_unit(run, divisor, unit):
    t = run.accel_t_ns // divisor
    e = run.encoder_t_ns // divisor
    with pytest.raises(strut_kf.InvalidParameterError, match=unit):
        strut_kf.fuse(t, run.accel_mps2, e, run.encoder_position_m, config="paper")
    with pytest.raises(strut_kf.InvalidParameterError, match="median interval"):
        strut_kf.Run.from_arrays(t, run.accel_mps2, e, run.encoder_position_m)


def test_the_error_says_what_the_cli_says(run):
    """The check is the core's (`Run::check_time_unit`) in the one application layer, so
    `strut fuse` refuses such a file with the same message (crates/strut-io/tests/time_unit.rs
    fuses a file stamped in ms through `fuse_path`)."""
    t = run.accel_t_ns // MS
    with pytest.raises(strut_kf.InvalidParameterError,
                       match="checking the run's timestamps: accel timestamps"):
        strut_kf.fuse(t, run.accel_mps2, run.encoder_t_ns // MS, run.encoder_position_m)


# -- one NaN policy ----------------------------------------------------------------------------

def test_from_arrays_marks_nan_samples_invalid_and_the_file_round_trip_keeps_them(tmp_path):
    t = np.arange(2000, dtype=np.int64) * MS
    acc = np.zeros(2000)
    acc[[10, 20]] = [np.nan, np.inf]
    pos = np.zeros(2000)
    pos[30] = np.nan
    run = strut_kf.Run.from_arrays(t, acc, t, pos)
    assert not run.accel_valid[10] and not run.accel_valid[20] and run.accel_valid[11]
    assert not run.encoder_valid[30] and run.encoder_valid[31]
    strut_kf.write_run(tmp_path / "nan.mcap", run)
    back = strut_kf.read_run(tmp_path / "nan.mcap")
    assert back == run
    assert back.accel_mps2[10] == 0.0  # what the file stores for a NaN (JSON has none)
    res = strut_kf.fuse(run, config="paper")
    assert res.counters["accel_invalid"] == 2 and res.counters["encoder_invalid"] == 1


def test_streaming_filter_skips_a_nan_fix_as_it_skips_a_nan_sample():
    f = strut_kf.StrutFusion()
    f.fix_encoder(0, 0.0)
    e = f.step_accel(MS, float("nan"))
    assert e.flags & strut_kf.FLAG_INVALID_INPUT
    assert f.fix_encoder(MS, float("nan")) is None
    assert f.counters["accel_invalid"] == 1 and f.counters["encoder_invalid"] == 1
    assert np.isfinite(f.estimate().position_m)


# -- truncated files ---------------------------------------------------------------------------

def test_read_run_allow_truncated_returns_the_intact_part_with_a_warning(tmp_path):
    run = strut_kf.simulate("gao2007", seed=2, duration_s=30.0)
    good = tmp_path / "good.mcap"
    strut_kf.write_run(good, run, compression="none")
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(strut_kf.RunFileError):
        strut_kf.read_run(cut)
    with pytest.warns(UserWarning, match="intact part"):
        part = strut_kf.read_run(cut, allow_truncated=True)
    assert 0 < part.accel_t_ns.size < run.accel_t_ns.size
    k = part.accel_t_ns.size
    np.testing.assert_array_equal(part.accel_t_ns, run.accel_t_ns[:k])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert strut_kf.read_run(good, allow_truncated=True) == run  # no warning when intact


# -- round trip --------------------------------------------------------------------------------

@pytest.mark.parametrize("preset", strut_kf.presets())
def test_every_preset_survives_the_file_round_trip(preset, tmp_path):
    run = strut_kf.simulate(preset, seed=7)
    path = tmp_path / "run.mcap"
    strut_kf.write_run(path, run)
    assert strut_kf.read_run(path, strut=run.strut) == run


def test_equality_ignores_only_the_values_of_invalid_samples():
    t = np.arange(100, dtype=np.int64) * MS
    acc = np.ones(100)
    a = strut_kf.Run.from_arrays(t, acc, t, acc, accel_valid=np.arange(100) != 5)
    acc2 = acc.copy()
    acc2[5] = 123.0  # an invalid sample's value
    assert strut_kf.Run.from_arrays(t, acc2, t, acc, accel_valid=np.arange(100) != 5) == a
    acc2[6] = 2.0  # a valid one
    assert strut_kf.Run.from_arrays(t, acc2, t, acc, accel_valid=np.arange(100) != 5) != a


# -- runs of a chosen length -------------------------------------------------------------------

def test_simulate_duration_repeats_the_motion_and_matches_the_cli(tmp_path):
    short = strut_kf.simulate("gao2007", seed=4)
    one_cycle_s = float(short.accel_t_ns[-1]) * 1e-9
    long = strut_kf.simulate("gao2007", seed=4, duration_s=3 * one_cycle_s)
    assert long.accel_t_ns[-1] * 1e-9 == pytest.approx(3 * one_cycle_s, abs=0.01)
    # The motion repeats out and back over the same range (truth to a micrometre: thermal
    # growth differs).
    assert long.truth_position_m.max() == pytest.approx(short.truth_position_m.max(), abs=1e-6)
    with pytest.raises(strut_kf.InvalidParameterError, match="shorter than one cycle"):
        strut_kf.simulate("gao2007", duration_s=0.5 * one_cycle_s)
    path = tmp_path / "cli.mcap"
    strut("simulate", "--preset", "gao2007", "--seed", "4", "--duration-s",
          repr(3 * one_cycle_s), "-o", str(path))
    assert strut_kf.read_run(path) == long


def test_fuse_json_report_of_the_cli_still_matches(tmp_path):
    """The CLI's report is what `.report` holds (test_parity compares it key by key)."""
    path = tmp_path / "run.mcap"
    strut("simulate", "--preset", "ideal", "--seed", "1", "-o", str(path))
    out = json.loads(strut("fuse", str(path), "-o", str(tmp_path / "o.mcap"), "--config",
                           "paper", "--json").stdout)
    res = strut_kf.fuse(strut_kf.read_run(path), config="paper")
    assert res.report["counters"] == out["counters"]


# -- progress on long work ---------------------------------------------------------------------

def test_paper_table_reports_progress_to_a_callback_and_a_bar(capsys):
    seen: list[tuple[int, int]] = []
    table = strut_kf.paper_table("gao2007", 3,
                                 progress=lambda done, total: seen.append((done, total)))
    assert sorted(seen) == [(1, 3), (2, 3), (3, 3)]
    quiet = strut_kf.paper_table("gao2007", 3)
    assert str(quiet) == str(table)  # progress changes nothing computed
    pytest.importorskip("tqdm")
    strut_kf.paper_table("gao2007", 2, progress=True)
    assert "2/2" in capsys.readouterr().err


def _passes(seen: list[tuple[int, int]]) -> None:
    """A tuning's updates: planned total > 0, `done` non-decreasing and below the total until
    the one last update, `(total, total)`."""
    assert len(seen) > 10, seen
    total = seen[-1][1]
    assert total > 0 and seen[-1] == (total, total)
    assert all(t == total for _, t in seen)
    dones = [d for d, _ in seen[:-1]]
    assert dones == sorted(dones) and max(dones) < total


def test_tuning_reports_progress_and_changes_nothing(tmp_path, capsys):
    """`progress=` of `tune`, `fuse(config="auto")` and `fuse_file` (issue 21: the first auto
    fuse of a long run took minutes with no output)."""
    run = strut_kf.simulate("inclined_compliant", 3)
    seen: list[tuple[int, int]] = []
    cfg = strut_kf.tune(run, max_evaluations=40, force=True,
                        progress=lambda d, t: seen.append((d, t)))
    _passes(seen)
    assert cfg == strut_kf.tune(run, max_evaluations=40, force=True)  # changes nothing computed

    seen.clear()
    res = strut_kf.fuse(run, progress=lambda d, t: seen.append((d, t)))
    _passes(seen)
    np.testing.assert_array_equal(res.estimates["position_m"],
                                  strut_kf.fuse(run).estimates["position_m"])
    seen.clear()
    strut_kf.fuse(run, config="paper", progress=lambda d, t: seen.append((d, t)))
    assert seen == []  # nothing to tune

    path = tmp_path / "run.mcap"
    strut_kf.write_run(path, run)
    seen.clear()
    rep = strut_kf.fuse_file(path, tmp_path / "o.mcap",
                             progress=lambda d, t: seen.append((d, t)))
    _passes(seen)
    assert rep["config"] == "auto"

    pytest.importorskip("tqdm")
    strut_kf.tune(run, max_evaluations=20, force=True, progress=True)
    err = capsys.readouterr().err
    assert "tune" in err and "pass" in err
