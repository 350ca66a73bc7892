//! `KalmanFilter` against golden vectors from filterpy 2.0 (`tools/golden/filterpy_kalman.py`):
//! random stable models, predict then update on each of 1000 steps.

use nalgebra::{SMatrix, SVector};
use serde_json::Value;
use strut_kf::filter::kalman::KalmanFilter;

/// Largest accepted normwise relative difference (per step: max |Δ| / max |reference|).
const MAX_REL: f64 = 1e-10;
/// Largest accepted absolute difference of the log-likelihood.
const MAX_LL_ABS: f64 = 1e-9;

fn load(n: usize, m: usize) -> Value {
    let path = format!(
        "{}/tests/data/kalman/filterpy_n{n}_m{m}.json",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).expect("golden file");
    serde_json::from_str(&text).expect("golden JSON")
}

fn f(v: &Value) -> f64 {
    v.as_f64().expect("number")
}

fn mat<const R: usize, const C: usize>(v: &Value) -> SMatrix<f64, R, C> {
    SMatrix::from_fn(|i, j| f(&v[i][j]))
}

fn vec<const R: usize>(v: &Value) -> SVector<f64, R> {
    SVector::from_fn(|i, _| f(&v[i]))
}

fn rel<const R: usize, const C: usize>(a: &SMatrix<f64, R, C>, b: &SMatrix<f64, R, C>) -> f64 {
    let scale = b
        .iter()
        .fold(0.0_f64, |s, v| s.max(v.abs()))
        .max(f64::MIN_POSITIVE);
    (a - b).iter().fold(0.0_f64, |s, v| s.max(v.abs())) / scale
}

/// Runs one golden file; returns (max rel x, max rel P, max rel y, max |Δ ll|).
fn run<const N: usize, const M: usize>() -> (f64, f64, f64, f64) {
    let g = load(N, M);
    let fm: SMatrix<f64, N, N> = mat(&g["f"]);
    let h: SMatrix<f64, M, N> = mat(&g["h"]);
    let q: SMatrix<f64, N, N> = mat(&g["q"]);
    let r: SMatrix<f64, M, M> = mat(&g["r"]);
    let mut kf = KalmanFilter::<f64, N, M>::new(vec(&g["x0"]), mat(&g["p0"])).unwrap();
    let steps = g["steps"].as_array().unwrap();
    assert!(steps.len() >= 1000);
    let (mut ex, mut ep, mut ey, mut ell) = (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
    let mut p_checked = 0;
    for s in steps {
        kf.predict(&fm, &q).unwrap();
        let inn = kf.update(&vec(&s["z"]), &h, &r).unwrap();
        ex = ex.max(rel(kf.x(), &vec::<N>(&s["x"])));
        ey = ey.max(rel(&inn.y, &vec::<M>(&s["y"])));
        ell = ell.max((inn.log_likelihood - f(&s["ll"])).abs());
        if let Some(pu) = s.get("p") {
            // Upper triangle, row-major.
            let mut pref = SMatrix::<f64, N, N>::zeros();
            let mut k = 0;
            for i in 0..N {
                for j in i..N {
                    pref[(i, j)] = f(&pu[k]);
                    pref[(j, i)] = f(&pu[k]);
                    k += 1;
                }
            }
            ep = ep.max(rel(kf.p(), &pref));
            p_checked += 1;
        }
    }
    assert!(p_checked >= 500);
    println!("N={N} M={M}: max rel x {ex:.2e}, P {ep:.2e}, y {ey:.2e}, |d ll| {ell:.2e}");
    (ex, ep, ey, ell)
}

fn check<const N: usize, const M: usize>() {
    let (ex, ep, ey, ell) = run::<N, M>();
    assert!(ex <= MAX_REL, "x: {ex:e}");
    assert!(ep <= MAX_REL, "P: {ep:e}");
    assert!(ey <= MAX_REL, "y: {ey:e}");
    assert!(ell <= MAX_LL_ABS, "ll: {ell:e}");
}

#[test]
fn filterpy_n1_m1() {
    check::<1, 1>();
}

#[test]
fn filterpy_n2_m1() {
    check::<2, 1>();
}

#[test]
fn filterpy_n3_m1() {
    check::<3, 1>();
}

#[test]
fn filterpy_n3_m2() {
    check::<3, 2>();
}

#[test]
fn filterpy_n6_m3() {
    check::<6, 3>();
}

#[test]
fn filterpy_n6_m1() {
    check::<6, 1>();
}

/// The scalar path (`update_scalar`) on the M = 1 files gives the same numbers.
#[test]
fn filterpy_scalar_path_n6_m1() {
    let g = load(6, 1);
    let fm: SMatrix<f64, 6, 6> = mat(&g["f"]);
    let h: SMatrix<f64, 1, 6> = mat(&g["h"]);
    let q: SMatrix<f64, 6, 6> = mat(&g["q"]);
    let r = f(&g["r"][0][0]);
    let mut kf = KalmanFilter::<f64, 6, 1>::new(vec(&g["x0"]), mat(&g["p0"])).unwrap();
    let mut ex = 0.0_f64;
    for s in g["steps"].as_array().unwrap() {
        kf.predict(&fm, &q).unwrap();
        kf.update_scalar(f(&s["z"][0]), &h, r).unwrap();
        ex = ex.max(rel(kf.x(), &vec::<6>(&s["x"])));
    }
    println!("update_scalar N=6: max rel x {ex:.2e}");
    assert!(ex <= MAX_REL, "x: {ex:e}");
}
