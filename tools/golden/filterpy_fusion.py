#!/usr/bin/env python3
"""Golden vectors for the fusion filter (crates/strut-kf/tests/all/fusion_golden.rs).

A direct filterpy implementation of the paper's filter (Sec. IV) in the closed-loop form the
project uses: full state [p, v, c] with the measured acceleration as control input,
F of eq. (7), Q of eq. (8) corrected (the paper's sigma = Q(0) read as the variance of the
acceleration-error increment per step: q = sigma/dt), B = [dt^2/2, dt, 0], H = [1 0 0]
(eq. 9), the input over an interval the mean of its two accelerometer samples, and the filter
initialised at the first encoder fix (x0 = [z0, 0, 0], P0 = diag(1e-6, 4e-5, 3e-4)).

Also the physical process-noise model (white acceleration PSD into the velocity plus a bias
random walk). Inputs are synthetic and seeded; the script writes the inputs and filterpy's
posterior states so the Rust test can run `offline::fuse_run` on the same inputs.

Run: .venv/bin/python tools/golden/filterpy_fusion.py
"""

import json
import pathlib

import numpy as np
from filterpy.kalman import KalmanFilter

OUT = pathlib.Path(__file__).resolve().parents[2] / "crates/strut-kf/tests/data/fusion"


def q_white_jerk(dt, q):
    return q * np.array(
        [
            [dt**5 / 20, dt**4 / 8, dt**3 / 6],
            [dt**4 / 8, dt**3 / 3, dt**2 / 2],
            [dt**3 / 6, dt**2 / 2, dt],
        ]
    )


def q_model(dt, model):
    if model["kind"] == "paper":
        return q_white_jerk(dt, model["q0_m2ps4"] / dt)
    qa, qb = model["accel_white_psd"], model["bias_rw_psd"]
    q = q_white_jerk(dt, qb)
    q[:2, :2] += qa * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    return q


def case(name, model, n, every, seed):
    rng = np.random.default_rng(seed)
    dt = 1e-3
    t = np.arange(n) * dt
    a_true = 0.4 * np.sin(2 * np.pi * 0.7 * t) + 0.1 * np.sin(2 * np.pi * 3.1 * t)
    v = np.concatenate([[0.0], np.cumsum((a_true[1:] + a_true[:-1]) / 2 * dt)])
    p = 0.1 + np.concatenate([[0.0], np.cumsum((v[1:] + v[:-1]) / 2 * dt)])
    accel = a_true + 0.02 + rng.normal(0, 0.3, n)  # bias + the rig's 0.3 m/s² noise
    enc_idx = np.arange(0, n, every)
    step = 5e-3 / 1500
    enc = np.round((p[enc_idx] + rng.normal(0, 2e-6, enc_idx.size)) / step) * step
    r = 9e-12
    kf = KalmanFilter(dim_x=3, dim_z=1, dim_u=1)
    kf.F = np.array([[1, dt, dt * dt / 2], [0, 1, dt], [0, 0, 1.0]])
    kf.Q = q_model(dt, model)
    kf.B = np.array([[dt * dt / 2], [dt], [0.0]])
    kf.H = np.array([[1.0, 0, 0]])
    kf.R = np.array([[r]])
    kf.x = np.array([[enc[0]], [0.0], [0.0]])
    kf.P = np.diag([1e-6, 4e-5, 3e-4])
    fixes = set(enc_idx.tolist())
    enc_of = {int(i): float(z) for i, z in zip(enc_idx, enc)}
    xs = [kf.x[:, 0].tolist()]
    for k in range(1, n):
        kf.predict(u=np.array([[0.5 * (accel[k - 1] + accel[k])]]))
        if k in fixes:
            kf.update(np.array([[enc_of[k]]]))
        xs.append(kf.x[:, 0].tolist())
    return {
        "name": name,
        "model": model,
        "dt_ns": 1_000_000,
        "accel_mps2": accel.tolist(),
        "encoder_index": enc_idx.tolist(),
        "encoder_m": enc.tolist(),
        "r_m2": r,
        "p0_diag": [1e-6, 4e-5, 3e-4],
        "x": xs,
    }


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    cases = [
        case("paper_every_sample", {"kind": "paper", "q0_m2ps4": 0.09}, 3000, 1, 1),
        case("paper_every_10", {"kind": "paper", "q0_m2ps4": 0.09}, 3000, 10, 2),
        case(
            "physical_every_5",
            {"kind": "physical", "accel_white_psd": 9e-5, "bias_rw_psd": 3e-9},
            3000,
            5,
            3,
        ),
    ]
    for c in cases:
        (OUT / f"{c['name']}.json").write_text(json.dumps(c))
        print("wrote", OUT / f"{c['name']}.json")


if __name__ == "__main__":
    main()
