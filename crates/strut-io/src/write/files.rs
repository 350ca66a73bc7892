//! One call a file: [`write_run`], [`write_run_with_estimates`], [`write_runs`].

use super::WriteStats;
use super::WriterOptions;
use super::writer::RunWriter;
use crate::error::IoError;
use crate::schema::EstimateSample;
use std::path::Path;
use strut_kf::strut::run::Run;

/// Writes one run to a new file at `path` (strut `run.strut`; its metadata goes into the
/// `strut_kf.run` record).
pub fn write_run(
    path: impl AsRef<Path>,
    run: &Run,
    opts: &WriterOptions,
) -> Result<WriteStats, IoError> {
    let mut w = RunWriter::create(path, opts)?;
    w.add_strut(&run.strut)?;
    for (k, v) in &run.metadata {
        w.set_metadata(k, v)?;
    }
    w.write_run(run)?;
    w.finish()
}

/// Writes one run and its estimates to a new file at `path`.
pub fn write_run_with_estimates(
    path: impl AsRef<Path>,
    run: &Run,
    estimates: &[(u64, EstimateSample)],
    opts: &WriterOptions,
) -> Result<WriteStats, IoError> {
    let mut w = RunWriter::create(path, opts)?;
    w.add_strut(&run.strut)?;
    for (k, v) in &run.metadata {
        w.set_metadata(k, v)?;
    }
    w.write_run_with_estimates(run, estimates)?;
    w.finish()
}

/// Writes several struts' runs into one file (e.g. `leg1`…`leg6`); each run's metadata goes into
/// its `strut_kf.strut.<S>` record. The runs are written one after the other.
pub fn write_runs(
    path: impl AsRef<Path>,
    runs: &[Run],
    opts: &WriterOptions,
) -> Result<WriteStats, IoError> {
    let mut w = RunWriter::create(path, opts)?;
    for run in runs {
        w.add_strut(&run.strut)?;
        for (k, v) in &run.metadata {
            w.set_strut_metadata(&run.strut, k, v)?;
        }
    }
    for run in runs {
        w.write_run(run)?;
    }
    w.finish()
}
