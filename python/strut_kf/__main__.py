"""``python -m strut_kf``: version and a self-check of the paper's filter on synthetic data."""

from __future__ import annotations

import argparse
import sys

import numpy as np

import strut_kf


def _demo() -> int:
    """Fuse a synthetic 300 mm move (1 kHz accelerometer, 100 Hz encoder) and print errors."""
    rate_hz = 1000.0
    t_s = np.arange(0.0, 3.0, 1.0 / rate_hz)
    pos_m = 0.15 * (1.0 - np.cos(np.pi * t_s / 3.0))  # 0 → 300 mm
    acc = 0.15 * (np.pi / 3.0) ** 2 * np.cos(np.pi * t_s / 3.0)
    rng = np.random.default_rng(1)
    accel_mps2 = acc + 0.3 * rng.standard_normal(t_s.size) + 0.05
    t_ns = np.round(t_s * 1e9).astype(np.int64)
    enc = strut_kf.Encoder.paper_rig()
    enc_pos = np.array([enc.sample_m(p) for p in pos_m[::10]])
    out = strut_kf.fuse(t_ns, accel_mps2, t_ns[::10], enc_pos, smooth=True)
    for key in ("position_m", "smoothed_position_m"):
        stats = strut_kf.evaluate(t_ns, out[key], t_ns, pos_m)
        print(f"{key:22s} STD error {stats['std'] * 1e3:.4f} mm, max {stats['max_abs'] * 1e3:.4f} mm")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m strut_kf`` and the ``strut-kf`` script."""
    parser = argparse.ArgumentParser(prog="strut_kf", description=__doc__)
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    args = parser.parse_args(argv)
    if args.version:
        print(strut_kf.__version__)
        return 0
    return _demo()


if __name__ == "__main__":
    sys.exit(main())
