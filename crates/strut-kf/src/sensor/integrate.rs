//! Double integration of acceleration to velocity and position, eq. (4)–(5), and the random
//! walk of integrated noise (Fig. 4).
//!
//! Integrating the corrected acceleration of eq. (3), `a_Rx = (a_Mx − w)/K_sf − δa_p`, gives
//! `V_Rx = V_Mx − δa_p·t − (1/K_sf)∫w dt` (eq. (4)) and
//! `P_Rx = P_Mx − ½·δa_p·t² − (1/K_sf)∬w dt` (eq. (5)): an uncorrected constant δa_p drifts
//! as `δa_p·t` in velocity and `½·δa_p·t²` in position (both rules here integrate constants
//! and linear functions exactly, so the drift is reproduced to rounding).
//!
//! # Random walk of integrated white noise (Fig. 4)
//!
//! For white acceleration noise of density `N` (m/s²/√Hz, per-sample σ_w = N/√dt), the
//! integrals are Wiener processes: `σ_v(t) = N·√t` and, because
//! `Var ∫₀ᵗ W(s) ds = N²·∫₀ᵗ∫₀ᵗ min(s,u) du ds = N²·t³/3`,
//! `σ_p(t) = N·√(t³/3) = σ_w·√(dt·t³/3)`. See [`random_walk_sigma_velocity_position`] and
//! [`position_spread`].
//!
//! # Rules
//!
//! - [`Rule::Trapezoid`]: `∫_{t_i}^{t_{i+1}} f ≈ h·(f_i + f_{i+1})/2`.
//! - [`Rule::Simpson`]: cumulative Simpson: each interval `[t_i, t_{i+1}]` is integrated
//!   exactly for the parabola through samples `i−1, i, i+1` (the first interval through
//!   `0, 1, 2`), with the non-uniform weights
//!   `h₁/6·[−h₁²/(h₀(h₀+h₁)), (3h₀+h₁)/h₀, (3h₀+2h₁)/(h₀+h₁)]` (uniform: `h/12·[−1, 8, 5]`).
//!   Exact for quadratics; needs ≥ 3 samples (with 2 it falls back to the trapezoid).
//!
//! Generic over `T: RealField + Copy`; outputs go to caller slices; no allocation.

use nalgebra::RealField;

use crate::error::{Error, Result};
use crate::sensor::accel::{check_dt, finite};

/// Quadrature rule of the cumulative integrals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Rule {
    /// Trapezoidal rule (second order).
    #[default]
    Trapezoid,
    /// Cumulative Simpson (third order, exact for quadratics).
    Simpson,
}

/// Sample times of a series: uniform steps or explicit timestamps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Grid<'a, T> {
    /// Uniform sampling every `dt_s` seconds.
    Uniform {
        /// Sample interval, s (> 0).
        dt_s: T,
    },
    /// Explicit, strictly increasing timestamps, s (one per sample).
    Timed(&'a [T]),
}

impl<T: RealField + Copy> Grid<'_, T> {
    /// Checks the grid against a series of `len` samples.
    fn check(&self, len: usize) -> Result<()> {
        match *self {
            Grid::Uniform { dt_s } => check_dt(dt_s).map(|_| ()),
            Grid::Timed(t) => {
                if t.len() != len {
                    return Err(Error::LengthMismatch {
                        expected: len,
                        got: t.len(),
                    });
                }
                if t.iter().any(|x| !x.is_finite()) {
                    return Err(Error::NonFinite { what: "t_s" });
                }
                if let Some(i) = t.windows(2).position(|w| w[1] <= w[0]) {
                    return Err(Error::NonMonotonicTime { index: i + 1 });
                }
                Ok(())
            }
        }
    }

    /// Step `t[i+1] − t[i]`.
    #[inline]
    fn h(&self, i: usize) -> T {
        match *self {
            Grid::Uniform { dt_s } => dt_s,
            Grid::Timed(t) => t[i + 1] - t[i],
        }
    }
}

use crate::num::c;

/// Integral over `[t_i, t_{i+1}]` of the parabola through samples `i−1, i, i+1` (backward).
#[inline]
fn simpson_back<T: RealField + Copy>(h0: T, h1: T, fm: T, f0: T, f1: T) -> T {
    let six: T = c(6.0);
    let three: T = c(3.0);
    let two: T = c(2.0);
    h1 / six
        * (-(h1 * h1) / (h0 * (h0 + h1)) * fm
            + (three * h0 + h1) / h0 * f0
            + (three * h0 + two * h1) / (h0 + h1) * f1)
}

/// Integral over `[t_0, t_1]` of the parabola through samples `0, 1, 2` (forward).
#[inline]
fn simpson_fwd<T: RealField + Copy>(h0: T, h1: T, f0: T, f1: T, f2: T) -> T {
    let six: T = c(6.0);
    let three: T = c(3.0);
    let two: T = c(2.0);
    h0 / six
        * ((two * h0 + three * h1) / (h0 + h1) * f0 + (h0 + three * h1) / h1 * f1
            - (h0 * h0) / (h1 * (h0 + h1)) * f2)
}

/// Cumulative integral of `y` on `grid` from `y0` at the first sample into `out`
/// (`out[0] = y0`, `out.len() == y.len()`).
pub fn cumulative<T: RealField + Copy>(
    y: &[T],
    grid: Grid<'_, T>,
    y0: T,
    rule: Rule,
    out: &mut [T],
) -> Result<()> {
    if y.is_empty() {
        return Err(Error::TooShort { needed: 1, got: 0 });
    }
    if out.len() != y.len() {
        return Err(Error::LengthMismatch {
            expected: y.len(),
            got: out.len(),
        });
    }
    grid.check(y.len())?;
    if y.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite { what: "samples" });
    }
    let y0 = finite(y0, "initial value")?;
    cumulative_unchecked(y, grid, y0, rule, out);
    Ok(())
}

fn cumulative_unchecked<T: RealField + Copy>(
    y: &[T],
    grid: Grid<'_, T>,
    y0: T,
    rule: Rule,
    out: &mut [T],
) {
    let half: T = c(0.5);
    out[0] = y0;
    let n = y.len();
    let simpson = rule == Rule::Simpson && n >= 3;
    for i in 0..n - 1 {
        let h = grid.h(i);
        let inc = if !simpson {
            h * (y[i] + y[i + 1]) * half
        } else if i == 0 {
            simpson_fwd(h, grid.h(1), y[0], y[1], y[2])
        } else {
            simpson_back(grid.h(i - 1), h, y[i - 1], y[i], y[i + 1])
        };
        out[i + 1] = out[i] + inc;
    }
}

/// Double integration (eq. (4)–(5)): acceleration `accel_mps2` on `grid` to velocity (m/s)
/// and position (m), from `v0_mps` and `p0_m` at the first sample. Position integrates the
/// computed velocity with the same rule.
pub fn double_integrate<T: RealField + Copy>(
    accel_mps2: &[T],
    grid: Grid<'_, T>,
    v0_mps: T,
    p0_m: T,
    rule: Rule,
    vel_out_mps: &mut [T],
    pos_out_m: &mut [T],
) -> Result<()> {
    if pos_out_m.len() != accel_mps2.len() {
        return Err(Error::LengthMismatch {
            expected: accel_mps2.len(),
            got: pos_out_m.len(),
        });
    }
    let p0 = finite(p0_m, "p0_m")?;
    cumulative(accel_mps2, grid, v0_mps, rule, vel_out_mps)?;
    cumulative_unchecked(vel_out_mps, grid, p0, rule, pos_out_m);
    Ok(())
}

/// Double integration in segments: at every index of `rest_indices` (strictly increasing,
/// each `< len`) the strut is known to be at rest, so velocity is reset to zero there
/// (zero-velocity update) and integration restarts from that sample; position carries on
/// continuously, and `vel_out_mps` is 0 at each rest index. The first segment starts at sample
/// 0 with `v0_mps` (0 if 0 is a rest index) and `p0_m`.
#[allow(clippy::too_many_arguments)]
pub fn double_integrate_segments<T: RealField + Copy>(
    accel_mps2: &[T],
    grid: Grid<'_, T>,
    rest_indices: &[usize],
    v0_mps: T,
    p0_m: T,
    rule: Rule,
    vel_out_mps: &mut [T],
    pos_out_m: &mut [T],
) -> Result<()> {
    let n = accel_mps2.len();
    if n == 0 {
        return Err(Error::TooShort { needed: 1, got: 0 });
    }
    for out in [&*vel_out_mps, &*pos_out_m] {
        if out.len() != n {
            return Err(Error::LengthMismatch {
                expected: n,
                got: out.len(),
            });
        }
    }
    grid.check(n)?;
    if accel_mps2.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite { what: "samples" });
    }
    if rest_indices.iter().any(|&r| r >= n) || rest_indices.windows(2).any(|w| w[1] <= w[0]) {
        return Err(Error::InvalidParameter {
            what: "rest_indices must be strictly increasing and < len",
        });
    }
    let mut v0 = finite(v0_mps, "v0_mps")?;
    let mut p0 = finite(p0_m, "p0_m")?;
    let mut start = 0;
    let mut k = 0;
    while start < n {
        // skip a rest index equal to the segment start (it just resets velocity)
        while k < rest_indices.len() && rest_indices[k] <= start {
            if rest_indices[k] == start {
                v0 = T::zero();
            }
            k += 1;
        }
        let end = if k < rest_indices.len() {
            rest_indices[k]
        } else {
            n - 1
        };
        let seg = start..=end;
        let sub = match grid {
            Grid::Uniform { dt_s } => Grid::Uniform { dt_s },
            Grid::Timed(t) => Grid::Timed(&t[seg.clone()]),
        };
        let a = &accel_mps2[seg.clone()];
        cumulative_unchecked(a, sub, v0, rule, &mut vel_out_mps[seg.clone()]);
        cumulative_unchecked(
            &vel_out_mps[seg.clone()],
            sub,
            p0,
            rule,
            &mut pos_out_m[seg.clone()],
        );
        if end == n - 1 {
            break;
        }
        // the rest sample starts the next segment with zero velocity
        p0 = pos_out_m[end];
        v0 = T::zero();
        vel_out_mps[end] = T::zero();
        start = end;
        k += 1;
    }
    Ok(())
}

/// Streaming double integrator, O(1) state and time a sample, for per-sample use.
///
/// Trapezoid: identical to [`double_integrate`] with [`Rule::Trapezoid`]. Simpson: the first
/// interval uses the trapezoid (the forward parabola needs a future sample), every later one
/// the backward parabola, so it matches the batch Simpson from the second interval's
/// increments on; position uses the same rule on the velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StreamingIntegrator<T> {
    rule: Rule,
    /// (t, a, v) of the previous two samples; `n` counts samples seen (saturating at 2).
    prev: [(T, T, T); 2],
    n: u8,
    vel_mps: T,
    pos_m: T,
}

impl<T: RealField + Copy> StreamingIntegrator<T> {
    /// A fresh integrator with velocity `v0_mps` and position `p0_m` at the first sample.
    pub fn new(rule: Rule, v0_mps: T, p0_m: T) -> Result<Self> {
        Ok(Self {
            rule,
            prev: [(T::zero(), T::zero(), T::zero()); 2],
            n: 0,
            vel_mps: finite(v0_mps, "v0_mps")?,
            pos_m: finite(p0_m, "p0_m")?,
        })
    }

    /// Velocity after the last sample, m/s.
    pub fn velocity_mps(&self) -> T {
        self.vel_mps
    }

    /// Position after the last sample, m.
    pub fn position_m(&self) -> T {
        self.pos_m
    }

    /// Adds the sample `accel_mps2` taken at `t_s`; returns (velocity m/s, position m).
    /// Times must increase strictly; on error the state is unchanged.
    pub fn push(&mut self, t_s: T, accel_mps2: T) -> Result<(T, T)> {
        let t = finite(t_s, "t_s")?;
        let a = finite(accel_mps2, "accel_mps2")?;
        let half: T = c(0.5);
        if self.n == 0 {
            self.prev[1] = (t, a, self.vel_mps);
            self.n = 1;
            return Ok((self.vel_mps, self.pos_m));
        }
        let (t1, a1, v1) = self.prev[1];
        if t <= t1 {
            return Err(Error::NonMonotonicTime { index: 0 });
        }
        let h1 = t - t1;
        let (v, p) = if self.rule == Rule::Simpson && self.n >= 2 {
            let (t0, a0, v0) = self.prev[0];
            let h0 = t1 - t0;
            let v = v1 + simpson_back(h0, h1, a0, a1, a);
            (v, self.pos_m + simpson_back(h0, h1, v0, v1, v))
        } else {
            let v = v1 + h1 * (a1 + a) * half;
            (v, self.pos_m + h1 * (v1 + v) * half)
        };
        self.prev[0] = self.prev[1];
        self.prev[1] = (t, a, v);
        self.n = 2;
        self.vel_mps = v;
        self.pos_m = p;
        Ok((v, p))
    }

    /// Zero-velocity update: the strut is at rest now; velocity set to 0, position kept.
    pub fn reset_velocity(&mut self) {
        self.vel_mps = T::zero();
        self.prev[1].2 = T::zero();
        self.prev[0].2 = T::zero();
    }
}

/// σ of integrated white noise of density `vrw_mps2_per_rthz` after `t_s` seconds:
/// velocity `N·√t` (m/s) and position `N·√(t³/3)` (m) — the random-walk law of Fig. 4.
/// Returns `(σ_v in m/s, σ_p in m)`.
pub fn random_walk_sigma_velocity_position<T: RealField + Copy>(
    vrw_mps2_per_rthz: T,
    t_s: T,
) -> (T, T) {
    let three: T = c(3.0);
    (
        vrw_mps2_per_rthz * t_s.sqrt(),
        vrw_mps2_per_rthz * (t_s * t_s * t_s / three).sqrt(),
    )
}

/// The former name of [`random_walk_sigma_velocity_position`] (it returns a velocity and a
/// position, not only metres); kept for one release.
#[deprecated(note = "renamed random_walk_sigma_velocity_position: it returns (m/s, m)")]
pub fn random_walk_sigma_m<T: RealField + Copy>(vrw_mps2_per_rthz: T, t_s: T) -> (T, T) {
    random_walk_sigma_velocity_position(vrw_mps2_per_rthz, t_s)
}

/// Spread of position error over many zero-g runs (Fig. 4): each run of `run_len` samples
/// in the flat buffer `runs_mps2` (run `r` is `runs_mps2[r·run_len..(r+1)·run_len]`) is double
/// integrated from rest on `grid` with `rule`; `std_out_m[k]` receives the sample standard
/// deviation (n − 1) across runs of the position at sample `k`. `scratch` must hold
/// `3·run_len` values. Needs ≥ 2 runs.
pub fn position_spread<T: RealField + Copy>(
    runs_mps2: &[T],
    run_len: usize,
    grid: Grid<'_, T>,
    rule: Rule,
    scratch: &mut [T],
    std_out_m: &mut [T],
) -> Result<()> {
    if run_len == 0 {
        return Err(Error::InvalidParameter {
            what: "run_len must be >= 1",
        });
    }
    if !runs_mps2.len().is_multiple_of(run_len) {
        return Err(Error::LengthMismatch {
            expected: (runs_mps2.len() / run_len + 1) * run_len,
            got: runs_mps2.len(),
        });
    }
    let n_runs = runs_mps2.len() / run_len;
    if n_runs < 2 {
        return Err(Error::TooShort {
            needed: 2 * run_len,
            got: runs_mps2.len(),
        });
    }
    if std_out_m.len() != run_len {
        return Err(Error::LengthMismatch {
            expected: run_len,
            got: std_out_m.len(),
        });
    }
    if scratch.len() != 3 * run_len {
        return Err(Error::LengthMismatch {
            expected: 3 * run_len,
            got: scratch.len(),
        });
    }
    grid.check(run_len)?;
    if runs_mps2.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite { what: "runs_mps2" });
    }
    let (vel, rest) = scratch.split_at_mut(run_len);
    let (pos, mean) = rest.split_at_mut(run_len);
    mean.fill(T::zero());
    std_out_m.fill(T::zero());
    // Welford across runs: mean[k], M2 in std_out_m[k].
    for (r, run) in runs_mps2.chunks_exact(run_len).enumerate() {
        cumulative_unchecked(run, grid, T::zero(), rule, vel);
        cumulative_unchecked(vel, grid, T::zero(), rule, pos);
        let cnt: T = c((r + 1) as f64);
        for k in 0..run_len {
            let d = pos[k] - mean[k];
            mean[k] += d / cnt;
            std_out_m[k] += d * (pos[k] - mean[k]);
        }
    }
    let dof: T = c((n_runs - 1) as f64);
    for s in std_out_m.iter_mut() {
        *s = (*s / dof).sqrt();
    }
    Ok(())
}
