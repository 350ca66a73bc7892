"""Shared fixtures of the strut_kf pytest suite."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator, so every test sees the same random models."""
    return np.random.default_rng(20240611)


def random_model(
    rng: np.random.Generator, n: int, m: int
) -> tuple[np.ndarray, ...]:
    """A random, stable, well-conditioned linear-Gaussian model (x0, P0, F, Q, H, R)."""
    a = rng.standard_normal((n, n))
    f = np.eye(n) + 0.1 * a
    rho = max(abs(np.linalg.eigvals(f)))
    f = f / max(1.0, rho / 0.99)
    b = rng.standard_normal((n, n))
    q = 0.05 * (b @ b.T) + 0.01 * np.eye(n)
    h = rng.standard_normal((m, n))
    c = rng.standard_normal((m, m))
    r = 0.2 * (c @ c.T) + 0.1 * np.eye(m)
    d = rng.standard_normal((n, n))
    p0 = d @ d.T + np.eye(n)
    x0 = rng.standard_normal(n)
    return x0, p0, f, q, h, r


def simulate(
    rng: np.random.Generator, model: tuple[np.ndarray, ...], steps: int
) -> np.ndarray:
    """Measurements (steps, m) drawn from the model."""
    x0, _, f, q, h, r = model
    n = x0.size
    x = x0.copy()
    zs = []
    lq = np.linalg.cholesky(q)
    lr = np.linalg.cholesky(r)
    for _ in range(steps):
        x = f @ x + lq @ rng.standard_normal(n)
        zs.append(h @ x + lr @ rng.standard_normal(h.shape[0]))
    return np.array(zs)


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    """max |a − b| / max |b| (0 when both are zero)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    scale = float(np.max(np.abs(b)))
    diff = float(np.max(np.abs(a - b)))
    return diff / scale if scale > 0 else diff
