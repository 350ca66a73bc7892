"""Timing of strut_kf's Python API against filterpy on the paper's 3-state model.

Run:  python benches/python/bench_batch.py [--samples 1000000] [--filterpy-samples 20000]

Prints ns/sample of ``strut_kf.batch_filter`` (1e6 samples), of filterpy's
``KalmanFilter.batch_filter`` (fewer samples, per-sample figure), their ratio, and the cost of
one streaming ``KalmanFilter.predict`` + ``update`` call pair. Best of ``--repeat`` runs.
Not a test: figures depend on the machine (say which when you quote them).
"""

from __future__ import annotations

import argparse
import platform
import time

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


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--samples", type=int, default=1_000_000)
    ap.add_argument("--filterpy-samples", type=int, default=20_000)
    ap.add_argument("--stream-samples", type=int, default=200_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()

    x0, p0, f, q, h, r = paper_model()
    rng = np.random.default_rng(0)
    zs = (1e-4 * np.cumsum(rng.standard_normal(args.samples)) * 1e-3).reshape(-1, 1)

    t_rust = best(lambda: strut_kf.batch_filter(x0, p0, f, q, h, r, zs), args.repeat)
    ns_rust = t_rust / args.samples * 1e9

    from filterpy.kalman import KalmanFilter as FpKF

    def run_filterpy() -> None:
        kf = FpKF(dim_x=3, dim_z=1)
        kf.x = x0.reshape(3, 1).copy()
        kf.P = p0.copy()
        kf.F, kf.Q, kf.H, kf.R = f, q, h, r
        kf.batch_filter(list(zs[: args.filterpy_samples]))

    t_fp = best(run_filterpy, args.repeat)
    ns_fp = t_fp / args.filterpy_samples * 1e9

    kf = strut_kf.KalmanFilter(x0, p0, dim_z=1)
    z = np.zeros(1)
    n_stream = args.stream_samples

    def run_stream() -> None:
        predict, update = kf.predict, kf.update
        for _ in range(n_stream):
            predict(f, q)
            update(z, h, r)

    t_stream = best(run_stream, args.repeat)
    ns_stream = t_stream / n_stream * 1e9

    print(f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}")
    print(f"strut_kf.batch_filter   {args.samples:>9} samples: {ns_rust:8.1f} ns/sample")
    print(f"filterpy batch_filter   {args.filterpy_samples:>9} samples: {ns_fp:8.1f} ns/sample")
    print(f"speed-up over filterpy: {ns_fp / ns_rust:8.0f} x")
    print(f"streaming predict+update pair ({n_stream} pairs): {ns_stream:8.1f} ns/pair")


if __name__ == "__main__":
    main()
