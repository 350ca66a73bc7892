"""Timing of strut_kf's Python API against filterpy on the paper's 3-state model.

Run:  python benches/python/bench_batch.py [--samples 1000000] [--filterpy-samples 20000]

Prints, in one process and on the same measurements (encoder positions of a random walk,
the paper's F, Q of eq. 7-8, H = [1 0 0], R = (3 µm)²):

- ``strut_kf.batch_filter`` (1e6 samples) with fresh outputs, as filterpy allocates its own:
  the means ``(T, 3)`` and covariances ``(T, 3, 3)`` are new NumPy arrays every call (~100
  bytes a sample, ~100 MB). Each call's result is dropped before the next, as in a tuning or
  Monte-Carlo loop, so from the second call on the extension's output pool
  (``strut_kf.output_pool_info``) hands out the buffers of the dropped result, pages already
  mapped; the first call of the process, or one after ``release_output_pool``, gets fresh
  pages that the kernel zeroes;
- the same with the pool released before every call (timed together): every call pays for
  fresh pages, as every call did before the pool (and as with ``STRUT_KF_OUTPUT_POOL_MB=0``);
- the same with ``out=`` arrays reused between calls (no allocation, pages already mapped);
- ``strut_kf.batch_filter`` on filterpy's own input (the first ``--filterpy-samples``
  measurements, fresh outputs): the same inputs and outputs for both libraries. Its outputs
  (~2 MB) are small enough for the C allocator to recycle between calls, as it does
  filterpy's, so no page faults on either side;
- ``batch_filter_ll`` (also the log-likelihood, fresh outputs);
- filterpy's ``KalmanFilter.batch_filter`` (fewer samples; per-sample figure). It returns
  and so materialises four arrays — posterior means and covariances *and* the priors —
  where ``batch_filter`` returns the posteriors only: the ratio is for the posteriors, which
  is what both are used for (filterpy has no way to skip the priors);
- ``batch_filter_many`` (K filters through the core's filter bank) on 1 and 2 threads, per
  filter-step;
- one streaming ``KalmanFilter.predict`` + ``update`` call pair from Python.

Each figure is the best of ``--repeat`` runs, the runs of the different cases interleaved
(round robin) so that a burst of load from another process hits them alike; the median is
printed beside it. The load average is printed before and after. Not a test: figures depend
on the machine (say which, and the load, when you quote them).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from typing import Callable

import numpy as np

import strut_kf


def paper_model(dt: float = 1e-3):
    f = strut_kf.paper_f(dt)
    q = strut_kf.paper_q(dt, 0.09)
    h = np.array([[1.0, 0.0, 0.0]])
    r = np.array([[9e-12]])
    x0 = np.zeros(3)
    p0 = np.diag([1e-6, 4e-5, 3e-4])
    return x0, p0, f, q, h, r


def timed(cases: dict[str, Callable[[], object]], repeat: int) -> dict[str, list[float]]:
    """Seconds of each case, `repeat` times, the cases interleaved."""
    times: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(repeat):
        for name, fn in cases.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return times


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--samples", type=int, default=1_000_000)
    ap.add_argument("--filterpy-samples", type=int, default=20_000)
    ap.add_argument("--stream-samples", type=int, default=200_000)
    ap.add_argument("--many-filters", type=int, default=64)
    ap.add_argument("--many-steps", type=int, default=20_000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()

    x0, p0, f, q, h, r = paper_model()
    rng = np.random.default_rng(0)
    n = args.samples
    zs = (1e-4 * np.cumsum(rng.standard_normal(n)) * 1e-3).reshape(-1, 1)
    out = (np.empty((n, 3)), np.empty((n, 3, 3)))

    from filterpy.kalman import KalmanFilter as FpKF

    def run_filterpy() -> None:
        kf = FpKF(dim_x=3, dim_z=1)
        kf.x = x0.reshape(3, 1).copy()
        kf.P = p0.copy()
        kf.F, kf.Q, kf.H, kf.R = f, q, h, r
        kf.batch_filter(list(zs[: args.filterpy_samples]))

    k, t_many = args.many_filters, args.many_steps
    zs_many = (1e-4 * np.cumsum(rng.standard_normal((t_many, k)), axis=0) * 1e-3).copy()
    r_many = np.full(k, 9e-12)

    kf = strut_kf.KalmanFilter(x0, p0, dim_z=1)
    z = np.zeros(1)
    n_stream = args.stream_samples

    def run_stream() -> None:
        predict, update = kf.predict, kf.update
        for _ in range(n_stream):
            predict(f, q)
            update(z, h, r)

    cases: dict[str, tuple[Callable[[], object], int]] = {
        "batch_filter (fresh outputs)": (
            lambda: strut_kf.batch_filter(x0, p0, f, q, h, r, zs),
            n,
        ),
        "batch_filter (fresh, pool released)": (
            lambda: (strut_kf.release_output_pool(),
                     strut_kf.batch_filter(x0, p0, f, q, h, r, zs)),
            n,
        ),
        "batch_filter (out= reused)": (
            lambda: strut_kf.batch_filter(x0, p0, f, q, h, r, zs, out=out),
            n,
        ),
        "batch_filter (filterpy's samples)": (
            lambda: strut_kf.batch_filter(x0, p0, f, q, h, r, zs[: args.filterpy_samples]),
            args.filterpy_samples,
        ),
        "batch_filter_ll (fresh outputs)": (
            lambda: strut_kf.batch_filter_ll(x0, p0, f, q, h, r, zs),
            n,
        ),
        "filterpy batch_filter": (run_filterpy, args.filterpy_samples),
        f"batch_filter_many K={k}, 1 thread": (
            lambda: strut_kf.batch_filter_many(x0, p0, f, q, h, r_many, zs_many, threads=1),
            k * t_many,
        ),
        f"batch_filter_many K={k}, 2 threads": (
            lambda: strut_kf.batch_filter_many(x0, p0, f, q, h, r_many, zs_many, threads=2),
            k * t_many,
        ),
        "streaming predict+update pair": (run_stream, n_stream),
    }
    if not hasattr(strut_kf, "release_output_pool"):  # an older build, without the pool
        del cases["batch_filter (fresh, pool released)"]
    try:  # out= is new: leave it out when timing an older build
        strut_kf.batch_filter(x0, p0, f, q, h, r, zs[:1], out=(out[0][:1], out[1][:1]))
    except TypeError:
        del cases["batch_filter (out= reused)"]
    load0 = os.getloadavg()
    times = timed({name: fn for name, (fn, _) in cases.items()}, args.repeat)
    load1 = os.getloadavg()

    ns = {}
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"python {platform.python_version()}, numpy {np.__version__}")
    print(f"load average before {load0[0]:.2f}, after {load1[0]:.2f}; best (median) of {args.repeat}")
    for name, (_, count) in cases.items():
        best = min(times[name]) / count * 1e9
        med = statistics.median(times[name]) / count * 1e9
        ns[name] = best
        unit = "filter-step" if "many" in name else ("pair" if "pair" in name else "sample")
        print(f"{name:<38} {count:>9}: {best:9.1f} ns/{unit} ({med:.1f})")
    fp = ns["filterpy batch_filter"]
    for name in ("batch_filter (fresh outputs)", "batch_filter (fresh, pool released)",
                 "batch_filter (out= reused)", "batch_filter (filterpy's samples)"):
        if name in ns:
            label = name[len("batch_filter (") : -1]
            print(f"speed-up over filterpy, {label + ':':<22} {fp / ns[name]:6.0f} x")


if __name__ == "__main__":
    main()
