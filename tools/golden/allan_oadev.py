#!/usr/bin/env python3
"""Golden vectors for `strut_kf::allan` from allantools' overlapping Allan deviation.

For each series: allantools.oadev(data, rate=rate, data_type="freq", taus=...) with
taus="octave" and with an explicit list (non-integer multiples of tau0, duplicates, a tau
too long for the series, unsorted) to pin the tau semantics.

Series: synthetic white, random-walk (brown) and flicker (pink) frequency noise from a seeded
numpy generator, and the real Xsens accelerometer log sliced into
crates/strut-kf/tests/data/allan/xsens_accel.csv (see README.md there).

Run from the repository root:  .venv/bin/python tools/golden/allan_oadev.py
Writes crates/strut-kf/tests/data/allan/oadev_golden.json.
"""
import csv
import json
import pathlib

import allantools
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[2]
OUT_DIR = ROOT / "crates/strut-kf/tests/data/allan"
N = 2048


def flicker(rng, n):
    """Flicker (1/f) noise by spectral shaping of white noise (deterministic with rng)."""
    w = rng.standard_normal(n)
    f = np.fft.rfftfreq(n)
    scale = np.zeros_like(f)
    scale[1:] = 1.0 / np.sqrt(f[1:])
    return np.fft.irfft(np.fft.rfft(w) * scale, n)


def case(name, data, rate):
    data = np.asarray(data, dtype=float)
    explicit = [1.0 / rate, 2.5 / rate, 3.0 / rate, 3.0 / rate, 10.0 / rate, 7.0 / rate,
                100.0 / rate, 1e9 / rate]
    out = {"name": name, "rate_hz": rate, "data": data.tolist(), "results": []}
    for label, taus in (("octave", "octave"), ("explicit", explicit)):
        t, ad, ade, ns = allantools.oadev(data, rate=rate, data_type="freq", taus=taus)
        out["results"].append({
            "taus_arg": label,
            "taus_in": explicit if label == "explicit" else None,
            "taus": t.tolist(), "adev": ad.tolist(), "adev_err": ade.tolist(),
            "n": [int(x) for x in ns],
        })
    return out


def main():
    rng = np.random.default_rng(20240613)
    cases = [
        case("white", 0.3 * rng.standard_normal(N), 100.0),
        case("random_walk", 1e-3 * np.cumsum(rng.standard_normal(N)) + 5.0, 1000.0),
        case("flicker", 0.05 * flicker(rng, N) - 9.81, 50.0),
    ]
    with open(OUT_DIR / "xsens_accel.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    for axis in ("acc_x_mps2", "acc_y_mps2", "acc_z_mps2"):
        cases.append(case("xsens_" + axis, [float(r[axis]) for r in rows], 50.0))
    doc = {
        "generator": "tools/golden/allan_oadev.py",
        "allantools": allantools.__version__,
        "numpy": np.__version__,
        "cases": cases,
    }
    (OUT_DIR / "oadev_golden.json").write_text(json.dumps(doc, indent=None) + "\n")


if __name__ == "__main__":
    main()
