//! Batch drivers: a Kalman filter run over a whole series of measurements, and RTS smoothing
//! of a filter's stored posteriors — the loops behind filterpy-style `batch_filter` and
//! `rts_smoother`, over caller-provided storage.
//!
//! Nothing here allocates: inputs and outputs are slices the caller owns. The series functions
//! take and write **flat row-major** slices (`T × M` measurements, `T × N` means,
//! `T × N × N` covariances), which is how NumPy holds its arrays, so a binding can hand its
//! buffers over unchanged. Missing measurements are NaN. There is no math here of its own:
//! every step is a call to [`KalmanFilter`] or to [`smoother::rts_smooth`].
//!
//! Convention (filterpy's `KalmanFilter.batch_filter`): each row of `zs` is preceded by a time
//! update, so the first row is a measurement at `t₁`, one step after the prior `x0` at `t₀`.
//!
//! ```
//! use nalgebra::{Matrix3, RowVector3, Vector3};
//! use strut_kf::filter::batch::{BatchOutput, batch_filter_scalar};
//! use strut_kf::filter::kalman::KalmanFilter;
//! use strut_kf::filter::models;
//!
//! let dt_s = 1e-3;
//! let (f, q) = (models::paper_f(dt_s)?, models::paper_q(dt_s, 0.09)?); // eq. (7), (8)
//! let mut kf = KalmanFilter::<f64, 3, 1>::new(
//!     Vector3::zeros(),
//!     Matrix3::from_diagonal(&Vector3::new(1e-6, 4e-5, 3e-4)),
//! )?;
//! let zs_m = [1e-6, f64::NAN, 3e-6, 4e-6]; // encoder positions, one missing
//! let (mut xs, mut ps, mut ll) = ([0.0; 4 * 3], [0.0; 4 * 9], [0.0; 4]);
//! let out = &mut BatchOutput { xs: &mut xs, ps: &mut ps, log_likelihood: &mut ll };
//! batch_filter_scalar(&mut kf, &f, &q, &RowVector3::new(1.0, 0.0, 0.0), 9e-12, &zs_m, out)?;
//! assert_eq!(ll[1], 0.0); // the NaN row: predict only
//! assert!((xs[3 * 3] - 4e-6).abs() < 1e-7);
//! # Ok::<(), strut_kf::Error>(())
//! ```

use core::fmt;

use nalgebra::{RealField, SMatrix, SVector};

use crate::error::Error;
use crate::filter::kalman::{FixedModel, Innovation, KalmanFilter, ScalarInnovation};
use crate::filter::smoother;

/// A batch driver's failure: the core error and, when it happened at a step of the series
/// (not in the up-front length checks), that step's index (row of the input).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepError {
    /// Row of the input at which the filter or smoother failed; `None` for an argument error
    /// found before the first step (inconsistent lengths).
    pub step: Option<usize>,
    /// The core error.
    pub error: Error,
}

impl StepError {
    fn at(step: usize) -> impl Fn(Error) -> StepError {
        move |error| StepError {
            step: Some(step),
            error,
        }
    }

    fn args(error: Error) -> StepError {
        StepError { step: None, error }
    }
}

impl fmt::Display for StepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.step {
            Some(k) => write!(f, "step {k}: {}", self.error),
            None => write!(f, "{}", self.error),
        }
    }
}

impl core::error::Error for StepError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        Some(&self.error)
    }
}

impl From<StepError> for Error {
    fn from(e: StepError) -> Self {
        e.error
    }
}

/// The per-step outputs of a batch filter, flat and row-major, for a series of `T` rows.
#[derive(Debug)]
pub struct BatchOutput<'a, T> {
    /// Posterior means, `T × N`.
    pub xs: &'a mut [T],
    /// Posterior covariances, `T × N × N` (each exactly symmetric).
    pub ps: &'a mut [T],
    /// Log-likelihood `ln N(y; 0, S)` of each step's prior innovation, `T`; `0` for a step
    /// without any measurement. Empty when the caller does not want it (the drivers then
    /// neither store nor need it; a `T`-row series still writes `xs` and `ps`).
    pub log_likelihood: &'a mut [T],
}

impl<T> BatchOutput<'_, T> {
    /// Checks that the buffers hold `t` rows of an `N`-state filter (the log-likelihood may
    /// instead be empty: not wanted). Returns whether the log-likelihood is wanted.
    fn check<const N: usize>(&self, t: usize) -> Result<bool, StepError> {
        let want_ll = !self.log_likelihood.is_empty();
        for (expected, got) in [
            (t * N, self.xs.len()),
            (t * N * N, self.ps.len()),
            (if want_ll { t } else { 0 }, self.log_likelihood.len()),
        ] {
            if expected != got {
                return Err(StepError::args(Error::LengthMismatch { expected, got }));
            }
        }
        Ok(want_ll)
    }
}

/// One measurement update with NaN entries of `z` treated as missing: all present →
/// [`KalmanFilter::update`], some missing → [`KalmanFilter::update_masked`], none present → no
/// update (`Ok(None)`, the filter unchanged).
///
/// # Errors
/// As the update called.
#[inline]
pub fn update_nan<T: RealField + Copy, const N: usize, const M: usize>(
    kf: &mut KalmanFilter<T, N, M>,
    z: &SVector<T, M>,
    h: &SMatrix<T, M, N>,
    r: &SMatrix<T, M, M>,
) -> crate::Result<Option<Innovation<T, M>>> {
    let mut mask = [false; M];
    let mut present = 0;
    for (m, v) in mask.iter_mut().zip(z.iter()) {
        *m = !is_nan(*v);
        present += usize::from(*m);
    }
    if present == M {
        kf.update(z, h, r).map(Some)
    } else if present == 0 {
        Ok(None)
    } else {
        kf.update_masked(z, &mask, h, r).map(Some)
    }
}

/// NaN test for a generic real (`RealField` has no `is_nan`).
#[inline(always)]
#[allow(clippy::eq_op, clippy::inline_always)] // `v != v` is the NaN test itself
fn is_nan<T: RealField + Copy>(v: T) -> bool {
    v != v
}

/// Copies the filter's state into row `k` of the outputs.
#[inline(always)]
#[allow(clippy::inline_always)] // on the per-sample path; measured (bench_batch.py)
fn store<T: RealField + Copy, const N: usize, const M: usize>(
    kf: &KalmanFilter<T, N, M>,
    x_out: &mut [T],
    p_out: &mut [T],
) {
    x_out.copy_from_slice(kf.x().as_slice());
    // `P` is exactly symmetric, so its column-major storage is also its row-major one.
    p_out.copy_from_slice(kf.p().as_slice());
}

/// The number of rows of a flat `T × M` series.
fn rows<T>(zs: &[T], m: usize) -> Result<usize, StepError> {
    if m == 0 || !zs.len().is_multiple_of(m) {
        return Err(StepError::args(Error::LengthMismatch {
            expected: zs.len().next_multiple_of(m.max(1)),
            got: zs.len(),
        }));
    }
    Ok(zs.len() / m)
}

/// The update of one row of a series: the time update and the measurement update of that
/// row, returning its log-likelihood (`0` for a row without a measurement).
///
/// A trait with always-inlined `step`s rather than a closure: LLVM inlines a closure called
/// from both loops of [`drive`] only at its discretion, and out of line the log-likelihood
/// (a `ln`) is computed even where it is not stored; inlined it is dead code there.
/// `Z` is what the series holds per row: a value (`M = 1`) or a row slice; `Out` what a step
/// returns, from which [`Row::log_likelihood`] is taken only when it is stored (for
/// [`KalmanFilter::step_unit`] that is where its `ln` is computed).
trait Row<T: RealField + Copy, const N: usize, const M: usize, Z> {
    type Out: Copy;
    fn step(&self, kf: &mut KalmanFilter<T, N, M>, z: Z) -> crate::Result<Self::Out>;
    fn log_likelihood(out: Self::Out) -> T;
}

/// The loop of every series driver: for each row `z` of the series, `row.step(kf, z)`, then
/// the filter's posterior into the row's outputs. The log-likelihood is stored only when
/// `out` has room for it (an empty slice: not wanted), and then taken a block of rows after
/// their steps, so that no call of `ln` (step_unit's on-demand log-likelihood, libm) sits in
/// a step loop, not even one never taken: with one loop for both cases `batch_filter`, which
/// never takes it, ran the paper model at 34.5 instead of 24.2 ns a row (Python, `out=`
/// reused; the code around a possible call keeps less in registers). The step itself
/// (`step_unit`) stays a call; inlining it as well measured no faster.
/// Inlined into each driver, so that for each model size the loop and the filter's steps
/// are one monomorphic function.
#[inline(always)]
#[allow(clippy::inline_always)] // the per-sample path; measured (benches/python/bench_batch.py)
fn drive<T: RealField + Copy, const N: usize, const M: usize, Z, R: Row<T, N, M, Z>>(
    kf: &mut KalmanFilter<T, N, M>,
    zs: impl Iterator<Item = Z>,
    out: &mut BatchOutput<'_, T>,
    row: &R,
) -> Result<(), StepError> {
    let rows = zs.zip(
        out.xs
            .chunks_exact_mut(N)
            .zip(out.ps.chunks_exact_mut(N * N)),
    );
    if out.log_likelihood.is_empty() {
        for (k, (z, (x_out, p_out))) in rows.enumerate() {
            row.step(kf, z).map_err(StepError::at(k))?;
            store(kf, x_out, p_out);
        }
        return Ok(());
    }
    // The log-likelihoods are taken from the steps' outputs a block at a time, after the
    // block's steps: for `step_unit` that is a call of `ln`, kept out of the step loop.
    let mut rows = rows.enumerate();
    for ll_block in out.log_likelihood.chunks_mut(LL_BLOCK) {
        let mut outs = [None; LL_BLOCK];
        let mut failed = None;
        for (slot, (k, (z, (x_out, p_out)))) in outs.iter_mut().zip(rows.by_ref()) {
            match row.step(kf, z) {
                Ok(step) => *slot = Some(step),
                Err(e) => {
                    failed = Some(StepError::at(k)(e));
                    break;
                }
            }
            store(kf, x_out, p_out);
        }
        for (ll, step) in ll_block.iter_mut().zip(outs) {
            match step {
                Some(step) => *ll = R::log_likelihood(step),
                None => break,
            }
        }
        if let Some(e) = failed {
            return Err(e);
        }
    }
    Ok(())
}

/// Rows a block of [`drive`] steps before their log-likelihoods are taken.
const LL_BLOCK: usize = 64;

/// filterpy's `batch_filter` for a time-invariant model: for each row `z` of `zs`
/// (`T × M`, row-major), predict with `F`, `Q` (eq. 6–8), then update with `z`, `H`, `R`
/// (eq. 9) by [`update_nan`] (NaN entries missing; an all-NaN row is predict only). Writes the
/// posterior of every step into `out` (and its log-likelihood, unless
/// `out.log_likelihood` is empty) and leaves `kf` at the last one.
///
/// For `M = 1` prefer [`batch_filter_scalar`] (the scalar fast paths).
///
/// # Errors
/// [`Error::LengthMismatch`] (with `step: None`) when `zs` is not a whole number of rows or an
/// output buffer does not hold `T` rows; otherwise the first failing step's error and index.
/// The outputs before that step are written; `kf` holds the state where the step failed.
#[inline]
pub fn batch_filter<T: RealField + Copy, const N: usize, const M: usize>(
    kf: &mut KalmanFilter<T, N, M>,
    f: &SMatrix<T, N, N>,
    q: &SMatrix<T, N, N>,
    h: &SMatrix<T, M, N>,
    r: &SMatrix<T, M, M>,
    zs: &[T],
    out: &mut BatchOutput<'_, T>,
) -> Result<(), StepError> {
    let t = rows(zs, M)?;
    out.check::<N>(t)?;
    drive(kf, zs.chunks_exact(M), out, &VectorRow { f, q, h, r })
}

/// A row of [`batch_filter`]: predict, then [`update_nan`].
struct VectorRow<'a, T, const N: usize, const M: usize> {
    f: &'a SMatrix<T, N, N>,
    q: &'a SMatrix<T, N, N>,
    h: &'a SMatrix<T, M, N>,
    r: &'a SMatrix<T, M, M>,
}

impl<T: RealField + Copy, const N: usize, const M: usize> Row<T, N, M, &[T]>
    for VectorRow<'_, T, N, M>
{
    type Out = T;
    #[inline(always)]
    #[allow(clippy::inline_always)]
    fn step(&self, kf: &mut KalmanFilter<T, N, M>, z: &[T]) -> crate::Result<T> {
        kf.predict(self.f, self.q)?;
        let z = SVector::<T, M>::from_column_slice(z);
        Ok(update_nan(kf, &z, self.h, self.r)?.map_or(T::zero(), |i| i.log_likelihood))
    }
    fn log_likelihood(out: T) -> T {
        out
    }
}

/// A row of [`batch_filter_scalar`] with a unit row `H = e_indexᵀ`: the core's fast path
/// [`KalmanFilter::step_unit`] with the model validated once, or `predict` alone for a
/// missing value.
struct UnitRow<'a, T: RealField + Copy, const N: usize> {
    model: FixedModel<T, N>,
    f: &'a SMatrix<T, N, N>,
    q: &'a SMatrix<T, N, N>,
    index: usize,
    r: T,
}

impl<T: RealField + Copy, const N: usize> Row<T, N, 1, T> for UnitRow<'_, T, N> {
    type Out = Option<ScalarInnovation<T>>;
    #[inline(always)]
    #[allow(clippy::inline_always)]
    fn step(&self, kf: &mut KalmanFilter<T, N, 1>, z: T) -> crate::Result<Self::Out> {
        if is_nan(z) {
            kf.predict(self.f, self.q).map(|()| None)
        } else {
            kf.step_unit(&self.model, z, self.index, self.r).map(Some)
        }
    }
    #[inline(always)]
    #[allow(clippy::inline_always)]
    fn log_likelihood(out: Self::Out) -> T {
        out.map_or(T::zero(), |i| i.log_likelihood())
    }
}

/// A row of [`batch_filter_scalar`] with a general measurement row `h`: `predict`, then
/// [`KalmanFilter::update_scalar`] unless the value is missing.
struct ScalarRow<'a, T, const N: usize> {
    f: &'a SMatrix<T, N, N>,
    q: &'a SMatrix<T, N, N>,
    h: &'a SMatrix<T, 1, N>,
    r: T,
}

impl<T: RealField + Copy, const N: usize> Row<T, N, 1, T> for ScalarRow<'_, T, N> {
    type Out = T;
    #[inline(always)]
    #[allow(clippy::inline_always)]
    fn step(&self, kf: &mut KalmanFilter<T, N, 1>, z: T) -> crate::Result<T> {
        kf.predict(self.f, self.q)?;
        if is_nan(z) {
            Ok(T::zero())
        } else {
            kf.update_scalar(z, self.h, self.r)
                .map(|i| i.log_likelihood)
        }
    }
    fn log_likelihood(out: T) -> T {
        out
    }
}

/// The index `i` when `h` is the unit row `e_iᵀ` (exact zeros and one exact one).
fn unit_index<T: RealField + Copy, const N: usize>(h: &SMatrix<T, 1, N>) -> Option<usize> {
    let mut index = None;
    for (i, v) in h.iter().enumerate() {
        if *v == T::one() && index.is_none() {
            index = Some(i);
        } else if *v != T::zero() {
            return None;
        }
    }
    index
}

/// [`batch_filter`] for scalar measurements (`M = 1`): `zs` holds `T` values (NaN =
/// missing), `h` is the measurement row, `r` its noise variance. When `h` is a unit row
/// `e_iᵀ` (the encoder fix of eq. 9, `H = [1 0 0]`), detected once before the loop, `F` and
/// `Q` are checked once into a [`FixedModel`] and each step is the core's fast path
/// [`KalmanFilter::step_unit`] (the numbers of `predict` + `update_unit` to rounding, see
/// there); otherwise `predict` + [`KalmanFilter::update_scalar`] (the numbers of
/// [`KalmanFilter::update`]: the same Joseph update, in vector operations). A missing value
/// is `predict` only.
///
/// # Errors
/// As [`batch_filter`].
#[inline]
pub fn batch_filter_scalar<T: RealField + Copy, const N: usize>(
    kf: &mut KalmanFilter<T, N, 1>,
    f: &SMatrix<T, N, N>,
    q: &SMatrix<T, N, N>,
    h: &SMatrix<T, 1, N>,
    r: T,
    zs: &[T],
    out: &mut BatchOutput<'_, T>,
) -> Result<(), StepError> {
    out.check::<N>(zs.len())?;
    match unit_index(h) {
        Some(index) => {
            // F and Q checked once for the fast path; an error is the first step's, as from
            // `predict` (and none for an empty series, which has no step).
            let model = match FixedModel::new(*f, *q) {
                Ok(model) => model,
                Err(e) if !zs.is_empty() => return Err(StepError::at(0)(e)),
                Err(_) => return Ok(()),
            };
            let row = UnitRow {
                model,
                f,
                q,
                index,
                r,
            };
            drive(kf, zs.iter().copied(), out, &row)
        }
        None => drive(kf, zs.iter().copied(), out, &ScalarRow { f, q, h, r }),
    }
}

/// `v[k]`, or `v[0]` when one matrix serves every step.
fn pick<M>(v: &[M], k: usize) -> &M {
    if v.len() == 1 { &v[0] } else { &v[k] }
}

/// filterpy's `rts_smoother` on a filter's stored posteriors: means `x_post` and covariances
/// `p_post` at `T` nodes, with `fs[k]`, `qs[k]` the transition and process noise from node `k`
/// to `k + 1` (filterpy 2.0's indexing: `T` entries, the last unused; or `T − 1`; or one entry
/// for every step). Writes the smoothed means and covariances to `x_smooth`, `p_smooth`
/// (length `T`).
///
/// The priors `x⁻_{k+1}`, `P⁻_{k+1}` are recomputed from the posteriors by
/// [`KalmanFilter::predict`], and each backward step is [`smoother::rts_smooth`] over the pair
/// of nodes `(k, k + 1)`, so nothing is stored besides the outputs.
///
/// # Errors
/// [`Error::LengthMismatch`] (`step: None`) for inconsistent lengths; the prediction's or the
/// smoother's error at node `k` (a posterior that is not a valid covariance, a prior that
/// cannot be factored).
#[allow(non_snake_case)]
pub fn rts_smooth_posteriors<T: RealField + Copy, const N: usize>(
    x_post: &[SVector<T, N>],
    p_post: &[SMatrix<T, N, N>],
    fs: &[SMatrix<T, N, N>],
    qs: &[SMatrix<T, N, N>],
    x_smooth: &mut [SVector<T, N>],
    p_smooth: &mut [SMatrix<T, N, N>],
) -> Result<(), StepError> {
    let n = x_post.len();
    for got in [p_post.len(), x_smooth.len(), p_smooth.len()] {
        if got != n {
            return Err(StepError::args(Error::LengthMismatch { expected: n, got }));
        }
    }
    for got in [fs.len(), qs.len()] {
        if !(got == 1 || got == n || got + 1 == n) {
            return Err(StepError::args(Error::LengthMismatch { expected: n, got }));
        }
    }
    if n == 0 {
        return Ok(());
    }
    x_smooth[n - 1] = x_post[n - 1];
    p_smooth[n - 1] = p_post[n - 1];
    for k in (0..n - 1).rev() {
        let at = StepError::at(k);
        let f = pick(fs, k);
        let mut kf = KalmanFilter::<T, N, 1>::new(x_post[k], p_post[k]).map_err(&at)?;
        kf.predict(f, pick(qs, k)).map_err(&at)?;
        // The pair (k, k + 1) with the smoothed node k + 1 in the posterior slot: the core's
        // recursion copies it through and smooths node k from it.
        let mut xs = [x_post[k], x_smooth[k + 1]];
        let mut ps = [p_post[k], p_smooth[k + 1]];
        smoother::rts_smooth(
            core::slice::from_ref(f),
            &[*kf.x(), *kf.x()],
            &[*kf.p(), *kf.p()],
            &[x_post[k], x_smooth[k + 1]],
            &[p_post[k], p_smooth[k + 1]],
            &mut xs,
            &mut ps,
        )
        .map_err(&at)?;
        x_smooth[k] = xs[0];
        p_smooth[k] = ps[0];
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact agreement is the point of these tests
mod tests {
    use super::*;
    use crate::filter::models;
    use nalgebra::{Matrix2, Matrix3, RowVector3, Vector2, Vector3};

    /// Agreement of the drivers with the hand loop: the same calls, so bit for bit.
    const EXACT: f64 = 0.0;
    /// Agreement of `update_unit` / `update_scalar` with the general `update` (same Joseph
    /// form, different operation order), relative.
    const FAST_PATH_REL: f64 = 1e-9;
    /// Agreement of the smoother with a whole-series `smoother::rts_smooth`, relative.
    const SMOOTH_REL: f64 = 1e-12;

    fn paper() -> (Matrix3<f64>, Matrix3<f64>, KalmanFilter<f64, 3, 1>) {
        let dt = 1e-3;
        let f = models::paper_f(dt).unwrap();
        let q = models::paper_q(dt, 0.09).unwrap();
        let kf = KalmanFilter::new(
            Vector3::zeros(),
            Matrix3::from_diagonal(&Vector3::new(1e-6, 4e-5, 3e-4)),
        )
        .unwrap();
        (f, q, kf)
    }

    fn zs(t: usize) -> [f64; 64] {
        let mut z = [0.0; 64];
        for (k, v) in z.iter_mut().enumerate().take(t) {
            let s = k as f64 * 1e-3;
            *v = 0.01 * s * s + 3e-6 * (k as f64 * 1.7).sin();
        }
        z
    }

    fn rel(a: &[f64], b: &[f64]) -> f64 {
        let scale = b.iter().fold(0.0_f64, |m, v| m.max(v.abs())).max(1e-300);
        a.iter()
            .zip(b)
            .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()))
            / scale
    }

    #[test]
    fn scalar_unit_path_matches_hand_loop() {
        const T: usize = 64;
        let (f, q, kf0) = paper();
        let mut z = zs(T);
        z[5] = f64::NAN;
        z[6] = f64::NAN;
        let (mut xs, mut ps, mut ll) = ([0.0; T * 3], [0.0; T * 9], [0.0; T]);
        let mut kf = kf0.clone();
        let h = RowVector3::new(1.0, 0.0, 0.0);
        let out = &mut BatchOutput {
            xs: &mut xs,
            ps: &mut ps,
            log_likelihood: &mut ll,
        };
        batch_filter_scalar(&mut kf, &f, &q, &h, 9e-12, &z, out).unwrap();
        // The hand loop with the general vector update.
        let mut hand = kf0.clone();
        for k in 0..T {
            hand.predict(&f, &q).unwrap();
            let l = if z[k].is_nan() {
                0.0
            } else {
                hand.update(
                    &nalgebra::Vector1::new(z[k]),
                    &h,
                    &nalgebra::Matrix1::new(9e-12),
                )
                .unwrap()
                .log_likelihood
            };
            assert!(rel(&xs[k * 3..k * 3 + 3], hand.x().as_slice()) < FAST_PATH_REL);
            assert!(rel(&ps[k * 9..k * 9 + 9], hand.p().as_slice()) < FAST_PATH_REL);
            assert!((ll[k] - l).abs() <= FAST_PATH_REL * l.abs());
        }
        assert_eq!(ll[5], 0.0);
        assert_eq!(ll[6], 0.0);
        // Missing rows are predict-only: the covariance grows.
        assert!(ps[6 * 9] > ps[4 * 9]);
        assert!(rel(kf.x().as_slice(), hand.x().as_slice()) < FAST_PATH_REL);
    }

    #[test]
    fn unit_path_is_step_unit_exactly() {
        // The unit-row driver is the core's fast path, step by step: the bits of a hand loop
        // of `step_unit` (predict alone on a missing value), log-likelihood included.
        const T: usize = 64;
        let (f, q, kf0) = paper();
        let mut z = zs(T);
        z[9] = f64::NAN;
        let (mut xs, mut ps, mut ll) = ([0.0; T * 3], [0.0; T * 9], [0.0; T]);
        let mut kf = kf0.clone();
        let h = RowVector3::new(1.0, 0.0, 0.0);
        let out = &mut BatchOutput {
            xs: &mut xs,
            ps: &mut ps,
            log_likelihood: &mut ll,
        };
        batch_filter_scalar(&mut kf, &f, &q, &h, 9e-12, &z, out).unwrap();
        let model = FixedModel::new(f, q).unwrap();
        let mut hand = kf0;
        for k in 0..T {
            let l = if z[k].is_nan() {
                hand.predict(&f, &q).unwrap();
                0.0
            } else {
                hand.step_unit(&model, z[k], 0, 9e-12)
                    .unwrap()
                    .log_likelihood()
            };
            assert_eq!(&xs[k * 3..k * 3 + 3], hand.x().as_slice(), "{k}");
            assert_eq!(&ps[k * 9..k * 9 + 9], hand.p().as_slice(), "{k}");
            assert_eq!(ll[k].to_bits(), l.to_bits(), "{k}");
        }
        assert_eq!(kf.x(), hand.x());
        assert_eq!(kf.p(), hand.p());
    }

    #[test]
    fn unit_path_refuses_a_bad_model_at_step_0() {
        let (f, _, mut kf) = paper();
        let h = RowVector3::new(1.0, 0.0, 0.0);
        let z = zs(4);
        let (mut xs, mut ps) = ([0.0; 4 * 3], [0.0; 4 * 9]);
        let bad_q = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, 1.0));
        let out = &mut BatchOutput {
            xs: &mut xs,
            ps: &mut ps,
            log_likelihood: &mut [],
        };
        let e = batch_filter_scalar(&mut kf, &f, &bad_q, &h, 9e-12, &z[..4], out).unwrap_err();
        assert_eq!(e.step, Some(0));
        assert!(matches!(e.error, Error::NotPositiveDefinite { what: "Q" }));
        // An empty series has no step to fail.
        let out = &mut BatchOutput {
            xs: &mut [],
            ps: &mut [],
            log_likelihood: &mut [],
        };
        assert!(batch_filter_scalar(&mut kf, &f, &bad_q, &h, 9e-12, &[], out).is_ok());
    }

    #[test]
    fn empty_log_likelihood_is_not_wanted() {
        const T: usize = 16;
        let (f, q, kf0) = paper();
        let z = zs(T);
        let h = RowVector3::new(1.0, 0.0, 0.0);
        let (mut xs, mut ps, mut ll) = ([0.0; T * 3], [0.0; T * 9], [0.0; T]);
        let mut kf = kf0.clone();
        let out = &mut BatchOutput {
            xs: &mut xs,
            ps: &mut ps,
            log_likelihood: &mut ll,
        };
        batch_filter_scalar(&mut kf, &f, &q, &h, 9e-12, &z[..T], out).unwrap();
        let (mut xs2, mut ps2) = ([0.0; T * 3], [0.0; T * 9]);
        let out = &mut BatchOutput {
            xs: &mut xs2,
            ps: &mut ps2,
            log_likelihood: &mut [],
        };
        let mut kf2 = kf0.clone();
        batch_filter_scalar(&mut kf2, &f, &q, &h, 9e-12, &z[..T], out).unwrap();
        assert_eq!(xs, xs2);
        assert_eq!(ps, ps2);
        // The general vector driver too.
        let h1 = nalgebra::Matrix1x3::new(1.0, 0.0, 0.0);
        let r1 = nalgebra::Matrix1::new(9e-12);
        let out = &mut BatchOutput {
            xs: &mut xs2,
            ps: &mut ps2,
            log_likelihood: &mut [],
        };
        let mut kf3 = kf0;
        batch_filter(&mut kf3, &f, &q, &h1, &r1, &z[..T], out).unwrap();
        assert!(rel(&xs2, &xs) < FAST_PATH_REL);
        assert!(rel(&ps2, &ps) < FAST_PATH_REL);
    }

    #[test]
    fn scalar_general_row_matches_update_scalar_loop() {
        const T: usize = 32;
        let (f, q, kf0) = paper();
        let z = zs(T);
        let h = RowVector3::new(1.0, 0.5, 0.0);
        let (mut xs, mut ps, mut ll) = ([0.0; T * 3], [0.0; T * 9], [0.0; T]);
        let mut kf = kf0.clone();
        let out = &mut BatchOutput {
            xs: &mut xs,
            ps: &mut ps,
            log_likelihood: &mut ll,
        };
        batch_filter_scalar(&mut kf, &f, &q, &h, 1e-8, &z[..T], out).unwrap();
        let mut hand = kf0;
        for k in 0..T {
            hand.predict(&f, &q).unwrap();
            let l = hand.update_scalar(z[k], &h, 1e-8).unwrap().log_likelihood;
            assert!(rel(&xs[k * 3..k * 3 + 3], hand.x().as_slice()) <= EXACT);
            assert!(rel(&ps[k * 9..k * 9 + 9], hand.p().as_slice()) <= EXACT);
            assert_eq!(ll[k].to_bits(), l.to_bits());
        }
    }

    #[test]
    fn vector_path_matches_hand_loop_with_partial_rows() {
        const T: usize = 20;
        let f = Matrix2::new(1.0, 0.1, 0.0, 1.0);
        let q = Matrix2::new(1e-3, 0.0, 0.0, 1e-3);
        let h = Matrix2::identity();
        let r = Matrix2::new(0.1, 0.01, 0.01, 0.2);
        let kf0 = KalmanFilter::<f64, 2, 2>::new(Vector2::zeros(), Matrix2::identity()).unwrap();
        let mut z = [0.0; T * 2];
        for (i, v) in z.iter_mut().enumerate() {
            *v = (i as f64 * 0.37).sin();
        }
        z[3 * 2] = f64::NAN; // row 3: first entry missing
        z[7 * 2] = f64::NAN; // row 7: both missing
        z[7 * 2 + 1] = f64::NAN;
        let (mut xs, mut ps, mut ll) = ([0.0; T * 2], [0.0; T * 4], [0.0; T]);
        let mut kf = kf0.clone();
        let out = &mut BatchOutput {
            xs: &mut xs,
            ps: &mut ps,
            log_likelihood: &mut ll,
        };
        batch_filter(&mut kf, &f, &q, &h, &r, &z, out).unwrap();
        let mut hand = kf0;
        for k in 0..T {
            hand.predict(&f, &q).unwrap();
            let zk = Vector2::new(z[2 * k], z[2 * k + 1]);
            let l = match k {
                3 => {
                    hand.update_masked(&zk, &[false, true], &h, &r)
                        .unwrap()
                        .log_likelihood
                }
                7 => 0.0,
                _ => hand.update(&zk, &h, &r).unwrap().log_likelihood,
            };
            assert!(rel(&xs[k * 2..k * 2 + 2], hand.x().as_slice()) <= EXACT);
            assert!(rel(&ps[k * 4..k * 4 + 4], hand.p().as_slice()) <= EXACT);
            assert_eq!(ll[k].to_bits(), l.to_bits());
        }
        assert_eq!(ll[7], 0.0);
    }

    #[test]
    fn bad_lengths_are_refused_before_any_step() {
        let (f, q, mut kf) = paper();
        let h = RowVector3::new(1.0, 0.0, 0.0);
        let z = [0.0; 4];
        let (mut xs, mut ps, mut ll) = ([0.0; 4 * 3], [0.0; 4 * 9], [0.0; 3]);
        let out = &mut BatchOutput {
            xs: &mut xs,
            ps: &mut ps,
            log_likelihood: &mut ll,
        };
        let e = batch_filter_scalar(&mut kf, &f, &q, &h, 1e-8, &z, out).unwrap_err();
        assert_eq!(
            e,
            StepError {
                step: None,
                error: Error::LengthMismatch {
                    expected: 4,
                    got: 3
                }
            }
        );
        // zs not a whole number of rows.
        let mut kf2 =
            KalmanFilter::<f64, 2, 2>::new(Vector2::zeros(), Matrix2::identity()).unwrap();
        let (mut xs, mut ps, mut ll) = ([0.0; 4], [0.0; 8], [0.0; 2]);
        let out = &mut BatchOutput {
            xs: &mut xs,
            ps: &mut ps,
            log_likelihood: &mut ll,
        };
        let m2 = Matrix2::identity();
        let e = batch_filter(&mut kf2, &m2, &m2, &m2, &m2, &[0.0; 3], out).unwrap_err();
        assert_eq!(e.step, None);
        assert!(matches!(e.error, Error::LengthMismatch { .. }));
        // The filter was not touched.
        assert_eq!(*kf.x(), Vector3::zeros());
    }

    #[test]
    fn failing_step_is_named() {
        let (f, q, mut kf) = paper();
        let h = RowVector3::new(1.0, 0.0, 0.0);
        let mut z = zs(8);
        z[4] = f64::INFINITY;
        let (mut xs, mut ps, mut ll) = ([0.0; 8 * 3], [0.0; 8 * 9], [0.0; 8]);
        let out = &mut BatchOutput {
            xs: &mut xs,
            ps: &mut ps,
            log_likelihood: &mut ll,
        };
        let e = batch_filter_scalar(&mut kf, &f, &q, &h, 9e-12, &z[..8], out).unwrap_err();
        assert_eq!(e.step, Some(4));
        assert_eq!(e.error, Error::NonFinite { what: "z" });
        assert_eq!(
            e.to_string(),
            "step 4: z contains NaN or infinity".to_owned()
        );
        // A negative R fails at step 0.
        let out = &mut BatchOutput {
            xs: &mut xs,
            ps: &mut ps,
            log_likelihood: &mut ll,
        };
        let e = batch_filter_scalar(&mut kf, &f, &q, &h, -1.0, &z[..8], out).unwrap_err();
        assert_eq!(e.step, Some(0));
    }

    #[test]
    fn outputs_before_a_failing_step_are_written_across_blocks() {
        // A failure in the second block of log-likelihoods: every row before it is written,
        // log-likelihood included, as by a run that stops there.
        const T: usize = 100;
        let (f, q, kf0) = paper();
        let h = RowVector3::new(1.0, 0.0, 0.0);
        let mut z = [0.0; T];
        for (k, v) in z.iter_mut().enumerate() {
            *v = 1e-6 * (k as f64 * 0.3).sin();
        }
        let (mut xs, mut ps, mut ll) = ([0.0; T * 3], [0.0; T * 9], [0.0; T]);
        let mut kf = kf0.clone();
        let out = &mut BatchOutput {
            xs: &mut xs,
            ps: &mut ps,
            log_likelihood: &mut ll,
        };
        batch_filter_scalar(&mut kf, &f, &q, &h, 9e-12, &z, out).unwrap();
        z[70] = f64::INFINITY;
        let (mut xs2, mut ps2, mut ll2) = ([0.0; T * 3], [0.0; T * 9], [0.0; T]);
        let mut kf = kf0;
        let out = &mut BatchOutput {
            xs: &mut xs2,
            ps: &mut ps2,
            log_likelihood: &mut ll2,
        };
        let e = batch_filter_scalar(&mut kf, &f, &q, &h, 9e-12, &z, out).unwrap_err();
        assert_eq!(e.step, Some(70));
        assert_eq!(xs2[..70 * 3], xs[..70 * 3]);
        assert_eq!(ps2[..70 * 9], ps[..70 * 9]);
        assert_eq!(ll2[..70], ll[..70]);
        assert!(ll2[70..].iter().all(|v| *v == 0.0));
    }

    #[test]
    fn unit_rows_are_detected_exactly() {
        assert_eq!(unit_index(&RowVector3::new(0.0, 1.0, 0.0)), Some(1));
        assert_eq!(unit_index(&RowVector3::new(1.0, 1.0, 0.0)), None);
        assert_eq!(unit_index(&RowVector3::new(0.0, 0.0, 0.0)), None);
        assert_eq!(unit_index(&RowVector3::new(1.0, 0.0, 1e-300)), None);
        assert_eq!(unit_index(&RowVector3::new(-0.0, 0.0, 1.0)), Some(2));
    }

    #[test]
    fn smoother_matches_whole_series_core_smoother() {
        const T: usize = 40;
        let (f, q, mut kf) = paper();
        let z = zs(T);
        let mut x_prior = [Vector3::zeros(); T];
        let mut p_prior = [Matrix3::zeros(); T];
        let mut x_post = [Vector3::zeros(); T];
        let mut p_post = [Matrix3::zeros(); T];
        // Node 0 is the prior itself (no update), as filterpy's first row is not.
        for k in 0..T {
            if k > 0 {
                kf.predict(&f, &q).unwrap();
            }
            x_prior[k] = *kf.x();
            p_prior[k] = *kf.p();
            kf.update_unit(z[k], 0, 1e-10).unwrap();
            x_post[k] = *kf.x();
            p_post[k] = *kf.p();
        }
        let fs = [f; T];
        let (mut xs_ref, mut ps_ref) = ([Vector3::zeros(); T], [Matrix3::zeros(); T]);
        smoother::rts_smooth(
            &fs,
            &x_prior,
            &p_prior,
            &x_post,
            &p_post,
            &mut xs_ref,
            &mut ps_ref,
        )
        .unwrap();
        for per_step in [false, true] {
            let (fs_in, qs_in): (&[Matrix3<f64>], &[Matrix3<f64>]) = if per_step {
                (&[f; T], &[q; T])
            } else {
                (&[f], &[q])
            };
            let (mut xs, mut ps) = ([Vector3::zeros(); T], [Matrix3::zeros(); T]);
            rts_smooth_posteriors(&x_post, &p_post, fs_in, qs_in, &mut xs, &mut ps).unwrap();
            for k in 0..T {
                assert!(
                    rel(xs[k].as_slice(), xs_ref[k].as_slice()) < SMOOTH_REL,
                    "{k}"
                );
                assert!(
                    rel(ps[k].as_slice(), ps_ref[k].as_slice()) < SMOOTH_REL,
                    "{k}"
                );
            }
            assert_eq!(xs[T - 1], x_post[T - 1]);
        }
    }

    #[test]
    fn smoother_refuses_bad_lengths_and_names_bad_nodes() {
        let (f, q, _) = paper();
        let x = [Vector3::<f64>::zeros(); 3];
        let mut p = [Matrix3::<f64>::identity(); 3];
        let (mut xs, mut ps) = ([Vector3::zeros(); 3], [Matrix3::zeros(); 2]);
        let e = rts_smooth_posteriors(&x, &p, &[f], &[q], &mut xs, &mut ps).unwrap_err();
        assert_eq!(e.step, None);
        let mut ps = [Matrix3::zeros(); 3];
        let e = rts_smooth_posteriors(&x, &p, &[f, f, f, f], &[q], &mut xs, &mut ps).unwrap_err();
        assert_eq!(e.step, None);
        p[1] = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, 1.0));
        let e = rts_smooth_posteriors(&x, &p, &[f], &[q], &mut xs, &mut ps).unwrap_err();
        assert_eq!(e.step, Some(1));
        assert!(rts_smooth_posteriors::<f64, 3>(&[], &[], &[f], &[q], &mut [], &mut []).is_ok());
    }

    #[test]
    fn update_nan_dispatches() {
        let mut kf = KalmanFilter::<f64, 2, 2>::new(Vector2::zeros(), Matrix2::identity()).unwrap();
        let (h, r) = (Matrix2::identity(), Matrix2::identity());
        let none = update_nan(&mut kf, &Vector2::new(f64::NAN, f64::NAN), &h, &r).unwrap();
        assert!(none.is_none());
        assert_eq!(*kf.p(), Matrix2::identity());
        let some = update_nan(&mut kf, &Vector2::new(f64::NAN, 1.0), &h, &r)
            .unwrap()
            .unwrap();
        assert_eq!(some.y[0], 0.0);
        assert_eq!(kf.p()[(0, 0)], 1.0);
        assert!(kf.p()[(1, 1)] < 1.0);
    }
}
