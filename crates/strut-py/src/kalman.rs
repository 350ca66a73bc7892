//! `KalmanFilter`, `Innovation`, `batch_filter`, `rts_smooth`, `steady_state_gain`.
//!
//! The Python `KalmanFilter` holds a `Box<dyn Filter>`: a core
//! `strut_kf::filter::kalman::KalmanFilter<f64, N, M>` of the sizes fixed at construction
//! (`N` from `x0`) and at the first update (`M` from `z`, or from `dim_z`), chosen by
//! [`with_nm!`](crate::dispatch::with_nm).

use nalgebra::{SMatrix, SVector};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use strut_kf::filter::batch::{self, BatchOutput, StepError};
use strut_kf::filter::kalman::KalmanFilter as CoreKf;
use strut_kf::{Error, steady_state};

use crate::convert::{
    Arr, MAX_M, Small, array, check_m, check_n, opt_array, read_mat, rows_of, smat, svec,
};
use crate::dispatch::{with_n, with_nm};
use crate::error::{PyStrutErr, param_err, shape_err};
use crate::pool;

/// Largest control-input dimension of `predict(..., B, u)`.
const MAX_U: usize = 9;

/// An innovation copied out of the core (sizes up to `MAX_M`): `y`, then `S` row by row.
#[derive(Debug, Clone)]
struct Innov {
    m: usize,
    entries: Entries,
    nis: f64,
    log_likelihood: f64,
}

/// Entries of `y` and `S` kept inline up to `m = 2`.
const INLINE_ENTRIES: usize = 6;

/// The `m + m²` entries of an [`Innov`]: inline up to `m = 2` (every strut model's encoder fix
/// is `m = 1`), on the heap above. Why (issue 20): arrays sized for `MAX_M` made the returned
/// `Innovation` 360 bytes, zeroed and copied twice a call (`memset` + `memmove` ≈ 10 % of a
/// `step(z)` profile).
#[derive(Debug, Clone)]
enum Entries {
    Inline([f64; INLINE_ENTRIES]),
    Heap(Box<[f64]>),
}

impl Innov {
    fn entries(&self) -> &[f64] {
        match &self.entries {
            Entries::Inline(a) => &a[..self.m + self.m * self.m],
            Entries::Heap(b) => b,
        }
    }
    fn y(&self) -> &[f64] {
        &self.entries()[..self.m]
    }
    fn s(&self) -> &[f64] {
        &self.entries()[self.m..]
    }
}

/// The size-erased view of a core filter.
trait Filter: Send + Sync {
    fn n(&self) -> usize;
    fn m(&self) -> usize;
    fn x(&self) -> &[f64];
    fn p_rows(&self) -> Vec<f64>;
    fn gain_rows(&self) -> Vec<f64>;
    fn gate(&self) -> Option<f64>;
    fn set_gate(&mut self, g: Option<f64>) -> Result<(), Error>;
    fn set_state(&mut self, x: &[f64], p: &[f64]) -> Result<(), Error>;
    fn predict(&mut self, f: &[f64], q: &[f64]) -> Result<(), Error>;
    /// `predict` of the Python arguments `F`, `Q` ([`read_mat`]: no allocation).
    fn predict_args(&mut self, f: &Bound<'_, PyAny>, q: &Bound<'_, PyAny>) -> PyResult<()>;
    /// `update` of `z` and the Python arguments `H`, `R` ([`read_mat`]).
    fn update_args(
        &mut self,
        z: &[f64],
        h: &Bound<'_, PyAny>,
        r: &Bound<'_, PyAny>,
    ) -> PyResult<Innov>;
    fn predict_with_control(
        &mut self,
        f: &[f64],
        q: &[f64],
        b: &[f64],
        u: &[f64],
    ) -> Result<(), Error>;
    /// Stores the model of [`step`](Filter::step), checked by the core as `predict` and
    /// `update` check it.
    fn set_model(&mut self, f: &[f64], q: &[f64], h: &[f64], r: &[f64]) -> Result<(), Error>;
    fn has_model(&self) -> bool;
    /// `predict(F, Q)` then `update(z, H, R)` with the stored model.
    fn step(&mut self, z: &[f64]) -> Result<Innov, Error>;
}

/// The stored model of `step`.
#[derive(Clone, Copy)]
struct Model<const N: usize, const M: usize> {
    f: SMatrix<f64, N, N>,
    q: SMatrix<f64, N, N>,
    h: SMatrix<f64, M, N>,
    r: SMatrix<f64, M, M>,
}

struct Sized<const N: usize, const M: usize> {
    kf: CoreKf<f64, N, M>,
    model: Option<Model<N, M>>,
}

/// The core's innovation (`None`: a skipped, all-missing update) as the binding keeps it.
fn innov_of<const M: usize>(inn: Option<strut_kf::filter::kalman::Innovation<f64, M>>) -> Innov {
    let fill = |e: &mut [f64]| match &inn {
        Some(i) => {
            e[..M].copy_from_slice(i.y.as_slice());
            rows_of(&i.s, &mut e[M..]);
        }
        None => {
            // Skipped (every entry missing): `y` zero, `S` the unit matrix (the core's
            // convention of update_masked).
            for j in 0..M {
                e[M + j * M + j] = 1.0;
            }
        }
    };
    let len = M + M * M;
    let entries = if len <= INLINE_ENTRIES {
        let mut a = [0.0; INLINE_ENTRIES];
        fill(&mut a[..len]);
        Entries::Inline(a)
    } else {
        let mut b = vec![0.0; len].into_boxed_slice();
        fill(&mut b);
        Entries::Heap(b)
    };
    let (nis, log_likelihood) = inn.map_or((0.0, 0.0), |i| (i.nis, i.log_likelihood));
    Innov {
        m: M,
        entries,
        nis,
        log_likelihood,
    }
}

impl<const N: usize, const M: usize> Filter for Sized<N, M> {
    fn n(&self) -> usize {
        N
    }
    fn m(&self) -> usize {
        M
    }
    fn x(&self) -> &[f64] {
        self.kf.x().as_slice()
    }
    fn p_rows(&self) -> Vec<f64> {
        let mut out = vec![0.0; N * N];
        rows_of(self.kf.p(), &mut out);
        out
    }
    fn gain_rows(&self) -> Vec<f64> {
        let mut out = vec![0.0; N * M];
        rows_of(self.kf.last_gain(), &mut out);
        out
    }
    fn gate(&self) -> Option<f64> {
        self.kf.gate()
    }
    fn set_gate(&mut self, g: Option<f64>) -> Result<(), Error> {
        self.kf.set_gate(g)
    }
    fn set_state(&mut self, x: &[f64], p: &[f64]) -> Result<(), Error> {
        self.kf.set_state(svec(x), smat(p))
    }
    fn predict(&mut self, f: &[f64], q: &[f64]) -> Result<(), Error> {
        self.kf.predict(&smat(f), &smat(q))
    }
    fn predict_args(&mut self, f: &Bound<'_, PyAny>, q: &Bound<'_, PyAny>) -> PyResult<()> {
        let (f, q) = (read_mat::<N, N>(f, "F")?, read_mat::<N, N>(q, "Q")?);
        self.kf.predict(&f, &q).map_err(PyStrutErr)?;
        Ok(())
    }
    fn update_args(
        &mut self,
        z: &[f64],
        h: &Bound<'_, PyAny>,
        r: &Bound<'_, PyAny>,
    ) -> PyResult<Innov> {
        let (h, r) = (read_mat::<M, N>(h, "H")?, read_mat::<M, M>(r, "R")?);
        Ok(batch::update_nan(&mut self.kf, &svec(z), &h, &r)
            .map(innov_of)
            .map_err(PyStrutErr)?)
    }
    fn predict_with_control(
        &mut self,
        f: &[f64],
        q: &[f64],
        b: &[f64],
        u: &[f64],
    ) -> Result<(), Error> {
        // B (N×U) and u (U) are zero-padded to U = MAX_U: the padding adds exact zeros.
        let nu = u.len();
        let bp = SMatrix::<f64, N, MAX_U>::from_fn(|i, j| {
            if j < nu {
                b.get(i * nu + j).copied().unwrap_or(f64::NAN)
            } else {
                0.0
            }
        });
        let up = SVector::<f64, MAX_U>::from_fn(|i, _| u.get(i).copied().unwrap_or(0.0));
        self.kf.predict_with_control(&smat(f), &smat(q), &bp, &up)
    }
    fn set_model(&mut self, f: &[f64], q: &[f64], h: &[f64], r: &[f64]) -> Result<(), Error> {
        let model = Model {
            f: smat(f),
            q: smat(q),
            h: smat(h),
            r: smat(r),
        };
        // The core's own checks of F and Q (predict) and of H and R (update), on a copy of the
        // filter: a measurement equal to the predicted one (NIS 0) passes any gate.
        let mut probe = self.kf.clone();
        probe.predict(&model.f, &model.q)?;
        let z = model.h * probe.x();
        probe.update(&z, &model.h, &model.r)?;
        self.model = Some(model);
        Ok(())
    }
    fn has_model(&self) -> bool {
        self.model.is_some()
    }
    fn step(&mut self, z: &[f64]) -> Result<Innov, Error> {
        let Some(m) = &self.model else {
            return Err(Error::InvalidParameter { what: "model" });
        };
        self.kf.predict(&m.f, &m.q)?;
        batch::update_nan(&mut self.kf, &svec(z), &m.h, &m.r).map(innov_of)
    }
}

fn new_filter(x: &[f64], p: &[f64], m: usize) -> PyResult<Box<dyn Filter>> {
    let n = x.len();
    with_nm!(n, m, |N, M| {
        Ok(Box::new(Sized::<N, M> {
            kf: CoreKf::<f64, N, M>::new(svec(x), smat(p)).map_err(PyStrutErr)?,
            model: None,
        }) as Box<dyn Filter>)
    }, _ => Err(param_err(format!("unsupported sizes N = {n}, M = {m}"))))
}

fn vec1(py: Python<'_>, v: &[f64]) -> Py<PyArray1<f64>> {
    Array1::from(v.to_vec()).into_pyarray(py).unbind()
}

fn mat2(py: Python<'_>, v: Vec<f64>, r: usize, c: usize) -> PyResult<Py<PyArray2<f64>>> {
    Array2::from_shape_vec((r, c), v)
        .map(|a| a.into_pyarray(py).unbind())
        .map_err(|e| param_err(format!("internal shape error: {e}")))
}

/// The innovation of one update (all values of the prior, before the update).
#[pyclass(name = "Innovation", module = "strut_kf._native", frozen)]
pub struct Innovation {
    inner: Innov,
}

#[pymethods]
impl Innovation {
    /// Innovation `z − H x⁻`, shape `(M,)`; zero where `z` was missing.
    #[getter]
    fn y(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        vec1(py, self.inner.y())
    }
    /// Innovation covariance `H P⁻ Hᵀ + R`, shape `(M, M)`; unit diagonal where missing.
    #[getter(S)]
    #[allow(non_snake_case)]
    fn S(&self, py: Python<'_>) -> PyResult<Py<PyArray2<f64>>> {
        let m = self.inner.m;
        mat2(py, self.inner.s().to_vec(), m, m)
    }
    /// Normalised innovation squared `yᵀ S⁻¹ y` (χ², one dof per present dimension).
    #[getter]
    fn nis(&self) -> f64 {
        self.inner.nis
    }
    /// `ln N(y; 0, S)` of the prior innovation (0 when the update was skipped).
    #[getter]
    fn log_likelihood(&self) -> f64 {
        self.inner.log_likelihood
    }
    fn __repr__(&self) -> String {
        format!(
            "Innovation(m={}, nis={}, log_likelihood={})",
            self.inner.m, self.inner.nis, self.inner.log_likelihood
        )
    }
}

/// Linear Kalman filter with N = 1…9 states and M = 1…6 measurement dimensions.
///
/// Backed by the core's const-generic `KalmanFilter<f64, N, M>`: Joseph-form update with a
/// Cholesky solve, exactly symmetric `P`, optional χ² gate. `N` comes from `x0`. `M`
/// is fixed by `dim_z` or else by the length of `z` at the first `update`; after
/// that a `z` of another length raises `ShapeError`.
///
/// Arguments:
///     x0: initial state, shape `(N,)` or `(N, 1)`.
///     P0: initial covariance, shape `(N, N)`; finite, symmetric, positive semi-definite.
///     dim_z: measurement dimension M (1…6), or `None` to take it from the first update.
///
/// Raises:
///     InvalidParameterError: N or `dim_z` out of range.
///     ShapeError: `P0` not `(N, N)`.
///     NonFiniteError, NotSymmetricError, NotPositiveDefiniteError: bad `x0`/`P0`.
#[pyclass(name = "KalmanFilter", module = "strut_kf._native")]
pub struct KalmanFilter {
    kf: Box<dyn Filter>,
    /// Whether `M` is fixed (by `dim_z` or the first update).
    m_fixed: bool,
}

impl KalmanFilter {
    /// Fixes `M` to `m` on the first update (rebuilding the filter with the same state).
    fn ensure_m(&mut self, m: usize) -> PyResult<()> {
        if self.kf.m() == m {
            self.m_fixed = true;
            return Ok(());
        }
        if self.m_fixed {
            return Err(shape_err("z", &format!("({},)", self.kf.m()), &[m]));
        }
        check_m(m)?;
        let gate = self.kf.gate();
        let mut kf = new_filter(self.kf.x(), &self.kf.p_rows(), m)?;
        kf.set_gate(gate).map_err(PyStrutErr)?;
        self.kf = kf;
        self.m_fixed = true;
        Ok(())
    }
}

#[pymethods]
impl KalmanFilter {
    #[new]
    #[pyo3(signature = (x0, P0, dim_z = None))]
    #[allow(non_snake_case)]
    fn new(x0: &Bound<'_, PyAny>, P0: &Bound<'_, PyAny>, dim_z: Option<usize>) -> PyResult<Self> {
        let x = array(x0, "x0")?;
        let n = check_n(x.vector_len("x0")?)?;
        let p = array(P0, "P0")?;
        let m = match dim_z {
            Some(m) => check_m(m)?,
            None => 1,
        };
        let kf = new_filter(x.vector("x0", n)?, p.matrix("P0", n, n)?, m)?;
        Ok(Self {
            kf,
            m_fixed: dim_z.is_some(),
        })
    }

    /// Number of states N.
    #[getter]
    fn dim_x(&self) -> usize {
        self.kf.n()
    }

    /// Measurement dimension M, or `None` until fixed.
    #[getter]
    fn dim_z(&self) -> Option<usize> {
        self.m_fixed.then(|| self.kf.m())
    }

    /// State estimate, shape `(N,)` (a copy).
    #[getter]
    fn x(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        vec1(py, self.kf.x())
    }

    /// State covariance, shape `(N, N)` (a copy, exactly symmetric).
    #[getter(P)]
    #[allow(non_snake_case)]
    fn P(&self, py: Python<'_>) -> PyResult<Py<PyArray2<f64>>> {
        let n = self.kf.n();
        mat2(py, self.kf.p_rows(), n, n)
    }

    /// Gain of the last update, shape `(N, M)` (zero before the first).
    #[getter(K)]
    #[allow(non_snake_case)]
    fn K(&self, py: Python<'_>) -> PyResult<Py<PyArray2<f64>>> {
        mat2(py, self.kf.gain_rows(), self.kf.n(), self.kf.m())
    }

    /// χ² gate threshold on the NIS, or `None`. Settable (see `set_gate`).
    #[getter]
    fn gate(&self) -> Option<f64> {
        self.kf.gate()
    }

    #[setter(gate)]
    fn set_gate_prop(&mut self, threshold: Option<f64>) -> PyResult<()> {
        self.set_gate(threshold)
    }

    /// Sets (or with `None` removes) the innovation gate.
    ///
    /// Arguments:
    ///     threshold: χ² threshold (finite, > 0), e.g. 6.63 for 1 % false rejections at M = 1.
    ///
    /// Raises:
    ///     InvalidParameterError: threshold not finite and > 0.
    #[pyo3(signature = (threshold))]
    fn set_gate(&mut self, threshold: Option<f64>) -> PyResult<()> {
        self.kf.set_gate(threshold).map_err(PyStrutErr)?;
        Ok(())
    }

    /// Replaces the estimate and its covariance (checked as in the constructor).
    ///
    /// Raises:
    ///     ShapeError, NonFiniteError, NotSymmetricError, NotPositiveDefiniteError.
    #[pyo3(signature = (x, P))]
    #[allow(non_snake_case)]
    fn set_state(&mut self, x: &Bound<'_, PyAny>, P: &Bound<'_, PyAny>) -> PyResult<()> {
        let n = self.kf.n();
        let xa = array(x, "x")?;
        let pa = array(P, "P")?;
        self.kf
            .set_state(xa.vector("x", n)?, pa.matrix("P", n, n)?)
            .map_err(PyStrutErr)?;
        Ok(())
    }

    /// Time update `x ← F x (+ B u)`, `P ← F P Fᵀ + Q`.
    ///
    /// Arguments:
    ///     F: transition, `(N, N)`, finite.
    ///     Q: process noise, `(N, N)`, symmetric positive semi-definite.
    ///     B: control matrix `(N, U)` (U = 1…9), together with `u`.
    ///     u: control input `(U,)`.
    ///
    /// Raises:
    ///     ShapeError: wrong shapes. NonFiniteError, NotSymmetricError,
    ///     NotPositiveDefiniteError: bad `F`/`Q`/`B`/`u` (the filter is unchanged).
    ///     InvalidParameterError: only one of `B` and `u` given.
    #[pyo3(signature = (F, Q, B = None, u = None))]
    #[allow(non_snake_case)]
    fn predict(
        &mut self,
        F: &Bound<'_, PyAny>,
        Q: &Bound<'_, PyAny>,
        B: Option<&Bound<'_, PyAny>>,
        u: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let n = self.kf.n();
        if B.is_none() && u.is_none() {
            return self.kf.predict_args(F, Q);
        }
        let f = array(F, "F")?;
        let q = array(Q, "Q")?;
        let (f, q) = (f.matrix("F", n, n)?, q.matrix("Q", n, n)?);
        match (opt_array(B, "B")?, opt_array(u, "u")?) {
            (None, None) => self.kf.predict(f, q).map_err(PyStrutErr)?,
            (Some(b), Some(ua)) => {
                let nu = ua.vector_len("u")?;
                if nu == 0 || nu > MAX_U {
                    return Err(param_err(format!(
                        "u must have 1 to {MAX_U} entries, got {nu}"
                    )));
                }
                let uv = ua.vector("u", nu)?;
                let bm = b.matrix("B", n, nu)?;
                self.kf
                    .predict_with_control(f, q, bm, uv)
                    .map_err(PyStrutErr)?;
            }
            _ => return Err(param_err("B and u must be given together".to_owned())),
        }
        Ok(())
    }

    /// Measurement update `z = H x + v`, `v ~ N(0, R)`, in Joseph form.
    ///
    /// NaN entries of `z` are missing (exact masked update: their rows of `H` and
    /// rows/columns of `R` are ignored, NaN allowed there); an all-NaN `z` leaves the
    /// filter unchanged and returns a zero innovation. `±inf` is an error.
    ///
    /// Arguments:
    ///     z: measurement `(M,)` (or `(M, 1)`; a scalar for M = 1).
    ///     H: measurement matrix `(M, N)`.
    ///     R: measurement noise `(M, M)`, symmetric positive definite.
    ///
    /// Returns:
    ///     The prior `Innovation`.
    ///
    /// Raises:
    ///     ShapeError: wrong shapes, or `z` of another length than the fixed M.
    ///     GatedError: NIS above the gate (filter unchanged).
    ///     NonFiniteError, NotSymmetricError, NotPositiveDefiniteError: bad inputs.
    #[pyo3(signature = (z, H, R))]
    #[allow(non_snake_case)]
    fn update(
        &mut self,
        z: &Bound<'_, PyAny>,
        H: &Bound<'_, PyAny>,
        R: &Bound<'_, PyAny>,
    ) -> PyResult<Innovation> {
        let za = Small::<MAX_M>::read(z, "z")?;
        let m = za.vector_len("z")?;
        self.ensure_m(m)?;
        let inner = self.kf.update_args(za.vector("z", m)?, H, R)?;
        Ok(Innovation { inner })
    }

    /// Stores the model of :meth:`step`: ``F``, ``Q`` of :meth:`predict` and ``H``, ``R`` of
    /// :meth:`update`, checked once here as those two check them (the filter is unchanged).
    /// ``H`` fixes M.
    ///
    /// Arguments:
    ///     F: transition, `(N, N)`, finite.
    ///     Q: process noise, `(N, N)`, symmetric positive semi-definite.
    ///     H: measurement matrix `(M, N)` (or `(N,)` for M = 1), finite.
    ///     R: measurement noise `(M, M)`, symmetric positive definite.
    ///
    /// Raises:
    ///     ShapeError: wrong shapes, or `H` of another M than the fixed one.
    ///     NonFiniteError, NotSymmetricError, NotPositiveDefiniteError: a bad matrix.
    #[pyo3(signature = (F, Q, H, R))]
    #[allow(non_snake_case)]
    fn set_model(
        &mut self,
        F: &Bound<'_, PyAny>,
        Q: &Bound<'_, PyAny>,
        H: &Bound<'_, PyAny>,
        R: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let n = self.kf.n();
        let (f, q, h, r) = (
            array(F, "F")?,
            array(Q, "Q")?,
            array(H, "H")?,
            array(R, "R")?,
        );
        let m = match h.shape.as_slice() {
            [m, c] if *c == n => check_m(*m)?,
            [c] if *c == n => 1,
            _ => return Err(shape_err("H", &format!("(M, {n})"), &h.shape)),
        };
        if self.m_fixed && self.kf.m() != m {
            return Err(shape_err("H", &format!("({}, {n})", self.kf.m()), &h.shape));
        }
        let (f, q, r) = (
            f.matrix("F", n, n)?,
            q.matrix("Q", n, n)?,
            r.matrix("R", m, m)?,
        );
        self.ensure_m(m)?;
        self.kf.set_model(f, q, &h.data, r).map_err(PyStrutErr)?;
        Ok(())
    }

    /// One filter step with the model of :meth:`set_model`: ``predict(F, Q)`` then
    /// ``update(z, H, R)``, the same numbers as those two calls, in one call.
    ///
    /// ``z`` is read as :meth:`update` reads it: NaN entries are missing, an all-NaN ``z``
    /// only predicts (and returns a zero innovation), ``±inf`` is an error. A ``z`` of the
    /// wrong length or type is refused before anything changes; an error of the update
    /// (``NonFiniteError``, ``GatedError``) leaves the prediction applied, as after
    /// ``predict`` then a failed ``update``.
    ///
    /// Arguments:
    ///     z: measurement `(M,)` (or `(M, 1)`; a scalar for M = 1).
    ///
    /// Returns:
    ///     The prior `Innovation` of the update.
    ///
    /// Raises:
    ///     InvalidParameterError: no model set. ShapeError: `z` not of length M.
    ///     TypeError: `z` not numeric. GatedError: NIS above the gate.
    ///     NonFiniteError: `z` holds `±inf`.
    #[pyo3(signature = (z))]
    fn step(&mut self, z: &Bound<'_, PyAny>) -> PyResult<Innovation> {
        if !self.kf.has_model() {
            return Err(param_err(
                "step needs a model: call set_model(F, Q, H, R) first".to_owned(),
            ));
        }
        let za = Small::<MAX_M>::read(z, "z")?;
        let m = self.kf.m();
        // `update`'s check and message (`ensure_m` with M fixed).
        let len = za.vector_len("z")?;
        if len != m {
            return Err(shape_err("z", &format!("({m},)"), &[len]));
        }
        let inner = self.kf.step(za.vector("z", m)?).map_err(PyStrutErr)?;
        Ok(Innovation { inner })
    }

    fn __repr__(&self) -> String {
        format!(
            "KalmanFilter(dim_x={}, dim_z={:?}, x={:?})",
            self.kf.n(),
            self.m_fixed.then(|| self.kf.m()),
            self.kf.x()
        )
    }
}

/// Means `(T, N)` and covariances `(T, N, N)` as NumPy arrays.
type MeansCovs<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray3<f64>>);

/// Per-step outputs of `batch_filter` as NumPy arrays.
type BatchOut<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray3<f64>>,
    Bound<'py, PyArray1<f64>>,
);

/// Runs a Kalman filter over all measurements, as filterpy's `KalmanFilter.batch_filter`.
///
/// Each step predicts with `F`, `Q` and then updates with the row `zs[k]`; NaN entries
/// are missing (masked update) and an all-NaN row is no measurement (filterpy's `None`).
/// Runs in Rust with the GIL released, writing straight into the output arrays.
///
/// Arguments:
///     x0: initial state `(N,)`, N = 1…9.
///     P0: initial covariance `(N, N)`.
///     F: transition `(N, N)`.
///     Q: process noise `(N, N)`.
///     H: measurement matrix `(M, N)` (M = 1…6; `(N,)` for M = 1).
///     R: measurement noise `(M, M)`.
///     zs: measurements `(T, M)` (`(T,)` for M = 1).
///     out: optional preallocated outputs `(xs, Ps)`: C-contiguous, writeable float64
///         arrays of shapes `(T, N)` and `(T, N, N)`, sharing no memory with `zs`.
///         They are filled and returned (no new arrays: for repeated runs of one length,
///         this saves allocating and first-touching ~100 bytes a step). On an error the
///         rows before the failing step are written.
///
/// Returns:
///     `(xs, Ps)`: posterior means `(T, N)` and covariances `(T, N, N)` (the arrays
///     of `out` when given). Without `out`, outputs of at least 1 MiB are views of
///     buffers of the extension's output pool (`xs.base`; `owndata` is False, the
///     arrays are writeable, aligned, C-contiguous float64): once every view of a result
///     is gone, its buffers serve the next call, so a loop that drops each result runs on
///     pages already mapped, as with `out=`. See `output_pool_info`.
///
/// Raises:
///     ShapeError: wrong shapes (`out` included). InvalidParameterError: sizes out of
///     range; `out` not C-contiguous, read-only or overlapping another argument.
///     TypeError: `out` not a tuple of two float64 arrays.
///     StrutError subclasses: a core error, its message prefixed with the failing step.
#[pyfunction]
#[pyo3(signature = (x0, P0, F, Q, H, R, zs, *, out = None))]
#[allow(non_snake_case, clippy::too_many_arguments)]
pub fn batch_filter<'py>(
    py: Python<'py>,
    x0: &Bound<'py, PyAny>,
    P0: &Bound<'py, PyAny>,
    F: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    H: &Bound<'py, PyAny>,
    R: &Bound<'py, PyAny>,
    zs: &Bound<'py, PyAny>,
    out: Option<&Bound<'py, PyAny>>,
) -> PyResult<MeansCovs<'py>> {
    let (xs, ps, _) = batch_impl(py, x0, P0, F, Q, H, R, zs, out, false)?;
    Ok((xs, ps))
}

/// `batch_filter` that also returns each step's log-likelihood.
///
/// `out`, when given, is `(xs, Ps, log_likelihood)` (the last `(T,)`), as for
/// `batch_filter`.
///
/// Returns:
///     `(xs, Ps, log_likelihood)`, the last of shape `(T,)`: `ln N(y; 0, S)` of each
///     step's prior innovation (over the present dimensions), 0 for a step without one.
///
/// Raises:
///     As `batch_filter`.
#[pyfunction]
#[pyo3(signature = (x0, P0, F, Q, H, R, zs, *, out = None))]
#[allow(non_snake_case, clippy::too_many_arguments)]
pub fn batch_filter_ll<'py>(
    py: Python<'py>,
    x0: &Bound<'py, PyAny>,
    P0: &Bound<'py, PyAny>,
    F: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    H: &Bound<'py, PyAny>,
    R: &Bound<'py, PyAny>,
    zs: &Bound<'py, PyAny>,
    out: Option<&Bound<'py, PyAny>>,
) -> PyResult<BatchOut<'py>> {
    let (xs, ps, ll) = batch_impl(py, x0, P0, F, Q, H, R, zs, out, true)?;
    let ll = ll.ok_or_else(|| param_err("internal: log-likelihood not allocated".to_owned()))?;
    Ok((xs, ps, ll))
}

/// Outputs of [`batch_impl`]; the log-likelihood only when asked for.
type BatchArrays<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray3<f64>>,
    Option<Bound<'py, PyArray1<f64>>>,
);

/// Fresh output arrays for `t` steps of an `n`-state filter, **uninitialised**: large ones
/// are views of the extension's output pool ([`crate::pool`], warm pages of dropped results
/// reused), the others `numpy.empty` (not `zeros`: zeroing would write every page once more
/// before the filter writes it). Nothing reads them before the core has written every entry:
/// on an error they are dropped unseen. Made by NumPy (a few µs) rather than by the unsafe
/// `PyArray::new`, so that a failed allocation is Python's `MemoryError`, not a panic.
fn fresh_outputs(py: Python<'_>, t: usize, n: usize, want_ll: bool) -> PyResult<BatchArrays<'_>> {
    let xs = pool::empty(py, &[t, n])?;
    let ps = pool::empty(py, &[t, n, n])?;
    let ll = if want_ll {
        Some(pool::empty(py, &[t])?)
    } else {
        None
    };
    Ok((xs, ps, ll))
}

/// One array of `out=`: a C-contiguous, writeable float64 array of shape `shape`.
fn out_array<'py, D: numpy::ndarray::Dimension>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    shape: &[usize],
) -> PyResult<Bound<'py, numpy::PyArray<f64, D>>> {
    let Ok(a) = obj.cast::<PyArrayDyn<f64>>() else {
        return Err(pyo3::exceptions::PyTypeError::new_err(format!(
            "{name} must be a float64 numpy array, got {}",
            obj.get_type()
                .name()
                .map_or_else(|_| "an object".to_owned(), |n| n.to_string())
        )));
    };
    if a.shape() != shape {
        return Err(shape_err(name, &crate::error::fmt_shape(shape), a.shape()));
    }
    if !a.is_c_contiguous() {
        return Err(param_err(format!("{name} must be C-contiguous")));
    }
    a.cast::<numpy::PyArray<f64, D>>()
        .cloned()
        .map_err(|_| shape_err(name, &crate::error::fmt_shape(shape), a.shape()))
}

/// The caller's `out=` tuple: `(xs, Ps)`, or `(xs, Ps, log_likelihood)` when `want_ll`.
fn given_outputs<'py>(
    out: &Bound<'py, PyAny>,
    t: usize,
    n: usize,
    want_ll: bool,
) -> PyResult<BatchArrays<'py>> {
    let want = if want_ll { 3 } else { 2 };
    let items: Vec<Bound<'py, PyAny>> = match out.cast::<pyo3::types::PyTuple>() {
        Ok(tuple) if tuple.len() == want => tuple.iter().collect(),
        _ => {
            return Err(pyo3::exceptions::PyTypeError::new_err(format!(
                "out must be a tuple of {want} arrays ({})",
                if want_ll {
                    "xs, Ps, log_likelihood"
                } else {
                    "xs, Ps"
                }
            )));
        }
    };
    let xs = out_array(&items[0], "out[0] (xs)", &[t, n])?;
    let ps = out_array(&items[1], "out[1] (Ps)", &[t, n, n])?;
    let ll = if want_ll {
        Some(out_array(&items[2], "out[2] (log_likelihood)", &[t])?)
    } else {
        None
    };
    Ok((xs, ps, ll))
}

/// `readwrite` that names the array when it is read-only or aliases another argument.
fn writable<'py, D: numpy::ndarray::Dimension>(
    a: &Bound<'py, numpy::PyArray<f64, D>>,
    name: &str,
) -> PyResult<numpy::PyReadwriteArray<'py, f64, D>> {
    a.try_readwrite().map_err(|e| {
        param_err(format!(
            "{name} must be writeable and share no memory with another argument ({e})"
        ))
    })
}

/// Calls `f` with the data and shape of `obj` as a row-major float64 slice: borrowed from a
/// C-contiguous float64 array (no copy), else converted by [`array`]. (C-contiguous, not
/// just contiguous: rust-numpy's `as_slice` also hands out a Fortran-ordered array's
/// memory, which read as rows would be the transpose.)
fn with_f64_slice<R>(
    obj: &Bound<'_, PyAny>,
    name: &str,
    f: impl FnOnce(&[f64], &[usize]) -> PyResult<R>,
) -> PyResult<R> {
    if let Ok(a) = obj.cast::<PyArrayDyn<f64>>()
        && a.is_c_contiguous()
        && let Ok(ro) = a.try_readonly()
        && let Ok(data) = ro.as_slice()
    {
        return f(data, ro.shape());
    }
    let a = array(obj, name)?;
    f(&a.data, &a.shape)
}

#[allow(non_snake_case, clippy::too_many_arguments)]
fn batch_impl<'py>(
    py: Python<'py>,
    x0: &Bound<'py, PyAny>,
    P0: &Bound<'py, PyAny>,
    F: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    H: &Bound<'py, PyAny>,
    R: &Bound<'py, PyAny>,
    zs: &Bound<'py, PyAny>,
    out: Option<&Bound<'py, PyAny>>,
    want_ll: bool,
) -> PyResult<BatchArrays<'py>> {
    let x = array(x0, "x0")?;
    let n = check_n(x.vector_len("x0")?)?;
    let p = array(P0, "P0")?;
    let f = array(F, "F")?;
    let q = array(Q, "Q")?;
    let h = array(H, "H")?;
    let m = match h.shape.as_slice() {
        [m, c] if *c == n => check_m(*m)?,
        [c] if *c == n => 1,
        _ => return Err(shape_err("H", &format!("(M, {n})"), &h.shape)),
    };
    let r = array(R, "R")?;
    let (x, p, f, q, h, r) = (
        x.vector("x0", n)?,
        p.matrix("P0", n, n)?,
        f.matrix("F", n, n)?,
        q.matrix("Q", n, n)?,
        h.data.as_slice(),
        r.matrix("R", m, m)?,
    );
    with_f64_slice(zs, "zs", |zdata, zshape| {
        let t = match zshape {
            [t, c] if *c == m => *t,
            [t] if m == 1 => *t,
            _ => return Err(shape_err("zs", &format!("(T, {m})"), zshape)),
        };
        t.checked_mul(n * n)
            .ok_or_else(|| param_err("zs is too long".to_owned()))?;
        // The outputs are NumPy arrays from the start; the core writes into their buffers.
        let (xs, ps, ll) = match out {
            Some(o) if !o.is_none() => given_outputs(o, t, n, want_ll)?,
            _ => fresh_outputs(py, t, n, want_ll)?,
        };
        {
            let mut xw = writable(&xs, "out[0] (xs)")?;
            let mut pw = writable(&ps, "out[1] (Ps)")?;
            let mut lw = ll
                .as_ref()
                .map(|a| writable(a, "out[2] (log_likelihood)"))
                .transpose()?;
            let mut out = BatchOutput {
                xs: xw.as_slice_mut()?,
                ps: pw.as_slice_mut()?,
                // Empty: not wanted (the core then does not store it).
                log_likelihood: match lw.as_mut() {
                    Some(l) => l.as_slice_mut()?,
                    None => &mut [],
                },
            };
            py.detach(|| -> Result<(), StepError> {
                if m == 1 {
                    with_n!(n, |N| {
                        let mut kf = CoreKf::<f64, N, 1>::new(svec(x), smat(p))
                            .map_err(|error| StepError { step: None, error })?;
                        batch::batch_filter_scalar(
                            &mut kf, &smat(f), &smat(q), &smat(h), r[0], zdata, &mut out,
                        )
                    }, _ => Err(StepError { step: None, error: Error::InvalidParameter { what: "N" } }))
                } else {
                    with_nm!(n, m, |N, M| {
                        let mut kf = CoreKf::<f64, N, M>::new(svec(x), smat(p))
                            .map_err(|error| StepError { step: None, error })?;
                        batch::batch_filter(
                            &mut kf, &smat(f), &smat(q), &smat(h), &smat(r), zdata, &mut out,
                        )
                    }, _ => Err(StepError { step: None, error: Error::InvalidParameter { what: "sizes" } }))
                }
            })
            .map_err(PyStrutErr)?;
        }
        Ok((xs, ps, ll))
    })
}

/// Transition/noise matrices given once `(N, N)` or per step `(T, N, N)`.
fn per_step<const N: usize>(a: &Arr, name: &str, t: usize) -> PyResult<Vec<SMatrix<f64, N, N>>> {
    match a.shape.as_slice() {
        [] | [_] | [_, _] => Ok(vec![smat(a.matrix(name, N, N)?)]),
        [k, _, _] => {
            a.stack(name, N, N)?;
            if *k != t {
                return Err(shape_err(
                    name,
                    &format!("({N}, {N}) or ({t}, {N}, {N})"),
                    &a.shape,
                ));
            }
            Ok(a.data.chunks_exact(N * N).map(smat).collect())
        }
        _ => Err(shape_err(
            name,
            &format!("({N}, {N}) or ({t}, {N}, {N})"),
            &a.shape,
        )),
    }
}

/// Rauch–Tung–Striebel smoothing of filtered estimates, as filterpy's `rts_smoother`.
///
/// The priors `F x_k`, `F P_k Fᵀ + Q` are recomputed from the posteriors by the core's
/// predict step; the backward pass is `strut_kf::filter::smoother::rts_smooth` (Cholesky solve,
/// no inverse).
///
/// Arguments:
///     xs: filtered means `(T, N)`.
///     Ps: filtered covariances `(T, N, N)`.
///     Fs: transition `(N, N)` for every step, or `(T, N, N)` with `Fs[k]` the
///         transition from step `k` to `k + 1` (filterpy 2.0's indexing; the last one is
///         unused).
///     Qs: process noise, `(N, N)` or `(T, N, N)`, indexed as `Fs`.
///
/// Returns:
///     `(xs_smooth, Ps_smooth)` of the shapes of `xs`, `Ps`.
///
/// Raises:
///     ShapeError: wrong shapes. NotPositiveDefiniteError: a prior covariance is singular.
///     NonFiniteError, NotSymmetricError: bad inputs.
#[pyfunction]
#[pyo3(signature = (xs, Ps, Fs, Qs))]
#[allow(non_snake_case)]
pub fn rts_smooth<'py>(
    py: Python<'py>,
    xs: &Bound<'py, PyAny>,
    Ps: &Bound<'py, PyAny>,
    Fs: &Bound<'py, PyAny>,
    Qs: &Bound<'py, PyAny>,
) -> PyResult<MeansCovs<'py>> {
    let x = array(xs, "xs")?;
    let (t, n) = match x.shape.as_slice() {
        [t, n] => (*t, check_n(*n)?),
        _ => return Err(shape_err("xs", "(T, N)", &x.shape)),
    };
    let p = array(Ps, "Ps")?;
    if p.stack("Ps", n, n)? != t {
        return Err(shape_err("Ps", &format!("({t}, {n}, {n})"), &p.shape));
    }
    let f = array(Fs, "Fs")?;
    let q = array(Qs, "Qs")?;
    let (xd, pd) = (x.data, p.data);
    let (xo, po) = with_n!(n, |N| {
        let fs = per_step::<N>(&f, "Fs", t)?;
        let qs = per_step::<N>(&q, "Qs", t)?;
        let x_post: Vec<SVector<f64, N>> = xd.chunks_exact(N).map(svec).collect();
        let p_post: Vec<SMatrix<f64, N, N>> = pd.chunks_exact(N * N).map(smat).collect();
        let (x_s, p_s) = py.detach(|| -> Result<_, StepError> {
            let mut x_s = vec![SVector::<f64, N>::zeros(); t];
            let mut p_s = vec![SMatrix::<f64, N, N>::zeros(); t];
            batch::rts_smooth_posteriors(&x_post, &p_post, &fs, &qs, &mut x_s, &mut p_s)?;
            Ok((x_s, p_s))
        })
        .map_err(PyStrutErr)?;
        let mut xo = vec![0.0; t * N];
        let mut po = vec![0.0; t * N * N];
        for (k, (xk, pk)) in x_s.iter().zip(&p_s).enumerate() {
            xo[k * N..(k + 1) * N].copy_from_slice(xk.as_slice());
            rows_of(pk, &mut po[k * N * N..(k + 1) * N * N]);
        }
        (xo, po)
    }, _ => return Err(param_err(format!("unsupported N = {n}"))));
    let xo = Array2::from_shape_vec((t, n), xo).map_err(|e| param_err(e.to_string()))?;
    let po = Array3::from_shape_vec((t, n, n), po).map_err(|e| param_err(e.to_string()))?;
    Ok((xo.into_pyarray(py), po.into_pyarray(py)))
}

/// Gain `(N, M)` and covariance `(N, N)`.
type GainCov = (Py<PyArray2<f64>>, Py<PyArray2<f64>>);

/// Steady-state Kalman gain by the core's DARE solver (doubling + Riccati recursion).
///
/// Arguments:
///     F, Q: `(N, N)` transition and process noise.
///     H, R: `(M, N)` measurement matrix and `(M, M)` noise.
///     max_iter: recursion-step limit.
///     tol: relative convergence tolerance (default 100 ε).
///
/// Returns:
///     `(K, P)`: gain `(N, M)` and steady-state prior covariance `(N, N)`.
///
/// Raises:
///     NoConvergenceError: the model is not detectable/stabilisable enough.
///     ShapeError, NonFiniteError, NotSymmetricError, NotPositiveDefiniteError,
///     InvalidParameterError.
#[pyfunction]
#[pyo3(signature = (F, Q, H, R, max_iter = 100_000, tol = None))]
#[allow(non_snake_case)]
pub fn steady_state_gain<'py>(
    py: Python<'py>,
    F: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    H: &Bound<'py, PyAny>,
    R: &Bound<'py, PyAny>,
    max_iter: usize,
    tol: Option<f64>,
) -> PyResult<GainCov> {
    let f = array(F, "F")?;
    let n = check_n(f.square("F")?)?;
    let h = array(H, "H")?;
    let m = match h.shape.as_slice() {
        [m, c] if *c == n => check_m(*m)?,
        [c] if *c == n => 1,
        _ => return Err(shape_err("H", &format!("(M, {n})"), &h.shape)),
    };
    let q = array(Q, "Q")?;
    let r = array(R, "R")?;
    let tol = tol.unwrap_or(100.0 * f64::EPSILON);
    let (fd, qd, hd, rd) = (
        f.matrix("F", n, n)?,
        q.matrix("Q", n, n)?,
        h.data.as_slice(),
        r.matrix("R", m, m)?,
    );
    with_nm!(n, m, |N, M| {
        let (p, k) = steady_state::solve_dare::<f64, N, M>(
            &smat(fd), &smat(qd), &smat(hd), &smat(rd), max_iter, tol,
        )
        .map_err(PyStrutErr)?;
        let mut kr = vec![0.0; N * M];
        rows_of(&k, &mut kr);
        let mut pr = vec![0.0; N * N];
        rows_of(&p, &mut pr);
        Ok((mat2(py, kr, N, M)?, mat2(py, pr, N, N)?))
    }, _ => Err(param_err(format!("unsupported sizes N = {n}, M = {m}"))))
}

/// The states `(T, K, N)` of every filter after every step and the final covariances
/// `(K, N, N)` of [`batch_filter_many`].
type ManyOut<'py> = (Bound<'py, PyArray3<f64>>, Bound<'py, PyArray3<f64>>);

/// K independent filters of one model run together by the core's filter bank.
///
/// Each filter has `batch_filter`'s semantics (predict, then update with its column
/// of `zs`); the bank stores them as a structure of arrays, vectorised across filters, and
/// splits them over `threads` threads with the GIL released (Monte-Carlo runs, the six
/// struts of a hexapod).
///
/// Arguments:
///     x0: initial means `(K, N)`, or `(N,)` for all.
///     P0: initial covariances `(K, N, N)`, or `(N, N)` for all.
///     F: transition `(N, N)`.
///     Q: process noise `(N, N)`.
///     H: a unit row `(1, N)` or `(N,)`: the bank measures one state directly.
///     R: measurement variance, a scalar for all or `(K,)`.
///     zs: measurements `(T, K)`; NaN = no measurement for that filter at that step.
///     threads: worker threads (>= 1).
///
/// Returns:
///     `(xs, Ps)`: the means `(T, K, N)` after every step and the final covariances
///     `(K, N, N)`. `xs`, when at least 1 MiB, is a view of an output-pool buffer, as
///     for `batch_filter`.
///
/// Raises:
///     ShapeError: wrong shapes. InvalidParameterError: H not a unit row, threads < 1, N
///     outside 1..9. NonFiniteError, NotPositiveDefiniteError, NotSymmetricError: bad inputs.
#[pyfunction]
#[pyo3(signature = (x0, P0, F, Q, H, R, zs, threads = 2))]
// `float_cmp`: a unit row is exactly ones and zeros, nothing in between.
#[allow(non_snake_case, clippy::too_many_arguments, clippy::float_cmp)]
pub fn batch_filter_many<'py>(
    py: Python<'py>,
    x0: &Bound<'py, PyAny>,
    P0: &Bound<'py, PyAny>,
    F: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    H: &Bound<'py, PyAny>,
    R: &Bound<'py, PyAny>,
    zs: &Bound<'py, PyAny>,
    threads: usize,
) -> PyResult<ManyOut<'py>> {
    let f = array(F, "F")?;
    let n = check_n(f.square("F")?)?;
    let q = array(Q, "Q")?;
    let q = q.matrix("Q", n, n)?.to_vec();
    let f = f.matrix("F", n, n)?.to_vec();
    let h = array(H, "H")?;
    let h = match h.shape.as_slice() {
        [c] | [1, c] if *c == n => h.data.clone(),
        _ => return Err(shape_err("H", &format!("(1, {n})"), &h.shape)),
    };
    let index = match h.iter().position(|&v| v == 1.0) {
        Some(i)
            if h.iter()
                .enumerate()
                .all(|(j, &v)| v == if j == i { 1.0 } else { 0.0 }) =>
        {
            i
        }
        _ => {
            return Err(param_err(
                "batch_filter_many needs H to be a unit row e_i (one state measured directly)"
                    .to_owned(),
            ));
        }
    };
    if threads == 0 {
        return Err(param_err("threads must be >= 1".to_owned()));
    }
    let z = array(zs, "zs")?;
    let (t, k) = match z.shape.as_slice() {
        [t, k] if *k > 0 => (*t, *k),
        _ => return Err(shape_err("zs", "(T, K)", &z.shape)),
    };
    let x = array(x0, "x0")?;
    let x = match x.shape.as_slice() {
        [a] if *a == n => x.data.clone(),
        [a, b] if *a == k && *b == n => x.data.clone(),
        _ => return Err(shape_err("x0", &format!("({k}, {n}) or ({n},)"), &x.shape)),
    };
    let p = array(P0, "P0")?;
    let p = match p.shape.as_slice() {
        [a, b] if *a == n && *b == n => p.data.clone(),
        [c, a, b] if *c == k && *a == n && *b == n => p.data.clone(),
        _ => {
            return Err(shape_err(
                "P0",
                &format!("({k}, {n}, {n}) or ({n}, {n})"),
                &p.shape,
            ));
        }
    };
    let r = array(R, "R")?;
    let r = match r.shape.as_slice() {
        [] | [1] => r.data.clone(),
        [a] if *a == k => r.data.clone(),
        _ => return Err(shape_err("R", &format!("() or ({k},)"), &r.shape)),
    };
    t.checked_mul(k)
        .and_then(|v| v.checked_mul(n))
        .ok_or_else(|| param_err("zs is too long".to_owned()))?;
    // Every entry of `xs` is written by the bank (each step's row of every filter), so it may
    // come from the output pool uninitialised; `ps` is small and zeroed (a filter the bank
    // could not report keeps zeros).
    let xs = pool::empty::<numpy::Ix3>(py, &[t, k, n])?;
    let ps = PyArray3::<f64>::zeros(py, [k, n, n], false);
    {
        let (mut xw, mut pw) = (xs.readwrite(), ps.readwrite());
        let (xo, po) = (xw.as_slice_mut()?, pw.as_slice_mut()?);
        let zdata = &z.data;
        py.detach(|| -> Result<(), Error> {
            with_n!(n, |N| {
                let x0s: Vec<SVector<f64, N>> = x.chunks_exact(N).map(svec).collect();
                let p0s: Vec<SMatrix<f64, N, N>> = p.chunks_exact(N * N).map(smat).collect();
                let mut bank = strut_kf::filter::bank::FilterBank::<f64, N>::new(k, &x0s, &p0s)?;
                bank.run_parallel(&smat(&f), &smat(&q), index, zdata, &r, xo, threads)?;
                for (j, out) in po.chunks_exact_mut(N * N).enumerate() {
                    if let Some(pk) = bank.p(j) {
                        // Row-major for NumPy.
                        for a in 0..N {
                            for b in 0..N {
                                out[a * N + b] = pk[(a, b)];
                            }
                        }
                    }
                }
                Ok(())
            }, _ => Err(Error::InvalidParameter { what: "N" }))
        })
        .map_err(PyStrutErr)?;
    }
    Ok((xs, ps))
}
