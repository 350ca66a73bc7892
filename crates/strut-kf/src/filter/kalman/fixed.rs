//! The controller's fast path: one predict and one direct measurement with a **time-invariant
//! model** validated once.
//!
//! A controller at 1–20 kHz steps the same `F` and `Q` every sample (eq. 7–8 with a fixed
//! `dt`). [`FixedModel`] checks them once (finite `F`; finite, symmetric, positive
//! semi-definite `Q`) and records whether `F` is unit upper triangular (ones on the diagonal,
//! zeros below — the paper's `F = [[1, T, T²/2], [0, 1, T], [0, 0, 1]]` and the strut fusion's
//! transition). [`KalmanFilter::step_unit`] then does predict + encoder fix in one pass:
//!
//! - **Predict** (eq. 6–8): `x⁻ = F x`, `P⁻ = F P Fᵀ + Q` (upper triangle, mirrored); for a unit
//!   upper-triangular `F` the products with its structural zeros and ones are skipped (the
//!   filter bank's kernel, [`crate::filter::bank`]): 38 instead of 96 flops for `N = 3`. For `N ≤ 4`
//!   every entry of `P⁻` is formed straight from `P` with weights precomputed by
//!   [`FixedModel::new`] (`predict_kron`): one multiplication and a balanced sum deep instead of
//!   two multiply–add levels, and `s = P⁻_mm + r` with `r` inside that sum. The prediction is on
//!   the step-to-step chain `P → P⁻ → s → 1/s → P⁺`; this took the paper-model step from 19.9
//!   to 17.3 ns (docs/bench-log.md). For `N > 4` and an `F` that is block diagonal with 2 × 2 or
//!   3 × 3 blocks (several constant-velocity or constant-acceleration axes, `ca6`, `ca9`) the
//!   prediction runs block pair by block pair (`predict_blocks_into`: the zeros outside the
//!   blocks skipped, the same sums in the same order, so the same numbers), written into one
//!   scratch state that the update then changes in place (`unit_kernel_in_place`) and that is
//!   committed entry by entry (`store`): LLVM keeps 6 × 6 and 9 × 9 matrices in memory and
//!   moved each of them through `memcpy`, whose wide loads wait for the kernel's scalar stores
//!   to retire. `ca9`: 340–350 → 146–150 ns a step (docs/bench-log.md).
//! - **Update** with `H = e_mᵀ` (eq. 9): `s = P⁻_mm + r`, `k = P⁻ e_m / s`. For a unit `H` the
//!   Joseph form `(I − k h) P⁻ (I − k h)ᵀ + r k kᵀ` equals `P⁻ − k kᵀ s` exactly; it is evaluated
//!   in the form that cancels nothing where cancellation hurts: row `m` as `P⁻_mj · r/s` (so
//!   `P_mm` stays positive however small `r` is against `P⁻_mm`), the other entries as
//!   `P⁻_ij − k_i P⁻_jm`. The products that do not need `1/s` are formed while the division
//!   runs, so every entry is one multiplication (and a subtraction) after it: the step-to-step
//!   dependency chain through `P` stays short (docs/bench-log.md).
//! - **Checks**: one combined test of the committed result instead of a branch per check — `z`
//!   and `r` finite, `r > 0`, `s > 0`, the gate, the posterior finite (an overflowed prediction
//!   shows up there: every entry of `x⁻`, `P⁻` flows into it) and the posterior's cheap
//!   definiteness test (no negative variance, no 2×2 minor above one). Only when the test fails
//!   does a cold path run the exact checks of
//!   [`predict_update_unit`](KalmanFilter::predict_update_unit), so the error and the state
//!   afterwards are those of the two separate calls.
//! - **Memory**: the state is read entry by entry (`read_state`, compiler fences between the
//!   reads), so that every load is served from the previous step's stores in the store buffer
//!   instead of waiting for them to retire (which would put the checks' latency on the
//!   step-to-step chain).
//! - **Innovation**: [`ScalarInnovation`] holds `y`, `s` and the NIS; the log-likelihood (one
//!   `ln`) is computed on demand.
//!
//! The numbers agree with [`predict`](KalmanFilter::predict) + [`update_unit`](KalmanFilter::update_unit)
//! (Joseph form) to rounding: `P`, the gain and `s` to 1e-12 relative, `x` to 1e-10 (its
//! acceleration entry amplifies the rounding of the innovation by its large gain) over 10⁵
//! paper-model steps, `tests/all/kalman_fixed.rs`. One
//! difference: the two-call path also rejects a *predicted* covariance that lost definiteness
//! to rounding; here only the committed posterior is tested (it is what the filter keeps).

use nalgebra::{RealField, SMatrix, SVector};

use super::{
    Innovation, KalmanFilter, LN_2PI, all_finite, check_q, fenced, read_state, store, tree_levels,
    tree_sum, unit_step,
};
use crate::error::{Error, Result};

/// A time-invariant model `(F, Q)` for [`KalmanFilter::step_unit`], validated once.
///
/// `F` (the state transition over one step, eq. 7) must be finite; `Q` (process noise of one
/// step, in the states' units squared, eq. 8) finite, symmetric and positive semi-definite.
///
/// ```
/// use nalgebra::{Matrix3, Vector3};
/// use strut_kf::filter::kalman::{FixedModel, KalmanFilter};
/// use strut_kf::filter::models;
///
/// let dt_s = 1e-4; // 10 kHz
/// let model = FixedModel::new(models::paper_f(dt_s)?, models::paper_q(dt_s, 0.09)?)?;
/// assert!(model.is_unit_upper_triangular());
/// let p0 = Matrix3::from_diagonal(&Vector3::new(1e-6, 4e-5, 3e-4));
/// let mut kf = KalmanFilter::<f64, 3, 1>::new(Vector3::zeros(), p0)?;
/// for k in 0..1000 {
///     let z_m = 1e-6 * f64::from(k); // encoder position, m
///     let inn = kf.step_unit(&model, z_m, 0, 9e-12)?; // predict + fix H = [1 0 0]
///     assert!(inn.nis >= 0.0 && inn.log_likelihood().is_finite());
/// }
/// # Ok::<(), strut_kf::Error>(())
/// ```
#[derive(Clone, Copy, PartialEq)]
pub struct FixedModel<T: RealField + Copy, const N: usize> {
    f: SMatrix<T, N, N>,
    q: SMatrix<T, N, N>,
    upper: bool,
    /// The structure of `F` ([`structure`]): an upper-triangular `F` that is not unit
    /// upper triangular (the compliant fusion's 5-state transition) runs the same kernel as
    /// [`KalmanFilter::predict`] with it, so the same numbers.
    structure: u8,
    /// For a unit upper-triangular `F` with `N ≤ KRON_MAX_N`: the prediction `F P Fᵀ` as
    /// weights on the upper triangle of `P` (row: the entry `(i, j)` of the prediction, column:
    /// `P_kl`, both in [`tri_index`] order), used by [`predict_kron`]. Zero otherwise.
    kron: [[T; KRON_LEN]; KRON_LEN],
    /// For a unit upper-triangular `F` with `N > KRON_MAX_N` that is block diagonal with
    /// square blocks of this size (2 or 3: the constant-velocity and constant-acceleration
    /// models of several axes), the size, used by [`predict_blocks`]; 0 otherwise.
    block: u8,
}

/// `F`, `Q` and the structure flag; the precomputed weights are derived from `F` and left out.
impl<T: RealField + Copy, const N: usize> core::fmt::Debug for FixedModel<T, N> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("FixedModel")
            .field("f", &self.f)
            .field("q", &self.q)
            .field("unit_upper_triangular", &self.upper)
            .finish_non_exhaustive()
    }
}

impl<T: RealField + Copy, const N: usize> FixedModel<T, N> {
    /// Checks `F` and `Q` and records the structure of `F`.
    pub fn new(f: SMatrix<T, N, N>, q: SMatrix<T, N, N>) -> Result<Self> {
        if !all_finite(&f) {
            return Err(Error::NonFinite { what: "F" });
        }
        check_q(&q)?;
        let shape = structure(&f);
        let upper = shape == UNIT_UPPER;
        // Q is symmetric to √ε; the kernel reads its upper triangle.
        let mut kron = [[T::zero(); KRON_LEN]; KRON_LEN];
        if upper && N <= KRON_MAX_N {
            // (F P Fᵀ)_ij = Σ_kl F_ik F_jl P_kl; over the upper triangle of a symmetric P the
            // weight of P_kl (k < l) collects the ordered pairs (k, l) and (l, k).
            for i in 0..N {
                for j in i..N {
                    let row = &mut kron[tri_index::<N>(i, j)];
                    for k in 0..N {
                        for l in k..N {
                            row[tri_index::<N>(k, l)] = if k == l {
                                f[(i, k)] * f[(j, k)]
                            } else {
                                f[(i, k)] * f[(j, l)] + f[(i, l)] * f[(j, k)]
                            };
                        }
                    }
                }
            }
        }
        let block = if upper && N > KRON_MAX_N {
            [2u8, 3]
                .into_iter()
                .find(|&b| block_diagonal(&f, usize::from(b)))
                .unwrap_or(0)
        } else {
            0
        };
        Ok(Self {
            f,
            q,
            upper,
            structure: shape,
            kron,
            block,
        })
    }

    /// The transition `F`.
    pub fn f(&self) -> &SMatrix<T, N, N> {
        &self.f
    }

    /// The process noise `Q`.
    pub fn q(&self) -> &SMatrix<T, N, N> {
        &self.q
    }

    /// Whether `F` has ones on its diagonal and zeros below it (the kernel then skips them).
    pub fn is_unit_upper_triangular(&self) -> bool {
        self.upper
    }

    /// `(F x, F P Fᵀ + Q)` by the kernel for the structure of `F`: [`predict_kron`] for a unit
    /// upper-triangular `F` with `N ≤ KRON_MAX_N`, [`predict_blocks`] for a larger
    /// block-diagonal one, [`predict_kernel`] for that structure otherwise.
    #[inline(always)]
    fn predict(
        &self,
        x: &SVector<T, N>,
        p: &SMatrix<T, N, N>,
    ) -> (SVector<T, N>, SMatrix<T, N, N>) {
        if self.upper && N <= KRON_MAX_N {
            predict_kron(self, x, p)
        } else if self.block == 3 {
            predict_blocks::<T, N, 3>(self, x, p)
        } else if self.block == 2 {
            predict_blocks::<T, N, 2>(self, x, p)
        } else if self.upper {
            predict_kernel::<T, N, UNIT_UPPER>(&self.f, &self.q, x, p)
        } else if self.structure == UPPER {
            predict_kernel::<T, N, UPPER>(&self.f, &self.q, x, p)
        } else {
            predict_kernel::<T, N, DENSE>(&self.f, &self.q, x, p)
        }
    }
}

/// The prior innovation of a scalar update, as returned by [`KalmanFilter::step_unit`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScalarInnovation<T> {
    /// Innovation `y = z − x⁻_m` (unit of the measurement).
    pub y: T,
    /// Innovation variance `s = P⁻_mm + r` (unit of the measurement, squared).
    pub s: T,
    /// Normalised innovation squared `y² / s` (dimensionless, χ² with one degree of freedom).
    pub nis: T,
}

impl<T: RealField + Copy> ScalarInnovation<T> {
    /// `ln N(y; 0, s) = −½ (y²/s + ln s + ln 2π)`, computed on demand (one `ln`).
    pub fn log_likelihood(&self) -> T {
        let half: T = nalgebra::convert(0.5);
        let ln_2pi: T = nalgebra::convert(LN_2PI);
        -half * (self.nis + self.s.ln() + ln_2pi)
    }

    /// The [`Innovation`] of this scalar update, its log-likelihood computed.
    #[inline]
    pub(super) fn into_innovation(self) -> Innovation<T, 1> {
        Innovation {
            y: SVector::<T, 1>::new(self.y),
            s: SMatrix::<T, 1, 1>::new(self.s),
            nis: self.nis,
            log_likelihood: self.log_likelihood(),
        }
    }
}

/// `x⁻ = F x`, `P⁻ = F P Fᵀ + Q` (eq. 7–8; upper triangle, mirrored), for the structure of
/// `F` given by `S` ([`DENSE`], [`UPPER`], [`UNIT_UPPER`]). For an upper-triangular `F` the
/// products with its structural zeros are skipped, for a unit upper-triangular one those with
/// its ones too; each sum then starts from the term on the diagonal (`x_i`, `P_ij`,
/// `(F P)_ij + Q_ij`), so for `N = 3` it is as short a chain as a balanced tree. Dense `F`:
/// balanced sums ([`tree_sum`]). Plain loops with constant trip counts: fully unrolled for
/// small `N`, still straight loops for large `N`. Shared by [`KalmanFilter::step_unit`] and
/// the general [`KalmanFilter::predict`], which detects the structure once per new `F`.
#[inline(always)]
#[allow(clippy::needless_range_loop)]
pub(super) fn predict_kernel<T: RealField + Copy, const N: usize, const S: u8>(
    f: &SMatrix<T, N, N>,
    q: &SMatrix<T, N, N>,
    x: &SVector<T, N>,
    p: &SMatrix<T, N, N>,
) -> (SVector<T, N>, SMatrix<T, N, N>) {
    let triangular = S != DENSE;
    let unit = S == UNIT_UPPER;
    let mut xn = SVector::<T, N>::zeros();
    let mut fp = SMatrix::<T, N, N>::zeros();
    for i in 0..N {
        if triangular {
            let mut acc = if unit { x[i] } else { f[(i, i)] * x[i] };
            for k in i + 1..N {
                acc += f[(i, k)] * x[k];
            }
            xn[i] = acc; // eq. (7)
            // Row i of F P; only the columns j ≥ i are read below.
            for j in i..N {
                let mut acc = if unit {
                    p[(i, j)]
                } else {
                    f[(i, i)] * p[(i, j)]
                };
                for k in i + 1..N {
                    acc += f[(i, k)] * p[(k, j)];
                }
                fp[(i, j)] = acc;
            }
        } else {
            xn[i] = tree_sum(
                core::array::from_fn::<T, N, _>(|k| f[(i, k)] * x[k]),
                T::zero(),
            );
            for j in 0..N {
                fp[(i, j)] = tree_sum(
                    core::array::from_fn::<T, N, _>(|k| f[(i, k)] * p[(k, j)]),
                    T::zero(),
                );
            }
        }
    }
    let mut pn = SMatrix::<T, N, N>::zeros();
    for i in 0..N {
        for j in i..N {
            // (F P Fᵀ)_ij + Q_ij = Σ_k (F P)_ik F_jk + Q_ij, eq. (8); triangular: F_jk = 0 for
            // k < j (and F_jj = 1 for a unit diagonal).
            let v = if triangular {
                let mut acc = if unit {
                    fp[(i, j)] + q[(i, j)]
                } else {
                    fp[(i, j)] * f[(j, j)] + q[(i, j)]
                };
                for k in j + 1..N {
                    acc += fp[(i, k)] * f[(j, k)];
                }
                acc
            } else {
                tree_sum(
                    core::array::from_fn::<T, N, _>(|k| fp[(i, k)] * f[(j, k)]),
                    q[(i, j)],
                )
            };
            pn[(i, j)] = v;
            pn[(j, i)] = v;
        }
    }
    (xn, pn)
}

/// Structure of `F` for [`predict_kernel`]: no structure used.
pub(super) const DENSE: u8 = 0;
/// Structure of `F`: zeros below the diagonal.
pub(super) const UPPER: u8 = 1;
/// Structure of `F`: zeros below the diagonal and ones on it.
pub(super) const UNIT_UPPER: u8 = 2;

/// The structure of `F` ([`DENSE`], [`UPPER`] or [`UNIT_UPPER`]).
pub(super) fn structure<T: RealField + Copy, const N: usize>(f: &SMatrix<T, N, N>) -> u8 {
    let mut upper = true;
    let mut unit = true;
    for i in 0..N {
        unit &= f[(i, i)] == T::one();
        for j in 0..i {
            upper &= f[(i, j)] == T::zero();
        }
    }
    match (upper, unit) {
        (true, true) => UNIT_UPPER,
        (true, false) => UPPER,
        _ => DENSE,
    }
}

/// Largest `N` for which [`predict_kron`] forms the prediction straight from `P` (its
/// weights take `KRON_LEN²` entries of every [`FixedModel`], and for larger `N` its flops grow
/// past the two-level kernel's).
const KRON_MAX_N: usize = 4;
/// Entries of the upper triangle of a `KRON_MAX_N × KRON_MAX_N` matrix.
const KRON_LEN: usize = KRON_MAX_N * (KRON_MAX_N + 1) / 2;

/// Position of `(k, l)`, `k ≤ l < N`, in the row-by-row upper triangle.
#[inline(always)]
const fn tri_index<const N: usize>(k: usize, l: usize) -> usize {
    k * N - k * (k.saturating_sub(1)) / 2 - k + l
}

/// `x⁻ = F x`, `P⁻ = F P Fᵀ + Q` for a unit upper-triangular `F` and `N ≤ KRON_MAX_N`, every
/// entry of `P⁻` straight from `P`: `P⁻_ij = P_ij + Q_ij + Σ w_kl P_kl` over the `P_kl` with
/// `k ≥ i`, `l ≥ max(j, k)` (the others have structurally zero weight; the weight of `P_ij`
/// itself is exactly 1), the weights precomputed in [`FixedModel::new`]. Each entry is one
/// multiplication and a balanced sum deep (three additions for `N = 3`) instead of the
/// two multiply–add levels of [`predict_kernel`], for about as many flops (34 against 30 for
/// `N = 3`): the prediction sits on the step-to-step chain `P → P⁻ → s → 1/s → P⁺`, and
/// this shortens it by about a fifth (docs/bench-log.md). Equal to [`predict_kernel`] to rounding.
#[inline(always)]
#[allow(clippy::needless_range_loop)]
fn predict_kron<T: RealField + Copy, const N: usize>(
    m: &FixedModel<T, N>,
    x: &SVector<T, N>,
    p: &SMatrix<T, N, N>,
) -> (SVector<T, N>, SMatrix<T, N, N>) {
    let f = &m.f;
    let xn = SVector::<T, N>::from_fn(|i, _| {
        // eq. (7): x_i + Σ_{k>i} F_ik x_k; −0 is the neutral start (x + −0 = x exactly).
        let mut acc = -T::zero();
        for k in i + 1..N {
            acc += f[(i, k)] * x[k];
        }
        x[i] + acc
    });
    let mut pn = SMatrix::<T, N, N>::zeros();
    for i in 0..N {
        for j in i..N {
            let v = kron_entry(m, p, i, j, p[(i, j)] + m.q[(i, j)]); // eq. (8)
            pn[(i, j)] = v;
            pn[(j, i)] = v;
        }
    }
    (xn, pn)
}

/// Whether `F` is block diagonal with square blocks of size `b` (`b` divides `N`).
fn block_diagonal<T: RealField + Copy, const N: usize>(f: &SMatrix<T, N, N>, b: usize) -> bool {
    N.is_multiple_of(b) && (0..N).all(|i| (0..N).all(|k| i / b == k / b || f[(i, k)] == T::zero()))
}

/// `x⁻ = F x`, `P⁻ = F P Fᵀ + Q` for a unit upper-triangular `F` that is block diagonal with
/// `B × B` blocks ([`FixedModel`]'s `block`; `Q` may be anything): the two levels of
/// [`predict_kernel`] block pair by block pair, `P⁻_ab = F_a P_ab F_bᵀ + Q_ab` with
/// `F_a P_ab` formed in a `B × B` scratch, so the products with the zeros outside the blocks
/// are skipped and the fixed-size inner loops unroll. Every sum runs in [`predict_kernel`]'s
/// order without its zero terms, so the numbers are its numbers (a zero term adds `±0`).
/// For `ca9` (three 3-state axes) that is 6 block pairs of at most 18 multiply–adds instead of
/// the ≈ 240 multiply–adds of the triangular kernel.
#[inline(always)]
fn predict_blocks<T: RealField + Copy, const N: usize, const B: usize>(
    m: &FixedModel<T, N>,
    x: &SVector<T, N>,
    p: &SMatrix<T, N, N>,
) -> (SVector<T, N>, SMatrix<T, N, N>) {
    let mut xn = SVector::<T, N>::zeros();
    let mut pn = SMatrix::<T, N, N>::zeros();
    predict_blocks_into::<T, N, B>(m, x, p, &mut xn, &mut pn);
    (xn, pn)
}

/// [`predict_blocks`] into `xn`, `pn` (every entry written), reading `x` and `P` entry by
/// entry (compiler fences, see [`read_state`]: they may be the filter's own storage, just
/// written by the previous step) and without moving a matrix: for `N = 6` and `9` LLVM keeps
/// these matrices in memory, and every move is a `memcpy` (callgrind).
#[inline(always)]
#[allow(clippy::needless_range_loop)]
fn predict_blocks_into<T: RealField + Copy, const N: usize, const B: usize>(
    m: &FixedModel<T, N>,
    x: &SVector<T, N>,
    p: &SMatrix<T, N, N>,
    xn: &mut SVector<T, N>,
    pn: &mut SMatrix<T, N, N>,
) {
    let read = fenced;
    let (f, q) = (&m.f, &m.q);
    for a in 0..N / B {
        let oa = a * B;
        for i in 0..B {
            let mut acc = read(x[oa + i]);
            for k in i + 1..B {
                acc += f[(oa + i, oa + k)] * read(x[oa + k]);
            }
            xn[oa + i] = acc; // eq. (7)
        }
        for b in a..N / B {
            let ob = b * B;
            // Row i of F_a P_ab (on a diagonal block, only the columns j ≥ i are read).
            let mut fp = [[T::zero(); B]; B];
            for i in 0..B {
                for j in 0..B {
                    if a == b && j < i {
                        continue;
                    }
                    let mut acc = read(p[(oa + i, ob + j)]);
                    for k in i + 1..B {
                        acc += f[(oa + i, oa + k)] * read(p[(oa + k, ob + j)]);
                    }
                    fp[i][j] = acc;
                }
            }
            for i in 0..B {
                for j in 0..B {
                    if a == b && j < i {
                        continue;
                    }
                    let mut acc = fp[i][j] + q[(oa + i, ob + j)]; // eq. (8)
                    for k in j + 1..B {
                        acc += fp[i][k] * f[(ob + j, ob + k)];
                    }
                    pn[(oa + i, ob + j)] = acc;
                    pn[(ob + j, oa + i)] = acc;
                }
            }
        }
    }
}

/// [`unit_kernel`] in place: `(x, P)` the prior on entry, the posterior on return, `k` the
/// gain; returns `(y, nis)`. The same operations on the same values (column `mi` of the prior
/// is kept aside first), so the same numbers, without the matrix moves of the by-value form.
#[inline(always)]
fn unit_kernel_in_place<T: RealField + Copy, const N: usize>(
    x: &mut SVector<T, N>,
    p: &mut SMatrix<T, N, N>,
    k: &mut SVector<T, N>,
    mi: usize,
    z: T,
    r: T,
    s: T,
) -> (T, T) {
    let y = z - x[mi]; // eq. (9)
    let inv = T::one() / s;
    let nis = y * y * inv;
    // Column `mi` entry by entry: the prediction has just stored it one entry at a time, and
    // LLVM read it (a runtime column) with 16-byte loads that wait for those stores to retire
    // (perf, `ca6`).
    let col: [T; N] = core::array::from_fn(|i| fenced(p[(i, mi)]));
    for i in 0..N {
        k[i] = col[i] * inv;
        x[i] += (col[i] * y) * inv;
    }
    // Every entry in the general form first (constant trip counts: the loops unroll and have no
    // branch), then row and column `mi` overwritten with `P⁻_mj r / s` (`P⁻_mj = col[j]`, `P`
    // being exactly symmetric): the values of `unit_kernel`.
    for j in 0..N {
        for i in 0..N {
            if i <= j {
                let v = p[(i, j)] - (col[i] * col[j]) * inv;
                p[(i, j)] = v;
                p[(j, i)] = v;
            }
        }
    }
    for j in 0..N {
        let v = (col[j] * r) * inv; // no cancellation
        p[(mi, j)] = v;
        p[(j, mi)] = v;
    }
    (y, nis)
}

/// `base + Σ w_kl P_kl` for the entry `(i, j)`, `i ≤ j`, of [`predict_kron`] (`base` holds the
/// product-free term `P_ij`).
#[inline(always)]
fn kron_entry<T: RealField + Copy, const N: usize>(
    m: &FixedModel<T, N>,
    p: &SMatrix<T, N, N>,
    i: usize,
    j: usize,
    base: T,
) -> T {
    let w = &m.kron[tri_index::<N>(i, j)];
    // Row k of the sum; −0 is the neutral start (x + −0 = x exactly, so it folds away).
    let rows: [T; N] = core::array::from_fn(|k| {
        let mut acc = -T::zero();
        if k >= i {
            for l in j.max(k)..N {
                if k != i || l != j {
                    acc += w[tri_index::<N>(k, l)] * p[(k, l)];
                }
            }
        }
        acc
    });
    tree_sum(rows, base)
}

/// The posterior of a direct measurement of state `mi` (cancellation-free form, module doc).
/// Returns `(x⁺, P⁺, k, y, s, nis)`.
///
/// The products that do not need `1/s` (`P⁻_im P⁻_jm`, `P⁻_mj r`, `P⁻_im y`) are formed while
/// the division runs, so each entry is one multiplication (and one subtraction) after it.
#[inline(always)]
#[allow(clippy::type_complexity)]
pub(super) fn unit_kernel<T: RealField + Copy, const N: usize>(
    x: &SVector<T, N>,
    p: &SMatrix<T, N, N>,
    mi: usize,
    z: T,
    r: T,
    s: T,
) -> (SVector<T, N>, SMatrix<T, N, N>, SVector<T, N>, T, T, T) {
    let y = z - x[mi]; // eq. (9); s = P⁻_mm + r, formed by the caller
    let inv = T::one() / s;
    let nis = y * y * inv;
    let mut k = SVector::<T, N>::zeros();
    let mut xn = SVector::<T, N>::zeros();
    for i in 0..N {
        k[i] = p[(i, mi)] * inv;
        xn[i] = x[i] + (p[(i, mi)] * y) * inv;
    }
    let mut pn = SMatrix::<T, N, N>::zeros();
    for i in 0..N {
        for j in i..N {
            let v = if i == mi || j == mi {
                (p[(i, j)] * r) * inv // P⁻_mj r / s: no cancellation
            } else {
                p[(i, j)] - (p[(i, mi)] * p[(j, mi)]) * inv
            };
            pn[(i, j)] = v;
            pn[(j, i)] = v;
        }
    }
    (xn, pn, k, y, s, nis)
}

/// The fast path's test of the posterior it is about to commit, in few instructions and
/// without a branch per entry (measured: the full per-entry checks cost more than the
/// kernel itself). True when it is safe to commit:
///
/// - **finite**: the sum of every entry of `x` and of the upper triangle of `P` is finite (a NaN
///   or ±∞ anywhere makes it NaN or ±∞; a sum that overflows from finite entries, above
///   ~1e308 m², is refused too — conservative);
/// - **no visible loss of definiteness**: no negative variance and no 2×2 minor
///   `P_ij² > P_ii P_jj + 1e-8·(max_i P_ii)²`. This is [`super::lost_psd`]'s test with the
///   largest *variance* in place of the largest |entry| (equal for a positive semi-definite
///   `P`, never larger), so it refuses everything that test refuses.
///
/// A refusal sends the step to the exact cold path, so being stricter only costs time.
#[inline(always)]
pub(super) fn posterior_ok<T: RealField + Copy, const N: usize>(
    x: &SVector<T, N>,
    p: &SMatrix<T, N, N>,
) -> bool {
    let zero = T::zero();
    // From 5 × 5 on, `P` lives in memory, written entry by entry by the kernel: read it entry
    // by entry too (a 16-byte load over two 8-byte stores waits for them to retire; perf of
    // the 5-state fusion step). Smaller `P` stays in registers.
    let read = |v: T| if N > 4 { fenced(v) } else { v };
    let rows: [T; N] = core::array::from_fn(|i| {
        let mut acc = read(x[i]);
        for j in i..N {
            acc += read(p[(i, j)]);
        }
        acc
    });
    let total = tree_sum(rows, zero);
    #[allow(clippy::eq_op)]
    let finite = total - total == zero;
    let diag: [T; N] = core::array::from_fn(|i| read(p[(i, i)]));
    let dmax = tree_max(diag);
    let slack = dmax * dmax * nalgebra::convert::<f64, T>(1e-8);
    let diag_ok = diag.iter().fold(true, |ok, &d| ok & (d >= zero));
    // Every `P_ij² − P_ii P_jj ≤ slack` over the pairs i < j, as independent comparisons
    // joined by `&` (a running maximum made them one chain of `maxsd`, 15 deep for `N = 6`,
    // that held up the retirement of the step: perf, `ca6`). A NaN compares false and
    // refuses, as the finiteness test does anyway.
    let mut minors_ok = true;
    for j in 1..N {
        for i in 0..j {
            minors_ok &= p[(i, j)] * p[(i, j)] - diag[i] * diag[j] <= slack;
        }
    }
    finite & diag_ok & minors_ok
}

/// The fast paths' one combined test (`&`, no branch per check) of an update with a direct
/// measurement: `z` and `r` finite, `r > 0`, `s > 0`, the gate, the posterior finite and not
/// visibly indefinite ([`posterior_ok`]). False sends the step to its exact cold path.
#[inline(always)]
#[allow(clippy::eq_op, clippy::needless_bitwise_bool)]
fn fast_accept<T: RealField + Copy, const N: usize>(
    gate: Option<T>,
    z: T,
    r: T,
    s: T,
    nis: T,
    x: &SVector<T, N>,
    p: &SMatrix<T, N, N>,
) -> bool {
    let zero = T::zero();
    let gate_ok = match gate {
        Some(t) => nis <= t,
        None => true,
    };
    (z - z == zero) & (r - r == zero) & (r > zero) & (s > zero) & gate_ok & posterior_ok(x, p)
}

/// `max(a, b)` as a compare-and-select, one `maxsd` (`T::max` is NaN-aware and costs five
/// instructions; NaNs are caught by the finiteness test beside it).
#[inline(always)]
fn max_select<T: RealField + Copy>(a: T, b: T) -> T {
    if a > b { a } else { b }
}

/// `max t[i]` as a balanced tree (NaN-unaware, see [`max_select`]; 0 for `N = 0`).
#[inline(always)]
fn tree_max<T: RealField + Copy, const N: usize>(mut t: [T; N]) -> T {
    let mut len = N;
    if len == 0 {
        return T::zero();
    }
    // As in [`tree_sum`]: the halvings counted by a constant for N > 4, so that they unroll.
    if N <= 4 {
        while len > 1 {
            max_level(&mut t, &mut len);
        }
    } else {
        for _ in 0..tree_levels(N) {
            max_level(&mut t, &mut len);
        }
    }
    t[0]
}

/// One level of [`tree_max`]: the first `len` entries of `t` reduced pairwise.
#[inline(always)]
fn max_level<T: RealField + Copy, const N: usize>(t: &mut [T; N], len: &mut usize) {
    let half = *len / 2;
    for i in 0..half {
        t[i] = max_select(t[2 * i], t[2 * i + 1]);
    }
    if *len % 2 == 1 {
        t[half] = t[*len - 1];
        *len = half + 1;
    } else {
        *len = half;
    }
}

impl<T: RealField + Copy, const N: usize> KalmanFilter<T, N, 1> {
    /// Predict with a [`FixedModel`] and update with a direct measurement `z` of state `index`
    /// (`H = e_indexᵀ`, the encoder fix of eq. 9) with variance `r`: the controller's per-sample
    /// path (module documentation of [`crate::filter::kalman`]'s `fixed` part above).
    ///
    /// Numbers: those of [`predict_update_unit`](Self::predict_update_unit) to rounding (the
    /// covariance is updated in the cancellation-free form `P⁻ − k kᵀ s` instead of Joseph's).
    /// Errors and the state afterwards: as for
    /// [`predict_update_unit`](Self::predict_update_unit) — a bad `z`/`r`/`index`, a gated fix or
    /// an update that overflows keeps the prediction; a prediction that overflows changes
    /// nothing.
    #[inline]
    pub fn step_unit(
        &mut self,
        model: &FixedModel<T, N>,
        z: T,
        index: usize,
        r: T,
    ) -> Result<ScalarInnovation<T>> {
        if index >= N {
            return self.step_unit_failed(model, z, index, r);
        }
        if N > KRON_MAX_N && model.block != 0 {
            // A block-diagonal `F` (`ca6`, `ca9`): the prediction written into one scratch
            // state ([`predict_blocks_into`]), updated there in place ([`unit_kernel_in_place`])
            // and committed entry by entry ([`store`]), so no matrix is moved through `memcpy`.
            let mut x = SVector::<T, N>::zeros();
            let mut p = SMatrix::<T, N, N>::zeros();
            if model.block == 3 {
                predict_blocks_into::<T, N, 3>(model, &self.x, &self.p, &mut x, &mut p);
            } else {
                predict_blocks_into::<T, N, 2>(model, &self.x, &self.p, &mut x, &mut p);
            }
            let s = p[(index, index)] + r;
            let mut k = SVector::<T, N>::zeros();
            let (y, nis) = unit_kernel_in_place(&mut x, &mut p, &mut k, index, z, r, s);
            let inn = ScalarInnovation { y, s, nis };
            if self.commit_checked(z, r, &inn, (&x, &p, &k)) {
                return Ok(inn);
            }
            return self.step_unit_failed(model, z, index, r);
        }
        let (x0, p0) = read_state(&self.x, &self.p); // entry by entry: see `read_state`
        let ((xp, pp), s) = if model.upper && N <= KRON_MAX_N {
            // s = P⁻_mm + r with r inside the balanced sum: one addition less on the chain.
            let s = kron_entry(
                model,
                &p0,
                index,
                index,
                p0[(index, index)] + (model.q[(index, index)] + r),
            );
            (predict_kron(model, &x0, &p0), s)
        } else {
            let pred = model.predict(&x0, &p0);
            let s = pred.1[(index, index)] + r;
            (pred, s)
        };
        let (x, p, k, y, s, nis) = unit_kernel(&xp, &pp, index, z, r, s);
        let inn = ScalarInnovation { y, s, nis };
        if self.commit_checked(z, r, &inn, (&x, &p, &k)) {
            Ok(inn)
        } else {
            self.step_unit_failed(model, z, index, r)
        }
    }

    /// The time update `x ← F x + b`, `P ← F P Fᵀ + Q` with a [`FixedModel`] (validated once)
    /// and a control term `b = B u` (the caller's, e.g. [`crate::strut::fusion`]'s
    /// accelerometer input): the kernel of [`step_unit`](Self::step_unit)'s prediction without
    /// the per-call comparisons of `F` and `Q` that [`predict_with_control`](Self::predict_with_control)
    /// does. The numbers are those of `predict_with_control(F, Q, B, u)` to rounding, and so
    /// are its checks: a non-finite `b` is [`Error::NonFinite`] (`"u"`), and the predicted
    /// state gets the same test ([`posterior_ok`], then the exact checks). On an error nothing
    /// changes.
    #[inline]
    pub(crate) fn predict_fixed(
        &mut self,
        model: &FixedModel<T, N>,
        b: &SVector<T, N>,
    ) -> Result<()> {
        if !all_finite(b) {
            return Err(Error::NonFinite { what: "u" });
        }
        let (x0, p0) = read_state(&self.x, &self.p); // entry by entry: see `read_state`
        let (mut x, p) = model.predict(&x0, &p0);
        for i in 0..N {
            x[i] += b[i]; // eq. (4)–(5)
        }
        Self::check_predicted(&x, &p)?;
        self.store_state(&x, &p);
        Ok(())
    }

    /// [`update_unit`](Self::update_unit) with one combined test of the result instead of a
    /// branch per check (as in [`step_unit`](Self::step_unit)), returning the innovation without
    /// its log-likelihood (the `ln` is computed when [`ScalarInnovation::log_likelihood`] is
    /// asked for). The numbers, the errors and the state afterwards are `update_unit`'s: when
    /// the test refuses, `update_unit` itself runs.
    #[inline]
    pub(crate) fn update_unit_fast(
        &mut self,
        z: T,
        index: usize,
        r: T,
    ) -> Result<ScalarInnovation<T>> {
        if index >= N {
            return self.update_unit_failed(z, index, r);
        }
        let (x0, p0) = read_state(&self.x, &self.p); // entry by entry: see `read_state`
        let s = p0[(index, index)] + r;
        let (x, p, k, y, s, nis) = unit_kernel(&x0, &p0, index, z, r, s);
        let inn = ScalarInnovation { y, s, nis };
        if self.commit_checked(z, r, &inn, (&x, &p, &k)) {
            Ok(inn)
        } else {
            self.update_unit_failed(z, index, r)
        }
    }

    /// The cold path of [`update_unit_fast`](Self::update_unit_fast): `update_unit`.
    #[cold]
    #[inline(never)]
    fn update_unit_failed(&mut self, z: T, index: usize, r: T) -> Result<ScalarInnovation<T>> {
        self.update_unit_exact(z, index, r)
    }

    /// Commits the posterior `(x, P, k)` of a fast step when [`fast_accept`] passes it (for
    /// the measurement `z` with variance `r` and the innovation `inn`); false leaves the filter
    /// untouched, for the caller's cold path.
    #[inline(always)]
    #[allow(clippy::type_complexity)]
    fn commit_checked(
        &mut self,
        z: T,
        r: T,
        inn: &ScalarInnovation<T>,
        (x, p, k): (&SVector<T, N>, &SMatrix<T, N, N>, &SVector<T, N>),
    ) -> bool {
        if !fast_accept(self.gate, z, r, inn.s, inn.nis, x, p) {
            return false;
        }
        self.store_state(x, p);
        store(&mut self.gain, k);
        true
    }

    /// The cold path of [`step_unit`](Self::step_unit): the exact checks of
    /// `predict_update_unit`, in its order, with its state afterwards. When they all pass (the
    /// fast form's definiteness test failed where Joseph's did not), the Joseph update is
    /// committed.
    #[cold]
    #[inline(never)]
    fn step_unit_failed(
        &mut self,
        model: &FixedModel<T, N>,
        z: T,
        index: usize,
        r: T,
    ) -> Result<ScalarInnovation<T>> {
        let (xp, pp) = self.predicted(&model.f, &model.q)?;
        match unit_step(&xp, &pp, self.gate, z, index, r) {
            Ok((x, p, k, inn)) => {
                self.commit(x, p, k);
                Ok(inn)
            }
            Err(e) => {
                self.x = xp;
                self.p = pp;
                Err(e)
            }
        }
    }
}
