"""Timing of strut_kf's streaming Python calls on the paper's 3-state model (issue 20).

Run (the release build: ``maturin develop --release`` in the venv):

    .venv/bin/python benches/python/bench_stream.py [--samples 200000] [--rounds 7]

Times, per call from a Python loop (the loop's own cost included, as a user's loop pays it):

- ``KalmanFilter.predict(F, Q)`` + ``update(z, H, R)``, one pair a sample, ``z`` a
  ``(1,)`` float64 array (what ``bench_batch.py``'s streaming case and the outside harness
  call) and ``z`` a Python float;
- ``KalmanFilter.step(z)`` with the model stored by ``set_model(F, Q, H, R)``, the same two
  kinds of ``z``;
- an empty loop of the same length (the floor the figures above include).

The paper's model: F, Q of eq. 7-8 at dt = 1 ms, H = [1 0 0], R = (3 um)^2; measurements
are zeros (the filter's cost does not depend on them). The cases run interleaved, round by
round, so that a burst of load from another process hits them alike; each figure is the
median over the rounds, the best round beside it. The load average and the CPU are printed.
A build without ``step`` (an older commit) times the pairs only.

OpenBLAS's worker threads are kept to one (``OPENBLAS_NUM_THREADS=1`` unless set): numpy's
BLAS threads spin after a matrix product and, on a 2-vCPU machine, take a core from the
timed loop. Not a test: figures depend on the machine (say which, and the load).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from typing import Callable  # noqa: E402

import numpy as np  # noqa: E402

import strut_kf  # noqa: E402


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--samples", type=int, default=200_000, help="calls a round and case")
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args()
    n = args.samples

    dt = 1e-3
    f, q = strut_kf.paper_f(dt), strut_kf.paper_q(dt, 0.09)
    h, r = np.array([[1.0, 0.0, 0.0]]), np.array([[9e-12]])
    x0, p0 = np.zeros(3), np.diag([1e-6, 4e-5, 3e-4])
    z_arr = np.zeros(1)

    def pair(z: object) -> Callable[[], None]:
        kf = strut_kf.KalmanFilter(x0, p0, dim_z=1)

        def run() -> None:
            predict, update = kf.predict, kf.update
            for _ in range(n):
                predict(f, q)
                update(z, h, r)

        return run

    def step(z: object) -> Callable[[], None]:
        kf = strut_kf.KalmanFilter(x0, p0, dim_z=1)
        kf.set_model(f, q, h, r)

        def run() -> None:
            s = kf.step
            for _ in range(n):
                s(z)

        return run

    def empty() -> None:
        for _ in range(n):
            pass

    cases: dict[str, Callable[[], None]] = {
        "predict(F, Q) + update(z, H, R), z (1,) array": pair(z_arr),
        "predict(F, Q) + update(z, H, R), z float": pair(0.0),
    }
    if hasattr(strut_kf.KalmanFilter, "step"):
        cases["step(z), z (1,) array"] = step(z_arr)
        cases["step(z), z float"] = step(0.0)
    cases["empty loop"] = empty

    times: dict[str, list[float]] = {name: [] for name in cases}
    load0 = os.getloadavg()
    for _ in range(args.rounds):
        for name, fn in cases.items():
            t0 = time.perf_counter()
            fn()
            times[name].append((time.perf_counter() - t0) / n * 1e9)
    load1 = os.getloadavg()

    print(f"strut_kf from {os.path.dirname(strut_kf.__file__)}")
    print(f"machine: {cpu_model()}, {os.cpu_count()} CPUs, python {platform.python_version()}, "
          f"numpy {np.__version__}")
    print(f"load average before {load0[0]:.2f}, after {load1[0]:.2f}; "
          f"{args.rounds} rounds of {n} calls; median (best) ns a call or pair")
    for name, ts in times.items():
        print(f"{name:<48} {statistics.median(ts):8.1f} ({min(ts):.1f})")


if __name__ == "__main__":
    main()
