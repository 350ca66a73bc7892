//! The MCAP file format of a strut-kf run: a streaming writer and reader.
//!
//! A run file holds, for each strut `S` (default `strut`; several per file, e.g. `leg1`…`leg6`),
//! JSON messages with `jsonschema` schemas on `/S/accel` (or `/S/accel_block`), `/S/encoder`,
//! `/S/reference`, `/S/truth` and `/S/estimate`, plus a `strut_kf.run` metadata record. The
//! contract is `docs/mcap-schema.md`; Foxglove, the Python `mcap` package and `@mcap/core` open
//! these files with nothing else installed.
//!
//! The in-memory form is the core's run model ([`strut_kf::strut::run::Run`]). [`pipeline`] is the
//! streaming read → fuse → write pass of `strut fuse`; [`synthetic`] writes the long synthetic
//! runs its throughput is measured on.
//!
//! Other recordings fill the same run model: [`ros2`] reads ROS 2 bags (CDR messages through
//! the `cdr` crate, `docs/ros2.md`), [`csv_import`] turns CSV files into run files, and
//! [`Input`] is the one place a command opens its input, whichever kind it is.
//!
//! ```
//! use strut_io::{read_run, write_run, WriterOptions};
//! use strut_kf::strut::run::{PositionStream, Run};
//!
//! let dir = std::env::temp_dir().join(format!("strut-io-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! let path = dir.join("run.mcap");
//! let mut run = Run { strut: "strut".into(), ..Run::default() };
//! run.encoder = PositionStream {
//!     t_ns: vec![0, 1_000_000],
//!     position_m: vec![0.0, 3.3e-6],
//!     count: Some(vec![0, 1]),
//!     valid: vec![true, true],
//! };
//! write_run(&path, &run, &WriterOptions::default()).unwrap();
//! assert_eq!(read_run(&path, "strut").unwrap(), run);
//! # std::fs::remove_dir_all(&dir).unwrap();
//! ```
//!
//! Samples round-trip bit for bit: `serde_json` prints the shortest decimal that parses back to
//! the same `f64`, and this crate turns on `serde_json`'s `float_roundtrip` feature so that
//! parsing is exact too (without it, parsing may be off by one ulp).

pub mod app;
pub mod config;
pub mod csv_import;
mod error;
mod fastjson;
pub mod fleet;
pub mod hexapod;
mod input;
mod inspect;
pub mod pipeline;
mod read;
pub mod ros2;
pub mod schema;
mod sink;
pub mod synthetic;
mod write;

pub use error::{IoError, Location};
pub use input::{Input, InputEvents, InputKind, inspect_recording, is_ros2};
pub use inspect::{Inspection, TopicInfo, inspect};
pub use read::{
    DuplicatePolicy, Event, ReadOptions, Recording, StrutEvents, events, read_estimates,
    read_recording, read_run, read_run_with,
};
pub use schema::{
    AccelBlock, AccelSample, EncoderSample, EstimateSample, ReferenceSample, TopicKind, TruthSample,
};
pub use write::{
    AccelLayout, Compression, EstimateLayout, JsonChannel, RunWriter, Stamp, WriteStats,
    WriterOptions, write_run, write_run_with_estimates, write_runs,
};
