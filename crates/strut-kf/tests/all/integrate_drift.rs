//! Double integration, eq. (4)–(5): analytic drift of a constant δa_p, exactness of the rules,
//! non-uniform time, segments, streaming, and the random-walk law of Fig. 4.
// Exact zeros (velocity reset) are compared exactly.
#![allow(clippy::float_cmp)]

use strut_kf::Error;
use strut_kf::sensor::integrate::{
    Grid, Rule, StreamingIntegrator, cumulative, double_integrate, double_integrate_segments,
    position_spread, random_walk_sigma_velocity_position,
};

/// Rounding tolerance of exact-in-theory integrals (relative to the value's scale).
const EXACT_TOL: f64 = 1e-11;

fn timestamps(n: usize) -> Vec<f64> {
    // non-uniform, strictly increasing
    let mut t = 0.0;
    (0..n)
        .map(|i| {
            let out = t;
            t += 1e-3 * (1.0 + 0.5 * ((i as f64) * 0.7).sin());
            out
        })
        .collect()
}

#[test]
fn constant_bias_drifts_linearly_and_quadratically() {
    let da = 0.05; // δa_p, m/s²
    for rule in [Rule::Trapezoid, Rule::Simpson] {
        // uniform
        let n = 5001;
        let dt = 1e-3;
        let a = vec![-da; n];
        let (mut v, mut p) = (vec![0.0; n], vec![0.0; n]);
        double_integrate(
            &a,
            Grid::Uniform { dt_s: dt },
            0.0,
            0.0,
            rule,
            &mut v,
            &mut p,
        )
        .unwrap();
        for k in (0..n).step_by(250) {
            let t = k as f64 * dt;
            assert!((v[k] + da * t).abs() < EXACT_TOL, "{rule:?} v at {t}");
            assert!(
                (p[k] + 0.5 * da * t * t).abs() < EXACT_TOL,
                "{rule:?} p at {t}"
            );
        }
        // non-uniform
        let t = timestamps(3000);
        let a = vec![-da; t.len()];
        let (mut v, mut p) = (vec![0.0; t.len()], vec![0.0; t.len()]);
        double_integrate(&a, Grid::Timed(&t), 0.2, 1.0, rule, &mut v, &mut p).unwrap();
        for k in 0..t.len() {
            let tk = t[k];
            assert!((v[k] - (0.2 - da * tk)).abs() < EXACT_TOL);
            assert!((p[k] - (1.0 + 0.2 * tk - 0.5 * da * tk * tk)).abs() < EXACT_TOL);
        }
    }
}

#[test]
fn simpson_is_exact_for_quadratics_trapezoid_is_not() {
    let t = timestamps(400);
    let f = |x: f64| 3.0 - 2.0 * x + 40.0 * x * x;
    let big_f = |x: f64| 3.0 * x - x * x + 40.0 / 3.0 * x * x * x;
    let y: Vec<f64> = t.iter().map(|&x| f(x)).collect();
    let mut out = vec![0.0; t.len()];
    cumulative(&y, Grid::Timed(&t), 0.0, Rule::Simpson, &mut out).unwrap();
    for k in 0..t.len() {
        assert!((out[k] - big_f(t[k])).abs() < EXACT_TOL, "k={k}");
    }
    cumulative(&y, Grid::Timed(&t), 0.0, Rule::Trapezoid, &mut out).unwrap();
    let last = t.len() - 1;
    assert!((out[last] - big_f(t[last])).abs() > 1e-9);
}

#[test]
fn streaming_matches_batch() {
    let n = 2000;
    let dt = 5e-4;
    let a: Vec<f64> = (0..n).map(|i| (i as f64 * 0.01).sin()).collect();
    let (mut v, mut p) = (vec![0.0; n], vec![0.0; n]);
    double_integrate(
        &a,
        Grid::Uniform { dt_s: dt },
        0.1,
        0.0,
        Rule::Trapezoid,
        &mut v,
        &mut p,
    )
    .unwrap();
    let mut s = StreamingIntegrator::new(Rule::Trapezoid, 0.1, 0.0).unwrap();
    for k in 0..n {
        let (vk, pk) = s.push(k as f64 * dt, a[k]).unwrap();
        assert!((vk - v[k]).abs() < 1e-12 && (pk - p[k]).abs() < 1e-12);
    }
    // Simpson streaming tracks the exact integral of sin to O(h^3)
    let mut s = StreamingIntegrator::new(Rule::Simpson, 0.0, 0.0).unwrap();
    let w = 3.0;
    for k in 0..n {
        let t = k as f64 * dt;
        s.push(t, (w * t).cos()).unwrap();
    }
    let t_end = (n - 1) as f64 * dt;
    assert!((s.velocity_mps() - (w * t_end).sin() / w).abs() < 1e-8);
    assert!((s.position_m() - (1.0 - (w * t_end).cos()) / (w * w)).abs() < 1e-8);
    // bad samples leave the state alone
    let keep = s;
    assert_eq!(
        s.push(t_end, 1.0),
        Err(Error::NonMonotonicTime { index: 0 })
    );
    assert!(s.push(t_end + dt, f64::NAN).is_err());
    assert_eq!(s, keep);
    s.reset_velocity();
    assert_eq!(s.velocity_mps(), 0.0);
}

#[test]
fn segments_reset_velocity_at_rest_points() {
    let n = 3001;
    let dt: f64 = 1e-3;
    let da: f64 = 0.02;
    let a = vec![da; n];
    let (mut v, mut p) = (vec![0.0; n], vec![0.0; n]);
    let rests = [1000, 2000];
    double_integrate_segments(
        &a,
        Grid::Uniform { dt_s: dt },
        &rests,
        0.0,
        0.0,
        Rule::Trapezoid,
        &mut v,
        &mut p,
    )
    .unwrap();
    // each 1 s segment drifts ½·δa·1² from the previous position, velocity restarts at zero
    let seg = 0.5 * da * 1.0;
    assert!((p[1000] - seg).abs() < EXACT_TOL);
    assert!((p[2000] - 2.0 * seg).abs() < EXACT_TOL);
    assert!((p[3000] - 3.0 * seg).abs() < EXACT_TOL);
    assert_eq!(v[1000], 0.0);
    assert!((v[1500] - da * 0.5).abs() < EXACT_TOL);
    assert!((v[3000] - da).abs() < EXACT_TOL);
    // with timestamps, same answer
    let t: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
    let (mut v2, mut p2) = (vec![0.0; n], vec![0.0; n]);
    double_integrate_segments(
        &a,
        Grid::Timed(&t),
        &rests,
        0.0,
        0.0,
        Rule::Simpson,
        &mut v2,
        &mut p2,
    )
    .unwrap();
    assert!((p2[3000] - 3.0 * seg).abs() < 1e-9);
    // bad rest indices
    assert!(
        double_integrate_segments(
            &a,
            Grid::Uniform { dt_s: dt },
            &[5, 5],
            0.0,
            0.0,
            Rule::Trapezoid,
            &mut v,
            &mut p
        )
        .is_err()
    );
    assert!(
        double_integrate_segments(
            &a,
            Grid::Uniform { dt_s: dt },
            &[n],
            0.0,
            0.0,
            Rule::Trapezoid,
            &mut v,
            &mut p
        )
        .is_err()
    );
}

/// xorshift64* + Box–Muller, for the zero-g runs.
struct Rng(u64);
impl Rng {
    fn normal(&mut self) -> f64 {
        let mut u = [0.0; 2];
        for x in &mut u {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            *x = ((self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 + 0.5)
                / (1u64 << 53) as f64;
        }
        (-2.0 * u[0].ln()).sqrt() * (std::f64::consts::TAU * u[1]).cos()
    }
}

#[test]
fn zero_g_position_spread_follows_random_walk_law() {
    // Fig. 4: many zero-g runs of white noise σ_w = 0.3 m/s² (the paper's figure) at 1 kHz
    let runs = 400;
    let len = 2001;
    let dt: f64 = 1e-3;
    let sigma_w = 0.3;
    let vrw = sigma_w * dt.sqrt();
    let mut rng = Rng(0x1234_5678_9ABC_DEF1);
    let data: Vec<f64> = (0..runs * len).map(|_| sigma_w * rng.normal()).collect();
    let mut scratch = vec![0.0; 3 * len];
    let mut std = vec![0.0; len];
    position_spread(
        &data,
        len,
        Grid::Uniform { dt_s: dt },
        Rule::Trapezoid,
        &mut scratch,
        &mut std,
    )
    .unwrap();
    // relative σ of a std estimate from `runs` samples ≈ 1/√(2(runs−1)) = 3.5 %; allow 4σ
    // plus the O(dt/t) discretisation of the trapezoid.
    let tol = 4.0 / (2.0 * (runs as f64 - 1.0)).sqrt();
    for k in [200, 500, 1000, 2000] {
        let t = k as f64 * dt;
        let (_, sp) = random_walk_sigma_velocity_position(vrw, t);
        let r = std[k] / sp;
        assert!(
            (r - 1.0).abs() < tol + 2.0 * dt / t,
            "t={t}: spread {} vs law {sp}",
            std[k]
        );
    }
    // bad inputs
    assert!(
        position_spread(
            &data[..len],
            len,
            Grid::Uniform { dt_s: dt },
            Rule::Trapezoid,
            &mut scratch,
            &mut std
        )
        .is_err()
    );
    assert!(
        position_spread(
            &data[..=(len * 2)],
            len,
            Grid::Uniform { dt_s: dt },
            Rule::Trapezoid,
            &mut scratch,
            &mut std
        )
        .is_err()
    );
    assert!(
        position_spread(
            &data,
            0,
            Grid::Uniform { dt_s: dt },
            Rule::Trapezoid,
            &mut scratch,
            &mut std
        )
        .is_err()
    );
}

#[test]
fn bad_input_is_an_error() {
    let mut out = [0.0; 3];
    let g = Grid::Uniform { dt_s: 1e-3 };
    assert_eq!(
        cumulative(&[], g, 0.0, Rule::Trapezoid, &mut out[..0]),
        Err(Error::TooShort { needed: 1, got: 0 })
    );
    assert_eq!(
        cumulative(&[1.0, f64::NAN, 2.0], g, 0.0, Rule::Trapezoid, &mut out),
        Err(Error::NonFinite { what: "samples" })
    );
    assert_eq!(
        cumulative(
            &[1.0, 2.0, 3.0],
            Grid::Uniform { dt_s: 0.0 },
            0.0,
            Rule::Trapezoid,
            &mut out
        ),
        Err(Error::InvalidTimeStep)
    );
    assert_eq!(
        cumulative(
            &[1.0, 2.0, 3.0],
            Grid::Timed(&[0.0, 1.0, 1.0]),
            0.0,
            Rule::Simpson,
            &mut out
        ),
        Err(Error::NonMonotonicTime { index: 2 })
    );
    assert!(
        cumulative(
            &[1.0, 2.0, 3.0],
            Grid::Timed(&[0.0, 1.0]),
            0.0,
            Rule::Simpson,
            &mut out
        )
        .is_err()
    );
    assert!(cumulative(&[1.0, 2.0], g, 0.0, Rule::Simpson, &mut out).is_err());
    // two samples with Simpson: trapezoid fallback
    let mut two = [0.0; 2];
    cumulative(&[1.0, 3.0], g, 0.0, Rule::Simpson, &mut two).unwrap();
    assert!((two[1] - 2e-3).abs() < 1e-15);
    let mut v = [0.0; 3];
    assert!(
        double_integrate(
            &[1.0, 2.0, 3.0],
            g,
            0.0,
            f64::NAN,
            Rule::Trapezoid,
            &mut v,
            &mut out
        )
        .is_err()
    );
}
