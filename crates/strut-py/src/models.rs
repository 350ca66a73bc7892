//! Model helpers (`strut_kf::filter::models`) and the Allan deviation (`strut_kf::sensor::allan`).

use nalgebra::SMatrix;
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use strut_kf::{allan, models};

use crate::convert::{array, rows_of};
use crate::error::{PyStrutErr, param_err};

type Mat<'py> = Bound<'py, PyArray2<f64>>;
type Vec1<'py> = Bound<'py, PyArray1<f64>>;

/// A square matrix as a `(D, D)` NumPy array.
fn np_mat<'py, const D: usize>(py: Python<'py>, m: &SMatrix<f64, D, D>) -> PyResult<Mat<'py>> {
    let mut v = vec![0.0; D * D];
    rows_of(m, &mut v);
    Array2::from_shape_vec((D, D), v)
        .map(|a| a.into_pyarray(py))
        .map_err(|e| param_err(e.to_string()))
}

fn pair<const D: usize>(
    py: Python<'_>,
    fq: (SMatrix<f64, D, D>, SMatrix<f64, D, D>),
) -> PyResult<(Mat<'_>, Mat<'_>)> {
    Ok((np_mat(py, &fq.0)?, np_mat(py, &fq.1)?))
}

/// Constant-velocity model `[p, v]`, continuous white acceleration of PSD `q` (m²/s³).
///
/// Returns:
///     `(F, Q)`, each `(2, 2)`; `Q = q [[T³/3, T²/2], [T²/2, T]]`.
///
/// Raises:
///     InvalidTimeStepError: `dt` not finite and > 0.
///     InvalidParameterError: `q` negative or not finite.
#[pyfunction]
pub fn constant_velocity(py: Python<'_>, dt: f64, q: f64) -> PyResult<(Mat<'_>, Mat<'_>)> {
    pair(py, models::constant_velocity(dt, q).map_err(PyStrutErr)?)
}

/// Constant-velocity model, piecewise-constant acceleration of σ `sigma` (m/s²).
///
/// Returns:
///     `(F, Q)`, `Q = σ² [[T⁴/4, T³/2], [T³/2, T²]]`.
///
/// Raises:
///     InvalidTimeStepError, InvalidParameterError.
#[pyfunction]
pub fn constant_velocity_discrete(
    py: Python<'_>,
    dt: f64,
    sigma: f64,
) -> PyResult<(Mat<'_>, Mat<'_>)> {
    pair(
        py,
        models::constant_velocity_discrete(dt, sigma).map_err(PyStrutErr)?,
    )
}

/// Constant-acceleration model `[p, v, a]`, continuous white jerk of PSD `q` (m²/s⁵).
///
/// Returns:
///     `(F, Q)`, each `(3, 3)`; exact Van Loan `Q`.
///
/// Raises:
///     InvalidTimeStepError, InvalidParameterError.
#[pyfunction]
pub fn constant_acceleration(py: Python<'_>, dt: f64, q: f64) -> PyResult<(Mat<'_>, Mat<'_>)> {
    pair(
        py,
        models::constant_acceleration(dt, q).map_err(PyStrutErr)?,
    )
}

/// Constant-acceleration model, piecewise-constant jerk (filterpy's
/// `Q_discrete_white_noise(dim=3, dt, var=sigma**2)`).
///
/// Returns:
///     `(F, Q)`, each `(3, 3)`.
///
/// Raises:
///     InvalidTimeStepError, InvalidParameterError.
#[pyfunction]
pub fn constant_acceleration_discrete(
    py: Python<'_>,
    dt: f64,
    sigma: f64,
) -> PyResult<(Mat<'_>, Mat<'_>)> {
    pair(
        py,
        models::constant_acceleration_discrete(dt, sigma).map_err(PyStrutErr)?,
    )
}

/// The paper's transition matrix, eq. (7), `(3, 3)`.
///
/// Raises:
///     InvalidTimeStepError.
#[pyfunction]
pub fn paper_f(py: Python<'_>, dt: f64) -> PyResult<Mat<'_>> {
    np_mat(py, &models::paper_f(dt).map_err(PyStrutErr)?)
}

/// The paper's process noise, eq. (8) corrected (symmetric), `(3, 3)`.
///
/// Arguments:
///     dt_s: filter step, s.
///     q0_m2ps4: the paper's `Q(0)`, variance of the acceleration-error increment a step,
///         m²/s⁴.
///
/// Raises:
///     InvalidTimeStepError, InvalidParameterError.
#[pyfunction]
pub fn paper_q(py: Python<'_>, dt_s: f64, q0_m2ps4: f64) -> PyResult<Mat<'_>> {
    np_mat(py, &models::paper_q(dt_s, q0_m2ps4).map_err(PyStrutErr)?)
}

/// Eq. (8) exactly as printed (asymmetric: not a covariance; `predict` refuses it).
///
/// Raises:
///     InvalidTimeStepError, InvalidParameterError.
#[pyfunction]
pub fn paper_q_printed(py: Python<'_>, dt_s: f64, q0_m2ps4: f64) -> PyResult<Mat<'_>> {
    np_mat(
        py,
        &models::paper_q_printed(dt_s, q0_m2ps4).map_err(PyStrutErr)?,
    )
}

fn oadev_points(
    py: Python<'_>,
    samples: &Bound<'_, PyAny>,
    rate_hz: f64,
    taus: Option<&Bound<'_, PyAny>>,
) -> PyResult<Vec<allan::AdevPoint>> {
    let s = array(samples, "samples")?;
    let data = s.series("samples")?.to_vec();
    let taus = match taus {
        Some(t) if !t.is_none() => {
            let a = array(t, "taus")?;
            let v = match a.shape.as_slice() {
                [] => a.data,
                _ => a.series("taus")?.to_vec(),
            };
            Some(v)
        }
        _ => None,
    };
    let pts = py.detach(move || {
        let tsel = match &taus {
            Some(v) => allan::Taus::Given(v),
            None => allan::Taus::Octave,
        };
        allan::oadev(&data, rate_hz, tsel)
    });
    pts.map_err(|e| PyStrutErr(e).into())
}

/// Overlapping Allan deviation, as allantools `oadev(samples, rate_hz, data_type="freq",
/// taus=taus)`.
///
/// Arguments:
///     samples: frequency-type series (e.g. acceleration, m/s²), `(n,)`, finite.
///     rate_hz: sample rate, Hz.
///     taus: averaging times, s (rounded to whole samples; invalid ones dropped), or
///         `None` for octaves.
///
/// Returns:
///     `(taus, adev)`, each `(k,)`, in increasing τ.
///
/// Raises:
///     NonFiniteError: NaN/inf samples. TooShortError: fewer than 3 samples.
///     InvalidParameterError: bad rate or taus.
#[pyfunction]
#[pyo3(signature = (samples, rate_hz, taus = None))]
pub fn allan_deviation<'py>(
    py: Python<'py>,
    samples: &Bound<'py, PyAny>,
    rate_hz: f64,
    taus: Option<&Bound<'py, PyAny>>,
) -> PyResult<(Vec1<'py>, Vec1<'py>)> {
    let pts = oadev_points(py, samples, rate_hz, taus)?;
    let t: Vec<f64> = pts.iter().map(|p| p.tau_s).collect();
    let a: Vec<f64> = pts.iter().map(|p| p.adev).collect();
    Ok((
        Array1::from(t).into_pyarray(py),
        Array1::from(a).into_pyarray(py),
    ))
}

const _: () = assert!(strut_kf::sensor::allan::MIN_INDEPENDENT_CLUSTERS == 10);

/// Allan points and the IEEE Std 952 noise terms read off them.
///
/// A term is read only off points with at least `min_clusters` independent clusters
/// (`⌊n / m⌋`; `strut_kf::sensor::allan::fit_noise_terms_min_clusters`): at longer τ the curve
/// scatters and a "slope" there is noise. Those points stay in `taus`/`adev` but are listed
/// under `dropped_taus`; requested τ that the record cannot hold (longer than half the
/// record, or rounding to the same m) are listed under `unused_taus`.
///
/// Arguments:
///     samples: frequency-type series (e.g. acceleration, m/s²), `(n,)`, finite.
///     rate_hz: sample rate, Hz.
///     taus: averaging times, s, or None for octaves.
///     min_clusters: fewest independent clusters a point needs to read a term off it
///         (default `strut_kf::sensor::allan::MIN_INDEPENDENT_CLUSTERS`, 10; 1 uses every point).
///
/// Returns:
///     dict with arrays `taus`, `adev`, `adev_err`, `m`, `n`, `clusters`, `dropped_taus`
///     (points with too few clusters, not used for the terms), `unused_taus` (requested τ
///     with no point) and `terms`: a dict `quantisation`, `velocity_random_walk`,
///     `bias_instability`, `rate_random_walk`, each None or a dict `value`, `ci68`, `ci95`,
///     `tau_s`, `unit`.
///
/// Raises:
///     As `allan_deviation`.
#[pyfunction]
// A literal, so that `help()` shows the default (pyo3 shows `...` for a path); the core's
// constant is checked against it at compile time below.
#[pyo3(signature = (samples, rate_hz, taus = None, *, min_clusters = 10))]
pub fn allan_analysis<'py>(
    py: Python<'py>,
    samples: &Bound<'py, PyAny>,
    rate_hz: f64,
    taus: Option<&Bound<'py, PyAny>>,
    min_clusters: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let n_samples = array(samples, "samples")?.series("samples")?.len();
    let requested: Option<Vec<f64>> = match taus {
        Some(t) if !t.is_none() => {
            let a = array(t, "taus")?;
            Some(a.data)
        }
        _ => None,
    };
    let pts = oadev_points(py, samples, rate_hz, taus)?;
    let d = PyDict::new(py);
    let col = |f: fn(&allan::AdevPoint) -> f64| -> Vec<f64> { pts.iter().map(f).collect() };
    d.set_item("taus", Array1::from(col(|p| p.tau_s)).into_pyarray(py))?;
    d.set_item("adev", Array1::from(col(|p| p.adev)).into_pyarray(py))?;
    d.set_item(
        "adev_err",
        Array1::from(col(|p| p.adev_err)).into_pyarray(py),
    )?;
    let m: Vec<u64> = pts.iter().map(|p| p.m as u64).collect();
    let n: Vec<u64> = pts.iter().map(|p| p.n as u64).collect();
    d.set_item("m", Array1::from(m).into_pyarray(py))?;
    d.set_item("n", Array1::from(n).into_pyarray(py))?;
    let clusters: Vec<u64> = pts
        .iter()
        .map(|p| (n_samples / p.m.max(1)) as u64)
        .collect();
    d.set_item("clusters", Array1::from(clusters).into_pyarray(py))?;
    let (terms, used) =
        allan::fit_noise_terms_min_clusters(&pts, n_samples, min_clusters).map_err(PyStrutErr)?;
    d.set_item(
        "dropped_taus",
        Array1::from(pts[used..].iter().map(|p| p.tau_s).collect::<Vec<f64>>()).into_pyarray(py),
    )?;
    let unused = allan::unused_taus(&requested.unwrap_or_default(), rate_hz, &pts);
    d.set_item("unused_taus", Array1::from(unused).into_pyarray(py))?;
    let td = PyDict::new(py);
    for (name, term) in [
        ("quantisation", terms.quantisation),
        ("velocity_random_walk", terms.velocity_random_walk),
        ("bias_instability", terms.bias_instability),
        ("rate_random_walk", terms.rate_random_walk),
    ] {
        match term {
            None => td.set_item(name, py.None())?,
            Some(t) => {
                let e = PyDict::new(py);
                e.set_item("value", t.value)?;
                e.set_item("ci68", t.ci68)?;
                e.set_item("ci95", t.ci95)?;
                e.set_item("tau_s", t.tau_s)?;
                e.set_item("unit", t.unit)?;
                td.set_item(name, e)?;
            }
        }
    }
    d.set_item("terms", td)?;
    Ok(d)
}
