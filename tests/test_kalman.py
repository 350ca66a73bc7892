"""KalmanFilter, batch_filter, rts_smooth and steady_state_gain against filterpy and scipy."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from filterpy.kalman import KalmanFilter as FpKalmanFilter
from filterpy.kalman import rts_smoother

import strut_kf
from conftest import random_model, rel_err, simulate

# Relative agreement with filterpy (same Joseph form; filterpy inverts S, the core solves by
# Cholesky): measured ≤ 1e-13 on these models, asserted at 1e-10.
TOL_FILTERPY = 1e-10
STEPS = 60


def filterpy_batch(model, zs):
    x0, p0, f, q, h, r = model
    n, m = x0.size, h.shape[0]
    kf = FpKalmanFilter(dim_x=n, dim_z=m)
    kf.x = x0.reshape(n, 1).copy()
    kf.P = p0.copy()
    kf.F, kf.Q, kf.H, kf.R = f, q, h, r
    rows = [None if np.all(np.isnan(z)) else z.reshape(m, 1) for z in zs]
    means, covs, _, _ = kf.batch_filter(rows)
    return means.reshape(len(zs), n), covs


def with_missing_rows(rng, zs):
    zs = zs.copy()
    idx = rng.choice(len(zs), size=len(zs) // 5, replace=False)
    zs[idx] = np.nan
    return zs


@pytest.mark.parametrize("n", [1, 2, 3, 6])
@pytest.mark.parametrize("m", [1, 2, 3])
def test_batch_filter_matches_filterpy(rng, n, m):
    model = random_model(rng, n, m)
    zs = with_missing_rows(rng, simulate(rng, model, STEPS))
    xs, ps = strut_kf.batch_filter(*model, zs)
    assert xs.shape == (STEPS, n) and ps.shape == (STEPS, n, n)
    fx, fp = filterpy_batch(model, zs)
    assert rel_err(xs, fx) <= TOL_FILTERPY
    assert rel_err(ps, fp) <= TOL_FILTERPY
    assert np.array_equal(ps, np.transpose(ps, (0, 2, 1)))  # exactly symmetric


@pytest.mark.parametrize("n", [2, 3, 6])
def test_partially_missing_equals_reduced_update(rng, n):
    """A NaN entry of z is the exact update with that row of H and R removed."""
    model = random_model(rng, n, 3)
    x0, p0, f, q, h, r = model
    zs = simulate(rng, model, STEPS)
    zs[5::7, 1] = np.nan
    zs[3::11, [0, 2]] = np.nan
    xs, ps = strut_kf.batch_filter(*model, zs)
    kf = FpKalmanFilter(dim_x=n, dim_z=3)
    kf.x = x0.reshape(n, 1).copy()
    kf.P = p0.copy()
    for k, z in enumerate(zs):
        kf.predict(F=f, Q=q)
        keep = ~np.isnan(z)
        kf.dim_z = int(keep.sum())
        kf.update(z[keep].reshape(-1, 1), R=r[np.ix_(keep, keep)], H=h[keep])
        assert rel_err(xs[k], kf.x.ravel()) <= TOL_FILTERPY
        assert rel_err(ps[k], kf.P) <= TOL_FILTERPY


@pytest.mark.parametrize("n,m", [(1, 1), (3, 1), (3, 2), (6, 3), (9, 6)])
def test_streaming_equals_batch(rng, n, m):
    model = random_model(rng, n, m)
    x0, p0, f, q, h, r = model
    zs = with_missing_rows(rng, simulate(rng, model, STEPS))
    xs, ps, ll = strut_kf.batch_filter_ll(*model, zs)
    kf = strut_kf.KalmanFilter(x0, p0)
    for k, z in enumerate(zs):
        kf.predict(f, q)
        inn = kf.update(z, h, r)
        # M = 1 batches use the core's scalar fast path: equal to rounding.
        assert rel_err(kf.x, xs[k]) <= 1e-12
        assert rel_err(kf.P, ps[k]) <= 1e-12
        assert inn.log_likelihood == pytest.approx(ll[k], rel=1e-12, abs=1e-300)
    assert kf.dim_z == m


# m = 1, 2 keep y and S inline in the Innovation, m = 3, 6 on the heap (kalman.rs `Entries`).
@pytest.mark.parametrize("n,m", [(3, 1), (3, 2), (4, 3), (9, 6)])
def test_innovation_fields(rng, n, m):
    model = random_model(rng, n, m)
    x0, p0, f, q, h, r = model
    kf = strut_kf.KalmanFilter(x0, p0, dim_z=m)
    kf.predict(f, q)
    x_prior, p_prior = kf.x, kf.P
    z = rng.normal(size=m)
    inn = kf.update(z, h, r)
    y = z - h @ x_prior
    s = h @ p_prior @ h.T + r
    assert inn.y.shape == (m,) and inn.S.shape == (m, m)
    assert rel_err(inn.y, y) <= 1e-13
    assert rel_err(inn.S, s) <= 1e-13
    nis = float(y @ np.linalg.solve(s, y))
    assert inn.nis == pytest.approx(nis, rel=1e-12)
    ll = -0.5 * (nis + np.log(np.linalg.det(s)) + m * np.log(2 * np.pi))
    assert inn.log_likelihood == pytest.approx(ll, rel=1e-12)
    k = p_prior @ h.T @ np.linalg.inv(s)
    assert rel_err(kf.K, k) <= 1e-12


def test_all_nan_update_is_skipped(rng):
    x0, p0, f, q, h, r = random_model(rng, 3, 2)
    kf = strut_kf.KalmanFilter(x0, p0)
    inn = kf.update([np.nan, np.nan], h, r)
    assert np.array_equal(kf.x, x0) and inn.nis == 0.0 and inn.log_likelihood == 0.0
    assert np.array_equal(inn.y, np.zeros(2)) and np.array_equal(inn.S, np.eye(2))
    x3, p3, _, _, h3, r3 = random_model(rng, 4, 3)
    inn = strut_kf.KalmanFilter(x3, p3).update([np.nan] * 3, h3, r3)
    assert np.array_equal(inn.y, np.zeros(3)) and np.array_equal(inn.S, np.eye(3))
    with pytest.raises(strut_kf.NonFiniteError):
        kf.update([np.inf, 0.0], h, r)


def test_gate_rejects_and_leaves_state(rng):
    x0, p0, f, q, h, r = random_model(rng, 2, 1)
    kf = strut_kf.KalmanFilter(x0, p0)
    assert kf.gate is None
    kf.gate = 9.0
    assert kf.gate == 9.0
    x_before, p_before = kf.x, kf.P
    with pytest.raises(strut_kf.GatedError) as info:
        kf.update([1e6], h, r)
    assert info.value.nis > 9.0
    assert np.array_equal(kf.x, x_before) and np.array_equal(kf.P, p_before)
    kf.set_gate(None)
    kf.update([1e6], h, r)
    with pytest.raises(strut_kf.InvalidParameterError):
        kf.set_gate(-1.0)


def test_dim_z_is_fixed(rng):
    x0, p0, f, q, h, r = random_model(rng, 3, 2)
    kf = strut_kf.KalmanFilter(x0, p0)
    assert kf.dim_z is None
    kf.predict(f, q)
    kf.update([0.1, 0.2], h, r)
    assert kf.dim_z == 2
    with pytest.raises(strut_kf.ShapeError, match=r"\(2,\)"):
        kf.update([0.1], h[:1], r[:1, :1])
    kf2 = strut_kf.KalmanFilter(x0, p0, dim_z=1)
    with pytest.raises(strut_kf.ShapeError):
        kf2.update([0.1, 0.2], h, r)


def test_predict_with_control_matches_filterpy(rng):
    x0, p0, f, q, h, r = random_model(rng, 3, 1)
    b = rng.standard_normal((3, 2))
    u = rng.standard_normal(2)
    kf = strut_kf.KalmanFilter(x0, p0)
    kf.predict(f, q, B=b, u=u)
    fp = FpKalmanFilter(dim_x=3, dim_z=1)
    fp.x = x0.reshape(3, 1).copy()
    fp.P, fp.F, fp.Q, fp.B = p0.copy(), f, q, b
    fp.predict(u=u.reshape(2, 1))
    assert rel_err(kf.x, fp.x.ravel()) <= 1e-13
    assert rel_err(kf.P, fp.P) <= 1e-13
    with pytest.raises(strut_kf.InvalidParameterError):
        kf.predict(f, q, B=b)


@pytest.mark.parametrize("n", [1, 2, 3, 6])
@pytest.mark.parametrize("per_step", [False, True])
def test_rts_smooth_matches_filterpy(rng, n, per_step):
    model = random_model(rng, n, 1)
    zs = with_missing_rows(rng, simulate(rng, model, STEPS))
    _, _, f, q, _, _ = model
    xs, ps = strut_kf.batch_filter(*model, zs)
    if per_step:
        fs = np.array([f * (1.0 + 0.01 * k / STEPS) for k in range(STEPS)])
        qs = np.array([q * (1.0 + 0.1 * k / STEPS) for k in range(STEPS)])
    else:
        fs = np.array([f] * STEPS)
        qs = np.array([q] * STEPS)
    sx, sp = strut_kf.rts_smooth(xs, ps, fs if per_step else f, qs if per_step else q)
    fx, fp, _, _ = rts_smoother(xs.copy(), ps.copy(), fs, qs)
    # filterpy inverts the prior covariance; the core solves by Cholesky. Measured ≲ 1e-12.
    assert rel_err(sx, fx) <= TOL_FILTERPY
    assert rel_err(sp, fp) <= TOL_FILTERPY
    assert np.array_equal(sx[-1], xs[-1])


def test_steady_state_gain_matches_scipy_dare():
    dt = 1e-3
    f = strut_kf.paper_f(dt)
    q = strut_kf.paper_q(dt, 0.09)
    h = np.array([[1.0, 0.0, 0.0]])
    r = np.array([[9e-12]])
    k, p = strut_kf.steady_state_gain(f, q, h, r)
    p_ref = scipy.linalg.solve_discrete_are(f.T, h.T, q, r)
    k_ref = p_ref @ h.T @ np.linalg.inv(h @ p_ref @ h.T + r)
    assert k.shape == (3, 1) and p.shape == (3, 3)
    # scipy's Schur-based DARE is itself accurate to ~1e-9 relative on this stiff model.
    assert rel_err(p, p_ref) <= 1e-6
    assert rel_err(k, k_ref) <= 1e-6
    # The time-varying filter converges to the same gain.
    kf = strut_kf.KalmanFilter(np.zeros(3), np.diag([1e-6, 4e-5, 3e-4]))
    for _ in range(20000):
        kf.predict(f, q)
        kf.update([0.0], h, r)
    assert rel_err(kf.K, k) <= 1e-6


def test_batch_filter_accepts_int_and_float32(rng):
    model = random_model(rng, 2, 1)
    zs = simulate(rng, model, 10)
    xs, _ = strut_kf.batch_filter(*model, zs)
    x0, p0, f, q, h, r = model
    xs32, _ = strut_kf.batch_filter(
        x0.astype(np.float32), p0, f, q, h, r, zs.astype(np.float32)
    )
    assert rel_err(xs32, xs) < 1e-5
    xs_i, _ = strut_kf.batch_filter(
        np.zeros(2, dtype=np.int64), np.eye(2, dtype=np.int32), f, q, h, r, zs
    )
    xs_f, _ = strut_kf.batch_filter(np.zeros(2), np.eye(2), f, q, h, r, zs)
    assert np.array_equal(xs_i, xs_f)
    # column-vector conventions (filterpy's (n, 1)) and (T,) measurements for M = 1
    xs_c, _ = strut_kf.batch_filter(x0.reshape(2, 1), p0, f, q, h.ravel(), r, zs.ravel())
    assert np.array_equal(xs_c, xs)


def test_batch_filter_reads_any_memory_layout(rng):
    """A Fortran-ordered or strided zs gives the numbers of the C-ordered one (zs is read in
    place only when C-contiguous; a Fortran array's memory is its transpose)."""
    model = random_model(rng, 3, 2)
    zs = with_missing_rows(rng, simulate(rng, model, STEPS))
    xs, ps, ll = strut_kf.batch_filter_ll(*model, zs)
    for other in (np.asfortranarray(zs), np.repeat(zs, 2, axis=0)[::2]):
        xo, po, lo = strut_kf.batch_filter_ll(*model, other)
        assert np.array_equal(xo, xs) and np.array_equal(po, ps) and np.array_equal(lo, ll)


@pytest.mark.parametrize("n,m", [(3, 1), (2, 1), (3, 2)])
def test_batch_filter_out_equals_fresh(rng, n, m):
    """out= fills the given arrays with the numbers of a fresh call and returns them."""
    model = random_model(rng, n, m)
    zs = with_missing_rows(rng, simulate(rng, model, STEPS))
    xs, ps = strut_kf.batch_filter(*model, zs)
    out = (np.full((STEPS, n), np.nan), np.full((STEPS, n, n), np.nan))
    got = strut_kf.batch_filter(*model, zs, out=out)
    assert got[0] is out[0] and got[1] is out[1]
    assert np.array_equal(out[0], xs) and np.array_equal(out[1], ps)
    # Reused: overwritten with the same numbers.
    strut_kf.batch_filter(*model, zs, out=out)
    assert np.array_equal(out[0], xs) and np.array_equal(out[1], ps)
    xs_l, ps_l, ll = strut_kf.batch_filter_ll(*model, zs)
    assert np.array_equal(xs_l, xs) and np.array_equal(ps_l, ps)
    out3 = (np.empty((STEPS, n)), np.empty((STEPS, n, n)), np.empty(STEPS))
    got = strut_kf.batch_filter_ll(*model, zs, out=out3)
    assert all(g is o for g, o in zip(got, out3))
    assert np.array_equal(out3[2], ll)
    assert strut_kf.batch_filter(*model, zs, out=None)[0].shape == (STEPS, n)


def test_batch_filter_paper_model_matches_filterpy_long(rng):
    """The paper's model (the unit-row fast path of the binding) against filterpy over a
    longer series with gaps, posteriors and log-likelihoods."""
    dt = 1e-3
    f, q = strut_kf.paper_f(dt), strut_kf.paper_q(dt, 0.09)
    h, r = np.array([[1.0, 0.0, 0.0]]), np.array([[9e-12]])
    x0, p0 = np.zeros(3), np.diag([1e-6, 4e-5, 3e-4])
    zs = (1e-7 * np.cumsum(rng.standard_normal(2000))).reshape(-1, 1)
    zs[100:140] = np.nan
    xs, ps, ll = strut_kf.batch_filter_ll(x0, p0, f, q, h, r, zs)
    fx, fp = filterpy_batch((x0, p0, f, q, h, r), zs)
    assert rel_err(xs, fx) <= TOL_FILTERPY
    assert rel_err(ps, fp) <= TOL_FILTERPY
    assert np.all(ll[100:140] == 0.0) and np.all(ll[:100] != 0.0)


def test_batch_filter_error_names_step(rng):
    model = random_model(rng, 2, 1)
    zs = simulate(rng, model, 10)
    zs[4, 0] = np.inf
    with pytest.raises(strut_kf.NonFiniteError, match="step 4"):
        strut_kf.batch_filter(*model, zs)


def test_paper_model_filter_runs_and_converges():
    dt = 1e-3
    f, q = strut_kf.paper_f(dt), strut_kf.paper_q(dt, 0.09)
    h, r = np.array([[1.0, 0.0, 0.0]]), np.array([[9e-12]])
    t = np.arange(2000) * dt
    zs = (1e-3 * t).reshape(-1, 1)
    xs, ps = strut_kf.batch_filter(np.zeros(3), np.diag([1e-6, 4e-5, 3e-4]), f, q, h, r, zs)
    assert abs(xs[-1, 1] - 1e-3) < 1e-5
    assert np.all(np.linalg.eigvalsh(ps[-1]) > -1e-18)
