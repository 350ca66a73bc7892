//! Hexapod kinematics (`strut_kf::hexapod`): the `Hexapod` class.
//!
//! Arrays are copied out of NumPy, checked for shape, turned into core poses (row by row,
//! an error names its row), and the batch work runs with the GIL released.

use nalgebra::Matrix6;
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use strut_kf::hexapod::{self, FkOptions, Pose, Preset};

use crate::convert::{Arr, array, rows_of, smat};
use crate::error::{PyStrutErr, at_row, param_err, shape_err};

type F64Array1<'py> = Bound<'py, PyArray1<f64>>;
type F64Array2<'py> = Bound<'py, PyArray2<f64>>;
type I64Array1<'py> = Bound<'py, PyArray1<i64>>;

/// `(n, cols)` array from row-major data.
fn np_rows(py: Python<'_>, cols: usize, data: Vec<f64>) -> PyResult<F64Array2<'_>> {
    Array2::from_shape_vec((data.len() / cols, cols), data)
        .map(|a| a.into_pyarray(py))
        .map_err(|e| param_err(e.to_string()))
}

fn np_mat6<'py>(py: Python<'py>, m: &Matrix6<f64>) -> PyResult<F64Array2<'py>> {
    let mut v = vec![0.0; 36];
    rows_of(m, &mut v);
    np_rows(py, 6, v)
}

/// Requires shape `(n, cols)`; returns `n`.
fn rows(a: &Arr, name: &str, cols: usize) -> PyResult<usize> {
    match a.shape.as_slice() {
        [n, c] if *c == cols => Ok(*n),
        _ => Err(shape_err(name, &format!("(n, {cols})"), &a.shape)),
    }
}

fn fixed<const N: usize>(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<[f64; N]> {
    let a = array(obj, name)?;
    let v = a.vector(name, N)?;
    Ok(core::array::from_fn(|i| v[i]))
}

/// A pose from `position` (3,) and `quat` (4,) arguments.
fn pose_arg(position: &Bound<'_, PyAny>, quat: &Bound<'_, PyAny>) -> PyResult<Pose<f64>> {
    Pose::new(fixed(position, "position")?, fixed(quat, "quat")?).map_err(|e| PyStrutErr(e).into())
}

/// The six joints of one side from a `(6, 3)` argument.
fn joints(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<[[f64; 3]; 6]> {
    let a = array(obj, name)?;
    let v = a.matrix(name, 6, 3)?;
    Ok(core::array::from_fn(|i| {
        [v[3 * i], v[3 * i + 1], v[3 * i + 2]]
    }))
}

/// A six-strut (Gough–Stewart) hexapod: kinematics and pose uncertainty
/// (`strut_kf::hexapod`).
///
/// Frames and units: base joints `b_i` in the base frame, platform joints `a_i` in the
/// platform frame, both in m; leg `i` joins `b_i` to `a_i`. A pose is the platform
/// origin's position (m, base frame) and a unit quaternion `[x, y, z, w]` (ROS / Foxglove
/// order) that rotates platform vectors into the base frame; its norm must be within 1e-5
/// of one. Leg length `l_i = |t + R a_i - b_i|`.
///
/// Arguments:
///     base_joints_m: `(6, 3)` base joints, m.
///     platform_joints_m: `(6, 3)` platform joints, m.
///
/// Raises:
///     ShapeError: an argument is not `(6, 3)`.
///     NonFiniteError: a joint holds NaN or infinity.
///     InvalidParameterError: two joints of one side coincide, or three base joints are
///         collinear (coplanar joints are fine).
///     ArchitecturallySingularError: the design is singular at every probe pose.
#[pyclass(name = "Hexapod", module = "strut_kf._native", frozen)]
pub struct Hexapod {
    inner: hexapod::Hexapod<f64>,
    preset: Option<&'static Preset>,
}

impl Hexapod {
    /// The class around a core kinematics object (a run's geometry).
    pub(crate) fn from_core(inner: &hexapod::Hexapod<f64>) -> Self {
        Self {
            inner: *inner,
            preset: None,
        }
    }
}

#[pymethods]
impl Hexapod {
    #[new]
    #[pyo3(signature = (base_joints_m, platform_joints_m),
           text_signature = "(base_joints_m, platform_joints_m)")]
    fn new(
        base_joints_m: &Bound<'_, PyAny>,
        platform_joints_m: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let base = joints(base_joints_m, "base_joints_m")?;
        let platform = joints(platform_joints_m, "platform_joints_m")?;
        Ok(Self {
            inner: hexapod::Hexapod::new(&base, &platform).map_err(PyStrutErr)?,
            preset: None,
        })
    }

    /// A published or reference design by name (see `preset_names`):
    /// `"gough_stewart_6_6"` (project-defined 6-6 machine-tool layout), `"rubin_camera"`
    /// and `"rubin_m2"` (Rubin Observatory hexapods, lsst-ts/ts_mthexapod constants).
    ///
    /// Raises:
    ///     InvalidParameterError: unknown name (the message lists the known ones).
    #[staticmethod]
    #[pyo3(text_signature = "(name)")]
    fn preset(name: &str) -> PyResult<Self> {
        let Some(p) = hexapod::preset(name) else {
            return Err(param_err(format!(
                "unknown hexapod preset {name:?}; known: {}",
                Self::preset_names().join(", ")
            )));
        };
        Ok(Self {
            inner: hexapod::Hexapod::from_preset(p).map_err(PyStrutErr)?,
            preset: Some(p),
        })
    }

    /// Names accepted by `preset`.
    #[staticmethod]
    #[pyo3(text_signature = "()")]
    fn preset_names() -> Vec<&'static str> {
        hexapod::PRESETS.iter().map(|p| p.name).collect()
    }

    /// Base joints, `(6, 3)`, m, base frame.
    #[getter]
    fn base_joints_m<'py>(&self, py: Python<'py>) -> PyResult<F64Array2<'py>> {
        np_rows(py, 3, self.inner.base_joints_m().concat())
    }

    /// Platform joints, `(6, 3)`, m, platform frame.
    #[getter]
    fn platform_joints_m<'py>(&self, py: Python<'py>) -> PyResult<F64Array2<'py>> {
        np_rows(py, 3, self.inner.platform_joints_m().concat())
    }

    /// Preset name, or `None` for a hexapod built from joints.
    #[getter]
    fn name(&self) -> Option<&'static str> {
        self.preset.map(|p| p.name)
    }

    /// Where the preset's numbers come from, or `None`.
    #[getter]
    fn source(&self) -> Option<&'static str> {
        self.preset.map(|p| p.source)
    }

    /// The preset's home pose `(position (3,), quat (4,))`, or `None`.
    #[getter]
    fn home<'py>(&self, py: Python<'py>) -> Option<(F64Array1<'py>, F64Array1<'py>)> {
        self.preset.map(|p| {
            (
                Array1::from(p.home_position_m.to_vec()).into_pyarray(py),
                Array1::from(p.home_quat_xyzw.to_vec()).into_pyarray(py),
            )
        })
    }

    /// The preset's allowed length of each leg, `(6, 2)` as `[min, max]` in m (home
    /// length plus the strut stroke), or `None`.
    #[getter]
    fn leg_range_m<'py>(&self, py: Python<'py>) -> PyResult<Option<F64Array2<'py>>> {
        let Some(p) = self.preset else {
            return Ok(None);
        };
        let r = p.leg_range_m::<f64>().map_err(PyStrutErr)?;
        np_rows(py, 2, r.concat()).map(Some)
    }

    /// Inverse kinematics of `n` poses.
    ///
    /// Arguments:
    ///     positions: `(n, 3)` platform-origin positions, m, base frame.
    ///     quats: `(n, 4)` orientations `[x, y, z, w]`.
    ///
    /// Returns:
    ///     `(n, 6)` leg lengths, m.
    ///
    /// Raises:
    ///     ShapeError: wrong shapes. NonFiniteError / InvalidParameterError: a row holds NaN,
    ///     a non-unit quaternion or puts a platform joint on its base joint (the message
    ///     starts with `row k:`).
    #[pyo3(text_signature = "($self, positions, quats)")]
    fn leg_lengths<'py>(
        &self,
        py: Python<'py>,
        positions: &Bound<'py, PyAny>,
        quats: &Bound<'py, PyAny>,
    ) -> PyResult<F64Array2<'py>> {
        let p = array(positions, "positions")?;
        let q = array(quats, "quats")?;
        let n = rows(&p, "positions", 3)?;
        if rows(&q, "quats", 4)? != n {
            return Err(shape_err("quats", &format!("({n}, 4)"), &q.shape));
        }
        let hex = self.inner;
        let out = py.detach(move || -> Result<Vec<f64>, (usize, strut_kf::Error)> {
            let mut out = Vec::with_capacity(6 * n);
            for k in 0..n {
                let t = [p.data[3 * k], p.data[3 * k + 1], p.data[3 * k + 2]];
                let qk = [
                    q.data[4 * k],
                    q.data[4 * k + 1],
                    q.data[4 * k + 2],
                    q.data[4 * k + 3],
                ];
                let l = Pose::new(t, qk)
                    .and_then(|pose| hex.leg_lengths(&pose))
                    .map_err(|e| (k, e))?;
                out.extend_from_slice(&l);
            }
            Ok(out)
        });
        np_rows(py, 6, out.map_err(|(k, e)| at_row(k, &e))?)
    }

    /// Leg length rates `(6,)`, m/s, at one pose under a twist: `velocity` (3,) of the
    /// platform origin, m/s, and `angular_velocity` (3,), rad/s, both in the base frame
    /// (`l̇_i = u_i · (v + ω × R a_i)`).
    #[pyo3(text_signature = "($self, position, quat, velocity, angular_velocity)")]
    fn length_rates<'py>(
        &self,
        py: Python<'py>,
        position: &Bound<'py, PyAny>,
        quat: &Bound<'py, PyAny>,
        velocity: &Bound<'py, PyAny>,
        angular_velocity: &Bound<'py, PyAny>,
    ) -> PyResult<F64Array1<'py>> {
        let pose = pose_arg(position, quat)?;
        let v = fixed(velocity, "velocity")?;
        let w = fixed(angular_velocity, "angular_velocity")?;
        let r = self.inner.length_rates(&pose, &v, &w).map_err(PyStrutErr)?;
        Ok(Array1::from(r.to_vec()).into_pyarray(py))
    }

    /// Forward kinematics of `n` rows of leg lengths: damped Newton with the rotation
    /// updated on SO(3). Row 0 starts from the guess, every later row from the solution of
    /// the last row that succeeded.
    ///
    /// Arguments:
    ///     lengths: `(n, 6)` leg lengths, m.
    ///     guess_position: `(3,)` starting position, m.
    ///     guess_quat: `(4,)` starting orientation `[x, y, z, w]`.
    ///     strict: raise at the first failed row instead of filling it with NaN.
    ///     tolerance_m: largest leg residual accepted, m (default 1e-12).
    ///     max_iterations: iteration limit per row (default 50).
    ///
    /// Returns:
    ///     `(positions (n, 3), quats (n, 4), iterations (n,))`; a failed row holds NaN and
    ///     iteration count -1.
    ///
    /// Raises:
    ///     ShapeError: wrong shapes. With `strict=True`: `NoConvergenceError`,
    ///     `SingularJacobianError`, `NonFiniteError`, `InvalidParameterError` whose
    ///     message starts with `row k:`.
    #[pyo3(signature = (lengths, guess_position, guess_quat, *, strict = false,
                        tolerance_m = None, max_iterations = None),
           text_signature = "($self, lengths, guess_position, guess_quat, *, strict=False, \
                             tolerance_m=None, max_iterations=None)")]
    #[allow(clippy::too_many_arguments)]
    fn forward<'py>(
        &self,
        py: Python<'py>,
        lengths: &Bound<'py, PyAny>,
        guess_position: &Bound<'py, PyAny>,
        guess_quat: &Bound<'py, PyAny>,
        strict: bool,
        tolerance_m: Option<f64>,
        max_iterations: Option<usize>,
    ) -> PyResult<(F64Array2<'py>, F64Array2<'py>, I64Array1<'py>)> {
        let l = array(lengths, "lengths")?;
        let n = rows(&l, "lengths", 6)?;
        let guess = Pose::new(
            fixed(guess_position, "guess_position")?,
            fixed(guess_quat, "guess_quat")?,
        )
        .map_err(PyStrutErr)?;
        let mut opts = FkOptions::default();
        if let Some(t) = tolerance_m {
            opts.tolerance_m = t;
        }
        if let Some(m) = max_iterations {
            opts.max_iterations = m;
        }
        let hex = self.inner;
        let results = py.detach(move || {
            let rows: Vec<[f64; 6]> = l
                .data
                .chunks_exact(6)
                .map(|r| core::array::from_fn(|i| r[i]))
                .collect();
            let mut out = vec![Err(strut_kf::Error::InvalidTimeStep); n];
            hex.forward_track(&rows, &guess, &opts, &mut out)
                .map(|()| out)
        });
        let results = results.map_err(PyStrutErr)?;
        let mut pos = Vec::with_capacity(3 * n);
        let mut quat = Vec::with_capacity(4 * n);
        let mut iters = Vec::with_capacity(n);
        for (k, r) in results.iter().enumerate() {
            match r {
                Ok(sol) => {
                    pos.extend_from_slice(&sol.pose.position_m());
                    quat.extend_from_slice(&sol.pose.quat_xyzw());
                    iters.push(sol.iterations as i64);
                }
                Err(e) if strict => return Err(at_row(k, e)),
                Err(_) => {
                    pos.extend_from_slice(&[f64::NAN; 3]);
                    quat.extend_from_slice(&[f64::NAN; 4]);
                    iters.push(-1);
                }
            }
        }
        Ok((
            np_rows(py, 3, pos)?,
            np_rows(py, 4, quat)?,
            Array1::from(iters).into_pyarray(py),
        ))
    }

    /// The `(6, 6)` Jacobian of the leg lengths w.r.t. `[position (m), small rotation
    /// (rad)]`, both in the base frame; row `i` is `[u_i, (R a_i) × u_i]`.
    #[pyo3(text_signature = "($self, position, quat)")]
    fn jacobian<'py>(
        &self,
        py: Python<'py>,
        position: &Bound<'py, PyAny>,
        quat: &Bound<'py, PyAny>,
    ) -> PyResult<F64Array2<'py>> {
        let j = self
            .inner
            .jacobian(&pose_arg(position, quat)?)
            .map_err(PyStrutErr)?;
        np_mat6(py, &j)
    }

    /// Condition number of the Jacobian at a pose (largest over smallest singular value;
    /// `inf` when singular).
    #[pyo3(text_signature = "($self, position, quat)")]
    fn condition_number(
        &self,
        position: &Bound<'_, PyAny>,
        quat: &Bound<'_, PyAny>,
    ) -> PyResult<f64> {
        Ok(self
            .inner
            .condition_number(&pose_arg(position, quat)?)
            .map_err(PyStrutErr)?)
    }

    /// Pose covariance `J⁻¹ Σ_L J⁻ᵀ` `(6, 6)` at a pose.
    ///
    /// Arguments:
    ///     position: `(3,)` m. quat: `(4,)` `[x, y, z, w]`.
    ///     leg_cov: legs' covariance, m²: `(6,)` variances of independent legs or a full
    ///         symmetric `(6, 6)` matrix.
    ///
    /// Returns:
    ///     `(6, 6)` ordered `[x, y, z, θx, θy, θz]`: position in m, rotation vector in
    ///     rad, both in the base frame.
    ///
    /// Raises:
    ///     ShapeError, NonFiniteError, NotSymmetricError, NotPositiveDefiniteError (a negative
    ///     variance), SingularJacobianError.
    #[pyo3(text_signature = "($self, position, quat, leg_cov)")]
    fn pose_covariance<'py>(
        &self,
        py: Python<'py>,
        position: &Bound<'py, PyAny>,
        quat: &Bound<'py, PyAny>,
        leg_cov: &Bound<'py, PyAny>,
    ) -> PyResult<F64Array2<'py>> {
        let pose = pose_arg(position, quat)?;
        let c = array(leg_cov, "leg_cov")?;
        let sigma = match c.shape.as_slice() {
            [6] => Matrix6::from_diagonal(&nalgebra::Vector6::from_column_slice(&c.data)),
            [6, 6] => smat::<6, 6>(&c.data),
            _ => return Err(shape_err("leg_cov", "(6,) or (6, 6)", &c.shape)),
        };
        let s = self
            .inner
            .pose_covariance(&pose, &sigma)
            .map_err(PyStrutErr)?;
        np_mat6(py, &s)
    }

    fn __repr__(&self) -> String {
        match self.preset {
            Some(p) => format!("Hexapod.preset({:?})", p.name),
            None => "Hexapod(<custom joints>)".to_owned(),
        }
    }
}
