//! `progress=` of the long calls (`paper_table`, `tune`, `fuse`, `fuse_file`): the bar or the
//! caller's callback lives in Python (`strut_kf._progress.Reporter`, shared with
//! `fleet.fuse_many`); the Rust work calls its `update(done, total)` with the GIL taken for
//! that call only. Conversion only: what counts as progress is the library's (filter passes of
//! a tuning, seeds of a table).

use pyo3::prelude::*;

/// One `Reporter`, or nothing when `progress` is `None` or `False`.
pub struct Bar {
    reporter: Option<(Py<PyAny>, Py<PyAny>)>,
}

impl Bar {
    /// A reporter for `progress` (`True`, a callable, `None` or `False`) over `total` steps of
    /// `unit`, labelled `desc`.
    pub fn new(
        py: Python<'_>,
        progress: Option<&Bound<'_, PyAny>>,
        total: usize,
        desc: &str,
        unit: &str,
    ) -> PyResult<Self> {
        let Some(p) = progress.filter(|p| !p.is_none() && p.is_truthy().unwrap_or(true)) else {
            return Ok(Bar { reporter: None });
        };
        let reporter = py
            .import("strut_kf._progress")?
            .getattr("Reporter")?
            .call1((p.clone(), total, desc, unit))?;
        let update = reporter.getattr("update")?.unbind();
        Ok(Bar {
            reporter: Some((reporter.unbind(), update)),
        })
    }

    /// `update(done, total)`, from any thread without the GIL. A failing callback must not stop
    /// the work: its exception is printed, not raised.
    pub fn report(&self, done: usize, total: usize) {
        if let Some((_, update)) = &self.reporter {
            Python::attach(|py| {
                if let Err(e) = update.call1(py, (done, total)) {
                    e.print(py);
                }
            });
        }
    }

    /// Closes the bar (with the GIL held).
    pub fn close(&self, py: Python<'_>) -> PyResult<()> {
        if let Some((r, _)) = &self.reporter {
            r.call_method0(py, "close")?;
        }
        Ok(())
    }
}
