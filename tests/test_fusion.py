"""StrutFusion (streaming) against fuse (offline driver), and evaluate."""

from __future__ import annotations

import numpy as np
import pytest

import strut_kf

MS = 1_000_000


def synthetic_run(rng, seconds=2.0, offset_ns=500_000):
    """A 1 kHz accelerometer with bias and noise, a quantised 100 Hz encoder, a move of 300 mm."""
    n = int(seconds * 1000)
    t_ns = np.arange(n, dtype=np.int64) * MS
    t_s = t_ns * 1e-9
    w = np.pi / seconds
    pos = 0.15 * (1.0 - np.cos(w * t_s))
    acc = 0.15 * w**2 * np.cos(w * t_s) + 0.02 + 0.3 * rng.standard_normal(n)
    enc_t = np.arange(0, n * MS, 10 * MS, dtype=np.int64) + offset_ns
    enc_t = enc_t[enc_t < n * MS]
    step = strut_kf.Encoder.paper_rig().step_m
    enc_pos = np.round((0.15 * (1.0 - np.cos(w * enc_t * 1e-9))) / step) * step
    return t_ns, acc, enc_t, enc_pos, pos


def stream(config, t_ns, acc, enc_t, enc_pos):
    """The event order of the offline driver, with the streaming API."""
    f = strut_kf.StrutFusion(config)
    out = []
    j = 0

    def fix(k):
        try:
            f.fix_encoder(int(enc_t[k]), float(enc_pos[k]))
        except strut_kf.StrutError:
            pass

    for i in range(len(t_ns)):
        t = int(t_ns[i])
        while j < len(enc_t) and enc_t[j] < t:
            fix(j)
            j += 1
        f.step_accel(t, float(acc[i]))
        while j < len(enc_t) and enc_t[j] == t:
            fix(j)
            j += 1
        out.append(f.estimate())
    return f, out


@pytest.mark.parametrize("offset_ns", [0, 500_000])
@pytest.mark.parametrize(
    "config", ["paper", {"gate_chi2": 25.0, "process_noise": {"model": "paper", "q0_m2ps4": 1.0}}]
)
def test_streaming_equals_fuse(rng, offset_ns, config):
    t_ns, acc, enc_t, enc_pos, _ = synthetic_run(rng, offset_ns=offset_ns)
    enc_pos = enc_pos.copy()
    enc_pos[57] += 0.01  # a 10 mm glitch: gated with the gate, absorbed without
    acc = acc.copy()
    acc[300] = np.nan  # an invalid accelerometer sample
    res = strut_kf.fuse(t_ns, acc, enc_t, enc_pos, config=config)
    f, est = stream(config, t_ns, acc, enc_t, enc_pos)
    for key in (
        "position_m",
        "velocity_mps",
        "accel_bias_mps2",
        "sigma_position_m",
        "sigma_velocity_mps",
        "sigma_accel_bias_mps2",
    ):
        np.testing.assert_array_equal(res[key], [getattr(e, key) for e in est], err_msg=key)
    np.testing.assert_array_equal(res["t_ns"], t_ns)
    assert res["counters"] == f.counters
    assert res["flags"].dtype == np.uint16
    assert res["flags"][300] & strut_kf.FLAG_INVALID_INPUT
    assert strut_kf.FLAG_ACCEL_INVALID == strut_kf.FLAG_INVALID_INPUT
    if isinstance(config, dict):
        assert res["counters"]["gated"] == 1
        assert np.any(res["flags"] & strut_kf.FLAG_GATED)


def test_fuse_accuracy_and_smoothing(rng):
    t_ns, acc, enc_t, enc_pos, truth = synthetic_run(rng)
    res = strut_kf.fuse(t_ns, acc, enc_t, enc_pos, config="paper", smooth=True)
    for key in ("smoothed_position_m", "smoothed_velocity_mps", "smoothed_sigma_position_m"):
        assert res[key].shape == t_ns.shape
    fwd = strut_kf.evaluate(t_ns, res["position_m"], t_ns, truth)
    smo = strut_kf.evaluate(t_ns, res["smoothed_position_m"], t_ns, truth)
    assert fwd["n"] == len(t_ns)
    assert smo["std"] < fwd["std"] < 1e-4  # sub-0.1 mm, smoothing better still
    nis = res["nis"][~np.isnan(res["nis"])]
    assert nis[0] == 0.0  # the first fix initialises the filter: no innovation
    assert np.mean(nis[1:]) == pytest.approx(res["mean_nis"], rel=1e-12)
    assert np.isnan(res["innovation_m"][2])  # no fix since the previous sample


def test_evaluate_matches_numpy(rng):
    t = np.arange(1000, dtype=np.int64) * MS
    ref = np.sin(t * 1e-9)
    est = ref + 1e-3 * rng.standard_normal(t.size) + 1e-4
    s = strut_kf.evaluate(t, est, t, ref)
    e = est - ref
    assert s["n"] == 1000 and s["skipped"] == 0
    assert s["mean"] == pytest.approx(e.mean(), rel=1e-12)
    assert s["std"] == pytest.approx(e.std(), rel=1e-10)
    assert s["rms"] == pytest.approx(np.sqrt(np.mean(e**2)), rel=1e-12)
    assert s["max_abs"] == pytest.approx(np.abs(e).max(), rel=1e-15)
    valid = np.ones(t.size, dtype=bool)
    valid[100:200] = False
    s2 = strut_kf.evaluate(t, est, t, ref, ref_valid=valid, max_gap_ns=5 * MS)
    assert s2["skipped"] > 0


def test_streaming_api(rng):
    f = strut_kf.StrutFusion()
    assert not f.is_initialised and f.time_ns is None
    e = f.step_accel(0, 0.0)
    assert e.flags & strut_kf.FLAG_UNINITIALISED
    o = f.fix_encoder(0, 0.1)
    assert o.nis == 0.0 and f.is_initialised
    for k in range(1, 100):
        f.step_accel(k * MS, 0.0)
    o = f.fix_encoder(99 * MS, 0.1)
    assert o.innovation_var_m2 > 0
    assert f.estimate().position_m == pytest.approx(0.1, abs=1e-6)
    assert f.state.shape == (5,) and f.covariance.shape == (5, 5)
    with pytest.raises(strut_kf.NonMonotonicTimeError):
        f.step_accel(50 * MS, 0.0)
    # The core's one NaN policy: a non-finite fix is skipped, counted and flagged, not raised.
    invalid_before = f.counters["encoder_invalid"]
    assert f.fix_encoder(100 * MS, float("nan")) is None
    assert f.counters["encoder_invalid"] == invalid_before + 1
    assert f.estimate().flags & strut_kf.FLAG_ENCODER_INVALID
    assert f.config["r_encoder_m2"] == 9e-12
    f.reset()
    assert not f.is_initialised


def test_config_dict():
    physical = {"model": "physical", "accel_white_psd_m2ps3": 1e-4, "bias_rw_psd_m2ps5": 1e-8}
    f = strut_kf.StrutFusion({"process_noise": physical, "gate_chi2": None})
    cfg = f.config
    # The keys are the configuration file's, every field present.
    assert cfg["process_noise"] == physical
    assert cfg["gate_chi2"] is None and cfg["format"] == "strut_kf.fusion_config"
    for key in ("compliance_s2", "compliance_tau_s", "max_gap_s", "reacquire_after",
                "jerk_psd_m2ps5", "model_error_m", "accel_full_scale_mps2"):
        assert key in cfg, key
    assert strut_kf.StrutFusion(cfg).config == cfg
    with pytest.raises(strut_kf.InvalidParameterError, match="unknown field `r`"):
        strut_kf.StrutFusion({"r": 1.0})
    # The keys of the old dict are refused by name (CHANGELOG).
    with pytest.raises(strut_kf.InvalidParameterError, match="accel_white_psd"):
        strut_kf.StrutFusion({"accel_white_psd": 1e-4})
    with pytest.raises(strut_kf.InvalidParameterError):
        strut_kf.StrutFusion({"process_noise": {"model": "physical", "accel_white_psd_m2ps3": 1e-4}})
    with pytest.raises(strut_kf.InvalidParameterError):
        strut_kf.StrutFusion({"r_encoder_m2": -1.0})
    with pytest.raises(strut_kf.RunFileError):
        strut_kf.StrutFusion("textbook")  # a path that does not exist
    with pytest.raises(strut_kf.InvalidParameterError, match="renamed"):
        strut_kf.StrutFusion("best")
    with pytest.raises(strut_kf.InvalidParameterError, match="tune"):
        strut_kf.StrutFusion("auto")
    with pytest.raises(TypeError):
        strut_kf.StrutFusion(3)  # type: ignore[arg-type]
    # NumPy values are accepted where the file has numbers and lists.
    f = strut_kf.StrutFusion({"p0_diag": np.array([1e-6, 1e-4, 1e-2]), "r_encoder_m2": np.float64(4e-12)})
    assert f.config["p0_diag"] == [1e-6, 1e-4, 1e-2] and f.config["r_encoder_m2"] == 4e-12


def test_load_and_save_config_round_trip_every_field(tmp_path):
    cfg = strut_kf.StrutFusion({"gate_chi2": 16.0, "compliance_s2": 1e-4}).config
    cfg = {**cfg, "encoder_latency_s": 0.001, "accel_offset_mps2": 0.0125, "notes": ["a note"]}
    strut_kf.save_config(cfg, tmp_path / "m.json")
    back = strut_kf.load_config(tmp_path / "m.json")
    assert back == cfg
    with pytest.raises(strut_kf.InvalidParameterError, match="unknown field `gate`"):
        strut_kf.save_config({"gate": 1.0}, tmp_path / "bad.json")
    assert not (tmp_path / "bad.json").exists()
    (tmp_path / "v9.json").write_text('{"format": "strut_kf.fusion_config", "version": 9}')
    with pytest.raises(strut_kf.InvalidParameterError):
        strut_kf.load_config(tmp_path / "v9.json")
    with pytest.raises(strut_kf.RunFileError):
        strut_kf.load_config(tmp_path / "missing.json")


def test_fuse_errors(rng):
    t_ns, acc, enc_t, enc_pos, _ = synthetic_run(rng, seconds=0.1)
    with pytest.raises(strut_kf.NotFoundError):
        strut_kf.fuse(t_ns, acc, enc_t, enc_pos, config="paper", encoder_valid=np.zeros(enc_t.size, bool))
    with pytest.raises(strut_kf.ShapeError):
        strut_kf.fuse(t_ns, acc[:-1], enc_t, enc_pos, config="paper")
    with pytest.raises(TypeError, match="nanoseconds"):
        strut_kf.fuse(t_ns * 1e-9, acc, enc_t, enc_pos, config="paper")
    with pytest.raises(strut_kf.NonMonotonicTimeError):
        strut_kf.fuse(t_ns[::-1].copy(), acc, enc_t, enc_pos, config="paper")
    with pytest.raises(strut_kf.InvalidParameterError):
        strut_kf.fuse(-t_ns - 1, acc, enc_t, enc_pos, config="paper")
    with pytest.raises(strut_kf.TooShortError):
        strut_kf.fuse(t_ns[:0], acc[:0], enc_t, enc_pos, config="paper")

    # auto on a run too short to tune on says so, then fuses with the paper's configuration.
    with pytest.warns(UserWarning, match="auto could not tune"):
        res = strut_kf.fuse(t_ns[:50], acc[:50], enc_t[:5], enc_pos[:5])
    assert res["report"]["config"] == "paper (auto could not tune)"