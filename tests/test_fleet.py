"""``strut_kf.fleet.fuse_many``: a batch of runs on a local thread pool, on a Dask cluster of
threads and on one of processes (loopback only, started and stopped here), each giving what a
serial run gives; broken files in the batch; bad requests; the same summary as the CLI's; and
``import strut_kf`` without the optional ``fleet`` extra."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import distributed  # the optional `fleet` extra, in requirements-test.txt
import pandas as pd
import pytest

import strut_kf
from strut_kf import fleet

ROOT = Path(__file__).resolve().parents[1]

# Dask's start-up may probe the network for the address to report (there is none here) and
# warn about it (shared/design/FACTS.md); that warning says nothing about the runs. Nothing
# else is filtered: any other warning fails the test (pyproject's filterwarnings = error).
pytestmark = pytest.mark.filterwarnings("ignore:Couldn't detect a suitable IP address")

# Columns that say where and how long, not what was computed.
NOT_COMPARED = ["output", "tuning_elapsed_s", "elapsed_s"]
GOOD = ["a/run", "b/run", "c"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> Path:
    """``in/a/run.mcap`` and ``in/b/run.mcap`` (same file name), ``in/c.mcap``, a file cut
    short and a file that is not MCAP."""
    root = tmp_path_factory.mktemp("fleet") / "in"
    for seed, rel in enumerate(["a/run.mcap", "b/run.mcap", "c.mcap"], start=1):
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        strut_kf.write_run(path, strut_kf.simulate("gao2007", seed=seed))
    data = (root / "c.mcap").read_bytes()
    (root / "cut.mcap").write_bytes(data[: len(data) * 3 // 5])
    (root / "foreign.mcap").write_bytes(b"not an MCAP file at all")
    return root


@pytest.fixture(scope="module")
def serial(runs, tmp_path_factory) -> tuple[pd.DataFrame, Path]:
    out = tmp_path_factory.mktemp("serial")
    return fleet.fuse_many(runs, "auto", out, jobs=1), out


def assert_same(df: pd.DataFrame, out: Path, serial: tuple[pd.DataFrame, Path]) -> None:
    """The same rows (less paths and timings) and the same fused files, byte for byte."""
    ref, ref_out = serial
    pd.testing.assert_frame_equal(df.drop(columns=NOT_COMPARED),
                                  ref.drop(columns=NOT_COMPARED))
    for name in GOOD:
        got = (out / f"{name}.fused.mcap").read_bytes()
        assert got == (ref_out / f"{name}.fused.mcap").read_bytes(), name


def test_a_serial_batch_fuses_the_good_runs_and_lists_the_broken(serial):
    df, out = serial
    assert list(df["run"]) == ["a/run", "b/run", "c", "cut", "foreign"]
    status = dict(zip(df["run"], df["status"]))
    assert status == {"a/run": "ok", "b/run": "ok", "c": "ok", "cut": "truncated",
                      "foreign": "failed"}
    ok = df[df["status"] == "ok"]
    assert (ok["config"] == "auto").all()
    assert (ok["accuracy.position_mm.std"] > 0).all() and (ok["nis_mean"] > 0).all()
    assert (ok["counters.fixes"] > 0).all()
    bad = df.set_index("run").loc["foreign"]
    assert "foreign.mcap" in bad["error"] and "MCAP" in bad["error"]
    assert "truncated" in df.set_index("run").loc["cut", "truncated"]
    for name in [*GOOD, "cut"]:
        assert (out / f"{name}.fused.mcap").exists(), name
    for name in [*GOOD, "cut", "foreign"]:
        assert (out / f"{name}.report.json").exists(), name
    with open(out / "summary.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["run"] for r in rows] == list(df["run"])
    assert list(rows[0]) == list(df.columns)


def test_local_threads_give_the_serial_results(runs, serial, tmp_path):
    df = fleet.fuse_many([runs], "auto", tmp_path, jobs=3)
    assert_same(df, tmp_path, serial)


# Thread workers talk in-process (no sockets at all); process workers on loopback only.
@pytest.mark.parametrize("cluster_kwargs", [
    pytest.param({"n_workers": 1, "threads_per_worker": 2, "processes": False}, id="threads"),
    pytest.param({"n_workers": 2, "threads_per_worker": 1, "processes": True,
                  "host": "127.0.0.1"}, id="processes"),
])
def test_a_dask_cluster_gives_the_serial_results(runs, serial, tmp_path, cluster_kwargs):
    # ":0": a free port for the dashboard (None falls back to the configured :8787, which may
    # be taken on a shared machine).
    with distributed.LocalCluster(**cluster_kwargs, dashboard_address=":0") as cluster, \
            distributed.Client(cluster) as client:
        df = fleet.fuse_many(runs, "auto", tmp_path, client)
    assert_same(df, tmp_path, serial)


def test_the_cli_writes_the_same_summary(runs, serial, tmp_path):
    exe = Path(os.environ.get("STRUT_BIN", ROOT / "target" / "debug" / "strut"))
    if not exe.exists():
        subprocess.run(["cargo", "build", "--quiet", "-p", "strut-cli"], cwd=ROOT, check=True,
                       timeout=1800)
    proc = subprocess.run([str(exe), "fuse", str(runs), "-o", f"{tmp_path}/", "--jobs", "2"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 4, proc.stderr
    assert "foreign.mcap" in proc.stderr and "2 of 5 runs" in proc.stderr
    cli = pd.read_csv(tmp_path / "summary.csv")
    py = pd.read_csv(serial[1] / "summary.csv")
    pd.testing.assert_frame_equal(cli.drop(columns=NOT_COMPARED),
                                  py.drop(columns=NOT_COMPARED))
    for name in GOOD:
        got = (tmp_path / f"{name}.fused.mcap").read_bytes()
        assert got == (serial[1] / f"{name}.fused.mcap").read_bytes(), name


def test_bad_requests_are_refused_before_anything_runs(runs, tmp_path):
    with pytest.raises(strut_kf.RunFileError, match="no such file"):
        fleet.fuse_many(tmp_path / "missing.mcap", "paper", tmp_path / "o")
    (tmp_path / "empty").mkdir()
    with pytest.raises(strut_kf.RunFileError, match="no .mcap file"):
        fleet.fuse_many(tmp_path / "empty", "paper", tmp_path / "o")
    with pytest.raises(strut_kf.RunFileError, match="matches no file"):
        fleet.fuse_many(str(runs / "*.bag"), "paper", tmp_path / "o")
    (tmp_path / "file").write_text("x")
    with pytest.raises(strut_kf.RunFileError, match="must be a directory"):
        fleet.fuse_many(runs, "paper", tmp_path / "file")
    with pytest.raises(strut_kf.InvalidParameterError, match="would both write"):
        fleet.fuse_many([runs / "a" / "run.mcap", runs / "b" / "run.mcap"], "paper",
                        tmp_path / "o")
    with pytest.raises(strut_kf.InvalidParameterError, match="jobs"):
        fleet.fuse_many(runs, "paper", tmp_path / "o", jobs=0)
    with pytest.raises(strut_kf.InvalidParameterError, match="renamed"):
        fleet.fuse_many(runs, "best", tmp_path / "o")
    with pytest.raises(strut_kf.InvalidParameterError, match="latency"):
        fleet.fuse_many(runs, "paper", tmp_path / "o", encoder_latency_s=-1.0)
    assert not list(tmp_path.glob("o/**/*.fused.mcap")), "nothing was fused"


def test_a_pattern_and_plan_name_the_runs(runs, tmp_path):
    names = [r["name"] for r in fleet.plan(str(runs / "*" / "run.mcap"), tmp_path)]
    assert names == ["a/run", "b/run"]
    p = fleet.plan(runs / "c.mcap", tmp_path)
    assert p == [{"name": "c", "input": str(runs / "c.mcap"),
                  "output": str(tmp_path / "c.fused.mcap"),
                  "report": str(tmp_path / "c.report.json")}]


def test_strut_kf_imports_without_the_fleet_extra():
    code = (
        "import sys\n"
        "for m in ('pandas', 'dask', 'distributed'):\n"
        "    sys.modules[m] = None\n"
        "import strut_kf, strut_kf.fleet\n"
        "try:\n"
        "    strut_kf.fleet.fuse_many([], 'paper', 'o')\n"
        "except ImportError as e:\n"
        "    print(e)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "strut-kf[fleet]" in proc.stdout


def test_progress_reports_every_run_and_keeps_the_results(runs, serial, tmp_path):
    """`progress=` (issue 21): a callback sees each run end, on threads and on Dask, and the
    rows stay in the plan's order."""
    n = len(fleet.plan([runs], tmp_path / "plan"))
    seen: list[tuple[int, int]] = []
    df = fleet.fuse_many([runs], "auto", tmp_path / "threads", jobs=2,
                         progress=lambda done, total: seen.append((done, total)))
    assert seen == [(k, n) for k in range(1, n + 1)]
    assert_same(df, tmp_path / "threads", serial)
    seen.clear()
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=":0") as cluster, \
            distributed.Client(cluster) as client:
        df = fleet.fuse_many(runs, "auto", tmp_path / "dask", client,
                             progress=lambda done, total: seen.append((done, total)))
    assert seen == [(k, n) for k in range(1, n + 1)]
    assert_same(df, tmp_path / "dask", serial)
