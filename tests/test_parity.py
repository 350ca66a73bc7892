"""Parity of the two front ends: the same file fused and tuned once through the ``strut`` binary
and once through Python, each with its default arguments, gives identical outputs — estimates
bit for bit, and equal reports. Both call the one application layer (``strut_io::app``), the CLI
streaming the file and Python fusing the run in memory, so this test fails whenever a decision
(configuration, latency, window, fallback, reference gap) is made differently on the two paths.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

import strut_kf

ROOT = Path(__file__).resolve().parents[1]

# Keys of `strut fuse --json` that say where and how long, not what was computed.
NOT_COMPARED = {"input", "output", "messages_written", "error", "tuning_elapsed_s", "elapsed_s",
                "accel_samples_per_s"}


def strut_binary() -> Path:
    """The `strut` binary of this checkout (`cargo test` or `cargo build` leaves it in
    target/debug); built here when it is missing, so the test never skips."""
    exe = Path(os.environ.get("STRUT_BIN", ROOT / "target" / "debug" / "strut"))
    if not exe.exists():
        subprocess.run(["cargo", "build", "--quiet", "-p", "strut-cli"], cwd=ROOT, check=True,
                       timeout=1800)
    assert exe.exists(), exe
    return exe


def strut(*args: str) -> subprocess.CompletedProcess[str]:
    proc = subprocess.run([str(strut_binary()), *args], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    return proc


def written_estimates(path: Path) -> dict[str, np.ndarray]:
    """Every estimate of a fused file, from `/strut/estimate` or `/strut/estimate_block`, read
    with the official Python MCAP reader (JSON floats parse back bit for bit)."""
    cols: dict[str, list[float]] = {"t_ns": [], "position_m": [], "velocity_mps": [],
                                    "sigma_position_m": []}
    with open(path, "rb") as f:
        reader = make_reader(f)
        topics = {c.topic for c in reader.get_summary().channels.values()}
        block = "/strut/estimate_block" in topics
        topic = "/strut/estimate_block" if block else "/strut/estimate"
        for _, _, msg in reader.iter_messages(topics=[topic]):
            m = json.loads(msg.data)
            if block:
                n = len(m["position_m"])
                cols["t_ns"].extend(msg.log_time + m["period_ns"] * i for i in range(n))
                for k in ("position_m", "velocity_mps", "sigma_position_m"):
                    cols[k].extend(m[k])
            else:
                cols["t_ns"].append(msg.log_time)
                for k in ("position_m", "velocity_mps", "sigma_position_m"):
                    cols[k].append(m[k])
    return {k: np.array(v, dtype=np.uint64 if k == "t_ns" else np.float64)
            for k, v in cols.items()}


@pytest.fixture(scope="module", params=["gao2007", "inclined_compliant"])
def run_file(request, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp(request.param) / "run.mcap"
    strut("simulate", "--preset", request.param, "--seed", "11", "-o", str(path))
    return path


def test_fuse_cli_and_python_agree_bit_for_bit(run_file, tmp_path):
    out = tmp_path / "cli.mcap"
    report = json.loads(strut("fuse", str(run_file), "-o", str(out), "--json").stdout)
    py = strut_kf.fuse(strut_kf.read_run(run_file))
    cli = written_estimates(out)
    assert cli["t_ns"].size == py["t_ns"].size > 1000
    for k, v in cli.items():
        assert v.tobytes() == np.ascontiguousarray(py[k]).tobytes(), k
    expected = {k: v for k, v in report.items() if k not in NOT_COMPARED}
    assert expected["config"] == "auto" and expected["tuning"]["method"] == "likelihood"
    assert py["report"] == expected
    # The file API is the same command.
    rep = strut_kf.fuse_file(run_file, tmp_path / "py.mcap")
    assert {k: v for k, v in rep.items() if k not in NOT_COMPARED} == expected
    assert (tmp_path / "py.mcap").read_bytes() == out.read_bytes()


def test_fuse_with_a_tuned_file_agrees_and_tune_writes_the_same_file(run_file, tmp_path):
    cli_cfg, py_cfg = tmp_path / "cli.json", tmp_path / "py.json"
    # Without `--force`: both tunings converge (gao2007 seed 11's search ended on its budget
    # before its restart from the best point was added; it converges in 400 passes now).
    strut("tune", str(run_file), "-o", str(cli_cfg))
    strut_kf.save_config(strut_kf.tune(run_file), py_cfg)
    assert py_cfg.read_text() == cli_cfg.read_text()
    assert strut_kf.load_config(cli_cfg)["calibration"]["method"] == "reference"
    out = tmp_path / "cli.mcap"
    report = json.loads(
        strut("fuse", str(run_file), "-o", str(out), "--config", str(cli_cfg), "--json").stdout)
    py = strut_kf.fuse(strut_kf.read_run(run_file), config=cli_cfg)
    cli = written_estimates(out)
    for k, v in cli.items():
        assert v.tobytes() == np.ascontiguousarray(py[k]).tobytes(), k
    assert py["report"] == {k: v for k, v in report.items() if k not in NOT_COMPARED}


def test_calibrate_writes_the_same_file_and_report(run_file, tmp_path):
    """`strut calibrate` and `strut_kf.calibrate` are one function (`strut_io::app::rest`):
    the same configuration file, byte for byte, and the same report; and a `Run` in memory
    calibrates to the same numbers as its file."""
    cli_cfg, py_cfg = tmp_path / "cli.json", tmp_path / "py.json"
    report = json.loads(strut("calibrate", str(run_file), "-o", str(cli_cfg), "--json").stdout)
    py = strut_kf.calibrate(run_file)
    strut_kf.save_config(py["config"], py_cfg)
    assert py_cfg.read_text() == cli_cfg.read_text()
    assert report.pop("config_file") == str(cli_cfg)
    assert py["report"].pop("config_file") is None
    assert py["report"] == report
    assert report["rest_segments"] >= 1 and report["accel_white_psd_m2ps3"] > 0
    mem = strut_kf.calibrate(strut_kf.read_run(run_file))
    assert mem["config"]["process_noise"] == py["config"]["process_noise"]
    assert mem["config"]["accel_offset_mps2"] == py["config"]["accel_offset_mps2"]
    assert mem["report"]["input"] == strut_kf.read_run(run_file).metadata.get("sim.name", "run")


def test_calibrate_without_rest_is_a_clear_error_in_both(tmp_path):
    """A run that never stands still: both front ends refuse it with the same message."""
    path = tmp_path / "moving.mcap"
    t = np.arange(4000, dtype=np.uint64) * np.uint64(1_000_000)
    ts = t.astype(np.float64) * 1e-9
    enc_t = t[::10]
    run = strut_kf.Run.from_arrays(
        accel_t_ns=t, accel_mps2=-0.01 * np.sin(ts), encoder_t_ns=enc_t,
        encoder_position_m=0.01 * np.sin(enc_t.astype(np.float64) * 1e-9))
    strut_kf.write_run(path, run)
    proc = subprocess.run([str(strut_binary()), "calibrate", str(path)], capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 1
    assert "no segment at rest" in proc.stderr
    with pytest.raises(strut_kf.TooShortError, match="no segment at rest"):
        strut_kf.calibrate(path)
