//! Transition matrices `F` and process-noise covariances `Q` of the kinematic models, in
//! closed form, for a time step `dt` in seconds.
//!
//! Two families (Bar-Shalom, Li & Kirubarajan 2001, *Estimation with Applications to Tracking
//! and Navigation*, §6.2 and §6.3):
//!
//! - **continuous white noise** ([`constant_velocity`], [`constant_acceleration`]): the
//!   highest derivative is driven by white noise of power spectral density `q`; `Q` is the exact
//!   discretisation `∫₀ᵀ e^{Aτ} G q Gᵀ e^{Aᵀτ} dτ` (Van Loan 1978);
//! - **piecewise constant** ([`constant_velocity_discrete`], [`constant_acceleration_discrete`]):
//!   the highest derivative jumps by a random amount of standard deviation `σ` once a step,
//!   `Q = σ² Γ Γᵀ`.
//!
//! The paper's model (Sec. IV, eq. 7–8) is [`paper_f`] and [`paper_q`]; its printed `Q` is kept
//! as [`paper_q_printed`] to show the misprint.
//!
//! Every function returns [`Error::InvalidTimeStep`] when `dt` is not finite and > 0, and
//! [`Error::InvalidParameter`] when a noise parameter is negative or not finite.

use nalgebra::{RealField, SMatrix};

use crate::error::{Error, Result};

fn check_dt<T: RealField + Copy>(dt: T) -> Result<()> {
    if dt.is_finite() && dt > T::zero() {
        Ok(())
    } else {
        Err(Error::InvalidTimeStep)
    }
}

fn check_noise<T: RealField + Copy>(v: T, what: &'static str) -> Result<()> {
    if v.is_finite() && v >= T::zero() {
        Ok(())
    } else {
        Err(Error::InvalidParameter { what })
    }
}

use crate::num::c;

/// Constant-velocity model, state `[position m, velocity m/s]`, driven by continuous white
/// acceleration noise of PSD `q_accel_psd` (m²/s³).
///
/// `F = [[1, T], [0, 1]]`, exact `Q = q [[T³/3, T²/2], [T²/2, T]]` (Bar-Shalom §6.2.2).
pub fn constant_velocity<T: RealField + Copy>(
    dt: T,
    q_accel_psd: T,
) -> Result<(SMatrix<T, 2, 2>, SMatrix<T, 2, 2>)> {
    check_dt(dt)?;
    check_noise(q_accel_psd, "q_accel_psd must be finite and >= 0 (m^2/s^3)")?;
    let t2 = dt * dt;
    let t3 = t2 * dt;
    let f = SMatrix::<T, 2, 2>::new(T::one(), dt, T::zero(), T::one());
    let q12 = q_accel_psd * t2 / c(2.0);
    let q = SMatrix::<T, 2, 2>::new(q_accel_psd * t3 / c(3.0), q12, q12, q_accel_psd * dt);
    Ok((f, q))
}

/// Constant-velocity model with piecewise-constant white acceleration of standard deviation
/// `sigma_accel` (m/s²) (Bar-Shalom §6.3.2): `Γ = [T²/2, T]ᵀ`,
/// `Q = σ² [[T⁴/4, T³/2], [T³/2, T²]]`.
pub fn constant_velocity_discrete<T: RealField + Copy>(
    dt: T,
    sigma_accel: T,
) -> Result<(SMatrix<T, 2, 2>, SMatrix<T, 2, 2>)> {
    check_dt(dt)?;
    check_noise(sigma_accel, "sigma_accel must be finite and >= 0 (m/s^2)")?;
    let var = sigma_accel * sigma_accel;
    let t2 = dt * dt;
    let t3 = t2 * dt;
    let f = SMatrix::<T, 2, 2>::new(T::one(), dt, T::zero(), T::one());
    let q12 = var * t3 / c(2.0);
    let q = SMatrix::<T, 2, 2>::new(var * t2 * t2 / c(4.0), q12, q12, var * t2);
    Ok((f, q))
}

/// The constant-acceleration transition matrix `[[1, T, T²/2], [0, 1, T], [0, 0, 1]]`.
fn ca_f<T: RealField + Copy>(dt: T) -> SMatrix<T, 3, 3> {
    let z = T::zero();
    let o = T::one();
    SMatrix::<T, 3, 3>::new(o, dt, dt * dt / c(2.0), z, o, dt, z, z, o)
}

/// Constant-acceleration model, state `[position m, velocity m/s, acceleration m/s²]`, driven by
/// continuous white jerk noise of PSD `q_jerk_psd` (m²/s⁵).
///
/// `F` as eq. (7); exact Van Loan `Q = q [[T⁵/20, T⁴/8, T³/6], [T⁴/8, T³/3, T²/2],
/// [T³/6, T²/2, T]]` (Bar-Shalom §6.2.3).
pub fn constant_acceleration<T: RealField + Copy>(
    dt: T,
    q_jerk_psd: T,
) -> Result<(SMatrix<T, 3, 3>, SMatrix<T, 3, 3>)> {
    check_dt(dt)?;
    check_noise(q_jerk_psd, "q_jerk_psd must be finite and >= 0 (m^2/s^5)")?;
    let q = q_jerk_psd;
    let t2 = dt * dt;
    let t3 = t2 * dt;
    let q13 = q * t3 / c(6.0);
    let q12 = q * t2 * t2 / c(8.0);
    let q23 = q * t2 / c(2.0);
    let qm = SMatrix::<T, 3, 3>::new(
        q * t3 * t2 / c(20.0),
        q12,
        q13,
        q12,
        q * t3 / c(3.0),
        q23,
        q13,
        q23,
        q * dt,
    );
    Ok((ca_f(dt), qm))
}

/// Constant-acceleration model with piecewise-constant white jerk: the acceleration jumps by a
/// random amount of standard deviation `sigma` (m/s²) once a step (Bar-Shalom §6.3.3; filterpy
/// `Q_discrete_white_noise(dim=3, dt, var=sigma²)`): `Γ = [T²/2, T, 1]ᵀ`,
/// `Q = σ² [[T⁴/4, T³/2, T²/2], [T³/2, T², T], [T²/2, T, 1]]`.
pub fn constant_acceleration_discrete<T: RealField + Copy>(
    dt: T,
    sigma: T,
) -> Result<(SMatrix<T, 3, 3>, SMatrix<T, 3, 3>)> {
    check_dt(dt)?;
    check_noise(sigma, "sigma must be finite and >= 0 (m/s^2)")?;
    let var = sigma * sigma;
    let t2 = dt * dt;
    let g = [t2 / c(2.0), dt, T::one()];
    let qm = SMatrix::<T, 3, 3>::from_fn(|i, j| var * g[i] * g[j]);
    Ok((ca_f(dt), qm))
}

/// The paper's transition matrix, eq. (7): `[[1, T, T²/2], [0, 1, T], [0, 0, 1]]` on the error
/// state `[x_p m, x_v m/s, x_a m/s²]`.
pub fn paper_f<T: RealField + Copy>(dt: T) -> Result<SMatrix<T, 3, 3>> {
    check_dt(dt)?;
    Ok(ca_f(dt)) // eq. (7)
}

/// Eq. (8) **exactly as printed** (`σ` = `q0_m2ps4`, the paper's `Q(0)`): `σ [[t⁴/20, t³/8, t²/8], [t³/8, t²/3, t/2], [t²/6, t/2, 1]]`.
///
/// Do not use it in a filter: it is not symmetric (entry (1,3) is `t²/8`, entry (3,1) `t²/6`),
/// so it is not a covariance, and [`KalmanFilter::predict`](crate::filter::kalman::KalmanFilter::predict)
/// rejects it. It is here to document and test the misprint; use [`paper_q`].
pub fn paper_q_printed<T: RealField + Copy>(dt_s: T, q0_m2ps4: T) -> Result<SMatrix<T, 3, 3>> {
    check_dt(dt_s)?;
    check_noise(q0_m2ps4, "q0_m2ps4 must be finite and >= 0 (m^2/s^4)")?;
    let t = dt_s;
    let t2 = t * t;
    let t3 = t2 * t;
    let m = SMatrix::<T, 3, 3>::new(
        t2 * t2 / c(20.0),
        t3 / c(8.0),
        t2 / c(8.0),
        t3 / c(8.0),
        t2 / c(3.0),
        t / c(2.0),
        t2 / c(6.0),
        t / c(2.0),
        T::one(),
    );
    Ok(m * q0_m2ps4) // eq. (8) as printed
}

/// The paper's process noise, eq. (8) **corrected**: the symmetric matrix the project uses.
///
/// The printed eq. (8), `σ [[t⁴/20, t³/8, t²/8], [t³/8, t²/3, t/2], [t²/6, t/2, 1]]`, is the
/// exact continuous white-jerk covariance `q [[T⁵/20, T⁴/8, T³/6], [T⁴/8, T³/3, T²/2],
/// [T³/6, T²/2, T]]` ([`constant_acceleration`]) divided by `T`, with entry (1,3) misprinted
/// `t²/8` for `t²/6` (entry (3,1) has the right `t²/6`). This function returns the printed
/// matrix with that entry corrected, i.e. `σ/T · Q_white_jerk(T)`.
///
/// **Interpretation of `q0_m2ps4`**: `q0_m2ps4` is the paper's `Q(0)` — the variance of the
/// acceleration-error increment over one filter step, in **m²/s⁴** (the paper sets
/// `Q(0) = 0.30² m²/s⁴` for the accelerometer's σ = 0.3 m/s²). It is *not* a standard deviation
/// and *not* a PSD: the jerk PSD passed to [`constant_acceleration`] is `q = q0_m2ps4 / dt_s`
/// (m²/s⁵), so that `Q[(2, 2)] = q0_m2ps4` exactly, as printed. Because `q` scales with `1/dt`,
/// the same `q0_m2ps4` means more process noise per second at a higher filter rate — that is the
/// paper's tuning knob (Fig. 7 sweeps it over 100², 1², 0.01²); callers who want a
/// rate-independent model use [`constant_acceleration`] with a PSD directly.
pub fn paper_q<T: RealField + Copy>(dt_s: T, q0_m2ps4: T) -> Result<SMatrix<T, 3, 3>> {
    check_dt(dt_s)?;
    check_noise(q0_m2ps4, "q0_m2ps4 must be finite and >= 0 (m^2/s^4)")?;
    let (_, q) = constant_acceleration(dt_s, q0_m2ps4 / dt_s)?; // eq. (8), corrected
    Ok(q)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_q_differs_from_printed_only_in_entry_1_3() {
        let dt = 1e-3_f64;
        let sigma = 0.09;
        let qp = paper_q_printed(dt, sigma).unwrap();
        let qc = paper_q(dt, sigma).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                let rel = (qp[(i, j)] - qc[(i, j)]).abs() / qc[(i, j)].abs();
                if (i, j) == (0, 2) {
                    assert!((qp[(i, j)] / qc[(i, j)] - 0.75).abs() < 1e-12);
                } else {
                    assert!(rel < 1e-12, "({i},{j}) rel {rel}");
                }
            }
        }
    }

    #[test]
    fn bad_dt_and_noise() {
        assert_eq!(constant_velocity(0.0_f64, 1.0), Err(Error::InvalidTimeStep));
        assert_eq!(paper_f(-1.0_f64), Err(Error::InvalidTimeStep));
        assert_eq!(paper_q(f64::NAN, 1.0), Err(Error::InvalidTimeStep));
        assert!(matches!(
            constant_acceleration(1e-3_f64, -1.0),
            Err(Error::InvalidParameter { .. })
        ));
    }
}
