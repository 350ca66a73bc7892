"""Error model, quantisers, integration and calibration: thin exposure of the core."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

import strut_kf


def test_error_model_round_trip():
    m = strut_kf.AccelErrorModel(
        scale_factor=1.02,
        bias_mps2=0.05,
        cross_coupling_y=0.01,
        inclination_rad=0.002,
        temp_scale_coeff_per_k=1e-4,
        temp_bias_coeff_mps2_per_k=1e-3,
    )
    for a in (-3.0, 0.0, 0.7):
        meas = m.measure(a, cross_y_mps2=0.4, temperature_k=300.0)
        assert m.correct(meas, cross_y_mps2=0.4, temperature_k=300.0) == pytest.approx(a, abs=1e-12)
    meas = np.array([m.measure(a) for a in np.linspace(-1, 1, 11)])
    np.testing.assert_allclose(m.correct_array(meas), np.linspace(-1, 1, 11), atol=1e-12)
    assert m.gravity_error_mps2 == pytest.approx(9.80665 * np.sin(0.002))
    assert m.delta_a_p_mps2() == pytest.approx(0.05 / 1.02 + 9.80665 * np.sin(0.002))
    assert m.to_dict()["scale_factor"] == 1.02
    assert strut_kf.AccelErrorModel.paper_rig(1e-3).to_dict()["white_density_mps2_per_rthz"] > 0
    with pytest.raises(strut_kf.InvalidParameterError):
        strut_kf.AccelErrorModel(scale_factor=0.0)
    with pytest.raises(strut_kf.NonFiniteError):
        m.measure(float("nan"))


def test_encoder_and_adc():
    e = strut_kf.Encoder.paper_rig()
    assert e.step_m == pytest.approx(5e-3 / 1500)
    assert e.quantisation_noise_m == pytest.approx(e.step_m / np.sqrt(12))
    assert e.count(0.1) == round(0.1 / e.step_m)
    assert e.position_m(e.count(0.1)) == e.sample_m(0.1)
    assert abs(e.sample_m(0.1) - 0.1) <= e.step_m / 2
    a = strut_kf.Adc.paper_rig(0.1)
    code, sat = a.quantise_mps2(1.0)
    assert not sat and a.code_to_mps2(code) == pytest.approx(1.0, abs=a.step_mps2)
    lo, hi = a.range_mps2
    assert a.quantise_mps2(hi * 2)[1]
    assert a.bits == 16
    with pytest.raises(strut_kf.InvalidParameterError):
        strut_kf.Adc(40, 0.0, 10.0, 0.1)
    with pytest.raises(strut_kf.InvalidParameterError):
        strut_kf.Encoder(0, False, 3.0, 5e-3)


def test_double_integrate_matches_scipy(rng):
    dt = 1e-3
    a = rng.standard_normal(1000)
    v, p = strut_kf.double_integrate(a, dt_s=dt, v0_mps=0.1, p0_m=0.2)
    v_ref = 0.1 + cumulative_trapezoid(a, dx=dt, initial=0.0)
    p_ref = 0.2 + cumulative_trapezoid(v_ref, dx=dt, initial=0.0)
    np.testing.assert_allclose(v, v_ref, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(p, p_ref, rtol=1e-12, atol=1e-15)
    t = np.cumsum(np.full(1000, dt)) - dt
    v2, _ = strut_kf.double_integrate(a, t_s=t)
    np.testing.assert_allclose(v2, v_ref - 0.1, atol=1e-12)
    quad = strut_kf.double_integrate(np.full(50, 2.0), dt_s=0.1, rule="simpson")[1]
    np.testing.assert_allclose(quad, (np.arange(50) * 0.1) ** 2, atol=1e-12)
    v3, _ = strut_kf.double_integrate(a, dt_s=dt, rest_indices=[500])
    assert v3[500] == 0.0
    with pytest.raises(strut_kf.InvalidParameterError):
        strut_kf.double_integrate(a, dt_s=dt, t_s=t)
    with pytest.raises(strut_kf.InvalidParameterError):
        strut_kf.double_integrate(a, dt_s=dt, rule="euler")
    sv, sp = strut_kf.random_walk_sigma(0.01, 3.0)
    assert sv == pytest.approx(0.01 * np.sqrt(3.0)) and sp == pytest.approx(0.01 * 3.0)


def test_calibration(rng):
    a = np.concatenate([0.3 + 0.01 * rng.standard_normal(500), rng.standard_normal(500) * 2])
    segs = strut_kf.detect_static(a, 50, (0.05) ** 2, 100)
    assert segs and segs[0][0] == 0 and 400 <= segs[0][1] <= 550
    value, unc, dof = strut_kf.static_mean(a, segs)
    assert value == pytest.approx(0.3, abs=5 * unc) and dof > 0
    d, _, _ = strut_kf.delta_a_p_from_static(a, segs, 2.0)
    assert d == pytest.approx(value / 2.0)
    angles = np.deg2rad([0.0, 90.0, 180.0, 270.0, 45.0])
    k, b, delta = 1.01, 0.05, 1e-3
    means = k * 9.80665 * np.sin(angles + delta) + b
    fit = strut_kf.fit_tumble(angles, means)
    assert fit["scale_factor"][0] == pytest.approx(k, rel=1e-9)
    assert fit["bias_mps2"][0] == pytest.approx(b, abs=1e-9)
    assert fit["misalignment_rad"][0] == pytest.approx(delta, abs=1e-9)
    t = np.arange(4000) * 1e-3
    pos = 0.1 * np.sin(2 * np.pi * t)
    acc = -0.1 * (2 * np.pi) ** 2 * np.sin(2 * np.pi * t) * 1.03 + 0.02
    f = strut_kf.fit_against_encoder(acc, pos, 1e-3, 20)
    assert f["scale_factor"][0] == pytest.approx(1.03, rel=1e-3) and f["windows"] > 10
    with pytest.raises(strut_kf.NotFoundError):
        strut_kf.detect_static(rng.standard_normal(1000) * 5, 50, 1e-4, 100)
