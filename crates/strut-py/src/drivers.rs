//! Loops the Python API needs and the core does not (yet) have. Each is a plain Rust function
//! over slices that only calls core methods — no math of its own — so it can move into
//! `strut-kf` unchanged. Nothing here touches Python.

use nalgebra::{SMatrix, SVector};
use strut_kf::Error;
use strut_kf::kalman::{Innovation, KalmanFilter};
use strut_kf::smoother;

use crate::convert::{rows_of, smat, svec};
use crate::error::StepErr;

/// The presence mask of a measurement vector: NaN = missing. Returns the mask and how many
/// entries are present.
pub fn nan_mask<const M: usize>(z: &SVector<f64, M>) -> ([bool; M], usize) {
    let mut mask = [false; M];
    let mut present = 0;
    for (i, v) in z.iter().enumerate() {
        mask[i] = !v.is_nan();
        present += usize::from(mask[i]);
    }
    (mask, present)
}

/// One update with NaN entries of `z` treated as missing: all present → `update`, some
/// missing → `update_masked`, none present → no update (`None`).
pub fn update_nan<const N: usize, const M: usize>(
    kf: &mut KalmanFilter<f64, N, M>,
    z: &SVector<f64, M>,
    h: &SMatrix<f64, M, N>,
    r: &SMatrix<f64, M, M>,
) -> Result<Option<Innovation<f64, M>>, Error> {
    let (mask, present) = nan_mask(z);
    if present == M {
        kf.update(z, h, r).map(Some)
    } else if present == 0 {
        Ok(None)
    } else {
        kf.update_masked(z, &mask, h, r).map(Some)
    }
}

/// Inputs of [`batch_filter`], row-major slices as NumPy holds them.
pub struct BatchInput<'a> {
    /// Initial state, `N`.
    pub x0: &'a [f64],
    /// Initial covariance, `N×N`.
    pub p0: &'a [f64],
    /// Transition, `N×N`.
    pub f: &'a [f64],
    /// Process noise, `N×N`.
    pub q: &'a [f64],
    /// Measurement matrix, `M×N`.
    pub h: &'a [f64],
    /// Measurement noise, `M×M`.
    pub r: &'a [f64],
    /// Measurements, `T×M` (NaN = missing).
    pub zs: &'a [f64],
}

/// filterpy's `batch_filter`: for each row of `zs`, predict then update (NaN entries missing,
/// an all-NaN row no update); writes the posterior means to `xs_out` (`T×N`) and covariances
/// to `ps_out` (`T×N×N`), and each step's log-likelihood to `ll_out` (`T`, 0 without update).
///
/// With `M == 1` and a finite measurement the scalar Joseph fast path `update_scalar` is used
/// (the same update in vector operations).
///
/// # Errors
/// The first failing step, with its index.
pub fn batch_filter<const N: usize, const M: usize>(
    inp: &BatchInput<'_>,
    xs_out: &mut [f64],
    ps_out: &mut [f64],
    ll_out: &mut [f64],
) -> Result<(), StepErr> {
    let at0 = |err| StepErr { step: 0, err };
    let mut kf = KalmanFilter::<f64, N, M>::new(svec(inp.x0), smat(inp.p0)).map_err(at0)?;
    let f: SMatrix<f64, N, N> = smat(inp.f);
    let q: SMatrix<f64, N, N> = smat(inp.q);
    let h: SMatrix<f64, M, N> = smat(inp.h);
    let r: SMatrix<f64, M, M> = smat(inp.r);
    let h1: SMatrix<f64, 1, N> = smat(inp.h);
    let r1 = inp.r.first().copied().unwrap_or(f64::NAN);
    let steps = inp.zs.chunks_exact(M);
    for (k, ((z, x_out), (p_out, ll))) in steps
        .zip(xs_out.chunks_exact_mut(N))
        .zip(ps_out.chunks_exact_mut(N * N).zip(ll_out.iter_mut()))
        .enumerate()
    {
        let at = |err| StepErr { step: k, err };
        kf.predict(&f, &q).map_err(at)?;
        *ll = if M == 1 {
            if z[0].is_nan() {
                0.0
            } else {
                kf_scalar(&mut kf, z[0], &h1, r1).map_err(at)?
            }
        } else {
            update_nan(&mut kf, &svec(z), &h, &r)
                .map_err(at)?
                .map_or(0.0, |i| i.log_likelihood)
        };
        x_out.copy_from_slice(kf.x().as_slice());
        rows_of(kf.p(), p_out);
    }
    Ok(())
}

/// `update_scalar` on a filter whose `M` is 1 (called only when `M == 1`; for any other `M`
/// it is never reached, and says so with an error rather than a panic).
fn kf_scalar<const N: usize, const M: usize>(
    kf: &mut KalmanFilter<f64, N, M>,
    z: f64,
    h: &SMatrix<f64, 1, N>,
    r: f64,
) -> Result<f64, Error> {
    let any: &mut dyn core::any::Any = kf;
    match any.downcast_mut::<KalmanFilter<f64, N, 1>>() {
        Some(kf1) => kf1.update_scalar(z, h, r).map(|i| i.log_likelihood),
        None => Err(Error::InvalidParameter {
            what: "scalar update needs M = 1",
        }),
    }
}

/// filterpy's `rts_smoother` on a filter's posteriors `xs` (`T×N`), `ps` (`T×N×N`), with
/// `fs[k]`, `qs[k]` the transition and noise from step `k` to `k + 1` (filterpy 2.0's
/// indexing; the last entry is unused), or one entry for every step. The priors `x⁻_{k+1}`, `P⁻_{k+1}` are recomputed by the core's
/// `KalmanFilter::predict` from the posteriors, then `strut_kf::smoother::rts_smooth` runs.
/// Writes the smoothed means and covariances to `xs_out`, `ps_out`.
///
/// # Errors
/// The first failing step, with its index.
pub fn rts_smooth<const N: usize>(
    xs: &[f64],
    ps: &[f64],
    fs: &[SMatrix<f64, N, N>],
    qs: &[SMatrix<f64, N, N>],
    xs_out: &mut [f64],
    ps_out: &mut [f64],
) -> Result<(), StepErr> {
    let x_post: Vec<SVector<f64, N>> = xs.chunks_exact(N).map(svec).collect();
    let p_post: Vec<SMatrix<f64, N, N>> = ps.chunks_exact(N * N).map(smat).collect();
    let t = x_post.len();
    let mut x_prior = x_post.clone();
    let mut p_prior = p_post.clone();
    for k in 1..t {
        let at = |err| StepErr { step: k, err };
        let mut kf = KalmanFilter::<f64, N, 1>::new(x_post[k - 1], p_post[k - 1]).map_err(at)?;
        let (f, q) = (pick(fs, k - 1), pick(qs, k - 1));
        kf.predict(f, q).map_err(at)?;
        x_prior[k] = *kf.x();
        p_prior[k] = *kf.p();
    }
    // The core's f[k] is the transition from node k to k + 1, as filterpy's Fs[k].
    let f_core: Vec<SMatrix<f64, N, N>> = (0..t.saturating_sub(1)).map(|k| *pick(fs, k)).collect();
    let mut x_s = vec![SVector::<f64, N>::zeros(); t];
    let mut p_s = vec![SMatrix::<f64, N, N>::zeros(); t];
    smoother::rts_smooth(
        &f_core, &x_prior, &p_prior, &x_post, &p_post, &mut x_s, &mut p_s,
    )
    .map_err(|err| StepErr { step: 0, err })?;
    for (k, (x, p)) in x_s.iter().zip(&p_s).enumerate() {
        xs_out[k * N..(k + 1) * N].copy_from_slice(x.as_slice());
        rows_of(p, &mut ps_out[k * N * N..(k + 1) * N * N]);
    }
    Ok(())
}

/// `v[k]`, or `v[0]` when one matrix serves every step (callers pass 1 or `T` entries).
fn pick<M>(v: &[M], k: usize) -> &M {
    if v.len() == 1 { &v[0] } else { &v[k] }
}
