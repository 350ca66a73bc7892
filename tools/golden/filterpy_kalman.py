#!/usr/bin/env python3
"""Golden vectors for `crates/strut-kf/src/kalman.rs` from filterpy 2.0.

For each (N, M) combination a random, stable, well-conditioned linear-Gaussian model is drawn
with a fixed seed, a measurement sequence is simulated from it, and
`filterpy.kalman.KalmanFilter` is run with `predict()` then `update(z)` on every step.
Written per step: the measurement z, the prior innovation y, the log-likelihood
log N(y; 0, S) of the prior innovation (scipy), the posterior x and the upper triangle
(row-major) of the posterior P (for N = 6 on every second step, to keep the files small).

filterpy 2.0's `update` uses the Joseph form (I-KH)P(I-KH)' + KRK', like strut-kf, and
`predict` uses F P F' + Q; S is inverted explicitly (strut-kf uses a Cholesky solve), so the
two agree to rounding on these well-conditioned models.

Run from the repository root:
    .venv/bin/python tools/golden/filterpy_kalman.py
Output: crates/strut-kf/tests/data/kalman/filterpy_n{N}_m{M}.json
"""

import json
import pathlib

import filterpy
import numpy as np
from filterpy.kalman import KalmanFilter
from scipy.stats import multivariate_normal

COMBOS = [(1, 1), (2, 1), (3, 1), (3, 2), (6, 3), (6, 1)]
STEPS = 1000
OUT = pathlib.Path(__file__).resolve().parents[2] / "crates/strut-kf/tests/data/kalman"


def random_spd(rng, n, lo, hi):
    """SPD matrix with eigenvalues log-uniform in [lo, hi]."""
    q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    ev = np.exp(rng.uniform(np.log(lo), np.log(hi), n))
    a = q @ np.diag(ev) @ q.T
    return 0.5 * (a + a.T)


def model(rng, n, m):
    """Random stable F (spectral radius 0.5..0.98), H, Q, R, x0, P0."""
    a = rng.standard_normal((n, n))
    rho = max(abs(np.linalg.eigvals(a)))
    f = a / rho * rng.uniform(0.5, 0.98)
    h = rng.standard_normal((m, n))
    q = random_spd(rng, n, 0.01, 1.0)
    r = random_spd(rng, m, 0.05, 2.0)
    x0 = rng.standard_normal(n)
    p0 = random_spd(rng, n, 0.1, 10.0)
    return f, h, q, r, x0, p0


def run(n, m, seed):
    rng = np.random.default_rng(seed)
    f, h, q, r, x0, p0 = model(rng, n, m)
    kf = KalmanFilter(dim_x=n, dim_z=m)
    kf.x = x0.reshape(n, 1).copy()
    kf.P = p0.copy()
    kf.F, kf.H, kf.Q, kf.R = f, h, q, r
    lq, lr = np.linalg.cholesky(q), np.linalg.cholesky(r)
    truth = x0 + np.linalg.cholesky(p0) @ rng.standard_normal(n)
    iu = np.triu_indices(n)
    steps = []
    for k in range(STEPS):
        truth = f @ truth + lq @ rng.standard_normal(n)
        z = h @ truth + lr @ rng.standard_normal(m)
        kf.predict()
        kf.update(z.reshape(m, 1))
        y = kf.y.reshape(m)
        ll = float(multivariate_normal.logpdf(y, mean=np.zeros(m), cov=kf.S))
        step = {"z": z.tolist(), "y": y.tolist(), "ll": ll, "x": kf.x.reshape(n).tolist()}
        # Size: for N = 6 the covariance is stored on every second step only.
        if n < 6 or k % 2 == 0:
            step["p"] = kf.P[iu].tolist()
        steps.append(step)
    return {
        "generator": f"tools/golden/filterpy_kalman.py, filterpy {filterpy.__version__}, "
        f"numpy {np.__version__}, seed {seed}",
        "n": n,
        "m": m,
        "f": f.tolist(),
        "h": h.tolist(),
        "q": q.tolist(),
        "r": r.tolist(),
        "x0": x0.tolist(),
        "p0": p0.tolist(),
        "steps": steps,
    }


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    for i, (n, m) in enumerate(COMBOS):
        data = run(n, m, seed=20240 + i)
        path = OUT / f"filterpy_n{n}_m{m}.json"
        path.write_text(json.dumps(data, separators=(",", ":")) + "\n")
        print(path.name, path.stat().st_size, "bytes")


if __name__ == "__main__":
    main()
