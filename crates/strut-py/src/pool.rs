//! A small, bounded pool of the large output arrays of the batch functions.
//!
//! Why: the fresh outputs of `batch_filter` over 10⁶ samples are ≈ 100 MB (means `T×N` and
//! covariances `T×N×N` f64). Allocations that large are `mmap`ed by glibc and unmapped when
//! freed, so every call faults in fresh pages that the kernel zeroes first (`perf`:
//! `clear_page_erms` 31 % of a call, ≈ 10 ns a sample). An analysis loop (tuning,
//! Monte-Carlo) calls the batch functions again and again with outputs of one size; the pool
//! keeps the buffers of dropped results so that the next call writes into pages already
//! mapped.
//!
//! How: a buffer is a 1-D float64 NumPy array made by `numpy.empty` (NumPy's allocator, its
//! huge-page advice and its memory tracing). The pool holds one reference to each; a result
//! handed to the caller is a *view* of a buffer (`result.base` is the buffer), so the buffer
//! lives as long as any view, slice, memoryview or `result.base` reference does. A buffer is
//! *idle*, and may be handed out again, only when the pool's reference is its only one
//! (reference count 1, and no weak reference to it) — checked, and the buffer claimed, with
//! the GIL held and under the
//! pool's lock, so two live results never share memory, across threads too. (The extension is
//! built for the stable ABI, `abi3`, which free-threaded CPython does not load: reference
//! counts are exact here.) The batch functions write every entry of their outputs before
//! returning, so a reused buffer's old contents are never seen; on an error the views are
//! dropped unseen, as fresh `numpy.empty` arrays were before.
//!
//! Bounds: only outputs of at least [`MIN_BYTES`] are pooled (smaller ones are plain
//! `numpy.empty`, which the C allocator recycles well); at most [`MAX_BUFFERS`] buffers and
//! `max_bytes` in all (default [`DEFAULT_MAX_BYTES`], set by the environment variable
//! [`ENV_VAR`] in MiB at import, or by `set_output_pool`; 0 turns the pool off). Buffers in use
//! count against the bound; when a new size does not fit, idle buffers are evicted, least
//! recently used first, and if it still does not fit the output is simply not pooled. A
//! buffer is reused for a request of `len` entries only if it holds `len` to `2 len`.

use std::sync::{Mutex, PoisonError};

use numpy::{PyArray, PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::sync::MutexExt;
use pyo3::types::{PyDict, PySlice};

use crate::error::param_err;

/// Smallest output (bytes) the pool keeps.
pub const MIN_BYTES: usize = 1 << 20;
/// Default bound of the pool's bytes (in use and idle together): 512 MiB.
pub const DEFAULT_MAX_BYTES: usize = 512 << 20;
/// Most buffers the pool keeps.
pub const MAX_BUFFERS: usize = 8;
/// Environment variable read at import: the pool's bound in MiB (0 = off).
pub const ENV_VAR: &str = "STRUT_KF_OUTPUT_POOL_MB";

const F64_BYTES: usize = std::mem::size_of::<f64>();

struct Pool {
    max_bytes: usize,
    /// 1-D float64 arrays, least recently handed out first.
    buffers: Vec<Py<PyAny>>,
    /// Outputs served from an idle buffer.
    reuses: u64,
    /// Buffers allocated and kept.
    allocations: u64,
}

static POOL: Mutex<Pool> = Mutex::new(Pool {
    max_bytes: DEFAULT_MAX_BYTES,
    buffers: Vec::new(),
    reuses: 0,
    allocations: 0,
});

/// Locks the pool (detached from Python while waiting, so a thread holding the lock can never
/// wait for the GIL held by one waiting for the lock). Nothing in the pool can be left half
/// updated by a panic, so a poisoned lock is taken as is.
fn lock(py: Python<'_>) -> std::sync::MutexGuard<'_, Pool> {
    POOL.lock_py_attached(py)
        .unwrap_or_else(PoisonError::into_inner)
}

/// The pool's reference is the buffer's only one: no result, view or other object uses it.
#[expect(
    deprecated,
    reason = "reference counts are exact under the GIL; abi3 builds never load free-threaded"
)]
fn is_idle(py: Python<'_>, b: &Py<PyAny>) -> bool {
    b.get_refcnt(py) == 1
}

/// Entries of a buffer if it is still one the pool can hand out: a 1-D, C-contiguous,
/// writeable float64 array (a caller holding `result.base` could have changed its flags).
fn usable_len(py: Python<'_>, b: &Py<PyAny>) -> Option<usize> {
    let a = b.bind(py).cast::<PyArray1<f64>>().ok()?;
    (a.is_c_contiguous() && a.try_readwrite().is_ok()).then(|| a.len())
}

/// Bytes of a buffer (0 if it is no longer a 1-D float64 array).
fn buf_bytes(py: Python<'_>, b: &Py<PyAny>) -> usize {
    b.bind(py)
        .cast::<PyArray1<f64>>()
        .map_or(0, |a| a.len() * F64_BYTES)
}

impl Pool {
    fn bytes(&self, py: Python<'_>) -> usize {
        self.buffers.iter().map(|b| buf_bytes(py, b)).sum()
    }

    /// Claims the smallest idle buffer of `len..=2 len` entries (moved to the back) that no
    /// weak reference can reach (`weakrefs` is `weakref.getweakrefcount`): a weak reference
    /// does not count in the reference count, yet would hand out the buffer, and with it the
    /// next result's memory. Such a buffer waits to be evicted (its weak references then die,
    /// as those of a freed array).
    fn claim(
        &mut self,
        py: Python<'_>,
        len: usize,
        weakrefs: &Bound<'_, PyAny>,
    ) -> Option<Py<PyAny>> {
        let mut best: Option<(usize, usize)> = None;
        for (i, b) in self.buffers.iter().enumerate() {
            if !is_idle(py, b)
                || !weakrefs
                    .call1((b.bind(py),))
                    .and_then(|n| n.extract::<usize>())
                    .is_ok_and(|n| n == 0)
            {
                continue;
            }
            if let Some(l) = usable_len(py, b)
                && l >= len
                && l / 2 <= len
                && best.is_none_or(|(_, bl)| l < bl)
            {
                best = Some((i, l));
            }
        }
        let (i, _) = best?;
        let b = self.buffers.remove(i);
        let out = b.clone_ref(py);
        self.buffers.push(b);
        self.reuses += 1;
        Some(out)
    }

    /// Keeps `buf` (`bytes` long) if it fits, evicting idle buffers (least recently used first)
    /// into `evicted` as needed.
    fn keep(
        &mut self,
        py: Python<'_>,
        buf: &Bound<'_, PyAny>,
        bytes: usize,
        evicted: &mut Vec<Py<PyAny>>,
    ) {
        let mut total = self.bytes(py);
        while total + bytes > self.max_bytes || self.buffers.len() >= MAX_BUFFERS {
            let Some(i) = self.buffers.iter().position(|b| is_idle(py, b)) else {
                return;
            };
            let b = self.buffers.remove(i);
            total -= buf_bytes(py, &b);
            evicted.push(b);
        }
        self.buffers.push(buf.clone().unbind());
        self.allocations += 1;
    }
}

/// An uninitialised C-contiguous float64 array of `shape`: a view of a pooled buffer when the
/// output is large enough and the pool is on, else `numpy.empty`. The caller must write every
/// entry before anyone reads it (a reused buffer holds an earlier result's numbers).
pub fn empty<'py, D: numpy::ndarray::Dimension>(
    py: Python<'py>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyArray<f64, D>>> {
    let len = shape
        .iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .filter(|l| l.checked_mul(F64_BYTES).is_some())
        .ok_or_else(|| param_err("output too large".to_owned()))?;
    let bytes = len * F64_BYTES;
    let np_empty = py.import("numpy")?.getattr("empty")?;
    let shape_tuple = pyo3::types::PyTuple::new(py, shape)?;
    if bytes < MIN_BYTES || bytes > lock(py).max_bytes {
        return Ok(np_empty
            .call1((shape_tuple,))?
            .cast_into::<PyArray<f64, D>>()?);
    }
    let weakrefs = py.import("weakref")?.getattr("getweakrefcount")?;
    let claimed = lock(py).claim(py, len, &weakrefs);
    let buf = if let Some(b) = claimed {
        b.into_bound(py)
    } else {
        let b = np_empty.call1((len,))?;
        let mut evicted = Vec::new();
        lock(py).keep(py, &b, bytes, &mut evicted);
        drop(evicted); // freed outside the lock
        b
    };
    // A view of the first `len` entries, shaped: `result.base` is the buffer.
    let head = buf.get_item(PySlice::new(py, 0, len as isize, 1))?;
    Ok(head
        .call_method1("reshape", (shape_tuple,))?
        .cast_into::<PyArray<f64, D>>()?)
}

/// Reads [`ENV_VAR`] (at import).
pub fn init_from_env(py: Python<'_>) -> PyResult<()> {
    let Ok(v) = std::env::var(ENV_VAR) else {
        return Ok(());
    };
    let mib: usize = v.trim().parse().map_err(|_| {
        param_err(format!(
            "{ENV_VAR} must be a whole number of MiB (0 turns the output pool off), got {v:?}"
        ))
    })?;
    let max = mib
        .checked_mul(1 << 20)
        .ok_or_else(|| param_err(format!("{ENV_VAR} is too large: {v:?}")))?;
    set_output_pool(py, max);
    Ok(())
}

/// Forgets every buffer of the output pool.
///
/// Idle buffers are freed now; buffers still used by results are freed with their last
/// view, as any NumPy array. The pool stays on and fills again with later calls.
///
/// Returns:
///     The bytes of the idle buffers freed.
#[pyfunction]
pub fn release_output_pool(py: Python<'_>) -> usize {
    let (taken, idle_bytes) = {
        let mut pool = lock(py);
        let idle: usize = pool
            .buffers
            .iter()
            .filter(|b| is_idle(py, b))
            .map(|b| buf_bytes(py, b))
            .sum();
        (std::mem::take(&mut pool.buffers), idle)
    };
    drop(taken); // outside the lock
    idle_bytes
}

/// Sets the bound of the output pool in bytes (0 turns it off), releases its buffers
/// (`release_output_pool`) and zeroes its counters.
///
/// Raises:
///     OverflowError: `max_bytes` negative.
#[pyfunction]
#[pyo3(signature = (max_bytes))]
pub fn set_output_pool(py: Python<'_>, max_bytes: usize) {
    {
        let mut pool = lock(py);
        pool.max_bytes = max_bytes;
        pool.reuses = 0;
        pool.allocations = 0;
    }
    release_output_pool(py);
}

/// The state of the output pool of `batch_filter`, `batch_filter_ll` and
/// `batch_filter_many`.
///
/// Fresh outputs of at least `min_bytes` (1 MiB) are views of buffers the pool keeps:
/// when every view of a result (slices, `.base`, memoryviews included) is gone, the
/// buffer is idle and the next output of `len` to `2 len` entries is written into it
/// instead of into new memory. Pages of new large arrays are zeroed by the kernel on first
/// touch (≈ 10 ns a sample of `batch_filter`'s ~100 bytes of outputs); reused ones are
/// not. A buffer still used by a live array is never handed out, from any thread. The pool
/// keeps at most `max_buffers` (8) buffers and `max_bytes` in all (512 MiB by default,
/// buffers in use included; idle ones are evicted, least recently used first, to make room,
/// and outputs that do not fit are not pooled). Set the bound with `set_output_pool`
/// or, at import, the environment variable `STRUT_KF_OUTPUT_POOL_MB` (MiB; 0 = off).
///
/// Returns:
///     `enabled`, `max_bytes`, `max_buffers`, `min_bytes`, `buffers` and
///     `bytes` (kept, in use or idle), `idle_buffers`, `idle_bytes`, and since import
///     or the last `set_output_pool`: `reuses` (outputs written into an idle
///     buffer) and `allocations` (buffers allocated and kept).
#[pyfunction]
pub fn output_pool_info(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    let pool = lock(py);
    let (mut idle, mut idle_bytes) = (0usize, 0usize);
    for b in &pool.buffers {
        if is_idle(py, b) {
            idle += 1;
            idle_bytes += buf_bytes(py, b);
        }
    }
    d.set_item("enabled", pool.max_bytes > 0)?;
    d.set_item("max_bytes", pool.max_bytes)?;
    d.set_item("max_buffers", MAX_BUFFERS)?;
    d.set_item("min_bytes", MIN_BYTES)?;
    d.set_item("buffers", pool.buffers.len())?;
    d.set_item("bytes", pool.bytes(py))?;
    d.set_item("idle_buffers", idle)?;
    d.set_item("idle_bytes", idle_bytes)?;
    d.set_item("reuses", pool.reuses)?;
    d.set_item("allocations", pool.allocations)?;
    Ok(d)
}
