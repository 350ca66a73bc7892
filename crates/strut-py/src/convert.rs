//! NumPy ⇄ Rust conversion: every array argument goes through [`array`], which copies it out
//! as a row-major `Vec<f64>` with its shape, converting bool/int/float32 to float64 and
//! refusing anything else with `TypeError`. Shapes are then checked against what the call
//! needs and refused with `ShapeError` (a `ValueError`) naming the expected shape.

use nalgebra::{SMatrix, SVector};
use numpy::{PyArrayDyn, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyFloat;

use crate::error::{dtype_err, param_err, shape_err};

/// Largest number of states of a Python `KalmanFilter`.
pub const MAX_N: usize = 9;
/// Largest measurement dimension of a Python `KalmanFilter`.
pub const MAX_M: usize = 6;

/// An array copied out of Python: row-major data and shape.
#[derive(Debug, Clone)]
pub struct Arr {
    /// Entries in C (row-major) order.
    pub data: Vec<f64>,
    /// NumPy shape.
    pub shape: Vec<usize>,
}

/// Copies a float64 array out in row-major order (contiguous or not).
fn copy_f64(a: &Bound<'_, PyArrayDyn<f64>>) -> Arr {
    // The common case (a small C-contiguous array: a matrix of the model, one measurement)
    // as one copy, without registering a borrow with rust-numpy's borrow checker, which
    // cost more than the copy itself (half of a streaming `predict` call, callgrind).
    if a.is_c_contiguous()
        && let Ok(data) = a.to_vec()
    {
        return Arr {
            data,
            shape: a.shape().to_vec(),
        };
    }
    let ro = a.readonly();
    let view = ro.as_array();
    let shape = view.shape().to_vec();
    let data = match view.as_slice() {
        Some(s) => s.to_vec(),
        None => view.iter().copied().collect(),
    };
    Arr { data, shape }
}

/// The argument `obj` as a float64 array (see the module docs).
pub fn array(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Arr> {
    if let Ok(a) = obj.cast::<PyArrayDyn<f64>>() {
        return Ok(copy_f64(a));
    }
    let py = obj.py();
    let np = py.import("numpy")?;
    if let Ok(u) = obj.cast::<PyUntypedArray>() {
        let dtype = u.dtype();
        let kind: char = dtype.getattr("kind")?.extract()?;
        if !matches!(kind, 'b' | 'i' | 'u' | 'f') {
            return Err(dtype_err(
                name,
                &format!("an array of dtype {}", dtype.str()?),
            ));
        }
        let conv = np.call_method1("asarray", (obj, "float64"))?;
        let a = conv
            .cast::<PyArrayDyn<f64>>()
            .map_err(|_| dtype_err(name, "an array numpy could not convert"))?;
        return Ok(copy_f64(a));
    }
    // Python scalars and (nested) sequences: let numpy build the array, then check its kind.
    let conv = np
        .call_method1("asarray", (obj,))
        .map_err(|_| dtype_err(name, &describe(obj)))?;
    let u = conv
        .cast::<PyUntypedArray>()
        .map_err(|_| dtype_err(name, &describe(obj)))?;
    let kind: char = u.dtype().getattr("kind")?.extract()?;
    if !matches!(kind, 'b' | 'i' | 'u' | 'f') {
        return Err(dtype_err(name, &describe(obj)));
    }
    let conv = np.call_method1("asarray", (u, "float64"))?;
    let a = conv
        .cast::<PyArrayDyn<f64>>()
        .map_err(|_| dtype_err(name, &describe(obj)))?;
    Ok(copy_f64(a))
}

/// `array` for an optional argument.
pub fn opt_array(obj: Option<&Bound<'_, PyAny>>, name: &str) -> PyResult<Option<Arr>> {
    match obj {
        Some(o) if !o.is_none() => array(o, name).map(Some),
        _ => Ok(None),
    }
}

fn describe(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type().name().map_or_else(
        |_| "an object".to_owned(),
        |n| format!("an object of type {n}"),
    )
}

impl Arr {
    /// Requires a vector of length `n`: shape `(n,)`, or `(n, 1)` (a column, as filterpy uses),
    /// or `()` when `n == 1`.
    pub fn vector(&self, name: &str, n: usize) -> PyResult<&[f64]> {
        vector_of(&self.data, &self.shape, name, n)
    }

    /// Length of a vector argument (shape `(n,)` or `(n, 1)`).
    pub fn vector_len(&self, name: &str) -> PyResult<usize> {
        vector_len_of(&self.shape, name)
    }

    /// Requires a 1-D array of any length.
    pub fn series(&self, name: &str) -> PyResult<&[f64]> {
        match self.shape.as_slice() {
            [_] => Ok(&self.data),
            _ => Err(shape_err(name, "(n,)", &self.shape)),
        }
    }

    /// Requires a matrix of shape `(r, c)` (a scalar or `(1,)` passes for `(1, 1)`).
    pub fn matrix(&self, name: &str, r: usize, c: usize) -> PyResult<&[f64]> {
        matrix_of(&self.data, &self.shape, name, r, c)
    }

    /// Requires a square matrix; returns its size.
    pub fn square(&self, name: &str) -> PyResult<usize> {
        match self.shape.as_slice() {
            [] | [1] => Ok(1),
            [a, b] if a == b => Ok(*a),
            _ => Err(shape_err(name, "(n, n)", &self.shape)),
        }
    }

    /// Requires a stack of `(r, c)` matrices `(t, r, c)`; returns `t`.
    pub fn stack(&self, name: &str, r: usize, c: usize) -> PyResult<usize> {
        match self.shape.as_slice() {
            [t, a, b] if *a == r && *b == c => Ok(*t),
            _ => Err(shape_err(name, &format!("(T, {r}, {c})"), &self.shape)),
        }
    }
}

/// [`Arr::vector`] on data and shape.
fn vector_of<'a>(data: &'a [f64], shape: &[usize], name: &str, n: usize) -> PyResult<&'a [f64]> {
    let ok = match shape {
        [] => n == 1,
        [a] | [a, 1] => *a == n,
        _ => false,
    };
    if ok {
        Ok(data)
    } else {
        Err(shape_err(name, &format!("({n},)"), shape))
    }
}

/// [`Arr::vector_len`] on a shape.
fn vector_len_of(shape: &[usize], name: &str) -> PyResult<usize> {
    match shape {
        [a] | [a, 1] => Ok(*a),
        [] => Ok(1),
        _ => Err(shape_err(name, "(n,)", shape)),
    }
}

/// [`Arr::matrix`] on data and shape.
fn matrix_of<'a>(
    data: &'a [f64],
    shape: &[usize],
    name: &str,
    r: usize,
    c: usize,
) -> PyResult<&'a [f64]> {
    let ok = match shape {
        [] | [1] => r == 1 && c == 1,
        [a, b] => *a == r && *b == c,
        _ => false,
    };
    if ok {
        Ok(data)
    } else {
        Err(shape_err(name, &format!("({r}, {c})"), shape))
    }
}

/// A small vector argument of the streaming calls (`z` of `update`, `step`): up to `CAP` entries,
/// read onto the stack without allocating when it is a Python float or a float64 array of at
/// most two dimensions (any strides: what [`array`] reads without converting); anything else
/// goes through [`array`], with its conversions and errors. The shape checks are [`Arr`]'s,
/// with the same messages.
///
/// Why: `array` allocates two `Vec`s an argument (data and shape) and builds a float's array
/// through `numpy.asarray` twice (issue 20).
pub struct Small<const CAP: usize> {
    buf: [f64; CAP],
    len: usize,
    shape: [usize; 2],
    ndim: usize,
    /// Set when the argument did not take the fast path (or did not fit).
    slow: Option<Arr>,
}

impl<const CAP: usize> Small<CAP> {
    /// Reads `obj` (see the type's docs).
    #[inline]
    pub fn read(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Self> {
        let mut out = Self {
            buf: [0.0; CAP],
            len: 0,
            shape: [0; 2],
            ndim: 0,
            slow: None,
        };
        if let Ok(f) = obj.cast::<PyFloat>() {
            if CAP >= 1 {
                out.buf[0] = f.value();
                out.len = 1;
                return Ok(out);
            }
        } else if let Ok(a) = obj.cast::<PyArrayDyn<f64>>()
            && out.read_f64_array(a)
        {
            return Ok(out);
        }
        out.slow = Some(array(obj, name)?);
        Ok(out)
    }

    /// Copies a float64 array of ≤ 2 dimensions and ≤ `CAP` entries, any strides, entry by
    /// entry; `false` (nothing read) for a larger one.
    #[inline]
    fn read_f64_array(&mut self, a: &Bound<'_, PyArrayDyn<f64>>) -> bool {
        let ndim = a.ndim();
        if ndim > 2 {
            return false;
        }
        let shape = a.shape();
        let (rows, cols) = match *shape {
            [] => (1, 1),
            [c] => (1, c),
            [r, c] => (r, c),
            _ => return false,
        };
        let Some(len) = rows.checked_mul(cols).filter(|&l| l <= CAP) else {
            return false;
        };
        for i in 0..rows {
            for j in 0..cols {
                let v = match ndim {
                    0 => a.get_owned(&[][..]),
                    1 => a.get_owned(&[j][..]),
                    _ => a.get_owned(&[i, j][..]),
                };
                // In bounds by the shape read above.
                self.buf[i * cols + j] = v.unwrap_or(f64::NAN);
            }
        }
        self.len = len;
        self.ndim = ndim;
        self.shape[..ndim].copy_from_slice(shape);
        true
    }

    /// The entries in row-major order.
    #[inline]
    pub fn data(&self) -> &[f64] {
        match &self.slow {
            Some(a) => &a.data,
            None => &self.buf[..self.len],
        }
    }

    /// The NumPy shape.
    #[inline]
    pub fn shape(&self) -> &[usize] {
        match &self.slow {
            Some(a) => &a.shape,
            None => &self.shape[..self.ndim],
        }
    }

    /// [`Arr::vector`].
    #[inline]
    pub fn vector(&self, name: &str, n: usize) -> PyResult<&[f64]> {
        vector_of(self.data(), self.shape(), name, n)
    }

    /// [`Arr::vector_len`].
    #[inline]
    pub fn vector_len(&self, name: &str) -> PyResult<usize> {
        vector_len_of(self.shape(), name)
    }
}

/// A state count in `1..=MAX_N`.
pub fn check_n(n: usize) -> PyResult<usize> {
    if (1..=MAX_N).contains(&n) {
        Ok(n)
    } else {
        Err(param_err(format!(
            "strut_kf supports 1 to {MAX_N} states, got {n}"
        )))
    }
}

/// A measurement dimension in `1..=MAX_M`.
pub fn check_m(m: usize) -> PyResult<usize> {
    if (1..=MAX_M).contains(&m) {
        Ok(m)
    } else {
        Err(param_err(format!(
            "strut_kf supports measurement dimensions 1 to {MAX_M}, got {m}"
        )))
    }
}

/// `SMatrix` from a row-major slice of exactly `R·C` values (callers checked the shape).
pub fn smat<const R: usize, const C: usize>(rows: &[f64]) -> SMatrix<f64, R, C> {
    SMatrix::<f64, R, C>::from_fn(|i, j| rows.get(i * C + j).copied().unwrap_or(f64::NAN))
}

/// `SVector` from a slice of exactly `N` values (callers checked the shape).
pub fn svec<const N: usize>(v: &[f64]) -> SVector<f64, N> {
    SVector::<f64, N>::from_fn(|i, _| v.get(i).copied().unwrap_or(f64::NAN))
}

/// The `(R, C)` matrix argument `obj` of a streaming call, read straight into an `SMatrix`:
/// a float64 array of exactly that shape (any strides) entry by entry, without allocating;
/// anything else as [`array`] and [`Arr::matrix`] read it, with their conversions and errors.
///
/// Why: `array` allocates two `Vec`s an argument (data and shape), ten allocations and frees
/// for the five matrices of a `predict` + `update` pair (issue 20).
#[inline]
pub fn read_mat<const R: usize, const C: usize>(
    obj: &Bound<'_, PyAny>,
    name: &str,
) -> PyResult<SMatrix<f64, R, C>> {
    if let Ok(a) = obj.cast::<numpy::PyArray2<f64>>()
        && a.shape() == [R, C]
    {
        let mut m = SMatrix::<f64, R, C>::zeros();
        for i in 0..R {
            for j in 0..C {
                // In bounds: the shape is (R, C).
                m[(i, j)] = a.get_owned([i, j]).unwrap_or(f64::NAN);
            }
        }
        return Ok(m);
    }
    let a = array(obj, name)?;
    Ok(smat(a.matrix(name, R, C)?))
}

/// Row-major entries of a matrix.
pub fn rows_of<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>, out: &mut [f64]) {
    for i in 0..R {
        for j in 0..C {
            out[i * C + j] = m[(i, j)];
        }
    }
}

/// Integer nanosecond timestamps (`int`/`uint` arrays; negative values refused).
pub fn times_ns(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<u64>> {
    let py = obj.py();
    let np = py.import("numpy")?;
    let a = np
        .call_method1("asarray", (obj,))
        .map_err(|_| dtype_err(name, "an object numpy could not convert"))?;
    let u = a
        .cast::<PyUntypedArray>()
        .map_err(|_| dtype_err(name, "an object numpy could not convert"))?;
    let kind: char = u.dtype().getattr("kind")?.extract()?;
    if !matches!(kind, 'i' | 'u') {
        return Err(pyo3::exceptions::PyTypeError::new_err(format!(
            "{name} must be an integer array of nanoseconds (int64/uint64), got dtype {}",
            u.dtype().str()?
        )));
    }
    if u.ndim() != 1 {
        return Err(shape_err(name, "(n,)", u.shape()));
    }
    if kind == 'i'
        && a.call_method0("min")
            .is_ok_and(|m| m.lt(0).unwrap_or(false))
    {
        return Err(param_err(format!("{name} must not hold negative times")));
    }
    let conv = np.call_method1("asarray", (a, "uint64"))?;
    let arr = conv
        .cast::<numpy::PyArray1<u64>>()
        .map_err(|_| dtype_err(name, "an array numpy could not convert"))?;
    let ro = arr.readonly();
    Ok(ro.as_array().iter().copied().collect())
}

/// Nanosecond timestamps for Python: an `int64` array, so that differences of two stamps are
/// signed (a `uint64` difference wraps around). A stamp beyond `int64` (after the year 2262
/// in epoch time) raises `InvalidParameterError` instead of wrapping.
pub fn times_out<'py>(py: Python<'py>, t_ns: &[u64]) -> PyResult<Bound<'py, numpy::PyArray1<i64>>> {
    let v = t_ns
        .iter()
        .map(|&t| {
            i64::try_from(t).map_err(|_| {
                param_err(format!(
                    "timestamp {t} ns does not fit an int64 (beyond the year 2262 in epoch time)"
                ))
            })
        })
        .collect::<PyResult<Vec<i64>>>()?;
    Ok(numpy::IntoPyArray::into_pyarray(
        numpy::ndarray::Array1::from(v),
        py,
    ))
}

/// A boolean mask of length `n` (`None`: all true). Any numeric array is read as `!= 0`.
pub fn mask(obj: Option<&Bound<'_, PyAny>>, name: &str, n: usize) -> PyResult<Vec<bool>> {
    match opt_array(obj, name)? {
        None => Ok(vec![true; n]),
        Some(a) => {
            let v = a.series(name)?;
            if v.len() != n {
                return Err(shape_err(name, &format!("({n},)"), &a.shape));
            }
            Ok(v.iter().map(|x| *x != 0.0).collect())
        }
    }
}

/// The chunk compression named `name` (`"zstd"`, `"lz4"`, `"none"`).
pub fn compression(name: &str) -> PyResult<strut_io::Compression> {
    use strut_io::Compression;
    match name {
        "zstd" => Ok(Compression::Zstd),
        "lz4" => Ok(Compression::Lz4),
        "none" => Ok(Compression::None),
        other => Err(crate::error::param_err(format!(
            "unknown compression {other:?} (known: \"zstd\", \"lz4\", \"none\")"
        ))),
    }
}
