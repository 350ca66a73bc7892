"""Model helpers against Van Loan's discretisation (scipy expm) and filterpy."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from filterpy.common import Q_discrete_white_noise

import strut_kf
from conftest import rel_err


def van_loan(a: np.ndarray, g: np.ndarray, q: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation of dx = A x dt + G dw, E[dw dwᵀ] = q dt (Van Loan 1978)."""
    n = a.shape[0]
    m = np.zeros((2 * n, 2 * n))
    m[:n, :n] = -a
    m[:n, n:] = q * g @ g.T
    m[n:, n:] = a.T
    e = scipy.linalg.expm(m * dt)
    f = e[n:, n:].T
    return f, f @ e[:n, n:]


@pytest.mark.parametrize("dt", [1e-3, 0.01, 0.5])
def test_constant_velocity_is_van_loan(dt):
    f, q = strut_kf.constant_velocity(dt, 2.5)
    a = np.array([[0.0, 1.0], [0.0, 0.0]])
    fr, qr = van_loan(a, np.array([[0.0], [1.0]]), 2.5, dt)
    assert rel_err(f, fr) <= 1e-14
    assert rel_err(q, qr) <= 1e-9  # expm's own accuracy on the tiny entries


@pytest.mark.parametrize("dt", [1e-3, 0.01, 0.5])
def test_constant_acceleration_is_van_loan(dt):
    f, q = strut_kf.constant_acceleration(dt, 0.7)
    a = np.diag([1.0, 1.0], k=1)
    fr, qr = van_loan(a, np.array([[0.0], [0.0], [1.0]]), 0.7, dt)
    assert rel_err(f, fr) <= 1e-14
    assert rel_err(q, qr) <= 1e-9


@pytest.mark.parametrize("dt", [1e-3, 0.1])
def test_discrete_models_match_filterpy(dt):
    _, q2 = strut_kf.constant_velocity_discrete(dt, 0.3)
    _, q3 = strut_kf.constant_acceleration_discrete(dt, 0.3)
    assert rel_err(q2, Q_discrete_white_noise(dim=2, dt=dt, var=0.09)) <= 1e-14
    assert rel_err(q3, Q_discrete_white_noise(dim=3, dt=dt, var=0.09)) <= 1e-14


def test_paper_q_corrects_only_entry_1_3():
    dt, sigma = 1e-3, 0.09
    qp = strut_kf.paper_q_printed(dt, sigma)
    qc = strut_kf.paper_q(dt, sigma)
    diff = np.abs(qp - qc) > 1e-12 * np.abs(qc)
    assert diff.sum() == 1 and diff[0, 2]
    assert np.allclose(qc, qc.T, rtol=0, atol=0)
    assert qc[2, 2] == pytest.approx(sigma)
    kf = strut_kf.KalmanFilter(np.zeros(3), np.eye(3))
    with pytest.raises(strut_kf.NotSymmetricError):
        kf.predict(strut_kf.paper_f(dt), qp)


def test_paper_f():
    f = strut_kf.paper_f(0.01)
    assert np.array_equal(f, np.array([[1, 0.01, 0.5e-4], [0, 1, 0.01], [0, 0, 1]]))


@pytest.mark.parametrize(
    "fn", [strut_kf.constant_velocity, strut_kf.constant_acceleration, strut_kf.paper_q]
)
def test_model_errors(fn):
    with pytest.raises(strut_kf.InvalidTimeStepError):
        fn(0.0, 1.0)
    with pytest.raises(strut_kf.InvalidTimeStepError):
        fn(float("nan"), 1.0)
    with pytest.raises(strut_kf.InvalidParameterError):
        fn(1e-3, -1.0)
