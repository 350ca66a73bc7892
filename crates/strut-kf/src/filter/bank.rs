//! A bank of `K` independent Kalman filters with the same model, stepped together so that the
//! compiler vectorises **across filters** (structure of arrays).
//!
//! Every filter of a [`FilterBank<T, N>`] has its own state `x` (`N` states) and covariance
//! `P`, its own measurement `z` and variance `r`, and shares the transition `F`, the process
//! noise `Q` (and, with a control input, the input column `b`) with the others: e.g. the 6
//! struts of a hexapod at 10 kHz, or thousands of sensor channels of one kind.
//!
//! ## Layout
//!
//! The filters are grouped in blocks of [`LANES`] lanes. A block stores, one `[T; LANES]`
//! array per quantity, the `N` entries of `x` and the `N (N + 1) / 2` unique entries of the
//! symmetric `P` (upper triangle, row by row): `x[i][lane]`, `p[ij][lane]`. The step of a block
//! is straight-line code over those arrays (every loop has a constant trip count), which LLVM
//! turns into packed SIMD instructions: one instruction does the same operation for several
//! filters. The last block is padded with idle lanes when `K` is not a multiple of [`LANES`].
//!
//! ## The step
//!
//! - **Predict** (eq. 6–8): `x ← F x (+ b u)`, `P ← F P Fᵀ + Q`, upper triangle only. When `F`
//!   is unit upper triangular (ones on the diagonal, zeros below it — the paper's
//!   `F = [[1, T, T²/2], [0, 1, T], [0, 0, 1]]` and every constant-velocity/acceleration chain),
//!   the products with its structural zeros and ones are skipped (38 instead of 96 flops a
//!   filter for `N = 3`); the results are the same up to rounding order.
//! - **Update** with a direct measurement of state `m` (`H = e_mᵀ`, the encoder fix of eq. 9),
//!   `s = P_mm + r`, `k = P e_m / s`: for a unit `H` the Joseph update
//!   `(I − k h) P (I − k h)ᵀ + r k kᵀ` equals `P − k kᵀ s` in exact arithmetic. It is evaluated
//!   in the form that cancels nothing where cancellation hurts: row `m` (the measured state) as
//!   `P_mj · r/s` — so `P_mm` stays positive however small `r` is against `P_mm` — and the other
//!   entries as `P_ij − k_i P_jm`. Only unique entries are stored, so `P` is exactly symmetric.
//!   The results agree with [`KalmanFilter::update_unit`] (Joseph form) to better than 1e-12
//!   relative over 10⁵ steps (measured: 7e-14 on the paper's model; `tests/all/bank_equivalence.rs`).
//! - **Missing measurements**: a NaN `z` leaves that filter's state as predicted (its gain is
//!   zero; the lane is not branched on).
//!
//! ## Differences from [`KalmanFilter`]
//!
//! Inputs are checked once per call for all filters (`F`, `Q`, every `z` and `r`), and nothing
//! changes when a check fails. The outputs are not checked for overflow on every step (that
//! would cost a reduction per step); [`FilterBank::all_finite`] checks them when wanted. There is
//! no χ² gate and no innovation is returned.
//!
//! ## Threads
//!
//! With the `std` feature, [`FilterBank::step_parallel`] and [`FilterBank::run_parallel`] split
//! the bank by blocks into contiguous parts, one per thread (`std::thread::scope`). A thread
//! start costs microseconds: a single step in parallel pays only for large `K`;
//! [`FilterBank::run_parallel`] starts the threads once for a whole batch of steps.
//!
//! ```
//! use nalgebra::{Matrix3, Vector3};
//! use strut_kf::{bank::FilterBank, models};
//!
//! let dt_s = 1e-4; // 10 kHz
//! let f = models::paper_f(dt_s)?; // eq. (7)
//! let q = models::paper_q(dt_s, 0.09)?; // eq. (8)
//! let p0 = Matrix3::from_diagonal(&Vector3::new(1e-6, 4e-5, 3e-4));
//! let mut bank = FilterBank::<f64, 3>::new(6, &[Vector3::zeros()], &[p0])?; // 6 struts
//! let zs_m = [1e-5, 2e-5, f64::NAN, 0.0, -1e-5, 3e-6]; // strut 2: no fix this step
//! for _ in 0..100 {
//!     bank.step(&f, &q, 0, &zs_m, &[9e-12])?; // predict + encoder fix, H = [1 0 0]
//! }
//! assert!((bank.x(0).unwrap()[0] - 1e-5).abs() < 1e-8);
//! assert!(bank.p(2).unwrap()[(0, 0)] > 1e-7); // never fixed
//! # Ok::<(), strut_kf::Error>(())
//! ```
//!
//! [`KalmanFilter`]: crate::filter::kalman::KalmanFilter
//! [`KalmanFilter::update_unit`]: crate::filter::kalman::KalmanFilter::update_unit

// The bank owns its storage: it needs an allocator.
#![cfg(feature = "alloc")]
// The block kernel is `inline(always)` so that the constant indices fold into it; the lane loops
// index several arrays in step, which reads clearer than zipped iterators. The validity checks
// use `&`, not `&&`: no branch per filter, so they vectorise; `z == z` is the NaN test and
// `v − v == 0` the finiteness test (one packed compare each).
#![allow(
    clippy::eq_op,
    clippy::too_many_lines,
    clippy::inline_always,
    clippy::needless_range_loop,
    clippy::needless_bitwise_bool,
    clippy::too_many_arguments
)]

use alloc::vec::Vec;

use nalgebra::{RealField, SMatrix, SVector};

use crate::error::{Error, Result};
use crate::filter::kalman::{KalmanFilter, all_finite, check_q};

/// Filters per block: the width of the `[T; LANES]` arrays the step works on.
///
/// 4 lanes of `f64` are two SSE2 or one AVX2 register per quantity.
pub const LANES: usize = 4;

/// Largest number of states a bank supports.
pub const MAX_STATES: usize = 9;

/// One quantity of one block: the same entry of `LANES` filters.
type Lanes<T> = [T; LANES];

/// Slots of a block: `N` state entries and `N (N + 1) / 2` unique covariance entries.
const fn slots(n: usize) -> usize {
    n + n * (n + 1) / 2
}

/// Slot of the covariance entry `(i, j)`, `i ≤ j` (upper triangle, row by row).
const fn p_slot(n: usize, i: usize, j: usize) -> usize {
    n + i * (2 * n - i + 1) / 2 + (j - i)
}

/// The shared model of one step, as plain arrays (row `i`, column `j`).
#[derive(Clone, Copy)]
struct Model<T, const N: usize> {
    f: [[T; N]; N],
    q: [[T; N]; N],
    b: [T; N],
}

/// Per-filter measurement variances: one for all, or one each.
#[derive(Clone, Copy)]
enum Rs<'a, T> {
    Same(T),
    Each(&'a [T]),
}

impl<'a, T: Copy> Rs<'a, T> {
    fn new(rs: &'a [T], k: usize) -> Result<Self> {
        match rs.len() {
            1 => Ok(Rs::Same(rs[0])),
            n if n == k => Ok(Rs::Each(rs)),
            n => Err(Error::LengthMismatch {
                expected: k,
                got: n,
            }),
        }
    }

    /// The part of `self` for lanes `lo..hi`.
    fn part(self, lo: usize, hi: usize) -> Self {
        match self {
            Rs::Same(r) => Rs::Same(r),
            Rs::Each(s) => Rs::Each(&s[lo..hi]),
        }
    }
}

/// Inputs of one pass over some blocks (slices cover exactly the lanes of those blocks that hold
/// filters).
#[derive(Clone, Copy)]
struct Pass<'a, T> {
    zs: &'a [T],
    rs: Rs<'a, T>,
    us: &'a [T],
}

/// What one call does: predict (with or without control), update.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Op {
    Predict,
    PredictControl,
    Update,
    Step,
    StepControl,
}

/// Lanes `bi·LANES ..` of `s`, padded with `fill` past its end.
#[inline(always)]
fn lanes_at<T: Copy>(s: &[T], bi: usize, fill: T) -> Lanes<T> {
    let base = bi * LANES;
    if let Some(c) = s.get(base..base + LANES) {
        <Lanes<T>>::try_from(c).unwrap_or([fill; LANES])
    } else {
        let mut out = [fill; LANES];
        if let Some(rest) = s.get(base..) {
            for (o, v) in out.iter_mut().zip(rest) {
                *o = *v;
            }
        }
        out
    }
}

/// `a·s + c` lane by lane (two roundings, no FMA: the same numbers as the scalar core).
#[inline(always)]
fn mul_s_add<T: RealField + Copy>(c: &Lanes<T>, a: &Lanes<T>, s: T) -> Lanes<T> {
    let mut o = *c;
    for l in 0..LANES {
        o[l] = c[l] + a[l] * s;
    }
    o
}

/// The step of one block. `PRED`/`CTRL`/`UPD` select the parts, `UPPER` the kernel for a unit
/// upper-triangular `F`, `IDX` the measured state.
#[allow(clippy::fn_params_excessive_bools)]
#[inline(always)]
fn block_step<
    T: RealField + Copy,
    const N: usize,
    const IDX: usize,
    const PRED: bool,
    const UPPER: bool,
    const CTRL: bool,
    const UPD: bool,
>(
    blk: &mut [Lanes<T>],
    m: &Model<T, N>,
    u: &Lanes<T>,
    z: &Lanes<T>,
    r: &Lanes<T>,
) {
    if blk.len() != slots(N) || (UPD && IDX >= N) {
        return;
    }
    let mut x: [Lanes<T>; N] = core::array::from_fn(|i| blk[i]);
    let mut p: [[Lanes<T>; N]; N] =
        core::array::from_fn(|i| core::array::from_fn(|j| blk[p_slot(N, i.min(j), i.max(j))]));

    if PRED {
        let f = &m.f;
        let zero = [T::zero(); LANES];
        // x ← F x (+ b u), eq. (7); F P, eq. (8).
        let mut xn = [zero; N];
        let mut fp = [[zero; N]; N];
        for i in 0..N {
            if UPPER {
                let mut acc = x[i];
                for k in i + 1..N {
                    acc = mul_s_add(&acc, &x[k], f[i][k]);
                }
                xn[i] = acc;
                for j in i..N {
                    let mut acc = p[i][j];
                    for k in i + 1..N {
                        acc = mul_s_add(&acc, &p[k][j], f[i][k]);
                    }
                    fp[i][j] = acc;
                }
            } else {
                let mut acc = zero;
                for l in 0..LANES {
                    acc[l] = x[0][l] * f[i][0];
                }
                for k in 1..N {
                    acc = mul_s_add(&acc, &x[k], f[i][k]);
                }
                xn[i] = acc;
                for j in 0..N {
                    let mut acc = zero;
                    for l in 0..LANES {
                        acc[l] = p[0][j][l] * f[i][0];
                    }
                    for k in 1..N {
                        acc = mul_s_add(&acc, &p[k][j], f[i][k]);
                    }
                    fp[i][j] = acc;
                }
            }
            if CTRL {
                xn[i] = mul_s_add(&xn[i], u, m.b[i]);
            }
        }
        // P ← (F P) Fᵀ + Q, upper triangle, mirrored.
        for i in 0..N {
            for j in i..N {
                let mut acc;
                if UPPER {
                    acc = fp[i][j];
                    for k in j + 1..N {
                        acc = mul_s_add(&acc, &fp[i][k], f[j][k]);
                    }
                } else {
                    acc = zero;
                    for l in 0..LANES {
                        acc[l] = fp[i][0][l] * f[j][0];
                    }
                    for k in 1..N {
                        acc = mul_s_add(&acc, &fp[i][k], f[j][k]);
                    }
                }
                let qij = m.q[i][j];
                for l in 0..LANES {
                    acc[l] += qij;
                }
                p[i][j] = acc;
                p[j][i] = acc;
            }
        }
        x = xn;
    }

    if UPD {
        let mi = IDX;
        let one = T::one();
        let zero = T::zero();
        // Innovation y = z − x_m, s = P_mm + r (eq. 9); a NaN z zeroes the gain.
        let mut y = [zero; LANES];
        let mut s_inv = [zero; LANES];
        let mut d = [one; LANES];
        for l in 0..LANES {
            let zl = z[l];
            let present = zl == zl;
            let inv = one / (p[mi][mi][l] + r[l]);
            y[l] = if present { zl - x[mi][l] } else { zero };
            s_inv[l] = if present { inv } else { zero };
            d[l] = if present { r[l] * inv } else { one };
        }
        // k = P e_m / s; x ← x + k y.
        let mut k = [[zero; LANES]; N];
        for i in 0..N {
            for l in 0..LANES {
                k[i][l] = p[i][mi][l] * s_inv[l];
                x[i][l] += k[i][l] * y[l];
            }
        }
        // P ← P − k kᵀ s: row m scaled by r/s, the rest P_ij − k_i P_jm.
        let mut pn = p;
        for i in 0..N {
            for j in i..N {
                let mut v = p[i][j];
                for l in 0..LANES {
                    v[l] = if i == mi || j == mi {
                        p[i][j][l] * d[l]
                    } else {
                        p[i][j][l] - k[i][l] * p[j][mi][l]
                    };
                }
                pn[i][j] = v;
                pn[j][i] = v;
            }
        }
        p = pn;
    }

    for i in 0..N {
        blk[i] = x[i];
        for j in i..N {
            blk[p_slot(N, i, j)] = p[i][j];
        }
    }
}

/// One pass of [`block_step`] over `blocks` (whole blocks; the inputs cover their lanes).
#[inline(never)]
fn pass_blocks<
    T: RealField + Copy,
    const N: usize,
    const IDX: usize,
    const PRED: bool,
    const UPPER: bool,
    const CTRL: bool,
    const UPD: bool,
>(
    blocks: &mut [Lanes<T>],
    m: &Model<T, N>,
    inp: Pass<'_, T>,
) {
    let zero = [T::zero(); LANES];
    let nan = T::zero() / T::zero();
    for (bi, blk) in blocks.chunks_exact_mut(slots(N)).enumerate() {
        let u = if CTRL {
            lanes_at(inp.us, bi, T::zero())
        } else {
            zero
        };
        let (z, r) = if UPD {
            let r = match inp.rs {
                Rs::Same(r) => [r; LANES],
                Rs::Each(s) => lanes_at(s, bi, T::one()),
            };
            (lanes_at(inp.zs, bi, nan), r)
        } else {
            (zero, zero)
        };
        block_step::<T, N, IDX, PRED, UPPER, CTRL, UPD>(blk, m, &u, &z, &r);
    }
}

/// Picks the monomorphised pass for `op`, `upper` and the measured state `idx`.
fn dispatch<T: RealField + Copy, const N: usize>(
    blocks: &mut [Lanes<T>],
    m: &Model<T, N>,
    op: Op,
    upper: bool,
    idx: usize,
    inp: Pass<'_, T>,
) {
    macro_rules! with_pred {
        ($idx:literal, $ctrl:literal, $upd:literal) => {
            if upper {
                pass_blocks::<T, N, $idx, true, true, $ctrl, $upd>(blocks, m, inp)
            } else {
                pass_blocks::<T, N, $idx, true, false, $ctrl, $upd>(blocks, m, inp)
            }
        };
    }
    macro_rules! with_idx {
        ($($idx:literal)*) => {
            match (op, idx) {
                (Op::Predict, _) => with_pred!(0, false, false),
                (Op::PredictControl, _) => with_pred!(0, true, false),
                $(
                    (Op::Update, $idx) => {
                        pass_blocks::<T, N, $idx, false, false, false, true>(blocks, m, inp)
                    }
                    (Op::Step, $idx) => with_pred!($idx, false, true),
                    (Op::StepControl, $idx) => with_pred!($idx, true, true),
                )*
                _ => {}
            }
        };
    }
    with_idx!(0 1 2 3 4 5 6 7 8);
}

/// Where [`FilterBank::run`] writes the states of one step (`K·N` values a step, or none).
trait Rows<T> {
    /// The output of step `t` for the lanes of this part (empty: no output).
    fn row(&mut self, t: usize) -> &mut [T];
}

/// Rows of one output slice: step `t` writes `out[t·stride + offset ..][..len]`.
struct SliceRows<'a, T> {
    out: &'a mut [T],
    stride: usize,
    offset: usize,
    len: usize,
}

impl<T> Rows<T> for SliceRows<'_, T> {
    fn row(&mut self, t: usize) -> &mut [T] {
        if self.out.is_empty() {
            return &mut [];
        }
        let lo = t * self.stride + self.offset;
        &mut self.out[lo..lo + self.len]
    }
}

#[cfg(feature = "std")]
impl<T> Rows<T> for Vec<&mut [T]> {
    fn row(&mut self, t: usize) -> &mut [T] {
        match self.get_mut(t) {
            Some(r) => r,
            None => &mut [],
        }
    }
}

/// Blocks of filters that stay in the L1 cache while [`FilterBank::run`] takes them through
/// several steps (~16 KiB of state).
fn group_blocks<T, const N: usize>() -> usize {
    let bytes = slots(N) * LANES * core::mem::size_of::<T>();
    (16 * 1024 / bytes.max(1)).max(1)
}

/// A bank of `K` Kalman filters with `N` states (`1 ≤ N ≤ 9`) sharing `F` and `Q`; see the
/// [module docs](self).
///
/// `T` is the scalar (`f32` or `f64`), `N` the number of states. The bank owns its storage
/// (`alloc` feature): `⌈K / LANES⌉` blocks of `N + N (N + 1) / 2` lane arrays.
#[derive(Debug, Clone)]
pub struct FilterBank<T: RealField + Copy, const N: usize> {
    k: usize,
    data: Vec<Lanes<T>>,
    /// The last `Q` that passed [`check_q`] (validation is skipped while it is unchanged).
    q_ok: Option<SMatrix<T, N, N>>,
}

impl<T: RealField + Copy, const N: usize> FilterBank<T, N> {
    /// A bank of `k` filters starting from the estimates `x0` with covariances `p0`.
    ///
    /// `x0` and `p0` hold either one entry each per filter or a single entry for all. Every `p0`
    /// must be finite, symmetric (to √ε relative) and positive semi-definite, as for
    /// [`KalmanFilter::new`]. `k = 0` or `N` outside `1..=9` is [`Error::InvalidParameter`].
    pub fn new(k: usize, x0: &[SVector<T, N>], p0: &[SMatrix<T, N, N>]) -> Result<Self> {
        if k == 0 {
            return Err(Error::InvalidParameter {
                what: "a filter bank needs k >= 1 filters",
            });
        }
        if N == 0 || N > MAX_STATES {
            return Err(Error::InvalidParameter {
                what: "a filter bank supports 1 to 9 states",
            });
        }
        for len in [x0.len(), p0.len()] {
            if len != 1 && len != k {
                return Err(Error::LengthMismatch {
                    expected: k,
                    got: len,
                });
            }
        }
        let blocks = k.div_ceil(LANES);
        let mut bank = Self {
            k,
            data: alloc::vec![[T::zero(); LANES]; blocks * slots(N)],
            q_ok: None,
        };
        let shared = KalmanFilter::<T, N, 1>::new(x0[0], p0[0])?;
        let (x_shared, p_shared) = (*shared.x(), *shared.p());
        for lane in 0..k {
            if x0.len() == 1 && p0.len() == 1 {
                bank.write(lane, &x_shared, &p_shared);
            } else {
                let xi = if x0.len() == 1 { 0 } else { lane };
                let pi = if p0.len() == 1 { 0 } else { lane };
                let kf = KalmanFilter::<T, N, 1>::new(x0[xi], p0[pi])?;
                let (x, p) = (*kf.x(), *kf.p());
                bank.write(lane, &x, &p);
            }
        }
        Ok(bank)
    }

    fn write(&mut self, lane: usize, x: &SVector<T, N>, p: &SMatrix<T, N, N>) {
        let (b, l) = (lane / LANES, lane % LANES);
        let blk = &mut self.data[b * slots(N)..(b + 1) * slots(N)];
        for i in 0..N {
            blk[i][l] = x[i];
            for j in i..N {
                blk[p_slot(N, i, j)][l] = p[(i, j)];
            }
        }
    }

    /// Number of filters `K`.
    pub fn len(&self) -> usize {
        self.k
    }

    /// Always false: a bank holds at least one filter.
    pub fn is_empty(&self) -> bool {
        self.k == 0
    }

    /// The state estimate of filter `k` (`None` for `k ≥ len()`).
    pub fn x(&self, k: usize) -> Option<SVector<T, N>> {
        if k >= self.k {
            return None;
        }
        let (b, l) = (k / LANES, k % LANES);
        let blk = &self.data[b * slots(N)..];
        Some(SVector::from_fn(|i, _| blk[i][l]))
    }

    /// The covariance of filter `k` (exactly symmetric; `None` for `k ≥ len()`).
    pub fn p(&self, k: usize) -> Option<SMatrix<T, N, N>> {
        if k >= self.k {
            return None;
        }
        let (b, l) = (k / LANES, k % LANES);
        let blk = &self.data[b * slots(N)..];
        Some(SMatrix::from_fn(|i, j| {
            blk[p_slot(N, i.min(j), i.max(j))][l]
        }))
    }

    /// Replaces the estimate and covariance of filter `k` (checked as in [`new`](Self::new)).
    pub fn set_state(&mut self, k: usize, x: SVector<T, N>, p: SMatrix<T, N, N>) -> Result<()> {
        if k >= self.k {
            return Err(Error::InvalidParameter {
                what: "filter index must be < len()",
            });
        }
        let kf = KalmanFilter::<T, N, 1>::new(x, p)?;
        let (x, p) = (*kf.x(), *kf.p());
        self.write(k, &x, &p);
        Ok(())
    }

    /// True when every filter's state and covariance is finite (the steps do not check their
    /// outputs for overflow).
    pub fn all_finite(&self) -> bool {
        let mut ok = true;
        for (bi, blk) in self.data.chunks_exact(slots(N)).enumerate() {
            let live = (self.k - bi * LANES).min(LANES);
            for lanes in blk {
                for v in &lanes[..live] {
                    ok &= *v - *v == T::zero();
                }
            }
        }
        ok
    }

    /// Time update of every filter (eq. 6–8): `x ← F x`, `P ← F P Fᵀ + Q`.
    ///
    /// `F` must be finite, `Q` finite, symmetric and positive semi-definite.
    pub fn predict(&mut self, f: &SMatrix<T, N, N>, q: &SMatrix<T, N, N>) -> Result<()> {
        let (m, upper) = self.model(f, q, None)?;
        self.pass(&m, Op::Predict, upper, 0, &[], Rs::Same(T::one()), &[]);
        Ok(())
    }

    /// Time update with a scalar control input per filter: `x_k ← F x_k + b u_k`,
    /// `P ← F P Fᵀ + Q` (e.g. the measured acceleration, eq. 4–5, with
    /// `b = [T²/2, T, 0]`). `us` holds one finite input per filter.
    pub fn predict_with_control(
        &mut self,
        f: &SMatrix<T, N, N>,
        q: &SMatrix<T, N, N>,
        b: &SVector<T, N>,
        us: &[T],
    ) -> Result<()> {
        let (m, upper) = self.model(f, q, Some((b, us)))?;
        self.pass(
            &m,
            Op::PredictControl,
            upper,
            0,
            &[],
            Rs::Same(T::one()),
            us,
        );
        Ok(())
    }

    /// Measurement update of every filter with a direct measurement of state `index`
    /// (`H = e_indexᵀ`, eq. 9): `zs[k]` measured with variance `rs[k]`.
    ///
    /// `zs` holds one value per filter, NaN where a filter has no measurement (its state is
    /// left as it is); `±∞` is [`Error::NonFinite`]. `rs` holds one variance per filter or one
    /// for all; each must be finite and > 0 where its `z` is present.
    pub fn update_unit(&mut self, index: usize, zs: &[T], rs: &[T]) -> Result<()> {
        let rs = self.measurements(index, zs, rs)?;
        let m = Model {
            f: [[T::zero(); N]; N],
            q: [[T::zero(); N]; N],
            b: [T::zero(); N],
        };
        self.pass(&m, Op::Update, false, index, zs, rs, &[]);
        Ok(())
    }

    /// [`predict`](Self::predict) then [`update_unit`](Self::update_unit) in one pass over the
    /// bank (the state is loaded and stored once). Checks everything before changing anything.
    pub fn step(
        &mut self,
        f: &SMatrix<T, N, N>,
        q: &SMatrix<T, N, N>,
        index: usize,
        zs: &[T],
        rs: &[T],
    ) -> Result<()> {
        let rs = self.measurements(index, zs, rs)?;
        let (m, upper) = self.model(f, q, None)?;
        self.pass(&m, Op::Step, upper, index, zs, rs, &[]);
        Ok(())
    }

    /// [`predict_with_control`](Self::predict_with_control) then
    /// [`update_unit`](Self::update_unit) in one pass over the bank.
    pub fn step_with_control(
        &mut self,
        f: &SMatrix<T, N, N>,
        q: &SMatrix<T, N, N>,
        b: &SVector<T, N>,
        us: &[T],
        index: usize,
        zs: &[T],
        rs: &[T],
    ) -> Result<()> {
        let rs = self.measurements(index, zs, rs)?;
        let (m, upper) = self.model(f, q, Some((b, us)))?;
        self.pass(&m, Op::StepControl, upper, index, zs, rs, us);
        Ok(())
    }

    /// Runs `zs.len() / K` steps ([`step`](Self::step)) with the measurements `zs`, a
    /// `steps × K` row-major array (row `t` = the measurements of step `t`, NaN = missing), and
    /// the variances `rs` (one per filter or one for all, the same every step).
    ///
    /// `out` receives the posterior state of every filter after every step, a
    /// `steps × K × N` row-major array (`out[(t·K + k)·N + i]`), or is empty for no output.
    /// The filters are taken through all steps a cache-sized group at a time. Returns the
    /// number of steps. Everything is checked before anything changes.
    pub fn run(
        &mut self,
        f: &SMatrix<T, N, N>,
        q: &SMatrix<T, N, N>,
        index: usize,
        zs: &[T],
        rs: &[T],
        out: &mut [T],
    ) -> Result<usize> {
        let (steps, m, upper) = self.check_run(f, q, index, zs, rs, out)?;
        let k = self.k;
        let rs = Rs::new(rs, k)?;
        let mut rows = SliceRows {
            out,
            stride: k * N,
            offset: 0,
            len: k * N,
        };
        run_part(
            &mut self.data,
            0,
            k,
            k,
            steps,
            &m,
            upper,
            index,
            zs,
            rs,
            &mut rows,
        );
        Ok(steps)
    }

    fn check_run(
        &mut self,
        f: &SMatrix<T, N, N>,
        q: &SMatrix<T, N, N>,
        index: usize,
        zs: &[T],
        rs: &[T],
        out: &[T],
    ) -> Result<(usize, Model<T, N>, bool)> {
        let k = self.k;
        if !zs.len().is_multiple_of(k) {
            return Err(Error::LengthMismatch {
                expected: zs.len().div_ceil(k) * k,
                got: zs.len(),
            });
        }
        let steps = zs.len() / k;
        if !out.is_empty() && out.len() != steps * k * N {
            return Err(Error::LengthMismatch {
                expected: steps * k * N,
                got: out.len(),
            });
        }
        if index >= N {
            return Err(Error::InvalidParameter {
                what: "index must be < N",
            });
        }
        let rs_k = Rs::new(rs, k)?;
        for row in zs.chunks_exact(k) {
            check_measurements(row, rs_k)?;
        }
        let (m, upper) = self.model(f, q, None)?;
        Ok((steps, m, upper))
    }

    /// Checks `F`, `Q` (and `b`, `us`) and converts them to the kernel's arrays; also says
    /// whether `F` is unit upper triangular.
    fn model(
        &mut self,
        f: &SMatrix<T, N, N>,
        q: &SMatrix<T, N, N>,
        control: Option<(&SVector<T, N>, &[T])>,
    ) -> Result<(Model<T, N>, bool)> {
        if !all_finite(f) {
            return Err(Error::NonFinite { what: "F" });
        }
        if self.q_ok.as_ref() != Some(q) {
            check_q(q)?;
        }
        let mut b = [T::zero(); N];
        if let Some((bv, us)) = control {
            if !all_finite(bv) {
                return Err(Error::NonFinite { what: "B" });
            }
            if us.len() != self.k {
                return Err(Error::LengthMismatch {
                    expected: self.k,
                    got: us.len(),
                });
            }
            if !us.iter().fold(true, |ok, &u| ok & (u - u == T::zero())) {
                return Err(Error::NonFinite { what: "u" });
            }
            b = core::array::from_fn(|i| bv[i]);
        }
        self.q_ok = Some(*q);
        let mut upper = true;
        for i in 0..N {
            upper &= f[(i, i)] == T::one();
            for j in 0..i {
                upper &= f[(i, j)] == T::zero();
            }
        }
        let m = Model {
            f: core::array::from_fn(|i| core::array::from_fn(|j| f[(i, j)])),
            q: core::array::from_fn(|i| core::array::from_fn(|j| q[(i, j)])),
            b,
        };
        Ok((m, upper))
    }

    fn measurements<'a>(&self, index: usize, zs: &[T], rs: &'a [T]) -> Result<Rs<'a, T>> {
        if index >= N {
            return Err(Error::InvalidParameter {
                what: "index must be < N",
            });
        }
        if zs.len() != self.k {
            return Err(Error::LengthMismatch {
                expected: self.k,
                got: zs.len(),
            });
        }
        let rs = Rs::new(rs, self.k)?;
        check_measurements(zs, rs)?;
        Ok(rs)
    }

    fn pass(
        &mut self,
        m: &Model<T, N>,
        op: Op,
        upper: bool,
        index: usize,
        zs: &[T],
        rs: Rs<'_, T>,
        us: &[T],
    ) {
        dispatch(&mut self.data, m, op, upper, index, Pass { zs, rs, us });
    }
}

/// Checks one step's measurements: `z` finite or NaN; `r` finite and > 0 where `z` is present.
fn check_measurements<T: RealField + Copy>(zs: &[T], rs: Rs<'_, T>) -> Result<()> {
    let zero = T::zero();
    let r_ok = |r: T| (r > zero) & (r - r == zero);
    let mut bad_z = false;
    let mut bad_r = false;
    match rs {
        Rs::Same(r) => {
            for &z in zs {
                bad_z |= (z == z) & !(z - z == zero);
            }
            bad_r = !r_ok(r);
        }
        Rs::Each(rs) => {
            for (&z, &r) in zs.iter().zip(rs) {
                let present = z == z;
                bad_z |= present & !(z - z == zero);
                bad_r |= present & !r_ok(r);
            }
        }
    }
    if bad_z {
        return Err(Error::NonFinite { what: "z" });
    }
    if bad_r {
        return Err(Error::NotPositiveDefinite { what: "R" });
    }
    Ok(())
}

/// Takes the blocks of one part (lanes `lane0 .. lane0 + lanes` of a bank of `k`) through
/// `steps` steps, a cache-sized group of blocks at a time (`rs_all`: the variances of the
/// whole bank).
fn run_part<T: RealField + Copy, const N: usize>(
    blocks: &mut [Lanes<T>],
    lane0: usize,
    lanes: usize,
    k: usize,
    steps: usize,
    m: &Model<T, N>,
    upper: bool,
    index: usize,
    zs: &[T],
    rs_all: Rs<'_, T>,
    rows: &mut dyn Rows<T>,
) {
    let group = group_blocks::<T, N>();
    let mut g0 = 0;
    for gblocks in blocks.chunks_mut(group * slots(N)) {
        let lo = g0 * LANES;
        let hi = ((g0 + group) * LANES).min(lanes).max(lo);
        for t in 0..steps {
            let row = &zs[t * k + lane0..t * k + lane0 + lanes];
            let inp = Pass {
                zs: &row[lo..hi],
                rs: rs_all.part(lane0 + lo, lane0 + hi),
                us: &[],
            };
            dispatch(gblocks, m, Op::Step, upper, index, inp);
            let out = rows.row(t);
            if !out.is_empty() {
                let out = &mut out[lo * N..hi * N];
                for (bi, blk) in gblocks.chunks_exact(slots(N)).enumerate() {
                    for l in 0..LANES {
                        let lane = bi * LANES + l;
                        if let Some(o) = out.get_mut(lane * N..lane * N + N) {
                            for i in 0..N {
                                o[i] = blk[i][l];
                            }
                        }
                    }
                }
            }
        }
        g0 += group;
    }
}

#[cfg(feature = "std")]
impl<T: RealField + Copy + Send + Sync, const N: usize> FilterBank<T, N> {
    /// The number of blocks and the blocks a part when the bank is split into up to `threads`
    /// parts.
    fn parts(&self, threads: usize) -> Result<(usize, usize)> {
        if threads == 0 {
            return Err(Error::InvalidParameter {
                what: "threads must be >= 1",
            });
        }
        let nblocks = self.k.div_ceil(LANES);
        let per = nblocks.div_ceil(threads.min(nblocks));
        Ok((nblocks, per))
    }

    /// [`step`](Self::step) with the bank split into up to `threads` parts stepped on as many
    /// threads (`std::thread::scope`; the calling thread steps the first part). The results
    /// are those of [`step`](Self::step), bit for bit. A thread start costs microseconds, so
    /// this pays only for large banks; see [`run_parallel`](Self::run_parallel).
    pub fn step_parallel(
        &mut self,
        f: &SMatrix<T, N, N>,
        q: &SMatrix<T, N, N>,
        index: usize,
        zs: &[T],
        rs: &[T],
        threads: usize,
    ) -> Result<()> {
        let (_, per) = self.parts(threads)?;
        let rs = self.measurements(index, zs, rs)?;
        let (m, upper) = self.model(f, q, None)?;
        let k = self.k;
        std::thread::scope(|scope| {
            let mut chunks = self.data.chunks_mut(per * slots(N)).enumerate();
            let first = chunks.next();
            for (p, blocks) in chunks {
                let (lo, hi) = (p * per * LANES, ((p + 1) * per * LANES).min(k));
                let inp = Pass {
                    zs: &zs[lo..hi],
                    rs: rs.part(lo, hi),
                    us: &[],
                };
                let m = &m;
                scope.spawn(move || dispatch(blocks, m, Op::Step, upper, index, inp));
            }
            if let Some((_, blocks)) = first {
                let hi = (per * LANES).min(k);
                let inp = Pass {
                    zs: &zs[..hi],
                    rs: rs.part(0, hi),
                    us: &[],
                };
                dispatch(blocks, &m, Op::Step, upper, index, inp);
            }
        });
        Ok(())
    }

    /// [`run`](Self::run) with the bank split into up to `threads` parts, each taken through
    /// all steps on its own thread (started once for the batch). The results are those of
    /// [`run`](Self::run), bit for bit.
    pub fn run_parallel(
        &mut self,
        f: &SMatrix<T, N, N>,
        q: &SMatrix<T, N, N>,
        index: usize,
        zs: &[T],
        rs: &[T],
        out: &mut [T],
        threads: usize,
    ) -> Result<usize> {
        let (_, per) = self.parts(threads)?;
        let (steps, m, upper) = self.check_run(f, q, index, zs, rs, out)?;
        let rs_all = Rs::new(rs, self.k)?;
        let k = self.k;
        let nparts = k.div_ceil(LANES).div_ceil(per);
        // Each part's slice of every output row.
        let mut part_rows: Vec<Vec<&mut [T]>> = (0..nparts).map(|_| Vec::new()).collect();
        if !out.is_empty() {
            for row in out.chunks_exact_mut(k * N) {
                let mut rest = row;
                for pr in &mut part_rows {
                    let take = (per * LANES * N).min(rest.len());
                    let (a, b) = rest.split_at_mut(take);
                    pr.push(a);
                    rest = b;
                }
            }
        }
        std::thread::scope(|scope| {
            let mut jobs = self
                .data
                .chunks_mut(per * slots(N))
                .zip(part_rows)
                .enumerate();
            let first = jobs.next();
            let m = &m;
            for (p, (blocks, mut rows)) in jobs {
                let lo = p * per * LANES;
                let lanes = ((p + 1) * per * LANES).min(k) - lo;
                scope.spawn(move || {
                    run_part(
                        blocks, lo, lanes, k, steps, m, upper, index, zs, rs_all, &mut rows,
                    );
                });
            }
            if let Some((_, (blocks, mut rows))) = first {
                let lanes = (per * LANES).min(k);
                run_part(
                    blocks, 0, lanes, k, steps, m, upper, index, zs, rs_all, &mut rows,
                );
            }
        });
        Ok(steps)
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact copies are compared
mod tests {
    use super::*;

    #[test]
    fn slots_cover_the_upper_triangle_once() {
        for n in 1..=MAX_STATES {
            let mut seen = alloc::vec![false; slots(n)];
            for i in 0..n {
                seen[i] = true;
                for j in i..n {
                    let s = p_slot(n, i, j);
                    assert!(!seen[s], "slot {s} twice for n = {n}");
                    seen[s] = true;
                }
            }
            assert!(seen.iter().all(|&v| v));
        }
    }

    #[test]
    fn lanes_at_pads_the_tail() {
        let s = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        assert_eq!(lanes_at(&s, 0, 0.0), [1.0, 2.0, 3.0, 4.0]);
        assert_eq!(lanes_at(&s, 1, -1.0), [5.0, 6.0, -1.0, -1.0]);
        assert_eq!(lanes_at(&s, 2, -1.0), [-1.0; 4]);
    }
}
