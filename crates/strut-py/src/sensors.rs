//! The accelerometer error model (`strut_kf::sensor::accel`), the quantisers (`strut_kf::sensor::quantisers`),
//! integration (`strut_kf::sensor::integrate`) and calibration (`strut_kf::sensor::calibrate`).

use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use strut_kf::sensor::accel::{self, AccelNoise, AxisConditions};
use strut_kf::sensor::calibrate::{self, Segment, StaticDetector};
use strut_kf::sensor::integrate::{self, Grid, Rule};
use strut_kf::sensor::quantisers;

use crate::convert::{array, opt_array};
use crate::error::{PyStrutErr, param_err, shape_err};

type F64Array<'py> = Bound<'py, PyArray1<f64>>;

/// The accelerometer error model of eq. (1)–(3). Keywords default to an ideal sensor.
///
/// Raises:
///     InvalidParameterError: a parameter out of range (e.g. `scale_factor <= 0`).
#[pyclass(name = "AccelErrorModel", module = "strut_kf._native")]
#[derive(Clone, Copy)]
pub struct AccelErrorModel {
    inner: accel::AccelErrorModel<f64>,
}

impl AccelErrorModel {
    fn cond(
        &self,
        cross_y_mps2: f64,
        cross_z_mps2: f64,
        temperature_k: Option<f64>,
    ) -> AxisConditions<f64> {
        AxisConditions {
            cross_y_mps2,
            cross_z_mps2,
            temperature_k: temperature_k.unwrap_or(self.inner.reference_temperature_k),
        }
    }
}

#[pymethods]
impl AccelErrorModel {
    #[new]
    #[pyo3(signature = (*, scale_factor = 1.0, sensitivity_nominal_v_per_mps2 = None,
                        bias_mps2 = 0.0, cross_coupling_y = 0.0, cross_coupling_z = 0.0,
                        temp_scale_coeff_per_k = 0.0, temp_bias_coeff_mps2_per_k = 0.0,
                        reference_temperature_k = 293.15, inclination_rad = 0.0,
                        gravity_mps2 = 9.806_65,
                        white_density_mps2_per_rthz = 0.0, bias_gm_sigma_mps2 = 0.0,
                        bias_gm_corr_time_s = 1.0, bias_random_walk_mps2_per_rts = 0.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        scale_factor: f64,
        sensitivity_nominal_v_per_mps2: Option<f64>,
        bias_mps2: f64,
        cross_coupling_y: f64,
        cross_coupling_z: f64,
        temp_scale_coeff_per_k: f64,
        temp_bias_coeff_mps2_per_k: f64,
        reference_temperature_k: f64,
        inclination_rad: f64,
        gravity_mps2: f64,
        white_density_mps2_per_rthz: f64,
        bias_gm_sigma_mps2: f64,
        bias_gm_corr_time_s: f64,
        bias_random_walk_mps2_per_rts: f64,
    ) -> PyResult<Self> {
        let ideal = accel::AccelErrorModel::<f64>::ideal();
        let inner = accel::AccelErrorModel {
            scale_factor,
            sensitivity_nominal_v_per_mps2: sensitivity_nominal_v_per_mps2
                .unwrap_or(ideal.sensitivity_nominal_v_per_mps2),
            bias_mps2,
            cross_coupling_y,
            cross_coupling_z,
            temp_scale_coeff_per_k,
            temp_bias_coeff_mps2_per_k,
            reference_temperature_k,
            inclination_rad,
            gravity_mps2,
            noise: AccelNoise {
                white_density_mps2_per_rthz,
                bias_gm_sigma_mps2,
                bias_gm_corr_time_s,
                bias_random_walk_mps2_per_rts,
            },
        };
        inner.validate().map_err(PyStrutErr)?;
        Ok(Self { inner })
    }

    /// The paper's rig: white noise σ = 0.3 m/s² a sample at interval `dt_s`.
    ///
    /// Raises:
    ///     InvalidTimeStepError.
    #[staticmethod]
    fn paper_rig(dt_s: f64) -> PyResult<Self> {
        Ok(Self {
            inner: accel::AccelErrorModel::paper_rig(dt_s).map_err(PyStrutErr)?,
        })
    }

    /// The parameters as a dict (the constructor's keywords).
    #[pyo3(name = "to_dict")]
    fn params_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let m = &self.inner;
        let d = PyDict::new(py);
        d.set_item("scale_factor", m.scale_factor)?;
        d.set_item(
            "sensitivity_nominal_v_per_mps2",
            m.sensitivity_nominal_v_per_mps2,
        )?;
        d.set_item("bias_mps2", m.bias_mps2)?;
        d.set_item("cross_coupling_y", m.cross_coupling_y)?;
        d.set_item("cross_coupling_z", m.cross_coupling_z)?;
        d.set_item("temp_scale_coeff_per_k", m.temp_scale_coeff_per_k)?;
        d.set_item("temp_bias_coeff_mps2_per_k", m.temp_bias_coeff_mps2_per_k)?;
        d.set_item("reference_temperature_k", m.reference_temperature_k)?;
        d.set_item("inclination_rad", m.inclination_rad)?;
        d.set_item("gravity_mps2", m.gravity_mps2)?;
        d.set_item(
            "white_density_mps2_per_rthz",
            m.noise.white_density_mps2_per_rthz,
        )?;
        d.set_item("bias_gm_sigma_mps2", m.noise.bias_gm_sigma_mps2)?;
        d.set_item("bias_gm_corr_time_s", m.noise.bias_gm_corr_time_s)?;
        d.set_item(
            "bias_random_walk_mps2_per_rts",
            m.noise.bias_random_walk_mps2_per_rts,
        )?;
        Ok(d)
    }

    /// Misalignment error `g·sin θ`, m/s².
    #[getter]
    fn gravity_error_mps2(&self) -> f64 {
        self.inner.gravity_error_mps2()
    }

    /// The predictable error δa_p of eq. (3), m/s² (`temperature_k` default: reference).
    #[pyo3(signature = (accel_true_mps2 = 0.0, temperature_k = None))]
    fn delta_a_p_mps2(&self, accel_true_mps2: f64, temperature_k: Option<f64>) -> f64 {
        self.inner.delta_a_p_mps2(
            accel_true_mps2,
            temperature_k.unwrap_or(self.inner.reference_temperature_k),
        )
    }

    /// Forward model: the measured acceleration (m/s², nominal sensitivity).
    ///
    /// Raises:
    ///     NonFiniteError, InvalidParameterError.
    #[pyo3(signature = (accel_true_mps2, *, cross_y_mps2 = 0.0, cross_z_mps2 = 0.0,
                        temperature_k = None, w_mps2 = 0.0))]
    fn measure(
        &self,
        accel_true_mps2: f64,
        cross_y_mps2: f64,
        cross_z_mps2: f64,
        temperature_k: Option<f64>,
        w_mps2: f64,
    ) -> PyResult<f64> {
        let c = self.cond(cross_y_mps2, cross_z_mps2, temperature_k);
        Ok(self
            .inner
            .measure(accel_true_mps2, &c, w_mps2)
            .map_err(PyStrutErr)?)
    }

    /// Inverse model (eq. 2/3): the pre-corrected acceleration, m/s².
    ///
    /// Raises:
    ///     NonFiniteError, InvalidParameterError.
    #[pyo3(signature = (accel_meas_mps2, *, cross_y_mps2 = 0.0, cross_z_mps2 = 0.0,
                        temperature_k = None, w_mps2 = 0.0))]
    fn correct(
        &self,
        accel_meas_mps2: f64,
        cross_y_mps2: f64,
        cross_z_mps2: f64,
        temperature_k: Option<f64>,
        w_mps2: f64,
    ) -> PyResult<f64> {
        let c = self.cond(cross_y_mps2, cross_z_mps2, temperature_k);
        Ok(self
            .inner
            .correct(accel_meas_mps2, &c, w_mps2)
            .map_err(PyStrutErr)?)
    }

    /// `correct` of a whole series at the same conditions (`w = 0`).
    ///
    /// Raises:
    ///     ShapeError, NonFiniteError, InvalidParameterError.
    #[pyo3(signature = (accel_meas_mps2, *, cross_y_mps2 = 0.0, cross_z_mps2 = 0.0,
                        temperature_k = None))]
    fn correct_array<'py>(
        &self,
        py: Python<'py>,
        accel_meas_mps2: &Bound<'py, PyAny>,
        cross_y_mps2: f64,
        cross_z_mps2: f64,
        temperature_k: Option<f64>,
    ) -> PyResult<F64Array<'py>> {
        let a = array(accel_meas_mps2, "accel_meas_mps2")?;
        let meas = a.series("accel_meas_mps2")?;
        let c = self.cond(cross_y_mps2, cross_z_mps2, temperature_k);
        let mut out = vec![0.0; meas.len()];
        self.inner
            .correct_slice(meas, &c, &mut out)
            .map_err(PyStrutErr)?;
        Ok(Array1::from(out).into_pyarray(py))
    }
}

/// A bipolar n-bit ADC (round to nearest) behind an accelerometer.
///
/// Arguments:
///     bits: 1…31. v_centre_v, v_half_range_v: input range `centre ± half range`, V.
///     sensitivity_v_per_mps2: sensor sensitivity, V per m/s² (non-zero).
///
/// Raises:
///     InvalidParameterError.
#[pyclass(name = "Adc", module = "strut_kf._native", frozen)]
pub struct Adc {
    inner: quantisers::Adc<f64>,
}

#[pymethods]
impl Adc {
    #[new]
    #[pyo3(signature = (bits, v_centre_v, v_half_range_v, sensitivity_v_per_mps2))]
    fn new(
        bits: u32,
        v_centre_v: f64,
        v_half_range_v: f64,
        sensitivity_v_per_mps2: f64,
    ) -> PyResult<Self> {
        Ok(Self {
            inner: quantisers::Adc::new(bits, v_centre_v, v_half_range_v, sensitivity_v_per_mps2)
                .map_err(PyStrutErr)?,
        })
    }
    /// The rig's 16-bit ±10 V DAQ (as assumed).
    #[staticmethod]
    fn paper_rig(sensitivity_v_per_mps2: f64) -> PyResult<Self> {
        Ok(Self {
            inner: quantisers::Adc::paper_rig(sensitivity_v_per_mps2).map_err(PyStrutErr)?,
        })
    }
    /// Number of bits.
    #[getter]
    fn bits(&self) -> u32 {
        self.inner.bits()
    }
    /// One code in m/s².
    #[getter]
    fn step_mps2(&self) -> f64 {
        self.inner.step_mps2()
    }
    /// One code in V.
    #[getter]
    fn step_v(&self) -> f64 {
        self.inner.step_v()
    }
    /// σ of the quantisation error, `step/√12`, m/s².
    #[getter]
    fn quantisation_noise_mps2(&self) -> f64 {
        self.inner.quantisation_noise_mps2()
    }
    /// Non-saturating range, m/s² (low, high).
    #[getter]
    fn range_mps2(&self) -> (f64, f64) {
        self.inner.range_mps2()
    }
    /// `(code, saturated)`. Raises: NonFiniteError.
    fn quantise_mps2(&self, accel_mps2: f64) -> PyResult<(i32, bool)> {
        let s = self.inner.quantise_mps2(accel_mps2).map_err(PyStrutErr)?;
        Ok((s.code, s.saturated))
    }
    /// `(code, saturated)`. Raises: NonFiniteError.
    fn quantise_v(&self, volts: f64) -> PyResult<(i32, bool)> {
        let s = self.inner.quantise_v(volts).map_err(PyStrutErr)?;
        Ok((s.code, s.saturated))
    }
    /// The acceleration a code stands for, m/s².
    fn code_to_mps2(&self, code: i32) -> f64 {
        self.inner.code_to_mps2(code)
    }
    /// Quantise and reconstruct: `(accel_mps2, saturated)`. Raises: NonFiniteError.
    fn sample_mps2(&self, accel_mps2: f64) -> PyResult<(f64, bool)> {
        Ok(self.inner.sample_mps2(accel_mps2).map_err(PyStrutErr)?)
    }
}

/// An incremental encoder (round to nearest) on a ball-screw strut drive.
///
/// Raises:
///     InvalidParameterError.
#[pyclass(name = "Encoder", module = "strut_kf._native", frozen)]
pub struct Encoder {
    inner: quantisers::Encoder<f64>,
}

#[pymethods]
impl Encoder {
    #[new]
    #[pyo3(signature = (lines_per_rev, quadrature_x4, ratio, pitch_m))]
    fn new(lines_per_rev: u32, quadrature_x4: bool, ratio: f64, pitch_m: f64) -> PyResult<Self> {
        Ok(Self {
            inner: quantisers::Encoder::new(lines_per_rev, quadrature_x4, ratio, pitch_m)
                .map_err(PyStrutErr)?,
        })
    }
    /// 500 ppr, 3:1 belt, 5 mm pitch: 3.33 µm a count.
    #[staticmethod]
    fn paper_rig() -> Self {
        Self {
            inner: quantisers::Encoder::paper_rig(),
        }
    }
    /// Metres a count.
    #[getter]
    fn step_m(&self) -> f64 {
        self.inner.step_m()
    }
    /// σ of the quantisation error, m.
    #[getter]
    fn quantisation_noise_m(&self) -> f64 {
        self.inner.quantisation_noise_m()
    }
    /// Counts a motor revolution.
    #[getter]
    fn counts_per_rev(&self) -> u64 {
        self.inner.counts_per_rev()
    }
    /// `round(position/step)`. Raises: NonFiniteError.
    fn count(&self, position_m: f64) -> PyResult<i64> {
        Ok(self.inner.count(position_m).map_err(PyStrutErr)?)
    }
    /// The position a count stands for, m.
    fn position_m(&self, count: i64) -> f64 {
        self.inner.position_m(count)
    }
    /// Quantise and reconstruct a position, m. Raises: NonFiniteError.
    fn sample_m(&self, position_m: f64) -> PyResult<f64> {
        Ok(self.inner.sample_m(position_m).map_err(PyStrutErr)?)
    }
}

fn rule_of(rule: &str) -> PyResult<Rule> {
    match rule {
        "trapezoid" => Ok(Rule::Trapezoid),
        "simpson" => Ok(Rule::Simpson),
        other => Err(param_err(format!(
            "rule must be \"trapezoid\" or \"simpson\", got {other:?}"
        ))),
    }
}

/// Double integration (eq. 4–5) on a uniform (`dt_s`) or timed (`t_s`) grid.
///
/// Arguments:
///     rule: `"trapezoid"` or `"simpson"`.
///     rest_indices: strictly increasing sample indices where velocity is reset to zero
///         (zero-velocity updates).
///
/// Returns:
///     `(velocity_mps, position_m)`.
///
/// Raises:
///     InvalidParameterError, InvalidTimeStepError, NonFiniteError, ShapeError.
#[pyfunction]
#[pyo3(signature = (accel_mps2, *, dt_s = None, t_s = None, v0_mps = 0.0, p0_m = 0.0,
                    rule = "trapezoid", rest_indices = None))]
// pyo3 extracts `rest_indices` as an owned Vec.
#[allow(clippy::too_many_arguments, clippy::needless_pass_by_value)]
pub fn double_integrate<'py>(
    py: Python<'py>,
    accel_mps2: &Bound<'py, PyAny>,
    dt_s: Option<f64>,
    t_s: Option<&Bound<'py, PyAny>>,
    v0_mps: f64,
    p0_m: f64,
    rule: &str,
    rest_indices: Option<Vec<usize>>,
) -> PyResult<(F64Array<'py>, F64Array<'py>)> {
    let a = array(accel_mps2, "accel_mps2")?;
    let acc = a.series("accel_mps2")?;
    let rule = rule_of(rule)?;
    let times = opt_array(t_s, "t_s")?;
    let grid = match (dt_s, &times) {
        (Some(dt_s), None) => Grid::Uniform { dt_s },
        (None, Some(t)) => {
            let ts = t.series("t_s")?;
            if ts.len() != acc.len() {
                return Err(shape_err("t_s", &format!("({},)", acc.len()), &t.shape));
            }
            Grid::Timed(ts)
        }
        _ => return Err(param_err("give exactly one of dt_s and t_s".to_owned())),
    };
    let mut v = vec![0.0; acc.len()];
    let mut p = vec![0.0; acc.len()];
    match &rest_indices {
        None => integrate::double_integrate(acc, grid, v0_mps, p0_m, rule, &mut v, &mut p),
        Some(r) => {
            integrate::double_integrate_segments(acc, grid, r, v0_mps, p0_m, rule, &mut v, &mut p)
        }
    }
    .map_err(PyStrutErr)?;
    Ok((
        Array1::from(v).into_pyarray(py),
        Array1::from(p).into_pyarray(py),
    ))
}

/// σ of integrated white noise after `t_s`: `(N·√t, N·√(t³/3))` (Fig. 4).
///
/// Arguments:
///     vrw_mps2_per_rthz: the accelerometer's white-noise density (velocity random walk)
///         `N`, m/s²/√Hz.
///     t_s: integration time, s.
///
/// Returns:
///     `(sigma_velocity_mps, sigma_position_m)`: σ of the once-integrated (velocity, m/s)
///     and twice-integrated (position, m) noise after `t_s`.
#[pyfunction]
pub fn random_walk_sigma(vrw_mps2_per_rthz: f64, t_s: f64) -> (f64, f64) {
    integrate::random_walk_sigma_velocity_position(vrw_mps2_per_rthz, t_s)
}

/// Static segments `[start, end)` by the moving-variance detector.
///
/// Raises:
///     InvalidParameterError, NotFoundError (no static segment).
#[pyfunction]
#[pyo3(signature = (accel_mps2, window, threshold_mps2_sq, min_len))]
pub fn detect_static(
    accel_mps2: &Bound<'_, PyAny>,
    window: usize,
    threshold_mps2_sq: f64,
    min_len: usize,
) -> PyResult<Vec<(usize, usize)>> {
    let a = array(accel_mps2, "accel_mps2")?;
    let acc = a.series("accel_mps2")?;
    let det = StaticDetector {
        window,
        threshold_mps2_sq,
        min_len,
    };
    // Segments are disjoint and separated by at least one sample.
    let mut out = vec![Segment::default(); acc.len() / 2 + 1];
    let k = calibrate::detect_static(acc, &det, &mut out).map_err(PyStrutErr)?;
    Ok(out[..k].iter().map(|s| (s.start, s.end)).collect())
}

fn segments(segs: &[(usize, usize)]) -> Vec<Segment> {
    segs.iter()
        .map(|&(start, end)| Segment { start, end })
        .collect()
}

/// Mean over static segments: `(value_mps2, std_unc_mps2, dof)`.
///
/// Raises:
///     InvalidParameterError, TooShortError.
#[pyfunction]
#[allow(clippy::needless_pass_by_value)] // pyo3 extracts `segs` as an owned Vec.
pub fn static_mean(
    accel_mps2: &Bound<'_, PyAny>,
    segs: Vec<(usize, usize)>,
) -> PyResult<(f64, f64, usize)> {
    let a = array(accel_mps2, "accel_mps2")?;
    let e =
        calibrate::static_mean(a.series("accel_mps2")?, &segments(&segs)).map_err(PyStrutErr)?;
    Ok((e.value, e.std_unc, e.dof))
}

/// δa_p of eq. (3) from static segments: `(value_mps2, std_unc_mps2, dof)`.
///
/// Raises:
///     InvalidParameterError, TooShortError.
#[pyfunction]
#[allow(clippy::needless_pass_by_value)] // pyo3 extracts `segs` as an owned Vec.
pub fn delta_a_p_from_static(
    accel_mps2: &Bound<'_, PyAny>,
    segs: Vec<(usize, usize)>,
    scale_factor: f64,
) -> PyResult<(f64, f64, usize)> {
    let a = array(accel_mps2, "accel_mps2")?;
    let e =
        calibrate::delta_a_p_from_static(a.series("accel_mps2")?, &segments(&segs), scale_factor)
            .map_err(PyStrutErr)?;
    Ok((e.value, e.std_unc, e.dof))
}

fn est_tuple(e: &calibrate::Estimate) -> (f64, f64, usize) {
    (e.value, e.std_unc, e.dof)
}

/// Tumble calibration (≥ 4 positions).
///
/// Returns:
///     dict `scale_factor`, `bias_mps2`, `misalignment_rad` (each
///     `(value, std_unc, dof)`) and `rms_residual_mps2`.
///
/// Raises:
///     LengthMismatchError, TooShortError, NotPositiveDefiniteError.
#[pyfunction]
#[pyo3(signature = (angles_rad, static_means_mps2, gravity_mps2 = 9.806_65))]
pub fn fit_tumble<'py>(
    py: Python<'py>,
    angles_rad: &Bound<'py, PyAny>,
    static_means_mps2: &Bound<'py, PyAny>,
    gravity_mps2: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let a = array(angles_rad, "angles_rad")?;
    let m = array(static_means_mps2, "static_means_mps2")?;
    let f = calibrate::fit_tumble(
        a.series("angles_rad")?,
        m.series("static_means_mps2")?,
        gravity_mps2,
    )
    .map_err(PyStrutErr)?;
    let d = PyDict::new(py);
    d.set_item("scale_factor", est_tuple(&f.scale_factor))?;
    d.set_item("bias_mps2", est_tuple(&f.bias_mps2))?;
    d.set_item("misalignment_rad", est_tuple(&f.misalignment_rad))?;
    d.set_item("rms_residual_mps2", f.rms_residual_mps2)?;
    Ok(d)
}

/// Scale factor and offset from a moving run against the encoder.
///
/// Returns:
///     dict `scale_factor`, `offset_mps2` (each `(value, std_unc, dof)`), `windows`.
///
/// Raises:
///     LengthMismatchError, InvalidTimeStepError, InvalidParameterError, TooShortError.
#[pyfunction]
pub fn fit_against_encoder<'py>(
    py: Python<'py>,
    accel_meas_mps2: &Bound<'py, PyAny>,
    encoder_pos_m: &Bound<'py, PyAny>,
    dt_s: f64,
    stride: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let a = array(accel_meas_mps2, "accel_meas_mps2")?;
    let e = array(encoder_pos_m, "encoder_pos_m")?;
    let f = calibrate::fit_against_encoder(
        a.series("accel_meas_mps2")?,
        e.series("encoder_pos_m")?,
        dt_s,
        stride,
    )
    .map_err(PyStrutErr)?;
    let d = PyDict::new(py);
    d.set_item("scale_factor", est_tuple(&f.scale_factor))?;
    d.set_item("offset_mps2", est_tuple(&f.offset_mps2))?;
    d.set_item("windows", f.windows)?;
    Ok(d)
}
