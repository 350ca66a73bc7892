//! The linear Kalman filter of the paper (Sec. IV, eq. 6–9), const-generic over the number of
//! states `N` and of measurements `M`.
//!
//! - **Predict** (eq. 6–8): `x ← F x (+ B u)`, `P ← F P Fᵀ + Q`. Only the upper triangle of
//!   `F P Fᵀ + Q` is computed; the lower one is its mirror, so `P` stays exactly symmetric.
//! - **Update** (eq. 9): innovation `y = z − H x`, `S = H P Hᵀ + R`, gain `K = P Hᵀ S⁻¹` by a
//!   Cholesky solve (no explicit inverse), and the covariance in Joseph form
//!   `P ← (I − K H) P (I − K H)ᵀ + K R Kᵀ`, which keeps `P` symmetric positive semi-definite
//!   where the textbook `(I − K H) P` loses it (tiny `R`, `f32`).
//! - **Scalar fast paths**: [`KalmanFilter::update_scalar`] does the same Joseph update with
//!   vector operations only; [`KalmanFilter::update_unit`] (`H = e_iᵀ`, the encoder fix of
//!   eq. 9) uses `P − k kᵀ s`, which for a unit row *is* the Joseph form, in a
//!   cancellation-free arrangement (the kernel of [`KalmanFilter::step_unit`]). [`update`](KalmanFilter::update)
//!   with `M = 1` runs them, a unit-row `H` detected once per new `H`.
//!
//! Every method checks its inputs first and changes nothing when it returns an error.

// The per-step helpers are `inline(always)`: measured (callgrind, docs/bench-log.md), LLVM kept
// `mat_mul`, `joseph_scalar` & co. out of line and returned their matrices through `memcpy`.
// The checks use `&`, not `&&`, on purpose: no branch per entry, so they vectorise.
#![allow(clippy::inline_always, clippy::needless_bitwise_bool)]

use nalgebra::{Cholesky, RealField, SMatrix, SVector};

use crate::error::{Error, Result};

mod fixed;
use fixed::{DENSE, UNIT_UPPER, UPPER, posterior_ok, predict_kernel, structure, unit_kernel};
pub use fixed::{FixedModel, ScalarInnovation};

/// ln(2π), for the Gaussian log-likelihood.
const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// What an update that lost definiteness reports (a negative variance or a correlation above
/// one: the prior covariance spanned too many orders of magnitude for the measurement).
const LOST_PSD: &str =
    "updated P (a variance came out negative: prior covariance too large for the measurement)";

/// Whether a covariance has visibly lost positive semi-definiteness: a negative variance, or a
/// 2×2 minor `P_ij² > P_ii·P_jj` beyond rounding of the largest entry (`1e-8·max|P|²`, the
/// allowance the fuzzer's invariant uses). A cheap necessary test, O(N²), no factorisation.
#[inline]
fn lost_psd<T: RealField + Copy, const N: usize>(p: &SMatrix<T, N, N>) -> bool {
    let mut scale = T::zero();
    for v in p.as_slice() {
        scale = scale.max(v.abs());
    }
    let slack = scale * scale * nalgebra::convert::<f64, T>(1e-8);
    for i in 0..N {
        let pii = p[(i, i)];
        if pii < T::zero() {
            return true;
        }
        for j in 0..i {
            let pij = p[(i, j)];
            if pij * pij > pii * p[(j, j)] + slack {
                return true;
            }
        }
    }
    false
}

/// True when every entry is finite (no short-circuit, over the contiguous storage, so it
/// vectorises; nalgebra's strided `iter()` does not).
#[allow(clippy::eq_op)] // `v - v` is the finiteness test itself
#[inline(always)]
pub(crate) fn all_finite<T: RealField + Copy, const R: usize, const C: usize>(
    m: &SMatrix<T, R, C>,
) -> bool {
    // `v − v` is +0 for every finite `v` and NaN for ±∞ and NaN: one subtraction and one
    // packed compare per pair of entries (a 64-bit `is_finite` needs integer shuffles on
    // baseline x86-64).
    m.as_slice()
        .iter()
        .fold(true, |acc, &v| acc & (v - v == T::zero()))
}

/// Entry-wise `a == b` (IEEE: NaN differs from everything), without short-circuit so that it
/// vectorises.
#[inline(always)]
fn same_entries<T: RealField + Copy, const R: usize, const C: usize>(
    a: &SMatrix<T, R, C>,
    b: &SMatrix<T, R, C>,
) -> bool {
    a.as_slice()
        .iter()
        .zip(b.as_slice())
        .fold(true, |acc, (x, y)| acc & (*x == *y))
}

/// `Σ t[i] + extra`, summed as a balanced tree: ⌈log₂(N + 1)⌉ dependent additions instead of
/// `N` (the sums of the filter sit on the step-to-step dependency chain through `P` and `x`).
/// Fully unrolled for a fixed `N`.
#[inline(always)]
pub(crate) fn tree_sum<T: RealField + Copy, const N: usize>(mut t: [T; N], extra: T) -> T {
    let mut len = N;
    let mut extra = Some(extra);
    if N <= 4 {
        while len > 1 {
            tree_level(&mut t, &mut len, &mut extra);
        }
    } else {
        // The same halvings with their count a constant: LLVM could not count them and kept
        // the loop, the array in memory, for N = 5 (perf: the 5-state scalar update). Up to
        // N = 4 the `while` form stays: the counted one made the 3-state step 2x slower.
        for _ in 0..tree_levels(N) {
            tree_level(&mut t, &mut len, &mut extra);
        }
    }
    match (N, extra) {
        (0, Some(e)) => e,
        (_, Some(e)) => t[0] + e,
        (_, None) => t[0],
    }
}

/// One level of [`tree_sum`]: the first `len` entries of `t` summed pairwise, `extra` added to
/// an odd one out.
#[inline(always)]
fn tree_level<T: RealField + Copy, const N: usize>(
    t: &mut [T; N],
    len: &mut usize,
    extra: &mut Option<T>,
) {
    let half = *len / 2;
    for i in 0..half {
        t[i] = t[2 * i] + t[2 * i + 1];
    }
    if *len % 2 == 1 {
        let last = t[*len - 1];
        t[half] = match extra.take() {
            Some(e) => last + e,
            None => last,
        };
        *len = half + 1;
    } else {
        *len = half;
    }
}

/// How many halvings take `n` entries to one (`⌈log₂ n⌉`): the levels of [`tree_sum`].
pub(crate) const fn tree_levels(n: usize) -> usize {
    let mut len = n;
    let mut levels = 0;
    while len > 1 {
        len = len.div_ceil(2);
        levels += 1;
    }
    levels
}

/// `v`, behind a compiler fence: a read that LLVM cannot merge with its neighbours into one
/// wide load (see [`read_state`]); it emits no instruction and changes no value.
#[inline(always)]
pub(crate) fn fenced<T>(v: T) -> T {
    core::sync::atomic::compiler_fence(core::sync::atomic::Ordering::SeqCst);
    v
}

/// The state `(x, P)` read entry by entry (`P` from its upper triangle), for the fast path
/// [`KalmanFilter::step_unit`]. The previous step stored it entry by entry; a wide load that
/// spans two of those stores cannot be served from the store buffer and waits until they
/// *retire*, which puts the previous step's checks on the step-to-step chain (measured: 28 →
/// 18 ns a fast step on a loaded machine, docs/bench-log.md). A compiler fence between the reads
/// keeps LLVM from merging them into wide loads; it emits no instruction (an earlier version
/// passed each value through `black_box`, a store and a reload on the stack: ≈ 0.7 ns more a
/// step on the paper model) and changes no value.
#[inline(always)]
pub(crate) fn read_state<T: RealField + Copy, const N: usize>(
    x: &SVector<T, N>,
    p: &SMatrix<T, N, N>,
) -> (SVector<T, N>, SMatrix<T, N, N>) {
    let read = fenced;
    // One read per entry of the upper triangle.
    let up: [[T; N]; N] = core::array::from_fn(|j| {
        core::array::from_fn(|i| if i <= j { read(p[(i, j)]) } else { T::zero() })
    });
    (
        SVector::from_fn(|i, _| read(x[i])),
        SMatrix::from_fn(|i, j| up[i.max(j)][i.min(j)]),
    )
}

/// `dst ← src` for the state's storage. Up to 4 × 4 a plain assignment (LLVM copies it in
/// registers). From 5 × 5 on, LLVM copies a matrix through `memcpy`, whose wide loads of the
/// freshly computed entries cannot be served from the kernel's scalar stores and wait until
/// they retire (perf: `memmove` 14 % of the measurement-form fusion step, and the 6 × 6 and
/// 9 × 9 fast paths); it is copied entry by entry then, compiler fences between the entries
/// keeping LLVM from turning the loop back into `memcpy` (they emit no instruction).
#[inline(always)]
pub(crate) fn store<T: RealField + Copy, const R: usize, const C: usize>(
    dst: &mut SMatrix<T, R, C>,
    src: &SMatrix<T, R, C>,
) {
    if R * C <= 16 {
        *dst = *src;
        return;
    }
    for (d, v) in dst.as_mut_slice().iter_mut().zip(src.as_slice()) {
        *d = *v;
        core::sync::atomic::compiler_fence(core::sync::atomic::Ordering::SeqCst);
    }
}

/// `[f(0), …, f(N − 1)]` in a plain loop (LLVM kept `core::array::from_fn` out of line in
/// the general path and returned its arrays through `memcpy`, perf).
#[inline(always)]
pub(crate) fn array<T: RealField + Copy, const N: usize>(f: impl Fn(usize) -> T) -> [T; N] {
    let mut a = [T::zero(); N];
    for (i, v) in a.iter_mut().enumerate() {
        *v = f(i);
    }
    a
}

/// `A x` for small fixed sizes (plain loops, fully unrolled by the compiler).
#[inline(always)]
pub(crate) fn mat_vec<T: RealField + Copy, const R: usize, const C: usize>(
    a: &SMatrix<T, R, C>,
    x: &SVector<T, C>,
) -> SVector<T, R> {
    if C == 0 {
        return SVector::zeros();
    }
    let mut out = a.column(0) * x[0];
    for j in 1..C {
        let xj = x[j];
        for i in 0..R {
            out[i] += a[(i, j)] * xj;
        }
    }
    out
}

/// `A B` for small fixed sizes (plain loops, fully unrolled by the compiler). The dense
/// prediction `F P Fᵀ` of the previous release is built from it in the tests, as the reference
/// of the structured kernels.
#[cfg(test)]
#[inline(always)]
pub(crate) fn mat_mul<T: RealField + Copy, const R: usize, const K: usize, const C: usize>(
    a: &SMatrix<T, R, K>,
    b: &SMatrix<T, K, C>,
) -> SMatrix<T, R, C> {
    let mut out = SMatrix::<T, R, C>::zeros();
    if K == 0 {
        return out;
    }
    for j in 0..C {
        let b0 = b[(0, j)];
        for i in 0..R {
            out[(i, j)] = a[(i, 0)] * b0;
        }
        for k in 1..K {
            let bkj = b[(k, j)];
            for i in 0..R {
                out[(i, j)] += a[(i, k)] * bkj;
            }
        }
    }
    out
}

/// True when `m` is symmetric to a relative tolerance of √ε (entry pairs compared against
/// the larger of the pair and the geometric mean of the two diagonal entries).
pub(crate) fn is_symmetric<T: RealField + Copy, const N: usize>(m: &SMatrix<T, N, N>) -> bool {
    let tol = T::default_epsilon().sqrt();
    for i in 0..N {
        for j in (i + 1)..N {
            let a = m[(i, j)];
            let b = m[(j, i)];
            let scale = a
                .abs()
                .max(b.abs())
                .max((m[(i, i)].abs() * m[(j, j)].abs()).sqrt());
            if (a - b).abs() > tol * scale {
                return false;
            }
        }
    }
    true
}

/// True when the symmetric matrix `m` (lower triangle read) is positive semi-definite up to
/// rounding: every diagonal entry ≥ 0 and the Cholesky factorisation of `m + δI` exists, with
/// `δ = 4 N ε · trace(m)`.
pub(crate) fn is_psd<T: RealField + Copy, const N: usize>(m: &SMatrix<T, N, N>) -> bool {
    let mut trace = T::zero();
    for i in 0..N {
        let d = m[(i, i)];
        if d < T::zero() {
            return false;
        }
        trace += d;
    }
    if trace == T::zero() {
        // All diagonal entries are zero: PSD exactly when the whole matrix is zero.
        return m.iter().all(|v| *v == T::zero());
    }
    let n: T = nalgebra::convert(4.0 * N as f64);
    let delta = n * T::default_epsilon() * trace;
    let mut shifted = *m;
    for i in 0..N {
        shifted[(i, i)] += delta;
    }
    Cholesky::new(shifted).is_some()
}

/// Converts a scalar of the filter to `f64` (for [`Error::Gated`]).
#[inline]
pub(crate) fn to_f64<T: RealField + Copy>(v: T) -> f64 {
    nalgebra::try_convert::<T, f64>(v).unwrap_or(f64::NAN)
}

/// Checks a process-noise matrix: finite, symmetric, positive semi-definite.
#[cold]
#[inline(never)]
pub(crate) fn check_q<T: RealField + Copy, const N: usize>(q: &SMatrix<T, N, N>) -> Result<()> {
    if !all_finite(q) {
        return Err(Error::NonFinite { what: "Q" });
    }
    if !is_symmetric(q) {
        return Err(Error::NotSymmetric { what: "Q" });
    }
    if !is_psd(q) {
        return Err(Error::NotPositiveDefinite { what: "Q" });
    }
    Ok(())
}

/// Checks a measurement-noise matrix: finite, symmetric, positive definite.
#[cold]
#[inline(never)]
pub(crate) fn check_r<T: RealField + Copy, const M: usize>(r: &SMatrix<T, M, M>) -> Result<()> {
    if !all_finite(r) {
        return Err(Error::NonFinite { what: "R" });
    }
    if !is_symmetric(r) {
        return Err(Error::NotSymmetric { what: "R" });
    }
    if Cholesky::new(*r).is_none() {
        return Err(Error::NotPositiveDefinite { what: "R" });
    }
    Ok(())
}

/// Upper triangle of `A Bᵀ + C` mirrored into a symmetric matrix (`C` read upper).
#[inline(always)]
fn sym_abt_plus_c<T: RealField + Copy, const N: usize, const K: usize>(
    a: &SMatrix<T, N, K>,
    b: &SMatrix<T, N, K>,
    c: &SMatrix<T, N, N>,
) -> SMatrix<T, N, N> {
    let mut out = SMatrix::<T, N, N>::zeros();
    for j in 0..N {
        for i in 0..=j {
            let s = tree_sum(array::<T, K>(|k| a[(i, k)] * b[(j, k)]), c[(i, j)]);
            out[(i, j)] = s;
            out[(j, i)] = s;
        }
    }
    out
}

/// Symmetric Joseph update of `P` for one scalar measurement, in vector operations only.
///
/// With `ph = P hᵀ`, `hph = h P hᵀ` and the computed gain `k ≈ ph / (hph + r)`, the Joseph form
/// `(I − k h) P (I − k h)ᵀ + r k kᵀ` is, exactly and for *any* `k` (using `h P = phᵀ`),
/// `A − a kᵀ + r k kᵀ` with `A = (I − k h) P = P − k phᵀ` and `a = A hᵀ = ph − k·hph`, i.e.
/// entry-wise `(Pᵢⱼ − kᵢ phⱼ) + kⱼ eᵢ`, `eᵢ = r kᵢ − aᵢ`.
/// `r` is kept apart from `hph` (not folded into `s = hph + r`, where it can round away when
/// `r ≪ hph`), so the `r k kᵀ` term that keeps `P` positive survives; the first-order
/// insensitivity to errors in `k` is the Joseph property. The upper triangle is computed and
/// mirrored.
#[inline(always)]
fn joseph_scalar<T: RealField + Copy, const N: usize>(
    p: &SMatrix<T, N, N>,
    ph: &SVector<T, N>,
    k: &SVector<T, N>,
    hph: T,
    r: T,
) -> SMatrix<T, N, N> {
    let mut e = SVector::<T, N>::zeros();
    for i in 0..N {
        e[i] = r * k[i] - (ph[i] - k[i] * hph);
    }
    let mut out = SMatrix::<T, N, N>::zeros();
    for j in 0..N {
        for i in 0..=j {
            let v = (p[(i, j)] - k[i] * ph[j]) + k[j] * e[i];
            out[(i, j)] = v;
            out[(j, i)] = v;
        }
    }
    out
}

/// The innovation of one measurement update (all values of the **prior**, before the update).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Innovation<T, const M: usize> {
    /// Innovation `y = z − H x⁻` (unit of the measurement). For
    /// [`KalmanFilter::update_masked`], zero in the missing dimensions.
    pub y: SVector<T, M>,
    /// Innovation covariance `S = H P⁻ Hᵀ + R` (unit of the measurement, squared). For
    /// [`KalmanFilter::update_masked`], the missing dimensions hold a unit diagonal and zero
    /// off-diagonal entries.
    pub s: SMatrix<T, M, M>,
    /// Normalised innovation squared `yᵀ S⁻¹ y` (dimensionless, χ² with as many degrees of
    /// freedom as measurement dimensions were present).
    pub nis: T,
    /// `ln N(y; 0, S) = −½ (yᵀ S⁻¹ y + ln|S| + m ln 2π)` of the prior innovation, `m` the number
    /// of present dimensions.
    pub log_likelihood: T,
}

/// Linear Kalman filter with `N` states and `M`-dimensional measurements.
///
/// The state is the estimate `x` (`SVector<T, N>`) and its covariance `P` (`SMatrix<T, N, N>`,
/// kept exactly symmetric). `predict` and `update` may be called in any order and with
/// different `F`, `Q`, `H`, `R` each time (variable time step, sensors at different rates).
/// An optional χ² gate rejects outliers by their NIS.
///
/// # Example
///
/// The paper's 3-state filter (eq. 6–9): 1 kHz, encoder position fix every step.
///
/// ```
/// use nalgebra::{Matrix3, Vector3};
/// use strut_kf::filter::kalman::KalmanFilter;
/// use strut_kf::filter::models;
///
/// let dt_s = 1e-3;
/// let f = models::paper_f(dt_s)?; // eq. (7)
/// let q = models::paper_q(dt_s, 0.3_f64 * 0.3)?; // eq. (8), corrected
/// let r_m2 = 9e-12; // (3 µm)², the paper's R(0)
/// let mut kf = KalmanFilter::<f64, 3, 1>::new(
///     Vector3::zeros(),
///     Matrix3::from_diagonal(&Vector3::new(1e-6, 4e-5, 0.09)),
/// )?;
/// kf.set_gate(Some(25.0))?; // reject a fix more than 5 σ off
/// for k in 0..100 {
///     kf.predict(&f, &q)?;
///     let z_m = 1e-4 * f64::from(k) * dt_s; // position error seen by the encoder
///     let innovation = kf.update_unit(z_m, 0, r_m2)?; // H = [1 0 0], eq. (9)
///     assert!(innovation.nis >= 0.0);
/// }
/// assert!(kf.p()[(0, 0)] < 1e-11);
/// # Ok::<(), strut_kf::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct KalmanFilter<T: RealField + Copy, const N: usize, const M: usize> {
    x: SVector<T, N>,
    p: SMatrix<T, N, N>,
    gate: Option<T>,
    gain: SMatrix<T, N, M>,
    /// The last `Q` that passed [`check_q`] (validation is skipped while `Q` is unchanged).
    q_ok: SMatrix<T, N, N>,
    /// The last `R` that passed [`check_r`].
    r_ok: SMatrix<T, M, M>,
    /// The last `F` that passed its check (finite), and its structure ([`structure`]): while
    /// `F` is unchanged, one comparison replaces the check and picks the kernel.
    f_ok: SMatrix<T, N, N>,
    f_structure: u8,
    /// The last `H` that passed its check (finite), and, for `M = 1`, the index `i` when it is
    /// the unit row `e_iᵀ` (`N` otherwise): such an update runs the vector kernel of
    /// [`update_unit`](Self::update_unit).
    h_ok: SMatrix<T, M, N>,
    h_unit: usize,
}

impl<T: RealField + Copy, const N: usize, const M: usize> KalmanFilter<T, N, M> {
    /// A filter starting from the estimate `x0` with covariance `p0`.
    ///
    /// `p0` must be finite, symmetric (to √ε relative) and positive semi-definite.
    pub fn new(x0: SVector<T, N>, p0: SMatrix<T, N, N>) -> Result<Self> {
        let p = Self::checked_state(&x0, &p0)?;
        Ok(Self {
            x: x0,
            p,
            gate: None,
            gain: SMatrix::zeros(),
            q_ok: SMatrix::zeros(),
            r_ok: SMatrix::identity(),
            // Zero F and H are finite, dense and not a unit row: the cache starts consistent.
            f_ok: SMatrix::zeros(),
            f_structure: DENSE,
            h_ok: SMatrix::zeros(),
            h_unit: N,
        })
    }

    fn checked_state(x: &SVector<T, N>, p: &SMatrix<T, N, N>) -> Result<SMatrix<T, N, N>> {
        if !all_finite(x) {
            return Err(Error::NonFinite { what: "x" });
        }
        if !all_finite(p) {
            return Err(Error::NonFinite { what: "P" });
        }
        if !is_symmetric(p) {
            return Err(Error::NotSymmetric { what: "P" });
        }
        // Store the exactly symmetric mean of P and Pᵀ.
        let p = (p + p.transpose()) * nalgebra::convert::<f64, T>(0.5);
        if !is_psd(&p) {
            return Err(Error::NotPositiveDefinite { what: "P" });
        }
        Ok(p)
    }

    /// The state estimate `x`.
    pub fn x(&self) -> &SVector<T, N> {
        &self.x
    }

    /// The state covariance `P` (exactly symmetric).
    pub fn p(&self) -> &SMatrix<T, N, N> {
        &self.p
    }

    /// The Kalman gain `K` (`N × M`) of the last successful update; zero before the first one.
    /// After [`update_masked`](Self::update_masked) the columns of missing dimensions are zero.
    pub fn last_gain(&self) -> &SMatrix<T, N, M> {
        &self.gain
    }

    /// The χ² gate threshold, if one is set.
    pub fn gate(&self) -> Option<T> {
        self.gate
    }

    /// Commits a new state (see [`store`]).
    #[inline(always)]
    fn store_state(&mut self, x: &SVector<T, N>, p: &SMatrix<T, N, N>) {
        store(&mut self.x, x);
        store(&mut self.p, p);
    }

    /// Replaces the estimate and its covariance (checked as in [`new`](Self::new)).
    pub fn set_state(&mut self, x: SVector<T, N>, p: SMatrix<T, N, N>) -> Result<()> {
        let p = Self::checked_state(&x, &p)?;
        self.x = x;
        self.p = p;
        Ok(())
    }

    /// Sets (or with `None` removes) the innovation gate: an update whose NIS `yᵀ S⁻¹ y`
    /// exceeds `chi2_threshold` is rejected with [`Error::Gated`] and leaves the filter
    /// unchanged. Pick the threshold from the χ² distribution with `M` degrees of freedom (e.g.
    /// 6.63 for 1 % false rejections at `M = 1`). The threshold must be finite and > 0.
    pub fn set_gate(&mut self, chi2_threshold: Option<T>) -> Result<()> {
        if let Some(t) = chi2_threshold
            && !(t.is_finite() && t > T::zero())
        {
            return Err(Error::InvalidParameter {
                what: "chi2_threshold must be finite and > 0",
            });
        }
        self.gate = chi2_threshold;
        Ok(())
    }

    #[inline(always)]
    fn accept_q(&mut self, q: &SMatrix<T, N, N>) -> Result<()> {
        if !same_entries(q, &self.q_ok) {
            check_q(q)?;
            self.q_ok = *q;
        }
        Ok(())
    }

    #[inline(always)]
    fn accept_r(&mut self, r: &SMatrix<T, M, M>) -> Result<()> {
        if !same_entries(r, &self.r_ok) {
            check_r(r)?;
            self.r_ok = *r;
        }
        Ok(())
    }

    /// Accepts `F` (finite) and records its structure; one comparison while it is unchanged.
    #[inline(always)]
    fn accept_f(&mut self, f: &SMatrix<T, N, N>) -> Result<()> {
        if !same_entries(f, &self.f_ok) {
            self.new_f(f)?;
        }
        Ok(())
    }

    #[cold]
    #[inline(never)]
    fn new_f(&mut self, f: &SMatrix<T, N, N>) -> Result<()> {
        if !all_finite(f) {
            return Err(Error::NonFinite { what: "F" });
        }
        self.f_ok = *f;
        self.f_structure = structure(f);
        Ok(())
    }

    /// Accepts `H` (finite) and records whether it is a unit row; one comparison while it is
    /// unchanged.
    #[inline(always)]
    fn accept_h(&mut self, h: &SMatrix<T, M, N>) -> Result<()> {
        if !same_entries(h, &self.h_ok) {
            self.new_h(h)?;
        }
        Ok(())
    }

    #[cold]
    #[inline(never)]
    fn new_h(&mut self, h: &SMatrix<T, M, N>) -> Result<()> {
        if !all_finite(h) {
            return Err(Error::NonFinite { what: "H" });
        }
        self.h_ok = *h;
        self.h_unit = N;
        if M == 1 {
            let ones = h.iter().filter(|v| **v == T::one()).count();
            let zeros = h.iter().filter(|v| **v == T::zero()).count();
            if ones == 1 && zeros == N - 1 {
                self.h_unit = h.iter().position(|v| *v == T::one()).unwrap_or(N);
            }
        }
        Ok(())
    }

    /// `(F x, F P Fᵀ + Q)` by the kernel for the structure of the accepted `F` (eq. 7–8).
    #[inline(always)]
    fn propagate(
        &self,
        f: &SMatrix<T, N, N>,
        q: &SMatrix<T, N, N>,
    ) -> (SVector<T, N>, SMatrix<T, N, N>) {
        let (x, p) = read_state(&self.x, &self.p); // entry by entry: see `read_state`
        match self.f_structure {
            UNIT_UPPER => predict_kernel::<T, N, UNIT_UPPER>(f, q, &x, &p),
            UPPER => predict_kernel::<T, N, UPPER>(f, q, &x, &p),
            _ => predict_kernel::<T, N, DENSE>(f, q, &x, &p),
        }
    }

    /// Time update (eq. 6–8): `x ← F x`, `P ← F P Fᵀ + Q`.
    ///
    /// `F` must be finite, `Q` finite, symmetric and positive semi-definite. Both are checked
    /// only when they differ from the last accepted ones (while they are unchanged, a
    /// comparison of their entries is all the validation costs), and the structure of `F` is
    /// recorded then: an upper-triangular `F` (the kinematic models of
    /// [`models`](crate::filter::models)) skips its structural zeros and ones.
    #[inline]
    pub fn predict(&mut self, f: &SMatrix<T, N, N>, q: &SMatrix<T, N, N>) -> Result<()> {
        self.accept_f(f)?;
        self.accept_q(q)?;
        // One arm per kernel, each committing its own result: a `match` that returned the
        // prediction by value merged the arms' matrices in one stack slot, moved it twice
        // more through `Result<(x, P)>`, and a 16-byte load spanning two of those 8-byte
        // stores could not be served from them (perf: 22 % of `predict`'s samples on it).
        match self.f_structure {
            UNIT_UPPER => self.predict_commit::<UNIT_UPPER>(f, q),
            UPPER => self.predict_commit::<UPPER>(f, q),
            _ => self.predict_commit::<DENSE>(f, q),
        }
    }

    /// The time update with the kernel for the structure `S` of the accepted `F`: predicted,
    /// checked ([`check_predicted`](Self::check_predicted)) and committed; on an error nothing
    /// changes.
    #[inline(always)]
    fn predict_commit<const S: u8>(
        &mut self,
        f: &SMatrix<T, N, N>,
        q: &SMatrix<T, N, N>,
    ) -> Result<()> {
        let (x0, p0) = read_state(&self.x, &self.p); // entry by entry: see `read_state`
        let (x, p) = predict_kernel::<T, N, S>(f, q, &x0, &p0); // eq. (7)–(8)
        Self::check_predicted(&x, &p)?;
        self.store_state(&x, &p);
        Ok(())
    }

    /// The checked time update `(F x, F P Fᵀ + Q)`, without committing it.
    #[allow(non_snake_case)]
    #[inline(always)]
    fn predicted(
        &mut self,
        f: &SMatrix<T, N, N>,
        q: &SMatrix<T, N, N>,
    ) -> Result<(SVector<T, N>, SMatrix<T, N, N>)> {
        self.accept_f(f)?;
        self.accept_q(q)?;
        let (x, p) = self.propagate(f, q); // eq. (7)–(8)
        Self::check_predicted(&x, &p)?;
        Ok((x, p))
    }

    /// Time update with a control input: `x ← F x + B u`, `P ← F P Fᵀ + Q`.
    #[allow(non_snake_case)]
    pub fn predict_with_control<const U: usize>(
        &mut self,
        f: &SMatrix<T, N, N>,
        q: &SMatrix<T, N, N>,
        b: &SMatrix<T, N, U>,
        u: &SVector<T, U>,
    ) -> Result<()> {
        self.accept_f(f)?;
        if !all_finite(b) {
            return Err(Error::NonFinite { what: "B" });
        }
        if !all_finite(u) {
            return Err(Error::NonFinite { what: "u" });
        }
        self.accept_q(q)?;
        let (fx, p) = self.propagate(f, q); // eq. (7)–(8)
        let x = fx + mat_vec(b, u); // eq. (4)–(5): the control input
        Self::check_predicted(&x, &p)?;
        self.store_state(&x, &p);
        Ok(())
    }

    /// The checks of a prediction: the cheap combined test of the fast path
    /// ([`posterior_ok`], stricter than the exact checks), and only when it refuses, the exact
    /// checks with their errors.
    #[inline(always)]
    fn check_predicted(x: &SVector<T, N>, p: &SMatrix<T, N, N>) -> Result<()> {
        if posterior_ok(x, p) {
            return Ok(());
        }
        Self::check_predicted_exactly(x, p)
    }

    #[cold]
    #[inline(never)]
    fn check_predicted_exactly(x: &SVector<T, N>, p: &SMatrix<T, N, N>) -> Result<()> {
        // Overflow guard: only huge (finite) inputs can make the result non-finite.
        if !(all_finite(x) & all_finite(p)) {
            return Err(Error::NonFinite {
                what: "predicted state (overflow)",
            });
        }
        // Cancellation in F P Fᵀ (f32, covariances spanning many orders) can cost definiteness.
        if lost_psd(p) {
            return Err(Error::NotPositiveDefinite {
                what: "predicted P (lost positive semi-definiteness to rounding)",
            });
        }
        Ok(())
    }

    /// Measurement update (eq. 9) with `z = H x + v`, `v ~ N(0, R)`, in Joseph form.
    ///
    /// Returns the prior innovation. `z`, `H` must be finite, `R` finite, symmetric, positive
    /// definite; `S = H P Hᵀ + R` must be positive definite. With a gate set, an update whose
    /// NIS exceeds the threshold returns [`Error::Gated`].
    ///
    /// `H` and `R` are checked only when they differ from the last accepted ones. A scalar
    /// measurement (`M = 1`) runs the vector kernel of [`update_scalar`](Self::update_scalar),
    /// and a unit row `H = e_iᵀ` (detected once per new `H`) that of
    /// [`update_unit`](Self::update_unit): the same update without matrix products or a
    /// factorisation (for a unit row, `P − k kᵀ s`, which equals the Joseph form), equal to
    /// the matrix form to rounding (tested against it).
    #[inline]
    pub fn update(
        &mut self,
        z: &SVector<T, M>,
        h: &SMatrix<T, M, N>,
        r: &SMatrix<T, M, M>,
    ) -> Result<Innovation<T, M>> {
        if !all_finite(z) {
            return Err(Error::NonFinite { what: "z" });
        }
        self.accept_h(h)?;
        if M == 1 {
            return self.update_one(z[0], h, r[(0, 0)]);
        }
        self.accept_r(r)?;
        self.update_checked(z, h, r, M)
    }

    /// [`update`](Self::update) for `M = 1` with `H` accepted: the scalar kernels. A 1×1 `R`
    /// is positive definite exactly when it is finite and > 0, which [`scalar_step`] checks
    /// with the errors [`check_r`] gives.
    #[inline(always)]
    fn update_one(&mut self, z: T, h: &SMatrix<T, M, N>, r: T) -> Result<Innovation<T, M>> {
        let m = self.h_unit;
        if m < N {
            // Up to 4 states, one copy of the kernel per index with the index a constant: with
            // the index read from `self`, the column `P e_m` was read through memory (the
            // state spilled to the stack, then 16-byte loads over its 8-byte stores, which
            // cannot be served from them: perf, 16 % of the general path's update samples).
            if N <= 4 {
                return match m {
                    0 => self.update_unit_at(z, 0, r),
                    1 => self.update_unit_at(z, 1, r),
                    2 => self.update_unit_at(z, 2, r),
                    _ => self.update_unit_at(z, 3, r),
                };
            }
            return self.update_unit_at(z, m, r);
        }
        let mut row = SVector::<T, N>::zeros();
        for i in 0..N {
            row[i] = h[(0, i)];
        }
        let h = row;
        let (hx, ph, hph) = scalar_terms(&self.x, &self.p, &h);
        let (x, p, k, inn) = scalar_step(&self.x, &self.p, self.gate, z, hx, &ph, hph, r)?;
        Ok(self.commit_one(&x, &p, &k, &inn))
    }

    /// [`update_one`](Self::update_one) for the unit row `H = e_mᵀ` (`m < N`).
    #[inline(always)]
    fn update_unit_at(&mut self, z: T, m: usize, r: T) -> Result<Innovation<T, M>> {
        let (x0, p0) = read_state(&self.x, &self.p); // entry by entry: see `read_state`
        let (x, p, k, inn) = unit_step(&x0, &p0, self.gate, z, m, r)?;
        Ok(self.commit_one(&x, &p, &k, &inn))
    }

    /// Commits the posterior of a scalar update and returns its innovation.
    #[inline(always)]
    fn commit_one(
        &mut self,
        x: &SVector<T, N>,
        p: &SMatrix<T, N, N>,
        k: &SVector<T, N>,
        inn: &ScalarInnovation<T>,
    ) -> Innovation<T, M> {
        self.store_state(x, p);
        for i in 0..N {
            self.gain[(i, 0)] = k[i];
        }
        Innovation {
            y: SVector::from_element(inn.y),
            s: SMatrix::from_element(inn.s),
            nis: inn.nis,
            log_likelihood: inn.log_likelihood(),
        }
    }

    /// Measurement update with some dimensions of `z` missing (`mask[j] == false`).
    ///
    /// Exact: the missing rows of `H` are replaced by zero, their `R` rows/columns by a unit
    /// diagonal, so they contribute nothing to the gain, the NIS or the log-likelihood (which
    /// counts only the present dimensions). Missing entries of `z`, `H` rows and `R` may hold
    /// anything (NaN included). With no dimension present the filter is left unchanged and a
    /// zero innovation (NIS 0, log-likelihood 0) is returned.
    pub fn update_masked(
        &mut self,
        z: &SVector<T, M>,
        mask: &[bool; M],
        h: &SMatrix<T, M, N>,
        r: &SMatrix<T, M, M>,
    ) -> Result<Innovation<T, M>> {
        let mut zm = SVector::<T, M>::zeros();
        let mut hm = SMatrix::<T, M, N>::zeros();
        let mut rm = SMatrix::<T, M, M>::identity();
        let mut present = 0usize;
        for i in 0..M {
            if !mask[i] {
                continue;
            }
            present += 1;
            zm[i] = z[i];
            for c in 0..N {
                hm[(i, c)] = h[(i, c)];
            }
            for j in 0..M {
                if mask[j] {
                    rm[(i, j)] = r[(i, j)];
                }
            }
        }
        if present == 0 {
            return Ok(Innovation {
                y: SVector::zeros(),
                s: SMatrix::identity(),
                nis: T::zero(),
                log_likelihood: T::zero(),
            });
        }
        if !all_finite(&zm) {
            return Err(Error::NonFinite { what: "z" });
        }
        if !all_finite(&hm) {
            return Err(Error::NonFinite { what: "H" });
        }
        check_r(&rm)?;
        self.update_checked(&zm, &hm, &rm, present)
    }

    #[allow(non_snake_case)]
    fn update_checked(
        &mut self,
        z: &SVector<T, M>,
        h: &SMatrix<T, M, N>,
        r: &SMatrix<T, M, M>,
        present: usize,
    ) -> Result<Innovation<T, M>> {
        let y = z - h * self.x; // innovation, eq. (9)
        let PHt = self.p * h.transpose();
        let s = sym_abt_plus_c(h, &PHt.transpose(), r); // S = H P Hᵀ + R
        let chol = Cholesky::new(s).ok_or(Error::NotPositiveDefinite { what: "S" })?;
        let l = chol.l_dirty();
        // w = L⁻¹ y: NIS = |w|², ln|S| = 2 Σ ln Lᵢᵢ.
        let mut w = y;
        let mut nis = T::zero();
        let mut ln_det = T::zero();
        for i in 0..M {
            let mut v = w[i];
            for k in 0..i {
                v -= l[(i, k)] * w[k];
            }
            v /= l[(i, i)];
            w[i] = v;
            nis += v * v;
            ln_det += l[(i, i)].ln();
        }
        ln_det += ln_det;
        if let Some(t) = self.gate
            && nis > t
        {
            return Err(Error::Gated { nis: to_f64(nis) });
        }
        let K = chol.solve(&PHt.transpose()).transpose(); // K = P Hᵀ S⁻¹
        let x = self.x + K * y;
        let IKH = SMatrix::<T, N, N>::identity() - K * h;
        let A = IKH * self.p;
        let KR = K * r;
        let p = sym_abt_plus_c(&A, &IKH, &(sym_abt_plus_c(&KR, &K, &SMatrix::zeros())));
        if !(all_finite(&x) && all_finite(&p)) {
            return Err(Error::NonFinite {
                what: "updated state (overflow)",
            });
        }
        if lost_psd(&p) {
            return Err(Error::NotPositiveDefinite { what: LOST_PSD });
        }
        self.store_state(&x, &p);
        self.gain = K;
        let m: T = nalgebra::convert(present as f64);
        let half: T = nalgebra::convert(0.5);
        let ln_2pi: T = nalgebra::convert(LN_2PI);
        Ok(Innovation {
            y,
            s,
            nis,
            log_likelihood: -half * (nis + ln_det + m * ln_2pi),
        })
    }
}

impl<T: RealField + Copy, const N: usize> KalmanFilter<T, N, 1> {
    /// Update with one scalar measurement `z = h x + v`, `v ~ N(0, r)`; the same Joseph update
    /// as [`update`](Self::update) in vector operations only.
    #[inline]
    pub fn update_scalar(&mut self, z: T, h: &SMatrix<T, 1, N>, r: T) -> Result<Innovation<T, 1>> {
        self.update_scalar_lean(z, h, r)
            .map(ScalarInnovation::into_innovation)
    }

    /// [`update_scalar`](Self::update_scalar) returning the innovation without its
    /// log-likelihood (computed when [`ScalarInnovation::log_likelihood`] is asked for): the
    /// per-sample updates of [`crate::strut::fusion`], which need the `ln` only when a
    /// likelihood is accumulated.
    #[inline]
    pub(crate) fn update_scalar_lean(
        &mut self,
        z: T,
        h: &SMatrix<T, 1, N>,
        r: T,
    ) -> Result<ScalarInnovation<T>> {
        if !(z.is_finite()) {
            return Err(Error::NonFinite { what: "z" });
        }
        if !all_finite(h) {
            return Err(Error::NonFinite { what: "H" });
        }
        let (hx, ph, hph) = scalar_terms(&self.x, &self.p, &h.transpose());
        let (x, p, k, innovation) = scalar_step(&self.x, &self.p, self.gate, z, hx, &ph, hph, r)?;
        self.commit(x, p, k);
        Ok(innovation)
    }

    /// [`update_scalar_lean`](Self::update_scalar_lean) with the row
    /// `h = ±e_Iᵀ ± e_Jᵀ` (`I < J < N`; `neg[0]`, `neg[1]`: the signs of its entries `I`
    /// and `J` are −1): the measurements of [`crate::strut::fusion`] (`z = p + d`, the
    /// accelerometer's `a − c`). The sums over the zero entries of `h` are left out: they add
    /// only zeros, and products with ±1 are exact, so `h x`, `P hᵀ` and `h P hᵀ` are the
    /// values of the dense form (two terms, one rounding), and the rest is its code; the
    /// numbers are the same (up to the sign of an exact zero, tested). Indices out of order
    /// or range are [`Error::InvalidParameter`].
    #[inline]
    pub(crate) fn update_pair_lean<const I: usize, const J: usize>(
        &mut self,
        z: T,
        neg: [bool; 2],
        r: T,
    ) -> Result<ScalarInnovation<T>> {
        if !(z.is_finite()) {
            return Err(Error::NonFinite { what: "z" });
        }
        if !(I < J && J < N) {
            return Err(Error::InvalidParameter {
                what: "the row's indices must be I < J < N",
            });
        }
        let signed = |v: T, n: bool| if n { -v } else { v };
        let (x0, p0) = read_state(&self.x, &self.p); // entry by entry: see `read_state`
        let hx = signed(x0[I], neg[0]) + signed(x0[J], neg[1]);
        let ph = SVector::<T, N>::from_fn(|k, _| {
            signed(p0[(k, I)], neg[0]) + signed(p0[(k, J)], neg[1])
        });
        let hph = signed(ph[I], neg[0]) + signed(ph[J], neg[1]);
        let (x, p, k, innovation) = scalar_step(&x0, &p0, self.gate, z, hx, &ph, hph, r)?;
        self.commit(x, p, k);
        Ok(innovation)
    }

    /// Update with a direct measurement of state `index` (`H = e_indexᵀ`, e.g. the encoder
    /// position of eq. 9 with `index = 0`): the numbers of [`update`](Self::update) with that
    /// `H`, without any product with `H` (only column `index` of `P` is read for the gain),
    /// and with the covariance as `P − k kᵀ s`, the Joseph form of a unit row, arranged so that
    /// nothing cancels where it hurts (row `index` as `P_ij r / s`; [`step_unit`](Self::step_unit)'s kernel).
    /// `index ≥ N` is [`Error::InvalidParameter`].
    #[inline]
    pub fn update_unit(&mut self, z: T, index: usize, r: T) -> Result<Innovation<T, 1>> {
        self.update_unit_exact(z, index, r)
            .map(ScalarInnovation::into_innovation)
    }

    /// [`update_unit`](Self::update_unit) without the log-likelihood.
    #[inline(always)]
    fn update_unit_exact(&mut self, z: T, index: usize, r: T) -> Result<ScalarInnovation<T>> {
        let (x0, p0) = read_state(&self.x, &self.p); // entry by entry: see `read_state`
        let (x, p, k, innovation) = unit_step(&x0, &p0, self.gate, z, index, r)?;
        self.commit(x, p, k);
        Ok(innovation)
    }

    /// Time update and direct measurement of state `index` in one call: exactly
    /// [`predict(f, q)`](Self::predict) followed by
    /// [`update_unit(z, index, r)`](Self::update_unit) — the same numbers, errors and state
    /// afterwards — but without storing and reloading the predicted state in between (the
    /// controller's per-sample path: one accelerometer step and one encoder fix).
    ///
    /// When the time update fails, nothing changes. When the measurement update fails
    /// (invalid `index`, `z` or `r`, `S` not positive, gated, overflow), the filter keeps the
    /// *predicted* state, as after the two separate calls, and the error is returned.
    #[inline]
    pub fn predict_update_unit(
        &mut self,
        f: &SMatrix<T, N, N>,
        q: &SMatrix<T, N, N>,
        z: T,
        index: usize,
        r: T,
    ) -> Result<Innovation<T, 1>> {
        let (x_prior, p_prior) = self.predicted(f, q)?;
        match unit_step(&x_prior, &p_prior, self.gate, z, index, r) {
            Ok((x, p, k, innovation)) => {
                self.commit(x, p, k);
                Ok(innovation.into_innovation())
            }
            Err(e) => {
                self.x = x_prior;
                self.p = p_prior;
                Err(e)
            }
        }
    }

    #[inline(always)]
    fn commit(&mut self, x: SVector<T, N>, p: SMatrix<T, N, N>, k: SVector<T, N>) {
        self.store_state(&x, &p);
        store(&mut self.gain, &k);
    }
}

/// The exact checks of an updated state, when the cheap test ([`posterior_ok`]) refused it.
#[cold]
#[inline(never)]
fn check_posterior_exactly<T: RealField + Copy, const N: usize>(
    x: &SVector<T, N>,
    p: &SMatrix<T, N, N>,
) -> Result<()> {
    if !(all_finite(x) & all_finite(p)) {
        return Err(Error::NonFinite {
            what: "updated state (overflow)",
        });
    }
    if lost_psd(p) {
        return Err(Error::NotPositiveDefinite { what: LOST_PSD });
    }
    Ok(())
}

/// `(h x, P hᵀ, h P hᵀ)` of a scalar measurement row `h` (eq. 9), balanced sums.
#[allow(clippy::type_complexity)]
#[inline(always)]
fn scalar_terms<T: RealField + Copy, const N: usize>(
    x: &SVector<T, N>,
    p: &SMatrix<T, N, N>,
    h: &SVector<T, N>,
) -> (T, SVector<T, N>, T) {
    let ph = mat_vec(p, h);
    let hph = tree_sum(array::<T, N>(|i| h[i] * ph[i]), T::zero());
    let hx = tree_sum(array::<T, N>(|i| h[i] * x[i]), T::zero());
    (hx, ph, hph)
}

/// The checked update of `(x, P)` with a direct measurement of state `index`; the filter is
/// not touched.
#[allow(clippy::type_complexity)]
#[inline(always)]
fn unit_step<T: RealField + Copy, const N: usize>(
    x: &SVector<T, N>,
    p: &SMatrix<T, N, N>,
    gate: Option<T>,
    z: T,
    index: usize,
    r: T,
) -> Result<(
    SVector<T, N>,
    SMatrix<T, N, N>,
    SVector<T, N>,
    ScalarInnovation<T>,
)> {
    if index >= N {
        return Err(Error::InvalidParameter {
            what: "index must be < N",
        });
    }
    if !(z.is_finite()) {
        return Err(Error::NonFinite { what: "z" });
    }
    if !r.is_finite() {
        return Err(Error::NonFinite { what: "R" });
    }
    if r <= T::zero() {
        return Err(Error::NotPositiveDefinite { what: "R" });
    }
    let s = p[(index, index)] + r;
    // r and P are finite, so s is: `<=` cannot miss a NaN here.
    if s <= T::zero() {
        return Err(Error::NotPositiveDefinite { what: "S" });
    }
    // For a unit row the Joseph form equals `P − k kᵀ s` exactly; `unit_kernel` evaluates it
    // without cancellation where it hurts (row `index` as `P_ij r / s`), so Joseph's matrix
    // products are not needed here (eq. 9).
    let (x_new, p_new, k, y, s, nis) = unit_kernel(x, p, index, z, r, s);
    if let Some(t) = gate
        && nis > t
    {
        return Err(Error::Gated { nis: to_f64(nis) });
    }
    if !posterior_ok(&x_new, &p_new) {
        check_posterior_exactly(&x_new, &p_new)?;
    }
    Ok((x_new, p_new, k, ScalarInnovation { y, s, nis }))
}

/// The scalar measurement update of `(x, P)` given `hx = h x`, `ph = P hᵀ`, `hph = h P hᵀ`:
/// gain, Joseph covariance ([`joseph_scalar`]), innovation. Returns the new `(x, P, k)` and
/// the prior innovation; the filter is not touched.
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
#[inline(always)]
fn scalar_step<T: RealField + Copy, const N: usize>(
    x: &SVector<T, N>,
    p: &SMatrix<T, N, N>,
    gate: Option<T>,
    z: T,
    hx: T,
    ph: &SVector<T, N>,
    hph: T,
    r: T,
) -> Result<(
    SVector<T, N>,
    SMatrix<T, N, N>,
    SVector<T, N>,
    ScalarInnovation<T>,
)> {
    if !r.is_finite() {
        return Err(Error::NonFinite { what: "R" });
    }
    if r <= T::zero() {
        return Err(Error::NotPositiveDefinite { what: "R" });
    }
    let y = z - hx; // eq. (9)
    let s = hph + r;
    // r and P are finite, so s is: `<=` cannot miss a NaN here.
    if s <= T::zero() {
        return Err(Error::NotPositiveDefinite { what: "S" });
    }
    // One division, off the dependency chain of `P` only through the gain.
    let s_inv = T::one() / s;
    let nis = y * y * s_inv;
    if let Some(t) = gate
        && nis > t
    {
        return Err(Error::Gated { nis: to_f64(nis) });
    }
    let k = ph * s_inv;
    let x_new = x + k * y;
    let p_new = joseph_scalar(p, ph, &k, hph, r);
    if !posterior_ok(&x_new, &p_new) {
        check_posterior_exactly(&x_new, &p_new)?;
    }
    Ok((x_new, p_new, k, ScalarInnovation { y, s, nis }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Vector2};

    const TOL: f64 = 1e-12;

    #[test]
    fn finite_check_detects_nan_and_inf_only() {
        let mut m = Matrix2::<f64>::new(1e308, -1e308, 1e308, 1e308);
        assert!(all_finite(&m));
        m[(1, 0)] = f64::INFINITY;
        assert!(!all_finite(&m));
        m[(1, 0)] = f64::NAN;
        assert!(!all_finite(&m));
    }

    #[test]
    fn psd_check_accepts_singular_rejects_indefinite() {
        assert!(is_psd(&Matrix2::<f64>::zeros()));
        assert!(is_psd(&Matrix2::<f64>::new(1.0, 1.0, 1.0, 1.0)));
        assert!(!is_psd(&Matrix2::<f64>::new(1.0, 2.0, 2.0, 1.0)));
        assert!(!is_psd(&Matrix2::<f64>::new(-1e-3, 0.0, 0.0, 1.0)));
    }

    #[test]
    fn scalar_update_matches_textbook() {
        let mut kf = KalmanFilter::<f64, 2, 1>::new(
            Vector2::new(1.0, 2.0),
            Matrix2::new(2.0, 0.5, 0.5, 1.0),
        )
        .unwrap();
        let inn = kf.update_unit(3.0, 0, 1.0).unwrap();
        // K = [2, 0.5]/3, y = 2, S = 3.
        assert!((inn.y[0] - 2.0).abs() < TOL);
        assert!((inn.s[(0, 0)] - 3.0).abs() < TOL);
        assert!((kf.x()[0] - (1.0 + 4.0 / 3.0)).abs() < TOL);
        assert!((kf.p()[(0, 0)] - (2.0 - 4.0 / 3.0)).abs() < TOL);
        assert!((kf.p()[(0, 1)] - (0.5 - 1.0 / 3.0)).abs() < TOL);
        assert!((kf.p()[(1, 1)] - (1.0 - 0.25 / 3.0)).abs() < TOL);
    }

    #[test]
    fn fused_predict_update_unit_equals_the_two_calls() {
        let f = crate::filter::models::paper_f(1e-3_f64).unwrap();
        let q = crate::filter::models::paper_q(1e-3_f64, 0.09).unwrap();
        let p0 = SMatrix::<f64, 3, 3>::from_diagonal(&SVector::<f64, 3>::new(1e-6, 4e-5, 3e-4));
        let mut a = KalmanFilter::<f64, 3, 1>::new(SVector::zeros(), p0).unwrap();
        let mut b = a.clone();
        for k in 0..2000 {
            let z = 1e-4 * (f64::from(k) * 1e-2).sin();
            a.predict(&f, &q).unwrap();
            let ia = a.update_unit(z, 0, 9e-12).unwrap();
            let ib = b.predict_update_unit(&f, &q, z, 0, 9e-12).unwrap();
            assert_eq!(ia, ib);
            assert_eq!(a.x(), b.x());
            assert_eq!(a.p(), b.p());
            assert_eq!(a.last_gain(), b.last_gain());
        }
        // A rejected fix keeps the prediction, as after the two calls.
        a.set_gate(Some(1.0)).unwrap();
        b.set_gate(Some(1.0)).unwrap();
        a.predict(&f, &q).unwrap();
        assert!(matches!(
            a.update_unit(1.0, 0, 9e-12),
            Err(Error::Gated { .. })
        ));
        assert!(matches!(
            b.predict_update_unit(&f, &q, 1.0, 0, 9e-12),
            Err(Error::Gated { .. })
        ));
        assert_eq!((a.x(), a.p()), (b.x(), b.p()));
        // A failing time update changes nothing.
        let before = (*b.x(), *b.p());
        let mut bad_f = f;
        bad_f[(0, 1)] = f64::NAN;
        assert!(b.predict_update_unit(&bad_f, &q, 0.0, 0, 9e-12).is_err());
        assert_eq!((*b.x(), *b.p()), before);
        // A bad index is an update error: the prediction is kept.
        assert!(b.predict_update_unit(&f, &q, 0.0, 3, 9e-12).is_err());
        a.predict(&f, &q).unwrap();
        assert_eq!((a.x(), a.p()), (b.x(), b.p()));
    }

    /// The previous release's predict (dense `F P Fᵀ + Q`) and update (Cholesky, matrix Joseph
    /// form), stepped beside the filter's own path on the same inputs; every entry must agree
    /// to `tol` relative to the largest entry of its matrix.
    fn matches_the_dense_reference<const N: usize>(
        f: &SMatrix<f64, N, N>,
        q: &SMatrix<f64, N, N>,
        h: &SMatrix<f64, 1, N>,
        steps: u32,
    ) {
        let r = SMatrix::<f64, 1, 1>::new(9e-12);
        let p0 = SMatrix::<f64, N, N>::from_fn(|i, j| if i == j { 1e-6 } else { 0.0 });
        let mut kf = KalmanFilter::<f64, N, 1>::new(SVector::zeros(), p0).unwrap();
        let mut reference = kf.clone();
        let close = |a: &[f64], b: &[f64], tol: f64| {
            let scale = a.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
            a.iter()
                .zip(b)
                .all(|(x, y)| (x - y).abs() <= tol * scale.max(f64::MIN_POSITIVE))
        };
        for k in 0..steps {
            let z = SVector::<f64, 1>::new(1e-4 * (f64::from(k) * 1e-2).sin());
            kf.predict(f, q).unwrap();
            reference.x = mat_vec(f, &reference.x);
            reference.p = sym_abt_plus_c(&mat_mul(f, &reference.p), f, q);
            assert!(
                close(reference.p.as_slice(), kf.p.as_slice(), 1e-12),
                "P⁻ at {k}"
            );
            let a = kf.update(&z, h, &r).unwrap();
            reference.accept_r(&r).unwrap();
            let b = reference.update_checked(&z, h, &r, 1).unwrap();
            assert!(
                close(reference.p.as_slice(), kf.p.as_slice(), 1e-10),
                "P at {k}"
            );
            assert!(
                close(reference.x.as_slice(), kf.x.as_slice(), 1e-9),
                "x at {k}"
            );
            assert!(
                close(reference.gain.as_slice(), kf.gain.as_slice(), 1e-10),
                "K at {k}"
            );
            assert!(
                (a.s[0] - b.s[0]).abs() <= 1e-10 * b.s[0]
                    && (a.nis - b.nis).abs() <= 1e-9 * b.nis.max(1.0),
                "S, NIS at {k}: {a:?} {b:?}"
            );
            assert!((a.log_likelihood - b.log_likelihood).abs() < 1e-9 * b.log_likelihood.abs());
        }
    }

    #[test]
    fn structured_kernels_match_the_dense_reference() {
        let f = crate::filter::models::paper_f(1e-3_f64).unwrap();
        let q = crate::filter::models::paper_q(1e-3_f64, 0.09).unwrap();
        let unit = SMatrix::<f64, 1, 3>::new(1.0, 0.0, 0.0);
        let row = SMatrix::<f64, 1, 3>::new(1.0, -2e-3, 2e-6);
        // Unit upper-triangular F; unit-row H and a general row.
        matches_the_dense_reference(&f, &q, &unit, 5000);
        matches_the_dense_reference(&f, &q, &row, 5000);
        // Every index of the unit-row kernel (one copy per index up to N = 4).
        for m in 1..3 {
            let e = SMatrix::<f64, 1, 3>::from_fn(|_, j| if j == m { 1.0 } else { 0.0 });
            matches_the_dense_reference(&f, &q, &e, 2000);
        }
        let mut f4 = SMatrix::<f64, 4, 4>::identity();
        f4.fixed_view_mut::<3, 3>(0, 0).copy_from(&f);
        let mut q4 = SMatrix::<f64, 4, 4>::zeros();
        q4.fixed_view_mut::<3, 3>(0, 0).copy_from(&q);
        q4[(3, 3)] = 1e-9;
        matches_the_dense_reference(
            &f4,
            &q4,
            &SMatrix::<f64, 1, 4>::new(0.0, 0.0, 0.0, 1.0),
            2000,
        );
        // Upper-triangular F with a diagonal entry ≠ 1 (the fusion's deflection state).
        let mut f5 = SMatrix::<f64, 5, 5>::identity();
        f5.fixed_view_mut::<3, 3>(0, 0).copy_from(&f);
        f5[(3, 3)] = (-2.0_f64).exp();
        let mut q5 = SMatrix::<f64, 5, 5>::zeros();
        q5.fixed_view_mut::<3, 3>(0, 0).copy_from(&q);
        q5[(3, 3)] = 1e-12;
        q5[(4, 4)] = 1e-9;
        let unit5 = SMatrix::<f64, 1, 5>::new(1.0, 0.0, 0.0, 0.0, 0.0);
        let row5 = SMatrix::<f64, 1, 5>::new(1.0, 0.0, 0.0, 1.0, 0.0);
        matches_the_dense_reference(&f5, &q5, &unit5, 3000);
        matches_the_dense_reference(&f5, &q5, &row5, 3000);
        // Dense F (the deflection driven by the acceleration correction).
        f5[(3, 2)] = 1e-4;
        matches_the_dense_reference(&f5, &q5, &unit5, 3000);
    }

    /// The fusion's 5-state kernels against the general ones, on the same inputs: the
    /// prediction with a [`FixedModel`] of an upper-triangular (not unit) `F` against
    /// `predict_with_control`, and the sparse `±e_I ± e_J` update against the dense scalar
    /// update. Bit for bit (`==`; the sign of an exact zero may differ).
    #[test]
    fn fusion_kernels_equal_the_general_ones() {
        let f3 = crate::filter::models::paper_f(1e-4_f64).unwrap();
        let q3 = crate::filter::models::paper_q(1e-4_f64, 0.09).unwrap();
        let mut f = SMatrix::<f64, 5, 5>::identity();
        f.fixed_view_mut::<3, 3>(0, 0).copy_from(&f3);
        f[(3, 3)] = (-0.05_f64).exp();
        f[(3, 4)] = 1e-5 * (1.0 - f[(3, 3)]);
        f[(0, 4)] = 5e-9;
        let mut q = SMatrix::<f64, 5, 5>::zeros();
        q.fixed_view_mut::<3, 3>(0, 0).copy_from(&q3);
        q[(3, 3)] = 1e-14;
        q[(4, 4)] = 1e-6;
        q[(3, 4)] = 1e-11;
        q[(4, 3)] = 1e-11;
        let b = SMatrix::<f64, 5, 1>::new(5e-9, 1e-4, 0.0, 3e-9, 0.0);
        let model = FixedModel::new(f, q).unwrap();
        assert!(!model.is_unit_upper_triangular());
        let p0 = SMatrix::<f64, 5, 5>::from_diagonal(&SVector::<f64, 5>::new(
            1e-6, 4e-5, 3e-4, 1e-10, 1e-2,
        ));
        let mut a = KalmanFilter::<f64, 5, 1>::new(SVector::zeros(), p0).unwrap();
        a.set_gate(Some(25.0)).unwrap();
        let mut d = a.clone();
        let h_accel = SMatrix::<f64, 1, 5>::new(0.0, 0.0, -1.0, 0.0, 1.0);
        let h_pos = SMatrix::<f64, 1, 5>::new(1.0, 0.0, 0.0, 1.0, 0.0);
        for k in 0..3000 {
            let u = (f64::from(k) * 3e-3).sin();
            a.predict_fixed(&model, &(b * u)).unwrap();
            d.predict_with_control(&f, &q, &b, &SVector::<f64, 1>::new(u))
                .unwrap();
            assert_eq!((a.x, a.p), (d.x, d.p), "prediction at {k}");
            let za = u + 1e-2 * (f64::from(k) * 0.7).cos();
            let ia = a.update_pair_lean::<2, 4>(za, [true, false], 1e-1);
            let id = d.update_scalar_lean(za, &h_accel, 1e-1);
            assert_eq!(ia, id, "accelerometer update at {k}");
            let zp = 1e-5 * (f64::from(k) * 1e-2).sin();
            let ia = a.update_pair_lean::<0, 3>(zp, [false, false], 9e-12);
            let id = d.update_scalar_lean(zp, &h_pos, 9e-12);
            assert_eq!(ia, id, "position update at {k}");
            assert_eq!((a.x, a.p, a.gain), (d.x, d.p, d.gain), "state at {k}");
        }
        // A gated fix and a bad index: errors, the state untouched.
        let before = (a.x, a.p);
        assert!(matches!(
            a.update_pair_lean::<0, 3>(1.0, [false, false], 9e-12),
            Err(Error::Gated { .. })
        ));
        assert!(
            a.update_pair_lean::<3, 0>(0.0, [false, false], 9e-12)
                .is_err()
        );
        assert!(
            a.update_pair_lean::<0, 5>(0.0, [false, false], 9e-12)
                .is_err()
        );
        assert_eq!((a.x, a.p), before);
    }

    #[test]
    fn model_cache_follows_changes_of_f_and_h() {
        let f = crate::filter::models::paper_f(1e-3_f64).unwrap();
        let q = crate::filter::models::paper_q(1e-3_f64, 0.09).unwrap();
        let p0 = SMatrix::<f64, 3, 3>::from_diagonal(&SVector::<f64, 3>::new(1e-6, 4e-5, 3e-4));
        let mut kf = KalmanFilter::<f64, 3, 1>::new(SVector::zeros(), p0).unwrap();
        kf.predict(&f, &q).unwrap();
        assert_eq!(kf.f_structure, UNIT_UPPER);
        let mut dense = f;
        dense[(2, 0)] = 1e-3;
        kf.predict(&dense, &q).unwrap();
        assert_eq!(kf.f_structure, DENSE);
        // A rejected F leaves the cache on the last accepted one.
        let mut bad = f;
        bad[(0, 2)] = f64::NAN;
        assert!(matches!(
            kf.predict(&bad, &q),
            Err(Error::NonFinite { what: "F" })
        ));
        assert_eq!((kf.f_ok, kf.f_structure), (dense, DENSE));
        let r = SMatrix::<f64, 1, 1>::new(1e-10);
        let z = SVector::<f64, 1>::new(1e-5);
        kf.update(&z, &SMatrix::<f64, 1, 3>::new(0.0, 1.0, 0.0), &r)
            .unwrap();
        assert_eq!(kf.h_unit, 1);
        kf.update(&z, &SMatrix::<f64, 1, 3>::new(0.0, 2.0, 0.0), &r)
            .unwrap();
        assert_eq!(kf.h_unit, 3);
        kf.update(&z, &SMatrix::<f64, 1, 3>::new(1.0, 1.0, 0.0), &r)
            .unwrap();
        assert_eq!(kf.h_unit, 3);
        let bad_h = SMatrix::<f64, 1, 3>::new(1.0, f64::INFINITY, 0.0);
        assert!(matches!(
            kf.update(&z, &bad_h, &r),
            Err(Error::NonFinite { what: "H" })
        ));
        // The scalar path reports R's errors as the matrix check did.
        let unit = SMatrix::<f64, 1, 3>::new(1.0, 0.0, 0.0);
        for (bad_r, nonfinite) in [(f64::NAN, true), (0.0, false), (-1.0, false)] {
            let e = kf
                .update(&z, &unit, &SMatrix::<f64, 1, 1>::new(bad_r))
                .unwrap_err();
            let expected = if nonfinite {
                Error::NonFinite { what: "R" }
            } else {
                Error::NotPositiveDefinite { what: "R" }
            };
            assert_eq!(e, expected);
        }
    }

    #[test]
    fn tree_sum_adds_everything() {
        assert!((tree_sum([1.0_f64, 2.0, 3.0], 4.0) - 10.0).abs() < TOL);
        assert!((tree_sum([1.0_f64; 9], 1.0) - 10.0).abs() < TOL);
        assert!((tree_sum([1.0_f64; 6], 0.5) - 6.5).abs() < TOL);
        assert!((tree_sum::<f64, 0>([], 2.0) - 2.0).abs() < TOL);
    }
}
