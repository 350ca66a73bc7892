//! Regression tests from the fuzzer (`fuzz/`, target `fusion_ops`): extreme but finite inputs
//! through `StrutFusion`.

use strut_kf::strut::fusion::{FusionConfig, StrutFusion};

const S: u64 = 1_000_000_000;

/// Whether `P` is still PSD by its diagonal and 2×2 minors.
fn psd(f: &StrutFusion<f64>) -> bool {
    let p = f.covariance();
    (0..3).all(|i| p[(i, i)] >= 0.0)
        && (0..3).all(|i| (0..i).all(|j| p[(i, j)].powi(2) <= p[(i, i)] * p[(j, j)] * (1.0 + 1e-9)))
}

/// After a gap of `gap_s` without any sample, two fixes 84 µs apart, the second far off.
fn after_gap(gap_s: u64) -> (bool, StrutFusion<f64>) {
    let mut f = StrutFusion::new(FusionConfig::<f64>::paper()).unwrap();
    f.fix_encoder(0, 0.1).unwrap();
    f.step_accel(0, 0.0).unwrap();
    let t1 = gap_s * S;
    let _ = f.fix_encoder(t1, 0.1);
    let ok1 = psd(&f);
    let _ = f.fix_encoder(t1 + 83_886, 1e3);
    (ok1 && psd(&f), f)
}

/// The gaps up to a day keep `P` PSD (the filter's normal range, and far beyond it).
#[test]
fn long_gaps_keep_p_psd() {
    for gap in [1, 10, 100, 1000, 10_000, 86_400] {
        let (ok, f) = after_gap(gap);
        assert!(ok, "gap {gap} s: P = {}", f.covariance());
    }
}

/// Fuzzer finding (`fuzz/regressions/fusion_ops-negative-pvv`): after a gap of years without
/// a sample, the predicted `P` spans ~30 orders of magnitude (P_pp ≈ R, P_vv ≈ 10¹⁶ m²/s²) and
/// the Joseph update of the next fixes cancels catastrophically: `P_vv` comes out negative
/// (−4.0 in the fuzzer's case), silently (σ_v is clamped to 0 by `estimate()`). Proposed fix in
/// docs/reliability.md (a maximum propagation interval that re-initialises the filter).
#[test]
fn gap_of_years_keeps_p_psd() {
    for gap in [1_000_000, 100_000_000, 3_000_000_000] {
        let (ok, f) = after_gap(gap);
        assert!(ok, "gap {gap} s: P = {}", f.covariance());
    }
}

/// The fuzzer's own input, replayed: `fuzz/regressions/fusion_ops-negative-pvv` through the
/// harness is reproduced by `cargo run --release --bin replay -- <file>` in `fuzz/`; here the
/// essential sequence: a filter left at P_vv ≈ 2·10¹⁶ m²/s² gets a fix 84 µs later.
#[test]
fn huge_velocity_variance_then_fix_keeps_p_psd() {
    let mut f = StrutFusion::new(FusionConfig::<f64>::paper()).unwrap();
    f.fix_encoder(0, 0.1).unwrap();
    // ~82 years at the paper's Q: P_vv grows as q·t.
    let t = 2_594_143_451_743_885_721;
    let _ = f.fix_encoder(t, 0.1);
    let _ = f.fix_encoder(t + 83_886, 2.97e284);
    let _ = f.fix_encoder(t + 2 * 83_886, 2.97e284);
    assert!(psd(&f), "P = {}", f.covariance());
}
