"""The binding surface is derived, not copied: every field of a configuration and every counter
reaches Python from the core's and the file format's own lists. Each field gets a distinct value,
goes through serde (the configuration file) or the core's counters, and must come back under its
own name with its own value — a field dropped or swapped on the way fails here."""

from __future__ import annotations

import json

import pytest

import strut_kf

MS = 1_000_000

# Every key of the configuration file (docs/cli.md, format version 5), each with a value no
# other key has.
DISTINCT = {
    "process_noise": {"model": "physical", "accel_white_psd_m2ps3": 1.25e-4,
                      "bias_rw_psd_m2ps5": 3.5e-9},
    "r_encoder_m2": 7.0e-12,
    "p0_diag": [1.1e-6, 2.2e-4, 3.3e-2],
    "gate_chi2": 31.0,
    "dropout_after_s": 0.061,
    "max_latency_s": 0.042,
    "compliance_s2": 4.4e-5,
    "compliance_tau_s": 0.0037,
    "max_gap_s": 17.0,
    "reacquire_after": 23,
    "jerk_psd_m2ps5": 55.0,
    "backlash_m": 7.7e-6,
    "model_error_m": 6.6e-6,
    "shared_model_error_m": 3.3e-6,
    "accel_full_scale_mps2": 88.0,
    "accel_offset_mps2": 0.0123,
    "encoder_latency_s": 0.0009,
    "notes": ["every field distinct"],
}


def test_every_configuration_field_survives_the_file_and_the_filter(tmp_path):
    path = tmp_path / "distinct.json"
    strut_kf.save_config(DISTINCT, path)
    on_disk = json.loads(path.read_text())  # what serde wrote
    loaded = strut_kf.load_config(path)
    for key, value in DISTINCT.items():
        assert on_disk[key] == value, key
        assert loaded[key] == value, key
    assert loaded["format"] == "strut_kf.fusion_config" and loaded["version"] == 5
    # The filter's own configuration: every filter field, none of the file-only ones.
    shown = strut_kf.StrutFusion(loaded).config
    for key, value in DISTINCT.items():
        if key in ("accel_offset_mps2", "encoder_latency_s", "notes"):
            assert key not in shown, key
        else:
            assert shown[key] == value, key
    # And the key set is exactly the documented schema.
    assert set(loaded) == set(DISTINCT) | {"format", "version"}


def test_every_counter_reaches_python_under_its_name():
    f = strut_kf.StrutFusion({"gate_chi2": 9.0, "max_gap_s": 0.5})

    def attempt(call, *args):
        try:
            call(*args)
        except strut_kf.StrutError:
            pass

    t = 0
    for i in range(200):  # 200 samples, 20 fixes
        t = i * MS
        attempt(f.step_accel, t, 0.0)
        if i % 10 == 0:
            attempt(f.fix_encoder, t, 0.0)
    for k in range(3):  # 3 accelerometer samples out of order
        attempt(f.step_accel, 10 * MS + k, 0.0)
    for k in range(4):  # 4 invalid accelerometer samples
        t += MS
        attempt(f.step_accel, t, float("nan"))
    for _ in range(5):  # 5 invalid encoder fixes
        attempt(f.fix_encoder, t, float("nan"))
    for k in range(6):  # 6 gated fixes (1 m off)
        t += MS
        attempt(f.step_accel, t, 0.0)
        attempt(f.fix_encoder, t, 1.0)
    for _ in range(2):  # 2 re-initialisations after gaps longer than max_gap_s
        t += 1000 * MS
        attempt(f.step_accel, t, 0.0)
        attempt(f.fix_encoder, t, 0.0)
    c = f.counters
    assert list(c) == strut_kf.COUNTER_NAMES
    assert c["accel_samples"] == 200 + 4 + 6 + 2  # the 3 out of order are refused, not processed
    assert c["accel_invalid"] == 4
    assert c["out_of_order"] == 3
    assert c["encoder_invalid"] == 5
    assert c["gated"] == 6
    assert c["reinitialised"] == 2
    assert c["fixes"] == 20 + 2
    assert len(set(c.values())) == len(c)  # distinct: no counter shows another's value


@pytest.mark.parametrize("bit", range(len(strut_kf.FLAG_NAMES)))
def test_every_flag_bit_has_a_constant_named_after_the_cores_name(bit):
    name = strut_kf.FLAG_NAMES[bit]
    assert getattr(strut_kf, f"FLAG_{name.upper()}") == 1 << bit
