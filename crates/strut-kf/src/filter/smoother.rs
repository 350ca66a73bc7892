//! Rauch–Tung–Striebel fixed-interval smoothing over caller-provided storage.
//!
//! Given the forward filter's priors and posteriors at nodes `0..n` and the transition `F_k`
//! from node `k` to node `k+1`, the RTS recursion (Rauch, Tung & Striebel 1965) runs backwards:
//!
//! ```text
//! C_k  = P_k⁺ F_kᵀ (P_{k+1}⁻)⁻¹
//! x_kˢ = x_k⁺ + C_k (x_{k+1}ˢ − x_{k+1}⁻)
//! P_kˢ = P_k⁺ + C_k (P_{k+1}ˢ − P_{k+1}⁻) C_kᵀ
//! ```
//!
//! The priors are passed in rather than recomputed as `F x⁺`, so a filter with a control input
//! (the fusion filter's measured acceleration) is smoothed exactly. `(P⁻)⁻¹` is never formed:
//! `C_kᵀ` is solved with a Cholesky factor of `P_{k+1}⁻`. Nothing is allocated.

use nalgebra::{Cholesky, RealField, SMatrix, SVector};

use crate::error::{Error, Result};

/// Smooths `n` nodes backwards into `x_smooth`, `p_smooth` (each of length `n`).
///
/// `f[k]` is the transition from node `k` to `k + 1` (length `n − 1` or more; extra entries are
/// ignored). All slices of states and covariances must have length `n`. `p_smooth` comes out
/// exactly symmetric.
///
/// # Errors
/// [`Error::LengthMismatch`] for inconsistent lengths; [`Error::NotPositiveDefinite`] when a
/// prior covariance cannot be factored (a zero-length interval with no process noise, say).
#[allow(non_snake_case, clippy::too_many_arguments)]
pub fn rts_smooth<T: RealField + Copy, const N: usize>(
    f: &[SMatrix<T, N, N>],
    x_prior: &[SVector<T, N>],
    p_prior: &[SMatrix<T, N, N>],
    x_post: &[SVector<T, N>],
    p_post: &[SMatrix<T, N, N>],
    x_smooth: &mut [SVector<T, N>],
    p_smooth: &mut [SMatrix<T, N, N>],
) -> Result<()> {
    let n = x_post.len();
    for len in [
        x_prior.len(),
        p_prior.len(),
        p_post.len(),
        x_smooth.len(),
        p_smooth.len(),
    ] {
        if len != n {
            return Err(Error::LengthMismatch {
                expected: n,
                got: len,
            });
        }
    }
    if n == 0 {
        return Ok(());
    }
    if f.len() + 1 < n {
        return Err(Error::LengthMismatch {
            expected: n - 1,
            got: f.len(),
        });
    }
    x_smooth[n - 1] = x_post[n - 1];
    p_smooth[n - 1] = p_post[n - 1];
    let half: T = nalgebra::convert(0.5);
    for k in (0..n - 1).rev() {
        let chol = Cholesky::new(p_prior[k + 1]).ok_or(Error::NotPositiveDefinite {
            what: "prior covariance P⁻ (smoother)",
        })?;
        // C_kᵀ = (P⁻_{k+1})⁻¹ F_k P⁺_k  (P⁻ and P⁺ symmetric)
        let Ct = chol.solve(&(f[k] * p_post[k]));
        let C = Ct.transpose();
        let x = x_post[k] + C * (x_smooth[k + 1] - x_prior[k + 1]);
        let p = p_post[k] + C * (p_smooth[k + 1] - p_prior[k + 1]) * Ct;
        x_smooth[k] = x;
        p_smooth[k] = (p + p.transpose()) * half;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::kalman::KalmanFilter;
    use crate::filter::models;
    use nalgebra::{Matrix2, Vector2};

    #[test]
    fn smoothed_variance_is_below_filtered_and_last_node_unchanged() {
        let (f, q) = models::constant_velocity(0.01_f64, 0.5).unwrap();
        let mut kf = KalmanFilter::<f64, 2, 1>::new(Vector2::zeros(), Matrix2::identity()).unwrap();
        let n = 200;
        let mut xp = [Vector2::zeros(); 200];
        let mut pp = [Matrix2::zeros(); 200];
        let mut xu = [Vector2::zeros(); 200];
        let mut pu = [Matrix2::zeros(); 200];
        let fs = [f; 200];
        for k in 0..n {
            kf.predict(&f, &q).unwrap();
            xp[k] = *kf.x();
            pp[k] = *kf.p();
            let z = (k as f64 * 0.01).sin() + if k % 2 == 0 { 0.01 } else { -0.01 };
            kf.update_unit(z, 0, 1e-4).unwrap();
            xu[k] = *kf.x();
            pu[k] = *kf.p();
        }
        let mut xs = [Vector2::zeros(); 200];
        let mut ps = [Matrix2::zeros(); 200];
        rts_smooth(&fs, &xp, &pp, &xu, &pu, &mut xs, &mut ps).unwrap();
        assert_eq!(xs[n - 1], xu[n - 1]);
        for k in 0..n - 1 {
            assert!(ps[k][(0, 0)] <= pu[k][(0, 0)] * (1.0 + 1e-12), "k={k}");
            assert_eq!(ps[k], ps[k].transpose());
        }
        // Bad lengths are refused.
        assert!(matches!(
            rts_smooth(&fs, &xp[..10], &pp, &xu, &pu, &mut xs, &mut ps),
            Err(Error::LengthMismatch { .. })
        ));
    }
}
