"""Bad input raises a Python exception from every public function — never a Rust panic.

pyo3 turns a panic into ``pyo3_runtime.PanicException``, a ``BaseException``: the fuzz below
catches only ``Exception``, so a panic would fail it.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import strut_kf

I3 = np.eye(3)
F3 = strut_kf.paper_f(1e-3)
Q3 = strut_kf.paper_q(1e-3, 0.09)
H3 = np.array([[1.0, 0.0, 0.0]])
R1 = np.array([[1e-6]])
ZS = np.zeros((20, 1))
T_NS = np.arange(20, dtype=np.int64) * 1_000_000
ACC = np.zeros(20)

GARBAGE = [
    None,
    "abc",
    b"xyz",
    object(),
    [[1, 2], [3]],  # ragged
    np.array([1 + 2j, 3j]),
    np.array(["a", "b"]),
    np.array([None, 1.0], dtype=object),
    np.zeros((0,)),
    np.zeros((2, 2, 2, 2)),
    np.full((3, 3), np.nan),
    np.full((3, 3), np.inf),
    np.eye(10),
    np.zeros(10**6),
    -1,
    2**70,
    float("nan"),
    1e308,
    {},
]

# name -> (callable, valid positional arguments, valid keyword arguments)
CALLS = {
    "KalmanFilter": (strut_kf.KalmanFilter, (np.zeros(3), I3), {}),
    "batch_filter": (strut_kf.batch_filter, (np.zeros(3), I3, F3, Q3, H3, R1, ZS), {}),
    "batch_filter_ll": (strut_kf.batch_filter_ll, (np.zeros(3), I3, F3, Q3, H3, R1, ZS), {}),
    "rts_smooth": (strut_kf.rts_smooth, (np.zeros((20, 3)), np.array([I3] * 20), F3, Q3), {}),
    "steady_state_gain": (strut_kf.steady_state_gain, (F3, Q3, H3, R1), {}),
    "constant_velocity": (strut_kf.constant_velocity, (1e-3, 1.0), {}),
    "constant_velocity_discrete": (strut_kf.constant_velocity_discrete, (1e-3, 1.0), {}),
    "constant_acceleration": (strut_kf.constant_acceleration, (1e-3, 1.0), {}),
    "constant_acceleration_discrete": (strut_kf.constant_acceleration_discrete, (1e-3, 1.0), {}),
    "paper_f": (strut_kf.paper_f, (1e-3,), {}),
    "paper_q": (strut_kf.paper_q, (1e-3, 0.09), {}),
    "paper_q_printed": (strut_kf.paper_q_printed, (1e-3, 0.09), {}),
    "allan_deviation": (strut_kf.allan_deviation, (np.arange(100.0) % 7, 10.0), {}),
    "allan_analysis": (strut_kf.allan_analysis, (np.arange(1000.0) % 7, 10.0), {}),
    "StrutFusion": (strut_kf.StrutFusion, ("paper",), {}),
    "fuse": (strut_kf.fuse, (T_NS, ACC, T_NS[::5], np.zeros(4)), {"config": "paper"}),
    "evaluate": (strut_kf.evaluate, (T_NS, ACC, T_NS, ACC), {}),
    "AccelErrorModel": (strut_kf.AccelErrorModel, (), {"scale_factor": 1.0}),
    "Adc": (strut_kf.Adc, (16, 0.0, 10.0, 0.1), {}),
    "Encoder": (strut_kf.Encoder, (500, False, 3.0, 5e-3), {}),
    "double_integrate": (strut_kf.double_integrate, (ACC,), {"dt_s": 1e-3}),
    "random_walk_sigma": (strut_kf.random_walk_sigma, (0.01, 1.0), {}),
    "detect_static": (strut_kf.detect_static, (np.zeros(100), 10, 1e-3, 20), {}),
    "static_mean": (strut_kf.static_mean, (np.zeros(100), [(0, 50)]), {}),
    "delta_a_p_from_static": (strut_kf.delta_a_p_from_static, (np.zeros(100), [(0, 50)], 1.0), {}),
    "fit_tumble": (strut_kf.fit_tumble, (np.arange(5.0), np.sin(np.arange(5.0))), {}),
    "fit_against_encoder": (
        strut_kf.fit_against_encoder,
        (np.sin(np.arange(400) * 0.05), np.sin(np.arange(400) * 0.05), 1e-3, 5),
        {},
    ),
}


@pytest.mark.parametrize("name", sorted(CALLS))
def test_valid_call_works(name):
    fn, args, kwargs = CALLS[name]
    fn(*args, **kwargs)


@pytest.mark.parametrize("name", sorted(CALLS))
def test_garbage_never_panics(name):
    """Each argument replaced by each garbage value: a result or an Exception, never a panic."""
    fn, args, kwargs = CALLS[name]
    for i, g in itertools.product(range(len(args)), GARBAGE):
        bad = list(args)
        bad[i] = g
        try:
            fn(*bad, **kwargs)
        except Exception:  # noqa: BLE001 - any ordinary exception is the point
            pass
    for key, g in itertools.product(kwargs, GARBAGE):
        try:
            fn(*args, **{**kwargs, key: g})
        except Exception:  # noqa: BLE001
            pass


def test_methods_garbage_never_panic():
    kf = strut_kf.KalmanFilter(np.zeros(3), I3)
    kf_model = strut_kf.KalmanFilter(np.zeros(3), I3)
    kf_model.set_model(F3, Q3, H3, R1)
    f = strut_kf.StrutFusion()
    m = strut_kf.AccelErrorModel()
    e = strut_kf.Encoder.paper_rig()
    a = strut_kf.Adc.paper_rig(0.1)
    calls = [
        (kf.predict, (F3, Q3)),
        (kf.update, (np.zeros(1), H3, R1)),
        (kf.set_state, (np.zeros(3), I3)),
        (kf.set_gate, (1.0,)),
        (kf.set_model, (F3, Q3, H3, R1)),
        (kf_model.step, (np.zeros(1),)),
        (f.step_accel, (0, 0.0)),
        (f.fix_encoder, (0, 0.0)),
        (f.advance_to, (0,)),
        (m.measure, (0.0,)),
        (m.correct, (0.0,)),
        (m.correct_array, (ACC,)),
        (m.delta_a_p_mps2, (0.0,)),
        (e.count, (0.0,)),
        (e.sample_m, (0.0,)),
        (e.position_m, (0,)),
        (a.quantise_mps2, (0.0,)),
        (a.sample_mps2, (0.0,)),
        (a.code_to_mps2, (0,)),
    ]
    for fn, args in calls:
        for i, g in itertools.product(range(len(args)), GARBAGE):
            bad = list(args)
            bad[i] = g
            try:
                fn(*bad)
            except Exception:  # noqa: BLE001
                pass


def _readonly_out():
    xs, ps = np.empty((20, 3)), np.empty((20, 3, 3))
    xs.flags.writeable = False
    return xs, ps


def _aliased_out():
    ps = np.empty((20, 3, 3))
    return ps.reshape(-1)[:60].reshape(20, 3), ps  # xs is the start of Ps's memory


# Specific bad inputs that must raise, with the class they raise.
MUST_RAISE = [
    # wrong shapes name the expected shape
    (lambda: strut_kf.KalmanFilter(np.zeros(3), np.eye(2)), strut_kf.ShapeError, r"\(3, 3\)"),
    (lambda: strut_kf.KalmanFilter(np.zeros((3, 3)), I3), strut_kf.ShapeError, None),
    (lambda: strut_kf.batch_filter(np.zeros(3), I3, np.eye(2), Q3, H3, R1, ZS), strut_kf.ShapeError, r"\(3, 3\)"),
    (lambda: strut_kf.batch_filter(np.zeros(3), I3, F3, Q3, H3, R1, np.zeros((5, 2))), strut_kf.ShapeError, r"\(T, 1\)"),
    (lambda: strut_kf.batch_filter(np.zeros(3), I3, F3, Q3, np.ones((1, 2)), R1, ZS), strut_kf.ShapeError, r"\(M, 3\)"),
    (lambda: strut_kf.batch_filter(np.zeros(3), I3, F3, Q3, H3, np.eye(2), ZS), strut_kf.ShapeError, r"\(1, 1\)"),
    (lambda: strut_kf.rts_smooth(np.zeros((5, 3)), np.array([I3] * 4), F3, Q3), strut_kf.ShapeError, r"\(5, 3, 3\)"),
    (lambda: strut_kf.rts_smooth(np.zeros((5, 3)), np.array([I3] * 5), np.array([F3] * 4), Q3), strut_kf.ShapeError, None),
    (lambda: strut_kf.KalmanFilter(np.zeros(3), I3).predict(np.eye(4), Q3), strut_kf.ShapeError, r"\(3, 3\)"),
    (lambda: strut_kf.KalmanFilter(np.zeros(3), I3).update([0.0], np.ones((1, 2)), R1), strut_kf.ShapeError, r"\(1, 3\)"),
    # out= of batch_filter: shapes, types, layout, aliasing
    (lambda: strut_kf.batch_filter(np.zeros(3), I3, F3, Q3, H3, R1, ZS, out=(np.empty((20, 3)), np.empty((19, 3, 3)))), strut_kf.ShapeError, r"\(20, 3, 3\)"),
    (lambda: strut_kf.batch_filter(np.zeros(3), I3, F3, Q3, H3, R1, ZS, out=(np.empty((20, 2)), np.empty((20, 3, 3)))), strut_kf.ShapeError, r"\(20, 3\)"),
    (lambda: strut_kf.batch_filter(np.zeros(3), I3, F3, Q3, H3, R1, ZS, out=(np.empty(60), np.empty((20, 3, 3)))), strut_kf.ShapeError, r"\(20, 3\)"),
    (lambda: strut_kf.batch_filter(np.zeros(3), I3, F3, Q3, H3, R1, ZS, out=(np.empty((20, 3), np.float32), np.empty((20, 3, 3)))), TypeError, "float64"),
    (lambda: strut_kf.batch_filter(np.zeros(3), I3, F3, Q3, H3, R1, ZS, out=[np.empty((20, 3)), np.empty((20, 3, 3))]), TypeError, "tuple"),
    (lambda: strut_kf.batch_filter(np.zeros(3), I3, F3, Q3, H3, R1, ZS, out=(np.empty((20, 3)),)), TypeError, "tuple of 2"),
    (lambda: strut_kf.batch_filter_ll(np.zeros(3), I3, F3, Q3, H3, R1, ZS, out=(np.empty((20, 3)), np.empty((20, 3, 3)))), TypeError, "tuple of 3"),
    (lambda: strut_kf.batch_filter(np.zeros(3), I3, F3, Q3, H3, R1, ZS, out=(np.empty((3, 20)).T, np.empty((20, 3, 3)))), strut_kf.InvalidParameterError, "C-contiguous"),
    (lambda: strut_kf.batch_filter(np.zeros(3), I3, F3, Q3, H3, R1, ZS, out=(np.zeros((20, 3)), np.zeros((20, 3, 3)))[::-1]), strut_kf.ShapeError, None),
    (lambda: strut_kf.batch_filter(np.zeros(3), I3, F3, Q3, H3, R1, ZS, out=_readonly_out()), strut_kf.InvalidParameterError, "writeable"),
    (lambda: strut_kf.batch_filter(np.zeros(3), I3, F3, Q3, H3, R1, ZS, out=_aliased_out()), strut_kf.InvalidParameterError, "share no memory"),
    # dtypes
    (lambda: strut_kf.KalmanFilter(np.array(["a", "b", "c"]), I3), TypeError, "real numeric"),
    (lambda: strut_kf.KalmanFilter(np.zeros(3, complex), I3), TypeError, "complex"),
    (lambda: strut_kf.KalmanFilter("abc", I3), TypeError, None),
    (lambda: strut_kf.KalmanFilter(None, I3), TypeError, None),
    (lambda: strut_kf.batch_filter(np.zeros(3), I3, F3, Q3, H3, R1, [[None]] * 3), TypeError, None),
    (lambda: strut_kf.evaluate(T_NS * 1.0, ACC, T_NS, ACC), TypeError, "nanoseconds"),
    # NaN / inf where not allowed
    (lambda: strut_kf.KalmanFilter([0.0, np.nan, 0.0], I3), strut_kf.NonFiniteError, None),
    (lambda: strut_kf.KalmanFilter(np.zeros(3), np.full((3, 3), np.nan)), strut_kf.NonFiniteError, None),
    (lambda: strut_kf.KalmanFilter(np.zeros(3), I3).predict(np.full((3, 3), np.nan), Q3), strut_kf.NonFiniteError, None),
    (lambda: strut_kf.batch_filter(np.zeros(3), I3, F3, Q3, H3, R1, np.full((4, 1), np.inf)), strut_kf.NonFiniteError, None),
    (lambda: strut_kf.allan_deviation([1.0, 2.0, np.inf, 3.0], 1.0), strut_kf.NonFiniteError, None),
    (lambda: strut_kf.paper_f(np.nan), strut_kf.InvalidTimeStepError, None),
    # definiteness and symmetry
    (lambda: strut_kf.KalmanFilter(np.zeros(2), [[1.0, 2.0], [2.0, 1.0]]), strut_kf.NotPositiveDefiniteError, None),
    (lambda: strut_kf.KalmanFilter(np.zeros(2), [[1.0, 0.5], [0.0, 1.0]]), strut_kf.NotSymmetricError, None),
    (lambda: strut_kf.batch_filter(np.zeros(3), I3, F3, Q3, H3, [[-1.0]], ZS), strut_kf.NotPositiveDefiniteError, "step 0"),
    # unsupported and huge sizes
    (lambda: strut_kf.KalmanFilter(np.zeros(10), np.eye(10)), strut_kf.InvalidParameterError, "1 to 9 states"),
    (lambda: strut_kf.KalmanFilter(np.zeros(0), np.eye(0)), strut_kf.InvalidParameterError, None),
    (lambda: strut_kf.KalmanFilter(np.zeros(3), I3, dim_z=7), strut_kf.InvalidParameterError, None),
    (lambda: strut_kf.KalmanFilter(np.zeros(3), I3).update(np.zeros(7), np.zeros((7, 3)), np.eye(7)), strut_kf.InvalidParameterError, None),
    (lambda: strut_kf.batch_filter(np.zeros(10), np.eye(10), np.eye(10), np.eye(10), np.ones((1, 10)), R1, ZS), strut_kf.InvalidParameterError, None),
    (lambda: strut_kf.batch_filter(np.zeros(3), I3, F3, Q3, np.ones((7, 3)), np.eye(7), np.zeros((2, 7))), strut_kf.InvalidParameterError, None),
    (lambda: strut_kf.rts_smooth(np.zeros((2, 12)), np.zeros((2, 12, 12)), np.eye(12), np.eye(12)), strut_kf.InvalidParameterError, None),
    (lambda: strut_kf.steady_state_gain(np.eye(10), np.eye(10), np.ones((1, 10)), R1), strut_kf.InvalidParameterError, None),
    (lambda: strut_kf.KalmanFilter(np.zeros(3), I3).predict(F3, Q3, B=np.ones((3, 10)), u=np.ones(10)), strut_kf.InvalidParameterError, None),
    (lambda: strut_kf.detect_static(np.zeros(100), 2**40, 1e-3, 20), strut_kf.StrutError, None),
    (lambda: strut_kf.StrutFusion().step_accel(2**64, 0.0), OverflowError, None),
    (lambda: strut_kf.StrutFusion().step_accel(-1, 0.0), OverflowError, None),
    # parameters out of range
    (lambda: strut_kf.steady_state_gain(F3, Q3, H3, R1, max_iter=0), strut_kf.InvalidParameterError, None),
    (lambda: strut_kf.steady_state_gain(2 * I3, I3, np.zeros((1, 3)), R1, max_iter=50), strut_kf.NoConvergenceError, None),
    (lambda: strut_kf.static_mean(np.zeros(10), [(5, 50)]), strut_kf.StrutError, None),
    (lambda: strut_kf.fit_tumble([0.0, 1.0], [0.0, 1.0]), strut_kf.StrutError, None),
    (lambda: strut_kf.evaluate(T_NS, ACC[:3], T_NS, ACC), strut_kf.LengthMismatchError, None),
]


@pytest.mark.parametrize("case", range(len(MUST_RAISE)))
def test_bad_input_raises(case):
    fn, exc, match = MUST_RAISE[case]
    with pytest.raises(exc, match=match):
        fn()


def test_batch_filter_out_overlapping_zs_is_refused():
    buf = np.zeros(80)
    zs = buf[:20].reshape(20, 1)
    with pytest.raises(strut_kf.InvalidParameterError, match="share no memory"):
        strut_kf.batch_filter(np.zeros(3), I3, F3, Q3, H3, R1, zs, out=(buf[:60].reshape(20, 3), np.empty((20, 3, 3))))
    # Disjoint parts of one buffer are fine.
    xs, _ = strut_kf.batch_filter(np.zeros(3), I3, F3, Q3, H3, R1, zs, out=(buf[20:].reshape(20, 3), np.empty((20, 3, 3))))
    assert np.array_equal(xs, strut_kf.batch_filter(np.zeros(3), I3, F3, Q3, H3, R1, ZS)[0])
