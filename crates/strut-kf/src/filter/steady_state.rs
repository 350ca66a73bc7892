//! The steady-state (constant-gain) Kalman filter and the discrete algebraic Riccati equation.
//!
//! For a time-invariant model (`F`, `Q`, `H`, `R` fixed, e.g. the paper's filter at a fixed
//! rate with an encoder fix every step) the prior covariance of the Kalman filter converges to
//! the solution `P` of the filter DARE
//!
//! `P = F P Fᵀ − F P Hᵀ (H P Hᵀ + R)⁻¹ H P Fᵀ + Q`,
//!
//! and the gain to `K = P Hᵀ (H P Hᵀ + R)⁻¹`. [`SteadyStateFilter`] runs predict + update with
//! that constant gain: no covariance arithmetic per step.

use nalgebra::{Cholesky, RealField, SMatrix, SVector};

use crate::error::{Error, Result};
use crate::filter::kalman::{all_finite, check_q, check_r, mat_vec, tree_sum};

/// Upper bound on doubling steps (each one doubles the horizon: 2⁶⁰ Riccati steps).
const MAX_DOUBLING: usize = 60;

fn max_abs<T: RealField + Copy, const N: usize>(m: &SMatrix<T, N, N>) -> T {
    m.iter().fold(T::zero(), |a, v| a.max(v.abs()))
}

fn symmetrised<T: RealField + Copy, const N: usize>(m: &SMatrix<T, N, N>) -> SMatrix<T, N, N> {
    (m + m.transpose()) * nalgebra::convert::<f64, T>(0.5)
}

/// Solves `W Y = B` by Gaussian elimination with partial pivoting (nalgebra's `LU` needs
/// type-level dimensions that a generic `const N` cannot provide). `None` when `W` is singular.
fn solve_pivoted<T: RealField + Copy, const N: usize, const K: usize>(
    mut w: SMatrix<T, N, N>,
    mut b: SMatrix<T, N, K>,
) -> Option<SMatrix<T, N, K>> {
    for col in 0..N {
        let mut piv = col;
        for row in (col + 1)..N {
            if w[(row, col)].abs() > w[(piv, col)].abs() {
                piv = row;
            }
        }
        let d = w[(piv, col)];
        if d == T::zero() || !d.is_finite() {
            return None;
        }
        if piv != col {
            w.swap_rows(piv, col);
            b.swap_rows(piv, col);
        }
        for row in (col + 1)..N {
            let factor = w[(row, col)] / d;
            if factor != T::zero() {
                for c in col..N {
                    let v = w[(col, c)];
                    w[(row, c)] -= factor * v;
                }
                for c in 0..K {
                    let v = b[(col, c)];
                    b[(row, c)] -= factor * v;
                }
            }
        }
    }
    for col in (0..N).rev() {
        let d = w[(col, col)];
        for c in 0..K {
            let mut v = b[(col, c)];
            for k in (col + 1)..N {
                v -= w[(col, k)] * b[(k, c)];
            }
            b[(col, c)] = v / d;
        }
    }
    Some(b)
}

/// One step of the Riccati recursion in Joseph form: prior `P` → (update) → (predict) → next
/// prior. Returns the next prior and the gain of this step.
#[allow(non_snake_case)]
fn riccati_step<T: RealField + Copy, const N: usize, const M: usize>(
    p: &SMatrix<T, N, N>,
    f: &SMatrix<T, N, N>,
    q: &SMatrix<T, N, N>,
    h: &SMatrix<T, M, N>,
    r: &SMatrix<T, M, M>,
) -> Option<(SMatrix<T, N, N>, SMatrix<T, N, M>)> {
    let PHt = p * h.transpose();
    let s = symmetrised(&(h * PHt + r));
    let chol = Cholesky::new(s)?;
    let K = chol.solve(&PHt.transpose()).transpose();
    let IKH = SMatrix::<T, N, N>::identity() - K * h;
    let post = symmetrised(&(IKH * p * IKH.transpose() + K * r * K.transpose()));
    let next = symmetrised(&(f * post * f.transpose() + q));
    if all_finite(&next) && all_finite(&K) {
        Some((next, K))
    } else {
        None
    }
}

/// Structure-preserving doubling algorithm (Chu, Fan & Lin 2005) on the filter DARE written as
/// `P = F P (I + G P)⁻¹ Fᵀ + Q`, `G = Hᵀ R⁻¹ H`: quadratic convergence. `None` when a step is
/// singular or non-finite (the caller then falls back on the Riccati recursion).
fn doubling<T: RealField + Copy, const N: usize, const M: usize>(
    f: &SMatrix<T, N, N>,
    q: &SMatrix<T, N, N>,
    h: &SMatrix<T, M, N>,
    r: &SMatrix<T, M, M>,
    max_iter: usize,
    tol: T,
) -> Option<(SMatrix<T, N, N>, usize)> {
    let lr = Cholesky::new(*r)?;
    let linv_h = lr.l_dirty().lower_triangle().solve_lower_triangular(h)?; // L⁻¹ H
    let mut g = symmetrised(&(linv_h.transpose() * linv_h));
    let mut a = f.transpose();
    let mut x = *q;
    let eye = SMatrix::<T, N, N>::identity();
    for it in 1..=max_iter.min(MAX_DOUBLING) {
        let w = eye + g * x;
        let w_a = solve_pivoted(w, a)?; // (I + G X)⁻¹ A
        let w_g = solve_pivoted(w, g)?; // (I + G X)⁻¹ G
        let x_next = symmetrised(&(x + a.transpose() * x * w_a));
        let g_next = symmetrised(&(g + a * w_g * a.transpose()));
        let a_next = a * w_a;
        if !(all_finite(&x_next) && all_finite(&g_next) && all_finite(&a_next)) {
            return None;
        }
        let change = max_abs(&(x_next - x));
        x = x_next;
        g = g_next;
        a = a_next;
        if change <= tol * max_abs(&x) {
            return Some((x, it));
        }
    }
    Some((x, max_iter.min(MAX_DOUBLING)))
}

/// Solves the filter DARE for the steady-state **prior** covariance `P∞` and gain `K∞`.
///
/// A structure-preserving doubling iteration gives a first solution in a few dozen steps at
/// most; the Riccati recursion in Joseph form then confirms it (or, when doubling fails,
/// replaces it), until one recursion step changes `P` by at most `tol` relative to its largest
/// entry. `max_iter` bounds the recursion steps.
///
/// Errors: non-finite inputs ([`Error::NonFinite`]); `Q` not symmetric PSD, `R` not SPD;
/// `max_iter == 0` or `tol` not finite and > 0 ([`Error::InvalidParameter`]);
/// [`Error::NoConvergence`] when the model is not detectable/stabilisable enough to converge
/// within `max_iter` steps.
pub fn solve_dare<T: RealField + Copy, const N: usize, const M: usize>(
    f: &SMatrix<T, N, N>,
    q: &SMatrix<T, N, N>,
    h: &SMatrix<T, M, N>,
    r: &SMatrix<T, M, M>,
    max_iter: usize,
    tol: T,
) -> Result<(SMatrix<T, N, N>, SMatrix<T, N, M>)> {
    if !all_finite(f) {
        return Err(Error::NonFinite { what: "F" });
    }
    if !all_finite(h) {
        return Err(Error::NonFinite { what: "H" });
    }
    check_q(q)?;
    check_r(r)?;
    if max_iter == 0 {
        return Err(Error::InvalidParameter {
            what: "max_iter must be > 0",
        });
    }
    if !(tol.is_finite() && tol > T::zero()) {
        return Err(Error::InvalidParameter {
            what: "tol must be finite and > 0",
        });
    }
    let mut p = doubling(f, q, h, r, max_iter, tol).map_or(*q, |(x, _)| x);
    for _ in 0..max_iter {
        let Some((next, _)) = riccati_step(&p, f, q, h, r) else {
            return Err(Error::NoConvergence {
                iterations: max_iter,
            });
        };
        let change = max_abs(&(next - p));
        p = next;
        if change <= tol * max_abs(&p) {
            let (_, k) = riccati_step(&p, f, q, h, r).ok_or(Error::NoConvergence {
                iterations: max_iter,
            })?;
            return Ok((p, k));
        }
    }
    Err(Error::NoConvergence {
        iterations: max_iter,
    })
}

/// `m x + c`, each entry a balanced sum with `c_i` inside it: only the products `m_ij x_j` and
/// ⌈log₂(N + 1)⌉ dependent additions sit on the recursion's step-to-step chain, not N.
#[allow(clippy::inline_always)] // the per-sample recursion: must fold into its callers
#[inline(always)]
fn affine<T: RealField + Copy, const N: usize>(
    m: &SMatrix<T, N, N>,
    x: &SVector<T, N>,
    c: &SVector<T, N>,
) -> SVector<T, N> {
    SVector::from_fn(|i, _| tree_sum(core::array::from_fn::<T, N, _>(|j| m[(i, j)] * x[j]), c[i]))
}

/// A Kalman filter with the constant steady-state gain `K∞`: each [`step`](Self::step) is
/// `x⁻ = F x`, `y = z − H x⁻`, `x = x⁻ + K∞ y` — the time-varying filter once it has
/// converged, at a fraction of the cost. (Computed as `x ← (I − K∞H)F x + K∞ z` with the
/// products precomputed, which equals it to rounding.)
///
/// # Example
///
/// ```
/// use nalgebra::{Matrix1x3, Matrix1, Vector1, Vector3};
/// use strut_kf::{models, steady_state::SteadyStateFilter};
///
/// let dt_s = 1e-3;
/// let f = models::paper_f(dt_s)?;
/// let q = models::paper_q(dt_s, 0.09)?;
/// let h = Matrix1x3::new(1.0_f64, 0.0, 0.0);
/// let r = Matrix1::new(9e-12); // (3 µm)²
/// let mut ss = SteadyStateFilter::new(&f, &q, &h, &r, Vector3::zeros())?;
/// assert!(ss.gain()[0] > 0.0 && ss.gain()[0] < 1.0);
/// for _ in 0..10 {
///     let y = ss.step(&Vector1::new(1e-6))?; // innovation, m
///     assert!(y[0].is_finite());
/// }
/// # Ok::<(), strut_kf::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct SteadyStateFilter<T: RealField + Copy, const N: usize, const M: usize> {
    f: SMatrix<T, N, N>,
    /// `(I − K H) F`: the state recursion `x ← (I − K H) F x + K z` in one product.
    a: SMatrix<T, N, N>,
    /// `H F`, for the innovation `y = z − H F x` off the recursion's critical path.
    hf: SMatrix<T, M, N>,
    k: SMatrix<T, N, M>,
    /// `A²` and `A K`: two steps at once in [`filter_into`](Self::filter_into).
    a2: SMatrix<T, N, N>,
    ak: SMatrix<T, N, M>,
    p_prior: SMatrix<T, N, N>,
    x: SVector<T, N>,
}

impl<T: RealField + Copy, const N: usize, const M: usize> SteadyStateFilter<T, N, M> {
    /// Solves the DARE ([`solve_dare`], up to 100 000 recursion steps, tolerance 100 ε) and
    /// starts from the estimate `x0` (taken as a posterior: the first step predicts first).
    pub fn new(
        f: &SMatrix<T, N, N>,
        q: &SMatrix<T, N, N>,
        h: &SMatrix<T, M, N>,
        r: &SMatrix<T, M, M>,
        x0: SVector<T, N>,
    ) -> Result<Self> {
        if !all_finite(&x0) {
            return Err(Error::NonFinite { what: "x0" });
        }
        let tol = T::default_epsilon() * nalgebra::convert::<f64, T>(100.0);
        let (p_prior, k) = solve_dare(f, q, h, r, 100_000, tol)?;
        let a = (SMatrix::<T, N, N>::identity() - k * h) * f;
        let hf = h * f;
        Ok(Self {
            f: *f,
            a,
            hf,
            k,
            a2: a * a,
            ak: a * k,
            p_prior,
            x: x0,
        })
    }

    /// The steady-state gain `K∞` (`N × M`).
    pub fn gain(&self) -> &SMatrix<T, N, M> {
        &self.k
    }

    /// The steady-state prior covariance `P∞` (solution of the DARE).
    pub fn p_prior(&self) -> &SMatrix<T, N, N> {
        &self.p_prior
    }

    /// The state estimate.
    pub fn x(&self) -> &SVector<T, N> {
        &self.x
    }

    /// Replaces the state estimate.
    pub fn set_x(&mut self, x: SVector<T, N>) -> Result<()> {
        if !all_finite(&x) {
            return Err(Error::NonFinite { what: "x" });
        }
        self.x = x;
        Ok(())
    }

    /// Predict and update with measurement `z`; returns the innovation `y = z − H F x`.
    /// A non-finite `z` is [`Error::NonFinite`] and leaves the state unchanged.
    #[inline]
    pub fn step(&mut self, z: &SVector<T, M>) -> Result<SVector<T, M>> {
        if !all_finite(z) {
            return Err(Error::NonFinite { what: "z" });
        }
        // x⁺ = F x + K (z − H F x) = (I − K H) F x + K z; `K z` is off the chain ([`affine`]).
        let x = self.x;
        let y = z - mat_vec(&self.hf, &x);
        self.x = affine(&self.a, &x, &mat_vec(&self.k, z));
        Ok(y)
    }

    /// Runs the filter over a recording: `xs[i]` = the estimate after measurement `zs[i]`, the
    /// numbers of calling [`step`](Self::step) for each `z` in turn to rounding (tested on the
    /// paper's model: position to 1e-12 of the move, the whole state to 1e-9 relative — its
    /// acceleration entry amplifies rounding by the large gain).
    ///
    /// Faster than a loop of `step`: the state stays in registers, and samples go in pairs
    /// with the recursion unrolled once, `x₂ = A² x₀ + A K z₁ + K z₂` (`A²`, `A K`
    /// precomputed), so the step-to-step dependency chain — one multiplication and two
    /// additions — is paid once per *two* samples; `x₁ = A x₀ + K z₁` is computed beside it
    /// (BENCHMARKS.md: ns per sample). `A` is stable (spectral radius < 1), so the unrolled
    /// form rounds no worse than the step.
    ///
    /// Every `z` is checked first (finite); on an error (a non-finite `z`, or `xs` shorter or
    /// longer than `zs`: [`Error::LengthMismatch`]) nothing is written and the filter is
    /// unchanged.
    pub fn filter_into(&mut self, zs: &[SVector<T, M>], xs: &mut [SVector<T, N>]) -> Result<()> {
        if xs.len() != zs.len() {
            return Err(Error::LengthMismatch {
                expected: zs.len(),
                got: xs.len(),
            });
        }
        if !zs.iter().fold(true, |ok, z| ok & all_finite(z)) {
            return Err(Error::NonFinite { what: "z" });
        }
        let mut x = self.x;
        let mut z_pairs = zs.chunks_exact(2);
        let mut x_pairs = xs.chunks_exact_mut(2);
        for (z, out) in (&mut z_pairs).zip(&mut x_pairs) {
            let kz2 = mat_vec(&self.k, &z[1]);
            let akz1 = mat_vec(&self.ak, &z[0]);
            out[0] = affine(&self.a, &x, &mat_vec(&self.k, &z[0]));
            x = affine(&self.a2, &x, &(akz1 + kz2));
            out[1] = x;
        }
        for (z, out) in z_pairs.remainder().iter().zip(x_pairs.into_remainder()) {
            x = affine(&self.a, &x, &mat_vec(&self.k, z));
            *out = x;
        }
        self.x = x;
        Ok(())
    }

    /// Predict only (no measurement this step): `x ← F x`.
    #[inline]
    pub fn predict_only(&mut self) {
        self.x = mat_vec(&self.f, &self.x);
    }
}
