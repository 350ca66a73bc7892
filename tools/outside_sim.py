#!/usr/bin/env python3
"""An outside simulator: machines unlike strut-sim's twin, to test the filter where it was not
tuned (issue 14: "make the filter right in general").

Nothing here comes from strut-sim; it shares only the file format. Per machine (drawn from
`--machines` seeds) it simulates one calibration run with a laser and two evaluation runs
without one, runs the three workflows of the CLI through the Python package (the same
library: ``tune`` = ``strut tune``, ``fuse(run)`` = plain ``strut fuse``, ``fuse(run,
config=cfg)`` = ``strut fuse --config``, ``"paper"`` = ``--config paper``) and scores each
estimate against the truth: the STD of the position error less its run mean, µm, and the
share of estimates whose error (less that mean) lies within 2σ of ``sigma_position_m``.

What differs from the twin:
- motion: random jerk-limited point-to-point moves (0.15-0.8 s, up to ±30 mm) with random
  dwells (0.05-1 s), different in every run;
- drive: the motor follows the motion exactly (an ideal servo); the strut end hangs on a
  spring-damper (6-50 Hz, ζ 0.02-0.25), simulated at 100 kHz (bilinear discretisation);
- the accelerometer also sees a lightly damped local mode (60-200 Hz) that the length does
  not; it has a first-order anti-alias filter (200-800 Hz: a group delay of 0.2-0.8 ms that the
  twin lacks), scale factor ±2 %, bias ±0.3 m/s², a bias random walk, a temperature-driven
  bias that settles exponentially, gravity on a 0-40° incline, white noise of 0.1-2 mg/√Hz,
  at 2, 4, 5 or 8 kHz;
- encoder: the motor behind a Coulomb play (0-15 µm), quantised to 0.5-5 µm, at 250 Hz -
  2 kHz, stamped 0-1.5 ms late, with one dropout of 0.05-0.3 s during a move; no metadata
  (the latency is not given);
- thermal growth of the strut: 0-50 µm, settling exponentially (τ 5-40 s), which neither
  sensor sees.

Run (about 40 s a machine on one core):
  .venv/bin/python tools/outside_sim.py --machines 1-10
It prints one line a run and a summary: the median and 90th percentile of each workflow's STD
and the pooled 2σ coverage. ``--write DIR`` also writes each run as MCAP (``os_m{M}_s{S}.mcap``,
S = 1 the calibration run) for the CLI.
"""
import argparse
import os
import sys

import numpy as np
from scipy import signal

import strut_kf as sk

DT = 1e-5  # s, the simulation's step (100 kHz)


def machine(mseed):
    r = np.random.default_rng(mseed)
    return dict(
        f=r.uniform(6, 50), zeta=r.uniform(0.02, 0.25), f2=r.uniform(60, 200),
        z2=r.uniform(0.01, 0.05), m2=r.uniform(0.0, 0.02),
        incline=np.radians(r.uniform(0, 40)), scale=r.uniform(-0.02, 0.02),
        bias=r.uniform(-0.3, 0.3), brw=10 ** r.uniform(-6, -4),
        white=10 ** r.uniform(-6.0, -3.4), aa_hz=r.uniform(200, 800),
        fs=int(r.choice([2000, 4000, 5000, 8000])), enc_hz=int(r.choice([250, 500, 1000, 2000])),
        q=float(r.choice([0.5e-6, 1e-6, 2e-6, 5e-6])), lat=r.uniform(0, 1.5e-3),
        play=r.uniform(0, 15e-6), thermal=r.uniform(0, 50e-6), ttau=r.uniform(5, 40),
        tbias=r.uniform(-0.02, 0.02),
    )


def motion(r, n):
    """The motor's position on the 100 kHz grid: moves with dwells."""
    xm = np.zeros(n)
    pos, k = 0.0, int(r.uniform(0.5, 1.5) / DT)
    while k < n:
        T, A = r.uniform(0.15, 0.8), r.uniform(-30e-3, 30e-3)
        A = np.clip(pos + A, -40e-3, 40e-3) - pos
        m = int(T / DT)
        s = np.arange(min(m, n - k)) / m
        xm[k:k + len(s)] = pos + A * (s - np.sin(2 * np.pi * s) / (2 * np.pi))
        pos += A
        k += len(s)
        d = int(r.uniform(0.05, 1.0) / DT)
        xm[k:k + d] = pos
        k += d
    return xm


def lowpass2(x, f_hz, zeta, num):
    """`num(s) / (s² + 2ζω s + ω²)` applied to `x` (bilinear, at 100 kHz)."""
    w = 2 * np.pi * f_hz
    b, a = signal.bilinear(num(w), [1.0, 2 * zeta * w, w * w], fs=1 / DT)
    return signal.lfilter(b, a, x)


def simulate(M, seed, duration_s=20.0, laser=False):
    r = np.random.default_rng(seed)
    n = int(duration_s / DT)
    t = np.arange(n) * DT
    xm = motion(r, n)
    # The end on the drive's spring-damper: X/Xm = (2ζω s + ω²)/(s² + 2ζω s + ω²).
    xe = lowpass2(xm, M["f"], M["zeta"], lambda w: [2 * M["zeta"] * w, w * w])
    ae = np.gradient(np.gradient(xe, DT), DT)
    # A local mode the accelerometer sees and the length does not: its acceleration.
    a2 = lowpass2(ae * M["m2"] * 50, M["f2"], M["z2"], lambda w: [1.0, 0.0, 0.0])
    truth = xe + M["thermal"] * (1 - np.exp(-t / M["ttau"]))
    # Accelerometer: anti-alias filter, then sampled.
    alpha = 1 - np.exp(-2 * np.pi * M["aa_hz"] * DT)
    af = signal.lfilter([alpha], [1.0, alpha - 1.0], ae + 1e-3 * a2, zi=[ae[0] * (1 - alpha)])[0]
    idx = np.arange(0, n, int(round(1 / (M["fs"] * DT))))
    fs = M["fs"]
    am = ((1 + M["scale"]) * af[idx] + 9.81 * np.sin(M["incline"]) + M["bias"]
          + np.cumsum(r.normal(0, np.sqrt(M["brw"] / fs), len(idx)))
          + M["tbias"] * (1 - np.exp(-t[idx] / M["ttau"]))
          + r.normal(0, np.sqrt(M["white"] * fs), len(idx)))
    # Encoder: the motor behind the play, quantised, late, with a dropout during a move.
    eidx = np.arange(0, n, int(round(1 / (M["enc_hz"] * DT))))
    nut, u, h = np.empty(len(eidx)), xm[0], M["play"] / 2
    for j, i in enumerate(eidx):
        u = min(max(u, xm[i] - h), xm[i] + h)
        nut[j] = u
    enc = np.round(nut / M["q"]) * M["q"]
    keep = np.ones(len(eidx), bool)
    moving = np.where(np.abs(np.gradient(xm, DT)[eidx]) > 1e-3)[0]
    if len(moving):
        j0 = moving[len(moving) // 2]
        keep[j0:j0 + int(r.uniform(0.05, 0.3) * M["enc_hz"])] = False
    tn = np.round(t * 1e9).astype(np.int64)
    et = np.round((t[eidx] + M["lat"]) * 1e9).astype(np.int64)
    kw = {}
    if laser:
        ridx = np.arange(0, n, int(1 / (200 * DT)))
        kw = dict(reference_t_ns=tn[ridx],
                  reference_position_m=truth[ridx] + r.normal(0, 0.3e-6, len(ridx)))
    run = sk.Run.from_arrays(
        tn[idx], am, et[keep], enc[keep], **kw,
        truth_t_ns=tn[idx], truth_position_m=truth[idx],
        truth_velocity_mps=np.gradient(truth, DT)[idx], truth_accel_mps2=ae[idx])
    return run


def score(result, run):
    e = result.estimates
    t = np.asarray(e["t_ns"])
    err = np.asarray(e["position_m"]) - np.interp(
        t, np.asarray(run.truth_t_ns), np.asarray(run.truth_position_m))
    s = np.asarray(e["sigma_position_m"])
    ok = np.isfinite(err) & (t > t[0] + 500_000_000)  # after the first 0.5 s
    c = err[ok] - err[ok].mean()
    return c.std() * 1e6, int(np.sum(np.abs(c) <= 2 * s[ok])), int(ok.sum())


def seeds(text):
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b or a) + 1))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--machines", type=seeds, default=seeds("1-10"), help="seeds, e.g. 1-10,15")
    ap.add_argument("--write", metavar="DIR", help="also write every run as MCAP here")
    a = ap.parse_args()
    stats = {}
    for mseed in a.machines:
        M = machine(mseed)
        cal_run = simulate(M, mseed * 100 + 1, laser=True)
        if a.write:
            os.makedirs(a.write, exist_ok=True)
            sk.write_run(os.path.join(a.write, f"os_m{mseed}_s1.mcap"), cal_run)
        try:
            cfg = sk.tune(cal_run)
        except Exception as ex:  # reported, and the machine scored without it
            print(f"m{mseed}: tune failed: {ex}", flush=True)
            cfg = None
        for s in (2, 3):
            run = simulate(M, mseed * 100 + s)
            if a.write:
                sk.write_run(os.path.join(a.write, f"os_m{mseed}_s{s}.mcap"), run)
            cols = []
            for name, c in (("paper", "paper"), ("default", None), ("calibrated", cfg)):
                if name == "calibrated" and c is None:
                    continue
                sd, cov, n = score(sk.fuse(run, config=c), run)
                st = stats.setdefault(name, [[], 0, 0])
                st[0].append(sd)
                st[1] += cov
                st[2] += n
                cols.append(f"{name} {sd:7.1f} µm {cov / n:6.1%}")
            print(f"m{mseed} s{s} drive {M['f']:4.1f} Hz ζ {M['zeta']:.2f} accel {M['fs']} Hz"
                  f" encoder {M['enc_hz']} Hz +{M['lat'] * 1e3:.2f} ms thermal"
                  f" {M['thermal'] * 1e6:2.0f} µm play {M['play'] * 1e6:4.1f} µm (tuned"
                  f" {cfg['backlash_m'] * 1e6 if cfg else float('nan'):+5.1f}) | "
                  + " | ".join(cols), flush=True)
    print("\n| workflow | runs | STD µm median [p90] | pooled 2σ coverage |\n|---|---|---|---|")
    for name, (v, cov, n) in stats.items():
        v = sorted(v)
        print(f"| {name} | {len(v)} | {np.median(v):.1f} [{v[int(0.9 * (len(v) - 1))]:.1f}]"
              f" | {cov / n:.1%} |")


if __name__ == "__main__":
    sys.exit(main())
