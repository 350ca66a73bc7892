//! The reader: a streaming record layer over mcap's sans-io [`LinearReader`](mcap::sans_io::LinearReader), typed decoding,
//! [`read_recording`] / [`read_run`] (whole streams) and [`StrutEvents`] (one strut's streams
//! merged in time order, bounded memory).
//!
//! Its layers, one file each: `records` (the MCAP record stream, bounds and truncation),
//! `decoding` (channels and typed messages), `feed` (the decoder on its own thread), `whole`
//! (whole-file reading) and `merged` (the time-ordered events of one strut).

/// What the reader does with two samples of one topic that share a timestamp.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum DuplicatePolicy {
    /// Keep both, in file order (the default; the core's run model allows non-decreasing time).
    #[default]
    Keep,
    /// Fail with [`IoError::DuplicateTime`](crate::IoError::DuplicateTime).
    Reject,
}

/// Options of the readers.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub struct ReadOptions {
    /// Return the intact part of a truncated file instead of failing (the cut is reported in
    /// [`Recording::truncated`] / [`StrutEvents::truncated`]).
    pub allow_truncated: bool,
    /// Duplicate-timestamp policy.
    pub duplicates: DuplicatePolicy,
    /// Check chunk and data-section CRCs (default true).
    pub validate_crcs: bool,
    /// [`events`] only: decompress and decode on a second thread (default false), which hands
    /// the decoded messages over in batches through a bounded queue (at most a few times 8192
    /// samples in flight). Same events, same errors, in the same order.
    pub background: bool,
}

impl Default for ReadOptions {
    fn default() -> Self {
        ReadOptions {
            allow_truncated: false,
            duplicates: DuplicatePolicy::Keep,
            validate_crcs: true,
            background: false,
        }
    }
}

impl ReadOptions {
    /// Default options that return the intact part of a truncated file.
    pub fn allow_truncated() -> Self {
        ReadOptions {
            allow_truncated: true,
            ..ReadOptions::default()
        }
    }
    /// These options with (or without) decoding on a second thread ([`ReadOptions::background`]).
    #[must_use]
    pub fn background(mut self, background: bool) -> Self {
        self.background = background;
        self
    }
    /// These options with the given duplicate policy.
    #[must_use]
    pub fn duplicates(mut self, policy: DuplicatePolicy) -> Self {
        self.duplicates = policy;
        self
    }
}

mod decoding;
mod feed;
mod merged;
mod records;
mod whole;

pub(crate) use decoding::*;
pub(crate) use feed::{Batches, Produce, spawn};
pub use merged::*;
pub(crate) use records::*;
pub use whole::*;
