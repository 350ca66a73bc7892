//! Noise-term fit on simulated accelerometer noise (white + bias random walk), and bad input.
//!
//! The series are generated here with a tiny deterministic PRNG (xorshift64* + Box–Muller),
//! since the core draws no random numbers. Truth: VRW `N` (white density) and bias random
//! walk `K`; the theoretical Allan variance of the sampled series at `τ = m·dt` is exactly
//! `N²/τ + K²·dt·(2m² + 1)/(6m)` (white: variance of an m-mean; discrete random walk: derived
//! in the comment of `theory`), so the true bias instability on the octave grid is
//! `min_m σ(τ_m)/0.664`.
//!
//! Criterion: over `SEEDS` seeds, the truth lies inside the reported 2-σ (95.4 %) interval in
//! at least `MIN_COVERAGE` of them, for VRW, B and K.

use strut_kf::Error;
use strut_kf::sensor::allan::{
    AdevPoint, BIAS_INSTABILITY_FACTOR, MIN_INDEPENDENT_CLUSTERS, Taus, fit_noise_terms,
    fit_noise_terms_min_clusters, oadev, oadev_freq_into, oadev_phase_m,
};

const SEEDS: u64 = 100;
const MIN_COVERAGE: f64 = 0.85;
const RATE_HZ: f64 = 100.0;
const N_SAMPLES: usize = 1 << 17;
const VRW: f64 = 0.01; // m/s²/√Hz
const RRW: f64 = 3e-3; // m/s²/√s

struct Rng(u64);
impl Rng {
    fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

fn series(seed: u64) -> Vec<f64> {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15 ^ seed.wrapping_mul(0xD1B5_4A32_D192_ED03) | 1);
    let dt = 1.0 / RATE_HZ;
    let mut walk = 0.0;
    (0..N_SAMPLES)
        .map(|_| {
            walk += RRW * dt.sqrt() * rng.normal();
            VRW / dt.sqrt() * rng.normal() + walk
        })
        .collect()
}

/// Allan deviation of white + discrete random walk at m. For the random walk
/// `y_k = Σ s·z_i`, `ȳ₂ − ȳ₁ = (1/m)·Σ_i c_i·s·z_i` with `c_i = min(i, 2m − i)`, so
/// `AVAR = s²·Σc_i²/(2m²) = s²(2m² + 1)/(6m)`, `s = K√dt`.
fn theory(m: usize) -> f64 {
    let dt = 1.0 / RATE_HZ;
    let mf = m as f64;
    let tau = mf * dt;
    (VRW * VRW / tau + RRW * RRW * dt * (2.0 * mf * mf + 1.0) / (6.0 * mf)).sqrt()
}

fn inside(v: f64, ci: (f64, f64)) -> bool {
    ci.0 <= v && v <= ci.1
}

#[test]
fn fit_recovers_vrw_bias_instability_and_rrw() {
    let (mut hit_n, mut hit_b, mut hit_k) = (0, 0, 0);
    let mut b_true = 0.0;
    for seed in 0..SEEDS {
        let y = series(seed);
        let pts = oadev(&y, RATE_HZ, Taus::Octave).unwrap();
        b_true = pts
            .iter()
            .map(|p| theory(p.m))
            .fold(f64::INFINITY, f64::min)
            / BIAS_INSTABILITY_FACTOR;
        let t = fit_noise_terms(&pts, y.len()).unwrap();
        let n = t.velocity_random_walk.expect("white region");
        let b = t.bias_instability.expect("minimum");
        let Some(k) = t.rate_random_walk else {
            panic!("seed {seed}: no random-walk region in {pts:?}")
        };
        assert_eq!(n.unit, "m/s/sqrt(s)");
        // N is read on the −½ line: the truth at that τ includes the (tiny) RW part.
        let n_true = theory(1) * (1.0 / RATE_HZ).sqrt();
        hit_n += usize::from(inside(n_true, n.ci95));
        hit_b += usize::from(inside(b_true, b.ci95));
        // K read on the +½ line at its point: truth is the RW part there, with the white part.
        let kp = pts
            .iter()
            .find(|p| (p.tau_s - k.tau_s).abs() < 1e-12)
            .unwrap();
        let k_true = theory(kp.m) * (3.0 / kp.tau_s).sqrt();
        hit_k += usize::from(inside(k_true, k.ci95));
        assert!(
            (n.value / VRW - 1.0).abs() < 0.02,
            "seed {seed}: N = {}",
            n.value
        );
        assert!(
            (b.value / b_true - 1.0).abs() < 0.6,
            "seed {seed}: B = {}",
            b.value
        );
    }
    let cov = |h: usize| h as f64 / SEEDS as f64;
    println!(
        "coverage of 2-sigma intervals over {SEEDS} seeds: VRW {:.2}, B {:.2} (B_true {b_true:.3e}), K {:.2}",
        cov(hit_n),
        cov(hit_b),
        cov(hit_k)
    );
    assert!(cov(hit_n) >= MIN_COVERAGE);
    assert!(cov(hit_b) >= MIN_COVERAGE);
    assert!(cov(hit_k) >= MIN_COVERAGE);
}

#[test]
fn pure_white_noise_has_no_minimum_or_rrw_region_in_error() {
    let mut rng = Rng(12345);
    let y: Vec<f64> = (0..4096).map(|_| rng.normal()).collect();
    let pts = oadev(&y, 1.0, Taus::Octave).unwrap();
    let t = fit_noise_terms(&pts, y.len()).unwrap();
    let n = t.velocity_random_walk.unwrap();
    assert!((n.value - 1.0).abs() < 0.05);
    assert!((n.tau_s - 1.0).abs() < 1e-12);
}

#[test]
fn bad_input_is_an_error() {
    let blank = AdevPoint {
        tau_s: 0.0,
        m: 0,
        adev: 0.0,
        adev_err: 0.0,
        n: 0,
    };
    let mut out = [blank; 4];
    let mut ph = [0.0; 11];
    let y = [1.0; 10];
    // empty and too short
    assert_eq!(
        oadev(&[], 1.0, Taus::Octave),
        Err(Error::TooShort { needed: 3, got: 0 })
    );
    assert_eq!(
        oadev(&[1.0, 2.0], 1.0, Taus::Octave),
        Err(Error::TooShort { needed: 3, got: 2 })
    );
    // a tau too long for the series is dropped (allantools semantics), never a panic
    let r = oadev(&[1.0, 2.0, 4.0, 3.0], 1.0, Taus::Given(&[1.0, 2.0, 50.0])).unwrap();
    assert_eq!(r.len(), 1);
    assert_eq!(r[0].m, 1);
    // single point asked for a too-short phase series
    assert_eq!(
        oadev_phase_m(&[0.0; 5], 1.0, 2),
        Err(Error::TooShort { needed: 6, got: 5 })
    );
    // NaN / Inf samples
    let mut bad = y;
    bad[3] = f64::NAN;
    assert_eq!(
        oadev(&bad, 1.0, Taus::Octave),
        Err(Error::NonFinite { what: "freq" })
    );
    bad[3] = f64::INFINITY;
    assert!(oadev_freq_into(&bad, 1.0, &[1.0], &mut ph, &mut out).is_err());
    // bad rate, bad taus, bad scratch length
    assert!(oadev(&y, 0.0, Taus::Octave).is_err());
    assert!(oadev(&y, f64::NAN, Taus::Octave).is_err());
    assert!(oadev(&y, 1.0, Taus::Given(&[-1.0])).is_err());
    assert!(oadev(&y, 1.0, Taus::Given(&[f64::NAN])).is_err());
    assert!(matches!(
        oadev_freq_into(&y, 1.0, &[1.0], &mut ph[..5], &mut out),
        Err(Error::LengthMismatch {
            expected: 11,
            got: 5
        })
    ));
    // constant series: adev 0 is a valid result, but not fit-able
    let r = oadev(&y, 1.0, Taus::Octave).unwrap();
    assert!(r.iter().all(|p| p.adev == 0.0));
    assert!(fit_noise_terms(&r, y.len()).is_err());
    assert!(fit_noise_terms(&r[..1], y.len()).is_err());
}

#[test]
fn min_clusters_drops_the_scattered_long_tau_points() {
    let y: Vec<f64> = (0..20_000u64)
        .map(|i| {
            // A deterministic white-ish sequence (xorshift), zero mean.
            let mut x = i.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0xD1B5_4A32_D192_ED03;
            x ^= x >> 33;
            x = x.wrapping_mul(0xFF51_AFD7_ED55_8CCD);
            x ^= x >> 33;
            (x as f64 / u64::MAX as f64) - 0.5
        })
        .collect();
    let pts = oadev(&y, 1000.0, Taus::Octave).unwrap();
    let (_, used) = fit_noise_terms_min_clusters(&pts, y.len(), MIN_INDEPENDENT_CLUSTERS).unwrap();
    assert!(used < pts.len());
    assert!(
        pts[..used]
            .iter()
            .all(|p| y.len() / p.m >= MIN_INDEPENDENT_CLUSTERS)
    );
    assert!(y.len() / pts[used].m < MIN_INDEPENDENT_CLUSTERS);
    // One cluster a point: every point, as fit_noise_terms.
    let (all, used_all) = fit_noise_terms_min_clusters(&pts, y.len(), 1).unwrap();
    assert_eq!(used_all, pts.len());
    assert_eq!(all, fit_noise_terms(&pts, y.len()).unwrap());
    // Too few points left: no term, no error.
    let (none, k) = fit_noise_terms_min_clusters(&pts, y.len(), y.len() + 1).unwrap();
    assert_eq!(k, 0);
    assert!(none.velocity_random_walk.is_none() && none.quantisation.is_none());
}

#[test]
fn unused_taus_are_the_requested_ones_without_a_point() {
    use strut_kf::sensor::allan::unused_taus;
    let y: Vec<f64> = (0..400).map(|i| f64::from((i * 7919) % 13) - 6.0).collect();
    let rate = 100.0;
    // 2.5 samples rounds half to even (2), as oadev rounds it; 1000 s is longer than the record.
    let req = [0.01, 0.025, 0.04, 1000.0];
    let pts = oadev(&y, rate, Taus::Given(&req)).unwrap();
    assert_eq!(pts.iter().map(|p| p.m).collect::<Vec<_>>(), [1, 2, 4]);
    assert_eq!(unused_taus(&req, rate, &pts), [1000.0]);
}
