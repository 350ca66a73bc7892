"""allan_deviation against allantools' oadev(..., data_type="freq")."""

from __future__ import annotations

import allantools
import numpy as np
import pytest

import strut_kf

# Both integrate to phase and sum the same second differences; measured ≤ 1e-12 relative.
TOL = 1e-10


@pytest.mark.parametrize("n", [3, 100, 10_007])
def test_octave_taus_match_allantools(rng, n):
    y = 0.3 * rng.standard_normal(n) + np.cumsum(1e-4 * rng.standard_normal(n)) + 9.81
    taus, adev = strut_kf.allan_deviation(y, 100.0)
    t_ref, ad_ref, _, _ = allantools.oadev(y, rate=100.0, data_type="freq", taus="octave")
    np.testing.assert_allclose(taus, t_ref, rtol=1e-15)
    np.testing.assert_allclose(adev, ad_ref, rtol=TOL)


def test_given_taus_match_allantools(rng):
    y = rng.standard_normal(5000)
    given = np.array([0.5, 0.01, 0.013, 0.1, 0.1, 2.0, 30.0, 1e3])  # unsorted, dups, too long
    taus, adev = strut_kf.allan_deviation(y, 200.0, taus=given)
    t_ref, ad_ref, _, _ = allantools.oadev(y, rate=200.0, data_type="freq", taus=given)
    np.testing.assert_allclose(taus, t_ref, rtol=1e-15)
    np.testing.assert_allclose(adev, ad_ref, rtol=TOL)


def test_allan_analysis_white_noise(rng):
    rate = 1000.0
    density = 0.01  # m/s²/√Hz
    y = density * np.sqrt(rate) * rng.standard_normal(200_000)
    res = strut_kf.allan_analysis(y, rate)
    _, adev = strut_kf.allan_deviation(y, rate)
    np.testing.assert_array_equal(res["adev"], adev)
    vrw = res["terms"]["velocity_random_walk"]
    assert vrw is not None
    assert vrw["value"] == pytest.approx(density, rel=0.1)
    lo, hi = vrw["ci95"]
    assert lo < vrw["value"] < hi


def test_allan_errors(rng):
    with pytest.raises(strut_kf.NonFiniteError):
        strut_kf.allan_deviation([1.0, np.nan, 2.0, 3.0], 1.0)
    with pytest.raises(strut_kf.TooShortError):
        strut_kf.allan_deviation([1.0, 2.0], 1.0)
    with pytest.raises(strut_kf.InvalidParameterError):
        strut_kf.allan_deviation(rng.standard_normal(10), 0.0)
    with pytest.raises(strut_kf.InvalidParameterError):
        strut_kf.allan_deviation(rng.standard_normal(10), 1.0, taus=[-1.0])
    with pytest.raises(strut_kf.ShapeError):
        strut_kf.allan_deviation(np.zeros((3, 3)), 1.0)


def test_allan_analysis_reads_no_term_off_a_few_scattered_clusters():
    """White noise has one term, N. Reading every point (min_clusters=1) the longest τ, with two
    or three clusters, could show a spurious slope; with the default (10 clusters) no term is
    read there, and the analysis says which τ it left out."""
    rate = 1000.0
    spurious = 0
    for seed in range(8):
        y = 0.3 * np.random.default_rng(seed).standard_normal(20_000)
        strict = strut_kf.allan_analysis(y, rate)
        loose = strut_kf.allan_analysis(y, rate, min_clusters=1)
        np.testing.assert_array_equal(strict["adev"], loose["adev"])  # same points
        clusters = np.asarray(strict["clusters"])
        dropped = np.asarray(strict["dropped_taus"])
        np.testing.assert_array_equal(dropped, np.asarray(strict["taus"])[clusters < 10])
        assert dropped.size > 0 and np.asarray(loose["dropped_taus"]).size == 0
        for name, term in strict["terms"].items():
            if term is not None:
                assert term["tau_s"] < dropped.min(), name
        assert strict["terms"]["velocity_random_walk"] is not None
        spurious += loose["terms"]["quantisation"] is not None
        assert [k for k, t in strict["terms"].items() if t is not None] == ["velocity_random_walk"]
    assert spurious > 0  # reading every point finds a 'quantisation' term in white noise
    # Requested taus longer than the record are named, not dropped silently.
    res = strut_kf.allan_analysis(0.3 * np.random.default_rng(0).standard_normal(2000), rate,
                                  taus=[0.001, 0.01, 0.1, 5.0])
    np.testing.assert_array_equal(res["unused_taus"], [5.0])
