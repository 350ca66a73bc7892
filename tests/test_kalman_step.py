"""KalmanFilter.step(z), the fused streaming call: the numbers of predict + update, their
errors, and the readers of the streaming calls' arguments (every layout and type numpy gives
reads as the general conversion reads it)."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter as FpKalmanFilter

import strut_kf
from conftest import random_model, rel_err, simulate

STEPS = 60
F3 = strut_kf.paper_f(1e-3)
Q3 = strut_kf.paper_q(1e-3, 0.09)
H3 = np.array([[1.0, 0.0, 0.0]])
R1 = np.array([[9e-12]])
P3 = np.diag([1e-6, 4e-5, 3e-4])


def same_innovation(a: strut_kf.Innovation, b: strut_kf.Innovation) -> bool:
    return (
        np.array_equal(a.y, b.y)
        and np.array_equal(a.S, b.S)
        and a.nis == b.nis
        and a.log_likelihood == b.log_likelihood
    )


def pair_and_step(model, gate=None):
    x0, p0, f, q, h, r = model
    pair = strut_kf.KalmanFilter(x0, p0)
    fused = strut_kf.KalmanFilter(x0, p0)
    if gate is not None:
        pair.gate = gate
        fused.gate = gate
    fused.set_model(f, q, h, r)
    return pair, fused


@pytest.mark.parametrize("n,m", [(1, 1), (3, 1), (3, 2), (6, 3), (9, 6)])
def test_step_equals_predict_then_update_exactly(rng, n, m):
    model = random_model(rng, n, m)
    _, _, f, q, h, r = model
    zs = simulate(rng, model, STEPS)
    zs[rng.choice(STEPS, size=STEPS // 5, replace=False)] = np.nan  # no measurement
    if m > 1:
        zs[3::7, 0] = np.nan  # partly missing
    pair, fused = pair_and_step(model)
    assert fused.dim_z == m  # set_model fixed M
    for z in zs:
        pair.predict(f, q)
        a = pair.update(z, h, r)
        b = fused.step(z)
        assert same_innovation(a, b)
        assert np.array_equal(pair.x, fused.x)
        assert np.array_equal(pair.P, fused.P)
        assert np.array_equal(pair.K, fused.K)


def test_step_on_the_paper_model_matches_filterpy(rng):
    zs = 1e-7 * np.cumsum(rng.standard_normal(2000))
    kf = strut_kf.KalmanFilter(np.zeros(3), P3)
    kf.set_model(F3, Q3, H3, R1)
    fp = FpKalmanFilter(dim_x=3, dim_z=1)
    fp.x = np.zeros((3, 1))
    fp.P, fp.F, fp.Q, fp.H, fp.R = P3.copy(), F3, Q3, H3, R1
    for z in zs:
        kf.step(z)  # a Python float
        fp.predict()
        fp.update(np.array([[z]]))
    assert rel_err(kf.x, fp.x.ravel()) <= 1e-10
    assert rel_err(kf.P, fp.P) <= 1e-10


def test_step_gate_and_infinity_leave_the_pairs_state(rng):
    """A gated or infinite z: the error of update, and the state predict + a failed update
    leave (the prediction applied)."""
    model = random_model(rng, 3, 1)
    _, _, f, q, h, r = model
    pair, fused = pair_and_step(model, gate=9.0)
    for z, exc in (([1e6], strut_kf.GatedError), ([np.inf], strut_kf.NonFiniteError)):
        pair.predict(f, q)
        with pytest.raises(exc) as want:
            pair.update(z, h, r)
        with pytest.raises(exc) as got:
            fused.step(z)
        assert str(got.value) == str(want.value)
        assert np.array_equal(pair.x, fused.x) and np.array_equal(pair.P, fused.P)


def test_step_nan_is_a_missing_measurement(rng):
    model = random_model(rng, 3, 2)
    _, _, f, q, h, r = model
    pair, fused = pair_and_step(model)
    pair.predict(f, q)
    a = pair.update([np.nan, np.nan], h, r)
    b = fused.step(np.array([np.nan, np.nan]))
    assert same_innovation(a, b) and b.nis == 0.0 and b.log_likelihood == 0.0
    assert np.array_equal(pair.x, fused.x) and np.array_equal(pair.P, fused.P)


BAD_Z = [
    (np.zeros(2), strut_kf.ShapeError),  # wrong length
    (np.zeros((1, 2)), strut_kf.ShapeError),
    (np.zeros((2, 2, 2)), strut_kf.ShapeError),
    (np.zeros(7), strut_kf.ShapeError),
    ([0.0, 1.0], strut_kf.ShapeError),
    (np.array(["a"]), TypeError),  # wrong dtype
    (np.array([1j]), TypeError),
    ("abc", TypeError),
    (None, TypeError),
    (object(), TypeError),
]


@pytest.mark.parametrize("case", range(len(BAD_Z)))
def test_step_bad_z_gives_updates_error_and_changes_nothing(case):
    z, exc = BAD_Z[case]
    kf = strut_kf.KalmanFilter(np.zeros(3), P3, dim_z=1)
    kf.set_model(F3, Q3, H3, R1)
    with pytest.raises(exc) as want:
        kf.update(z, H3, R1)
    with pytest.raises(exc) as got:
        kf.step(z)
    assert type(got.value) is type(want.value)
    assert str(got.value) == str(want.value)
    assert np.array_equal(kf.x, np.zeros(3)) and np.array_equal(kf.P, P3)


def test_step_without_a_model():
    kf = strut_kf.KalmanFilter(np.zeros(3), P3)
    with pytest.raises(strut_kf.InvalidParameterError, match="set_model"):
        kf.step(0.0)


BAD_MODEL = [
    ((np.eye(4), Q3, H3, R1), strut_kf.ShapeError, r"\(3, 3\)"),
    ((F3, Q3, np.ones((1, 2)), R1), strut_kf.ShapeError, r"\(M, 3\)"),
    ((F3, Q3, H3, np.eye(2)), strut_kf.ShapeError, r"\(1, 1\)"),
    ((F3, Q3, np.ones((7, 3)), np.eye(7)), strut_kf.InvalidParameterError, None),
    ((np.full((3, 3), np.nan), Q3, H3, R1), strut_kf.NonFiniteError, None),
    ((F3, Q3 + np.triu(np.ones((3, 3)), 1), H3, R1), strut_kf.NotSymmetricError, None),
    ((F3, Q3, np.array([[np.inf, 0.0, 0.0]]), R1), strut_kf.NonFiniteError, None),
    ((F3, Q3, H3, [[-1.0]]), strut_kf.NotPositiveDefiniteError, None),
    ((F3, Q3, H3, [["a"]]), TypeError, None),
]


@pytest.mark.parametrize("case", range(len(BAD_MODEL)))
def test_set_model_refuses_a_bad_model_and_changes_nothing(case):
    args, exc, match = BAD_MODEL[case]
    kf = strut_kf.KalmanFilter(np.zeros(3), P3)
    with pytest.raises(exc, match=match):
        kf.set_model(*args)
    assert np.array_equal(kf.x, np.zeros(3)) and np.array_equal(kf.P, P3)
    with pytest.raises(strut_kf.InvalidParameterError):
        kf.step(0.0)  # no model was stored


def test_set_model_keeps_the_fixed_m(rng):
    x0, p0, f, q, h, r = random_model(rng, 3, 2)
    kf = strut_kf.KalmanFilter(x0, p0, dim_z=2)
    with pytest.raises(strut_kf.ShapeError, match=r"\(2, 3\)"):
        kf.set_model(f, q, h[:1], r[:1, :1])
    kf.set_model(f, q, h, r)
    assert kf.dim_z == 2


def _layouts(a: np.ndarray) -> list[object]:
    """`a` as every kind of argument the streaming calls read."""
    out: list[object] = [
        a,
        np.asfortranarray(a),
        np.repeat(a, 2, axis=-1)[..., ::2],  # strided
        a.tolist(),
    ]
    if np.array_equal(a, np.round(a)):
        out.append(a.astype(np.int64))
    if a.size == 1:
        out += [float(a.ravel()[0]), np.float64(a.ravel()[0]), a.reshape(()), a.reshape(1)]
    return out


def test_streaming_arguments_read_alike_in_every_layout(rng):
    """predict/update/step give bit-identical numbers whatever the arguments' layout or type
    (the allocation-free readers against the general conversion)."""
    model = random_model(rng, 3, 1)
    x0, p0, f, q, h, r = model
    z = np.array([0.25])
    ref = strut_kf.KalmanFilter(x0, p0)
    ref.predict(f, q)
    ref_inn = ref.update(z, h, r)
    for ff in _layouts(f):
        kf = strut_kf.KalmanFilter(x0, p0)
        kf.predict(ff, q)
        kf.update(z, h, r)
        assert np.array_equal(kf.x, ref.x) and np.array_equal(kf.P, ref.P)
    for hh in _layouts(h):
        for rr in _layouts(r):
            kf = strut_kf.KalmanFilter(x0, p0)
            kf.predict(f, q)
            inn = kf.update(z, hh, rr)
            assert same_innovation(inn, ref_inn)
            assert np.array_equal(kf.x, ref.x) and np.array_equal(kf.P, ref.P)
    for zz in [*_layouts(z), z.reshape(1, 1), 0.25]:
        for call in ("pair", "step"):
            kf = strut_kf.KalmanFilter(x0, p0)
            if call == "pair":
                kf.predict(f, q)
                inn = kf.update(zz, h, r)
            else:
                kf.set_model(f, q, h.ravel(), r)  # (N,) for M = 1, as batch_filter takes it
                inn = kf.step(zz)
            assert same_innovation(inn, ref_inn), (call, zz)
            assert np.array_equal(kf.x, ref.x) and np.array_equal(kf.P, ref.P)


def test_float32_and_int_arguments_read_as_their_float64_values(rng):
    model = random_model(rng, 3, 1)
    x0, p0, f, q, h, r = model
    f32 = f.astype(np.float32)
    a = strut_kf.KalmanFilter(x0, p0)
    a.set_model(f32.astype(np.float64), q, np.array([[1.0, 0.0, 0.0]]), r)
    a.step(np.array([2.0]))
    b = strut_kf.KalmanFilter(x0, p0)
    b.predict(f32, q)
    b.update(np.array([2], dtype=np.int32), np.array([[1, 0, 0]]), r.astype(np.float64))
    assert np.array_equal(a.x, b.x) and np.array_equal(a.P, b.P)


def test_a_non_native_byte_order_reads_as_its_values(rng):
    model = random_model(rng, 2, 1)
    x0, p0, f, q, h, r = model
    a = strut_kf.KalmanFilter(x0, p0)
    a.predict(f, q)
    a.update([0.5], h, r)
    b = strut_kf.KalmanFilter(x0, p0)
    b.predict(f.astype(">f8"), q.astype(">f8"))
    b.update(np.array([0.5], dtype=">f8"), h.astype(">f8"), r.astype(">f8"))
    assert np.array_equal(a.x, b.x) and np.array_equal(a.P, b.P)
