"""Hexapod kinematics: inverse kinematics against numpy/scipy, forward round trip, strict mode,
a failed row, and the pose covariance against numpy's J⁻¹ Σ J⁻ᵀ."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import strut_kf
from strut_kf import Hexapod

# Inverse kinematics against numpy (same formula, other rounding), m.
TOL_IK_M = 1e-14
# Forward kinematics round trip (the solver's residual target is 1e-12 m).
TOL_FK = 1e-10
# Covariance against numpy, relative to its largest entry.
TOL_COV_REL = 1e-10


def numpy_lengths(hex_: Hexapod, positions: np.ndarray, quats: np.ndarray) -> np.ndarray:
    """|t + R a_i - b_i| with scipy's rotation ([x, y, z, w] order, as strut_kf)."""
    rot = Rotation.from_quat(quats)
    a = hex_.platform_joints_m
    b = hex_.base_joints_m
    out = np.empty((len(positions), 6))
    for k, (t, r) in enumerate(zip(positions, rot)):
        out[k] = np.linalg.norm(t + r.apply(a) - b, axis=1)
    return out


def numpy_jacobian(hex_: Hexapod, position: np.ndarray, quat: np.ndarray) -> np.ndarray:
    ra = Rotation.from_quat(quat).apply(hex_.platform_joints_m)
    leg = position + ra - hex_.base_joints_m
    u = leg / np.linalg.norm(leg, axis=1, keepdims=True)
    return np.hstack([u, np.cross(ra, u)])


def trajectory(n: int, home: np.ndarray, seed: int = 7) -> tuple[np.ndarray, np.ndarray]:
    """A 10 kHz circle of 50 mm radius with a precessing 0.1 rad tilt about `home`."""
    t = np.arange(n) * 1e-4
    w = 2 * np.pi
    positions = home + np.column_stack(
        [0.05 * np.cos(w * t), 0.05 * np.sin(w * t), 0.01 * np.sin(0.5 * w * t)]
    )
    rotvec = np.column_stack(
        [0.1 * np.sin(0.5 * w * t), 0.1 * np.cos(0.5 * w * t), 0.05 * np.sin(0.25 * w * t)]
    )
    return positions, Rotation.from_rotvec(rotvec).as_quat()


@pytest.fixture
def hexapod() -> Hexapod:
    return Hexapod.preset("gough_stewart_6_6")


def test_presets_are_listed_and_carry_their_source():
    names = Hexapod.preset_names()
    assert {"gough_stewart_6_6", "rubin_camera", "rubin_m2"} <= set(names)
    for name in names:
        h = Hexapod.preset(name)
        assert h.name == name
        assert h.source
        assert h.leg_range_m.shape == (6, 2)
        assert np.all(h.leg_range_m[:, 0] < h.leg_range_m[:, 1])
    assert "ts_mthexapod" in Hexapod.preset("rubin_camera").source
    with pytest.raises(strut_kf.InvalidParameterError, match="gough_stewart_6_6"):
        Hexapod.preset("nope")


def test_leg_lengths_match_numpy(hexapod):
    positions, quats = trajectory(500, np.array([0.0, 0.0, 0.7]))
    ours = hexapod.leg_lengths(positions, quats)
    assert ours.shape == (500, 6)
    np.testing.assert_allclose(ours, numpy_lengths(hexapod, positions, quats), rtol=0, atol=TOL_IK_M)


def test_custom_geometry_round_trips_and_matches_numpy():
    ang_b = np.deg2rad([-10, 10, 110, 130, 230, 250])
    ang_p = np.deg2rad([-45, 45, 75, 165, 195, 285])
    base = np.column_stack([0.6 * np.cos(ang_b), 0.6 * np.sin(ang_b), np.zeros(6)])
    plat = np.column_stack([0.3 * np.cos(ang_p), 0.3 * np.sin(ang_p), np.zeros(6)])
    h = Hexapod(base, plat)
    assert h.name is None and h.home is None and h.leg_range_m is None
    np.testing.assert_array_equal(h.base_joints_m, base)
    pos = np.array([[0.01, -0.02, 0.7]])
    quat = Rotation.from_rotvec([0.05, 0.02, -0.1]).as_quat()[None, :]
    np.testing.assert_allclose(h.leg_lengths(pos, quat), numpy_lengths(h, pos, quat), atol=TOL_IK_M)
    # Similar hexagons with corresponding corners joined: singular everywhere.
    with pytest.raises(strut_kf.ArchitecturallySingularError) as info:
        Hexapod(base, 0.5 * base)
    assert info.value.condition > 1e10


def test_forward_round_trip_from_the_previous_row(hexapod):
    home_pos, home_quat = hexapod.home
    positions, quats = trajectory(2000, home_pos)
    lengths = hexapod.leg_lengths(positions, quats)
    pos, q, iters = hexapod.forward(lengths, positions[0], quats[0])
    assert pos.shape == (2000, 3) and q.shape == (2000, 4) and iters.dtype == np.int64
    np.testing.assert_allclose(pos, positions, atol=TOL_FK)
    # q and -q are the same rotation: compare the rotation between them.
    err = (Rotation.from_quat(q) * Rotation.from_quat(quats).inv()).magnitude()
    assert np.max(err) < TOL_FK
    assert iters.max() <= 3
    np.testing.assert_allclose(hexapod.leg_lengths(pos, q), lengths, atol=1e-12)


def test_failed_row_is_nan_and_the_next_restarts_from_the_last_good(hexapod):
    home_pos, home_quat = hexapod.home
    positions, quats = trajectory(6, home_pos)
    lengths = hexapod.leg_lengths(positions, quats)
    lengths[2] = [0.1, 3.0, 0.1, 3.0, 0.1, 3.0]  # no pose has these
    lengths[4, 0] = np.nan
    pos, q, iters = hexapod.forward(lengths, home_pos, home_quat)
    assert list(iters[[2, 4]]) == [-1, -1]
    assert np.all(np.isnan(pos[[2, 4]])) and np.all(np.isnan(q[[2, 4]]))
    good = [0, 1, 3, 5]
    np.testing.assert_allclose(pos[good], positions[good], atol=TOL_FK)
    # Rows 3 and 5 started from rows 1 and 3 (0.2 ms away), not from the failed rows.
    assert iters[3] <= 3 and iters[5] <= 3
    with pytest.raises(strut_kf.NoConvergenceError, match="row 2") as info:
        hexapod.forward(lengths, home_pos, home_quat, strict=True)
    assert info.value.iterations >= 1 and info.value.residual_m > 0.1
    with pytest.raises(strut_kf.NonFiniteError, match="row 1"):
        hexapod.forward(lengths[3:], home_pos, home_quat, strict=True)


def test_forward_options_and_singular_pose(hexapod):
    home_pos, home_quat = hexapod.home
    far = hexapod.leg_lengths(
        np.array([[0.05, 0.0, 0.7]]), Rotation.from_rotvec([0, 0, 0.2]).as_quat()[None, :]
    )
    _, _, iters = hexapod.forward(far, home_pos, home_quat, max_iterations=1)
    assert iters[0] == -1
    _, _, iters = hexapod.forward(far, home_pos, home_quat, tolerance_m=1e-9)
    assert iters[0] >= 1
    with pytest.raises(strut_kf.InvalidParameterError, match="FK options"):
        hexapod.forward(far, home_pos, home_quat, tolerance_m=-1.0)
    # Platform in the base plane: every leg horizontal.
    flat = np.zeros(3)
    flat_lengths = hexapod.leg_lengths(flat[None, :], home_quat[None, :])
    with pytest.raises(strut_kf.SingularJacobianError) as info:
        hexapod.forward(flat_lengths, flat, home_quat, strict=True)
    assert info.value.condition > 1e10
    assert hexapod.condition_number(flat, home_quat) > 1e10
    assert hexapod.condition_number(home_pos, home_quat) < 100


def test_jacobian_and_rates_match_numpy(hexapod):
    pos = np.array([0.02, 0.01, 0.68])
    quat = Rotation.from_rotvec([0.04, 0.08, -0.12]).as_quat()
    j = hexapod.jacobian(pos, quat)
    np.testing.assert_allclose(j, numpy_jacobian(hexapod, pos, quat), atol=1e-14)
    v, w = np.array([0.1, -0.05, 0.02]), np.array([0.3, -0.2, 0.5])
    np.testing.assert_allclose(
        hexapod.length_rates(pos, quat, v, w), j @ np.concatenate([v, w]), atol=1e-14
    )


@pytest.mark.parametrize("full", [False, True])
def test_pose_covariance_matches_numpy(hexapod, full):
    pos = np.array([0.02, -0.01, 0.71])
    quat = Rotation.from_rotvec([0.05, -0.04, 0.2]).as_quat()
    sigma = np.array([2e-6, 2e-6, 2e-6, 2e-6, 2e-6, 5e-6])
    if full:
        corr = np.eye(6) + 0.3 * (np.eye(6, k=1) + np.eye(6, k=-1))
        leg_cov = corr * np.outer(sigma, sigma)
    else:
        leg_cov = sigma**2
    ours = hexapod.pose_covariance(pos, quat, leg_cov)
    j_inv = np.linalg.inv(numpy_jacobian(hexapod, pos, quat))
    cov_l = leg_cov if full else np.diag(leg_cov)
    expect = j_inv @ cov_l @ j_inv.T
    assert ours.shape == (6, 6)
    np.testing.assert_allclose(ours, expect, rtol=0, atol=TOL_COV_REL * np.abs(expect).max())
    np.testing.assert_array_equal(ours, ours.T)


def test_bad_inputs_raise_value_errors(hexapod):
    home_pos, home_quat = hexapod.home
    with pytest.raises(strut_kf.ShapeError, match=r"\(6, 3\)"):
        Hexapod(np.zeros((5, 3)), np.zeros((6, 3)))
    base = hexapod.base_joints_m
    nan_base = base.copy()
    nan_base[1, 1] = np.nan
    with pytest.raises(strut_kf.NonFiniteError):
        Hexapod(nan_base, hexapod.platform_joints_m)
    twin = base.copy()
    twin[3] = twin[0]
    with pytest.raises(strut_kf.InvalidParameterError, match="distinct"):
        Hexapod(twin, hexapod.platform_joints_m)
    with pytest.raises(strut_kf.ShapeError, match=r"\(n, 3\)"):
        hexapod.leg_lengths(np.zeros(3), home_quat)
    with pytest.raises(strut_kf.ShapeError, match=r"\(2, 4\)"):
        hexapod.leg_lengths(np.zeros((2, 3)), np.zeros((3, 4)))
    with pytest.raises(strut_kf.InvalidParameterError, match="row 1"):
        hexapod.leg_lengths(np.zeros((2, 3)), np.array([home_quat, [0.0, 0.0, 0.0, 2.0]]))
    with pytest.raises(strut_kf.ShapeError, match=r"\(n, 6\)"):
        hexapod.forward(np.zeros((4, 5)), home_pos, home_quat)
    with pytest.raises(strut_kf.ShapeError, match=r"\(4,\)"):
        hexapod.forward(np.ones((1, 6)), home_pos, home_quat[:3])
    with pytest.raises(strut_kf.NonFiniteError):
        hexapod.jacobian(np.array([np.nan, 0, 0.7]), home_quat)
    with pytest.raises(strut_kf.ShapeError, match=r"\(6,\) or \(6, 6\)"):
        hexapod.pose_covariance(home_pos, home_quat, np.ones(5))
    asym = np.eye(6) * 1e-12
    asym[0, 1] = 1e-13
    with pytest.raises(strut_kf.NotSymmetricError):
        hexapod.pose_covariance(home_pos, home_quat, asym)
    with pytest.raises(strut_kf.NotPositiveDefiniteError):
        hexapod.pose_covariance(home_pos, home_quat, -np.ones(6))
    with pytest.raises(TypeError):
        hexapod.jacobian(np.array(["a", "b", "c"]), home_quat)
    # Every one of these is a ValueError to callers who do not care which.
    assert issubclass(strut_kf.SingularJacobianError, ValueError)


def test_garbage_never_panics(hexapod):
    """Each argument of each method replaced by each garbage value of the house fuzz list:
    a result or an ordinary Exception, never a Rust panic (a BaseException)."""
    import itertools

    from test_bad_input import GARBAGE

    home_pos, home_quat = hexapod.home
    lengths = hexapod.leg_lengths(home_pos[None, :], home_quat[None, :])
    calls = [
        (Hexapod, (hexapod.base_joints_m, hexapod.platform_joints_m)),
        (Hexapod.preset, ("rubin_camera",)),
        (hexapod.leg_lengths, (home_pos[None, :], home_quat[None, :])),
        (hexapod.length_rates, (home_pos, home_quat, np.zeros(3), np.zeros(3))),
        (hexapod.forward, (lengths, home_pos, home_quat)),
        (hexapod.jacobian, (home_pos, home_quat)),
        (hexapod.condition_number, (home_pos, home_quat)),
        (hexapod.pose_covariance, (home_pos, home_quat, np.full(6, 1e-12))),
    ]
    raised = 0
    for fn, args in calls:
        fn(*args)  # the valid call works
        for i, g in itertools.product(range(len(args)), GARBAGE):
            bad = list(args)
            bad[i] = g
            try:
                fn(*bad)
            except Exception:  # noqa: BLE001 - any ordinary exception is the point
                raised += 1
    assert raised > 0.9 * sum(len(a) for _, a in calls) * len(GARBAGE) - 20
    for g in GARBAGE:
        for kw in ("strict", "tolerance_m", "max_iterations"):
            try:
                hexapod.forward(lengths, home_pos, home_quat, **{kw: g})
            except Exception:  # noqa: BLE001
                pass
