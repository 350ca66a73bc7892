"""Scaling of a batch fuse: one worker against two, on the CLI (``strut fuse DIR -o OUT/
--jobs N``) and on Dask (``strut_kf.fleet.fuse_many`` on a ``LocalCluster`` of N process
workers, one thread each), medians of several alternating runs (docs/fleet.md).

    .venv/bin/python tools/fleet_scaling.py                  # 100 files of 10 s at 10 kHz
    .venv/bin/python tools/fleet_scaling.py --files 20 --repeats 3 --modes cli

The files are ``strut bench-gen`` runs (``--duration-s``, ``--rate-hz``, seeds 0..files-1),
written once into ``--work`` and reused. Every batch writes into a fresh output directory.
Beside each batch's wall time it prints the CPU seconds the batch used (the ``strut``
process, or the Dask workers' processes) and the load average before and after: on a shared
machine the other work decides how many cores a second worker can get, and CPU / wall says
how many it got.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import time
import warnings
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]


def generate(strut: Path, work: Path, files: int, duration_s: float, rate_hz: float) -> Path:
    runs = work / f"runs-{files}x{duration_s:g}s-{rate_hz:g}Hz"
    runs.mkdir(parents=True, exist_ok=True)
    for i in range(files):
        path = runs / f"run-{i:04d}.mcap"
        if not path.exists():
            subprocess.run([str(strut), "bench-gen", "--duration-s", str(duration_s),
                            "--rate-hz", str(rate_hz), "--seed", str(i), "-o", str(path)],
                           check=True, capture_output=True)
    return runs


def _cpu_s(who: int) -> float:
    r = resource.getrusage(who)
    return r.ru_utime + r.ru_stime


def _worker_cpu_s() -> float:
    """CPU seconds of a Dask worker's process so far (run there by ``client.run``)."""
    return _cpu_s(resource.RUSAGE_SELF)


def cli_batch(strut: Path, runs: Path, out: Path, jobs: int, config: str) -> tuple[float, float]:
    cpu0 = _cpu_s(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([str(strut), "fuse", str(runs), "-o", f"{out}/", "--jobs", str(jobs),
                           "--config", config], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"strut fuse failed ({proc.returncode}): {proc.stderr}")
    return wall, _cpu_s(resource.RUSAGE_CHILDREN) - cpu0


def dask_batch(runs: Path, out: Path, workers: int, config: str) -> tuple[float, float]:
    import distributed

    from strut_kf import fleet

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                      dashboard_address=None, host="127.0.0.1") as cluster, \
                distributed.Client(cluster) as client:
            client.wait_for_workers(workers)
            cpu0 = client.run(_worker_cpu_s)
            t0 = time.perf_counter()  # the cluster's start-up is not the batch's
            df = fleet.fuse_many(runs, config, out, client)
            wall = time.perf_counter() - t0
            cpu1 = client.run(_worker_cpu_s)
    if not (df["status"] == "ok").all():
        raise SystemExit(f"a run failed: {df[df['status'] != 'ok'][['run', 'error']]}")
    return wall, sum(cpu1[w] - cpu0[w] for w in cpu1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--files", type=int, default=100)
    ap.add_argument("--duration-s", type=float, default=10.0)
    ap.add_argument("--rate-hz", type=float, default=10_000.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--config", default="auto", help="strut fuse --config (default auto)")
    ap.add_argument("--modes", default="cli,dask", help="cli, dask or both (default)")
    ap.add_argument("--strut", type=Path, default=ROOT / "target" / "debug" / "strut")
    ap.add_argument("--work", type=Path, default=Path("/tmp/strut-fleet-scaling"))
    ap.add_argument("--json", type=Path, help="also write the timings here")
    a = ap.parse_args()
    runs = generate(a.strut, a.work, a.files, a.duration_s, a.rate_hz)
    modes = [m.strip() for m in a.modes.split(",") if m.strip()]
    print(f"# {a.files} files of {a.duration_s:g} s at {a.rate_hz:g} Hz, --config {a.config}, "
          f"{os.cpu_count()} cores, {a.repeats} repeats, binary {a.strut}")
    times: dict[str, dict[int, list[float]]] = {m: {1: [], 2: []} for m in modes}
    cpus: dict[str, dict[int, list[float]]] = {m: {1: [], 2: []} for m in modes}
    for rep in range(a.repeats):
        for mode in modes:
            for n in (1, 2):
                out = a.work / f"out-{mode}-{n}"
                shutil.rmtree(out, ignore_errors=True)
                load0 = os.getloadavg()[0]
                if mode == "cli":
                    wall, cpu = cli_batch(a.strut, runs, out, n, a.config)
                else:
                    wall, cpu = dask_batch(runs, out, n, a.config)
                load1 = os.getloadavg()[0]
                times[mode][n].append(wall)
                cpus[mode][n].append(cpu)
                print(f"repeat {rep + 1} {mode:4} {n} worker{'s' if n > 1 else ' '}: "
                      f"{wall:7.2f} s wall, {cpu:7.2f} s CPU ({cpu / wall:.2f} cores), "
                      f"load average {load0:.2f} -> {load1:.2f}", flush=True)
    result: dict[str, Any] = {"files": a.files, "duration_s": a.duration_s,
                              "rate_hz": a.rate_hz, "config": a.config, "wall_s": times,
                              "cpu_s": cpus}
    print("\n| front end | 1 worker: wall median (CPU) | 2 workers: wall median (CPU) "
          "| speed-up | cores the 2 workers got |")
    print("|---|---:|---:|---:|---:|")
    for mode in modes:
        one, two = statistics.median(times[mode][1]), statistics.median(times[mode][2])
        c1, c2 = statistics.median(cpus[mode][1]), statistics.median(cpus[mode][2])
        result[f"{mode}_speedup"] = one / two
        label = "CLI `--jobs N`" if mode == "cli" else "Dask, N process workers"
        print(f"| {label} | {one:.1f} s ({c1:.1f} s) | {two:.1f} s ({c2:.1f} s) "
              f"| {one / two:.2f}x | {c2 / two:.2f} |")
    if a.json:
        a.json.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    sys.exit(main())
