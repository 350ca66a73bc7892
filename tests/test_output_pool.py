"""The output pool of the batch functions: reused buffers never alias a live result, results do
not depend on it, it stays bounded and can be released or turned off."""

from __future__ import annotations

import copy
import os
import pickle
import subprocess
import sys
import threading
import weakref

import numpy as np
import pytest

import strut_kf as sk

# 50 000 steps of the 3-state model: xs 1.2 MB and Ps 3.6 MB, both above the pool's minimum.
T = 50_000


@pytest.fixture(autouse=True)
def fresh_pool():
    """Each test starts from an empty pool of the default bound (512 MiB), and restores the
    bound it found."""
    before = sk.output_pool_info()["max_bytes"]
    sk.set_output_pool(512 << 20)
    yield
    sk.set_output_pool(before)


def _model():
    dt = 1e-3
    h = np.array([[1.0, 0.0, 0.0]])
    return np.zeros(3), np.diag([1e-6, 4e-5, 3e-4]), sk.paper_f(dt), sk.paper_q(dt, 0.09), h


def _zs(seed: int, t: int = T) -> np.ndarray:
    rng = np.random.default_rng(seed)
    zs = (1e-7 * np.cumsum(rng.standard_normal(t))).reshape(-1, 1)
    zs[rng.random(t) < 0.05] = np.nan
    return zs


R = np.array([[9e-12]])


def _run(zs: np.ndarray):
    x0, p0, f, q, h = _model()
    return sk.batch_filter(x0, p0, f, q, h, R, zs)


def _reference(zs: np.ndarray):
    """The same run written into caller-owned arrays (`out=`), which bypasses the pool."""
    x0, p0, f, q, h = _model()
    out = (np.empty((len(zs), 3)), np.empty((len(zs), 3, 3)))
    return sk.batch_filter(x0, p0, f, q, h, R, zs, out=out)


def _assert_equal(got, want):
    for g, w in zip(got, want):
        assert g.shape == w.shape and g.dtype == w.dtype
        np.testing.assert_array_equal(g, w)


def _no_shared_memory(arrays):
    for i, a in enumerate(arrays):
        for b in arrays[i + 1 :]:
            assert not np.shares_memory(a, b)


def test_large_outputs_are_pooled_and_reused():
    zs = _zs(1)
    a = _run(zs)
    info = sk.output_pool_info()
    assert info["enabled"] and info["buffers"] == 2 and info["idle_buffers"] == 0
    assert info["bytes"] == a[0].nbytes + a[1].nbytes
    del a
    assert sk.output_pool_info()["idle_buffers"] == 2
    b = _run(zs)
    info = sk.output_pool_info()
    assert info["reuses"] == 2 and info["allocations"] == 2 and info["idle_buffers"] == 0
    _assert_equal(b, _reference(zs))


def test_reused_buffers_never_alias_live_results():
    zs1, zs2, zs3 = _zs(1), _zs(2), _zs(3)
    r1 = _run(zs1)
    r2 = _run(zs2)  # r1 is alive: new buffers
    _no_shared_memory([*r1, *r2])
    assert sk.output_pool_info()["reuses"] == 0
    del r1
    r3 = _run(zs3)  # takes r1's buffers, never r2's
    assert sk.output_pool_info()["reuses"] == 2
    _no_shared_memory([*r2, *r3])
    _assert_equal(r2, _reference(zs2))
    _assert_equal(r3, _reference(zs3))


def test_views_and_base_keep_a_buffer_busy():
    zs = _zs(4)
    xs, ps = _run(zs)
    part = xs[10:20]  # a view outlives the result
    base = ps.base  # so does a reference to the buffer itself
    want_part, want_p = part.copy(), ps.copy()
    del xs, ps
    assert sk.output_pool_info()["idle_buffers"] == 0
    r = _run(_zs(5))
    _no_shared_memory([part, base, *r])
    np.testing.assert_array_equal(part, want_part)
    np.testing.assert_array_equal(base[: want_p.size].reshape(want_p.shape), want_p)
    mv = memoryview(r[0])
    del r
    r2 = _run(_zs(6))  # r[0]'s buffer is held by the memoryview, r[1]'s is free
    assert not np.shares_memory(np.asarray(mv), r2[0])


def test_a_weak_reference_to_a_buffer_keeps_it_out_of_reuse():
    zs = _zs(23)
    xs, ps = _run(zs)
    w = weakref.ref(xs.base)  # not counted in the reference count
    want = xs.copy()
    del xs, ps
    r = _run(_zs(24))
    base = w()
    if base is not None:  # still reachable: it must not be the new result's memory
        assert not any(np.shares_memory(base, a) for a in r)
        np.testing.assert_array_equal(base[: want.size].reshape(want.shape), want)
        del base
    sk.release_output_pool()
    assert w() is None  # freed with the pool's reference, as a plain array would be


def test_reused_buffer_is_fully_overwritten():
    zs = _zs(7)
    xs, ps = _run(zs)
    xs[...] = np.nan  # poison the buffers, then give them back
    ps[...] = np.inf
    del xs, ps
    before = sk.output_pool_info()["reuses"]
    got = _run(zs)
    assert sk.output_pool_info()["reuses"] == before + 2
    _assert_equal(got, _reference(zs))


def test_identical_with_pool_on_and_off():
    x0, p0, f, q, h = _model()
    zs = _zs(8)
    zs_many = np.column_stack([_zs(s)[:, 0] for s in range(9, 17)])  # (T, 8): xs 9.6 MB
    calls = [
        lambda: sk.batch_filter(x0, p0, f, q, h, R, zs),
        lambda: sk.batch_filter_ll(x0, p0, f, q, h, R, zs),
        lambda: sk.batch_filter_many(x0, p0, f, q, h, 9e-12, zs_many, threads=2),
    ]
    # Pool on, run twice so the second run writes into reused (stale) buffers.
    on = [c() for c in calls]
    del on
    on = [c() for c in calls]
    assert sk.output_pool_info()["reuses"] == 5  # xs, Ps twice, the bank's xs (ll is small)
    sk.set_output_pool(0)
    assert not sk.output_pool_info()["enabled"]
    off = [c() for c in calls]
    info = sk.output_pool_info()
    assert info["buffers"] == 0 and info["bytes"] == 0
    for a, b in zip(on, off):
        for x, y in zip(a, b):
            assert x.shape == y.shape and x.dtype == y.dtype == np.float64
            assert x.flags.c_contiguous and x.flags.aligned and x.flags.writeable
            np.testing.assert_array_equal(x, y)


def test_dtype_shape_flags_pickle_copy():
    x0, p0, f, q, h = _model()
    zs = _zs(17)
    xs, ps, ll = sk.batch_filter_ll(x0, p0, f, q, h, R, zs)
    assert xs.shape == (T, 3) and ps.shape == (T, 3, 3) and ll.shape == (T,)
    for a in (xs, ps, ll):
        assert a.dtype == np.float64
        assert a.flags.c_contiguous and a.flags.aligned and a.flags.writeable
        b = pickle.loads(pickle.dumps(a))
        assert b.shape == a.shape and b.flags.c_contiguous
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(copy.deepcopy(a), a)
    # Small outputs (below min_bytes) are plain numpy.empty arrays, not pooled.
    before = sk.output_pool_info()
    small = sk.batch_filter(x0, p0, f, q, h, R, zs[:100])
    assert small[0].flags.owndata and small[1].flags.owndata
    assert sk.output_pool_info()["buffers"] == before["buffers"]


def test_out_is_untouched_by_the_pool():
    x0, p0, f, q, h = _model()
    zs = _zs(18)
    out = (np.empty((T, 3)), np.empty((T, 3, 3)))
    got = sk.batch_filter(x0, p0, f, q, h, R, zs, out=out)
    assert got[0] is out[0] and got[1] is out[1]
    assert sk.output_pool_info()["buffers"] == 0


def test_release_frees_idle_buffers_and_keeps_live_results():
    zs1, zs2 = _zs(19), _zs(20)
    live = _run(zs1)
    dropped = _run(zs2)
    idle = dropped[0].nbytes + dropped[1].nbytes
    del dropped
    info = sk.output_pool_info()
    assert info["buffers"] == 4 and info["idle_bytes"] == idle
    assert sk.release_output_pool() == idle
    info = sk.output_pool_info()
    assert info["buffers"] == 0 and info["bytes"] == 0
    _assert_equal(live, _reference(zs1))  # still valid: the result owns its buffer now
    assert sk.release_output_pool() == 0


def test_many_calls_stay_bounded():
    zs = _zs(21)
    for _ in range(30):
        _run(zs)
    info = sk.output_pool_info()
    assert info["buffers"] == 2 and info["allocations"] == 2 and info["reuses"] == 58
    # Results kept alive: the pool stops at its bounds; calls beyond them still work.
    sk.set_output_pool(8 << 20)  # 8 MiB: one result (4.8 MB) fits, two do not
    kept = [_run(zs) for _ in range(12)]
    info = sk.output_pool_info()
    assert info["bytes"] <= 8 << 20 and info["buffers"] <= info["max_buffers"]
    want = _reference(zs)
    for r in kept:
        _assert_equal(r, want)
    _no_shared_memory([a for r in kept for a in r])
    sk.set_output_pool(1 << 30)
    kept += [_run(zs) for _ in range(12)]
    info = sk.output_pool_info()
    assert info["buffers"] <= info["max_buffers"] and info["bytes"] <= 1 << 30
    del kept
    # A new size evicts idle buffers of the old one rather than growing past the bound.
    sk.set_output_pool(8 << 20)
    _run(zs)  # 1.2 + 3.6 MB kept
    _run(_zs(22, t=2 * T))  # xs takes the idle 3.6 MB; Ps (7.2 MB) evicts the 1.2 MB one
    info = sk.output_pool_info()
    assert info["bytes"] <= 8 << 20


def test_threads_never_share_buffers():
    seeds = list(range(30, 36))
    refs = {s: _reference(_zs(s)) for s in seeds}
    zss = {s: _zs(s) for s in seeds}
    errors: list[BaseException] = []
    live: list[tuple[np.ndarray, np.ndarray]] = []
    lock = threading.Lock()

    def work(s: int) -> None:
        try:
            for i in range(6):
                r = _run(zss[s])
                _assert_equal(r, refs[s])
                if i == 5:
                    with lock:
                        live.append(r)
        except BaseException as e:  # reported by the main thread
            errors.append(e)

    threads = [threading.Thread(target=work, args=(s,)) for s in seeds]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    _no_shared_memory([a for r in live for a in r])
    info = sk.output_pool_info()
    assert info["buffers"] <= info["max_buffers"] and info["bytes"] <= info["max_bytes"]


def _python(code: str, **env: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", code],
        env={**os.environ, **env},
        capture_output=True,
        text=True,
        check=False,
    )


def test_environment_variable_sets_or_disables_the_pool():
    code = "import strut_kf as sk; i = sk.output_pool_info(); print(i['enabled'], i['max_bytes'])"
    p = _python(code, STRUT_KF_OUTPUT_POOL_MB="0")
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["False", "0"]
    p = _python(code, STRUT_KF_OUTPUT_POOL_MB="64")
    assert p.stdout.split() == ["True", str(64 << 20)]
    p = _python(code, STRUT_KF_OUTPUT_POOL_MB="lots")
    assert p.returncode != 0 and "STRUT_KF_OUTPUT_POOL_MB" in p.stderr
