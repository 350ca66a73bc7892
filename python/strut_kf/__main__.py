"""``python -m strut_kf``: version, a self-check of the paper's filter on synthetic data, and
``demo`` (the paper's table on the digital twin and its figures as PNG)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

import strut_kf


def _selfcheck() -> int:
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
    out = strut_kf.fuse(t_ns, accel_mps2, t_ns[::10], enc_pos, config="paper", smooth=True)
    for key in ("position_m", "smoothed_position_m"):
        stats = strut_kf.evaluate(t_ns, out[key], t_ns, pos_m)
        print(f"{key:22s} STD error {stats['std'] * 1e3:.4f} mm, max {stats['max_abs'] * 1e3:.4f} mm")
    return 0


def _demo(seeds: int, out: Path, preset: str, seed: int) -> int:
    """Print the paper's table over ``seeds`` runs and write fig6/fig7/allan/errors PNGs."""
    from strut_kf import plot  # matplotlib is needed from here on

    table = strut_kf.paper_table(preset, seeds)
    print(table)
    out.mkdir(parents=True, exist_ok=True)
    run = strut_kf.simulate(preset, seed)
    paper = strut_kf.fuse(run, config="paper")
    auto = strut_kf.fuse(run, smooth=True)
    print()
    print(strut_kf.format_table(
        {"KF paper": strut_kf.evaluate(paper, run), "auto forward": strut_kf.evaluate(auto, run)},
        title=f"Seed {seed} of {preset}:",
    ))
    static = strut_kf.simulate(preset, seed, settle_time_s=120.0)
    plot.fig6(run, auto, path=out / "fig6.png")
    plot.fig7(run, path=out / "fig7.png")
    plot.allan(static, path=out / "allan.png")
    plot.error_histograms(run, auto, path=out / "errors.png")
    for name in ("fig6.png", "fig7.png", "allan.png", "errors.png"):
        print(f"wrote {out / name}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m strut_kf`` and the ``strut-kf`` script."""
    parser = argparse.ArgumentParser(prog="strut_kf", description=__doc__)
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command")
    demo = sub.add_parser("demo", help="the paper's table on the twin and its figures (PNG)")
    demo.add_argument("--seeds", type=int, default=20, help="Monte-Carlo runs (seeds 0..N-1)")
    demo.add_argument("--out", type=Path, default=Path("out/demo"), help="directory of the PNGs")
    demo.add_argument("--preset", default="gao2007", choices=strut_kf.presets())
    demo.add_argument("--seed", type=int, default=0, help="seed of the run that is plotted")
    args = parser.parse_args(argv)
    if args.version:
        print(strut_kf.__version__)
        return 0
    if args.command == "demo":
        if args.seeds < 1:
            parser.error("--seeds must be at least 1")
        return _demo(args.seeds, args.out, args.preset, args.seed)
    return _selfcheck()


if __name__ == "__main__":
    sys.exit(main())
