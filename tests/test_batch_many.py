"""batch_filter_many (the core's filter bank) equals K separate batch_filter runs."""

import numpy as np
import pytest

import strut_kf as sk


def _model():
    dt = 1e-3
    return sk.paper_f(dt), sk.paper_q(dt, 0.09)


@pytest.mark.parametrize("threads", [1, 2])
def test_equals_separate_batch_filters(threads):
    rng = np.random.default_rng(7)
    F, Q = _model()
    H = np.array([[1.0, 0.0, 0.0]])
    T, K = 400, 13
    truth = np.cumsum(rng.normal(0, 1e-4, size=(T, K)), axis=0)
    zs = truth + rng.normal(0, 3e-6, size=(T, K))
    zs[rng.random((T, K)) < 0.1] = np.nan
    x0 = rng.normal(0, 1e-4, size=(K, 3))
    P0 = np.diag([1e-6, 4e-5, 3e-4])
    R = np.full(K, 9e-12)
    xs, Ps = sk.batch_filter_many(x0, P0, F, Q, H, R, zs, threads=threads)
    assert xs.shape == (T, K, 3) and Ps.shape == (K, 3, 3)
    for k in range(K):
        xk, Pk = sk.batch_filter(x0[k], P0, F, Q, H, np.array([[R[k]]]), zs[:, k : k + 1])
        scale = np.max(np.abs(xk))
        assert np.max(np.abs(xs[:, k, :] - xk)) <= 1e-9 * scale
        np.testing.assert_allclose(Ps[k], Pk[-1], rtol=1e-9, atol=0)


def test_bad_inputs_raise():
    F, Q = _model()
    zs = np.zeros((10, 4))
    with pytest.raises(sk.StrutError):
        sk.batch_filter_many(np.zeros(3), np.eye(3), F, Q, np.array([[1.0, 1.0, 0.0]]), 1e-6, zs)
    with pytest.raises(ValueError):
        sk.batch_filter_many(np.zeros(3), np.eye(3), F, Q, np.array([[1.0, 0.0, 0.0]]), 1e-6, np.zeros(10))
    with pytest.raises(ValueError):
        sk.batch_filter_many(np.zeros((5, 3)), np.eye(3), F, Q, np.array([1.0, 0.0, 0.0]), 1e-6, zs)
    with pytest.raises(sk.StrutError):
        sk.batch_filter_many(np.zeros(3), np.eye(3), F, Q, np.array([1.0, 0.0, 0.0]), 1e-6, zs, threads=0)
    with pytest.raises(sk.StrutError):
        sk.batch_filter_many(np.zeros(3), -np.eye(3), F, Q, np.array([1.0, 0.0, 0.0]), 1e-6, zs)
