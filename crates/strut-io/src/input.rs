//! [`Input`]: the one place where a command's input is opened, whatever recorded it — a strut
//! run file (this crate's MCAP format) or a ROS 2 bag (an `.mcap` file or a `ros2 bag record`
//! directory, read through a [`Ros2Mapping`]). Every command (`fuse`, `tune`, `calibrate`,
//! `allan`, `info`) asks it for the run, a window of it or its merged events, so every command
//! reads every kind of recording.
//!
//! Both stream with bounded memory: a strut run file through [`crate::events`], a ROS 2 bag
//! through [`Ros2Events`] (file after file of a bag directory), each decoding on the reading
//! thread of `crate::read::feed` when asked to ([`ReadOptions::background`]). The commands that
//! need a run whole (`tune`, `calibrate`, `allan`, `info`, `fuse --smooth`) read it whole
//! ([`crate::ros2::read_ros2`]); `fuse`'s `auto` configuration reads only its window.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::{Mutex, OnceLock};

use strut_kf::strut::run::Run;

use crate::app::AppError;
use crate::error::IoError;
use crate::inspect::{Inspection, inspect};
use crate::read::{ReadOptions, StrutEvents, events, read_run_with};
use crate::ros2::{
    MappingOverrides, ReportSlot, Ros2Events, Ros2Mapping, Ros2Options, Ros2Report, Ros2Run,
    is_bag_dir, is_ros2_file, read_bag, read_ros2, recording_files,
};
use crate::{Event, pipeline};

/// What an input is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum InputKind {
    /// A strut run file (`docs/mcap-schema.md`).
    StrutRun,
    /// A ROS 2 bag (file or directory) with a mapping.
    Ros2,
}

/// A command's input (see the module docs of `strut_io::input`).
#[derive(Debug)]
pub struct Input {
    path: PathBuf,
    ros2: Option<(Ros2Mapping, Ros2Options)>,
    /// The bag's run, read whole once (for the commands that need it whole).
    bag: OnceLock<Ros2Run>,
    /// The report of the last reading of the bag that came to its end.
    report: ReportSlot,
}

/// The hint of every error about an unmapped bag.
const MAP_HINT: &str = "map its topics with --accel-topic T --accel-axis x|y|z|a,b,c \
                        --encoder-topic T [--joint J] or --ros2-map FILE (docs/ros2.md)";

impl Input {
    /// A strut run file.
    pub fn run_file(path: impl Into<PathBuf>) -> Input {
        Input {
            path: path.into(),
            ros2: None,
            bag: OnceLock::new(),
            report: Arc::new(Mutex::new(None)),
        }
    }

    /// Opens `path`: with a mapping, a ROS 2 bag (file or directory); without one, a strut
    /// run file. A directory needs a mapping and a `metadata.yaml` (else it is not one
    /// recording); the error says which.
    pub fn open(
        path: impl Into<PathBuf>,
        mapping: Option<Ros2Mapping>,
        opts: Ros2Options,
    ) -> Result<Input, IoError> {
        let path = path.into();
        if mapping.is_none() && path.is_dir() {
            let files = recording_files(&path)?;
            return Err(IoError::Ros2 {
                detail: format!(
                    "a ROS 2 bag ({} file{}): {MAP_HINT}; its topics: {}",
                    files.len(),
                    if files.len() == 1 { "" } else { "s" },
                    topics_of(&files[0])
                ),
                path,
            });
        }
        Ok(Input {
            path,
            ros2: mapping.map(|m| (m, opts)),
            bag: OnceLock::new(),
            report: Arc::new(Mutex::new(None)),
        })
    }

    /// Opens `path` as a reading command's ROS 2 options say (`docs/ros2.md`): the mapping
    /// file `map_file` with the fields of `overrides` over it ([`Ros2Mapping::resolve`]), and
    /// `strict` ([`Ros2Options::strict`]); without any ROS 2 option, a strut run file, and
    /// `strict` is refused (it applies to bags). The CLI's flags and Python's keyword
    /// arguments both come here.
    pub fn open_with(
        path: impl Into<PathBuf>,
        map_file: Option<&Path>,
        overrides: &MappingOverrides,
        strict: bool,
    ) -> Result<Input, AppError> {
        let mapping = Ros2Mapping::resolve(map_file, overrides).map_err(AppError::Usage)?;
        if mapping.is_none() && strict {
            return Err(AppError::Usage(
                "strict applies to ROS 2 bags: give a mapping (an accelerometer topic and axis and an encoder topic, or a mapping file)".to_owned(),
            ));
        }
        let opts = Ros2Options {
            strict,
            ..Ros2Options::default()
        };
        Ok(Input::open(path, mapping, opts)?)
    }

    /// The path as given.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// What the input is.
    pub fn kind(&self) -> InputKind {
        if self.ros2.is_some() {
            InputKind::Ros2
        } else {
            InputKind::StrutRun
        }
    }

    /// The ROS 2 mapping, for a bag.
    pub fn mapping(&self) -> Option<&Ros2Mapping> {
        self.ros2.as_ref().map(|(m, _)| m)
    }

    fn bag(&self) -> Result<Option<&Ros2Run>, IoError> {
        let Some((m, o)) = &self.ros2 else {
            return Ok(None);
        };
        if let Some(b) = self.bag.get() {
            return Ok(Some(b));
        }
        let opts = Ros2Options {
            allow_truncated: true,
            ..*o
        };
        let run = read_ros2(&self.path, m, &opts)?;
        self.set_report(run.report.clone());
        Ok(Some(self.bag.get_or_init(|| run)))
    }

    fn set_report(&self, r: Ros2Report) {
        if let Ok(mut s) = self.report.lock() {
            *s = Some(r);
        }
    }

    fn last_report(&self) -> Option<Ros2Report> {
        self.report.lock().ok().and_then(|r| r.clone())
    }

    /// A ROS 2 bag's reading report: that of the last reading that came to the bag's end (a
    /// fuse pass, a whole read), else the bag is read whole for it; `None` for a strut run
    /// file.
    pub fn ros2_report(&self) -> Result<Option<Ros2Report>, IoError> {
        if self.ros2.is_none() {
            return Ok(None);
        }
        if let Some(r) = self.last_report() {
            return Ok(Some(r));
        }
        Ok(self.bag()?.map(|b| b.report.clone()))
    }

    /// The notes a command prints about the reading (a bag's dropped or invalid samples);
    /// empty for a strut run file or a bag not read to its end yet.
    pub fn notes(&self) -> Vec<String> {
        self.last_report().map(|r| r.notes()).unwrap_or_default()
    }

    /// Samples the last reading of a bag dropped because their stamp went backwards (every
    /// stream): the reader's share of a fused report's `out_of_order` (0 for a run file). The
    /// streaming fuse counts them itself ([`crate::Event::OutOfOrder`]); a fuse of the run read
    /// whole (`smooth`) adds these.
    pub fn out_of_order(&self) -> u64 {
        self.last_report().map_or(0, |r| r.backwards.iter().sum())
    }

    /// Flags [`strut_kf::strut::fusion::flags::OUT_OF_ORDER`] on the estimates of the run
    /// [`Self::read_run_with`] read (one per accelerometer sample, the encoder latency
    /// `latency_ns` removed) where a bag's reader dropped samples for a backwards stamp, as the
    /// streaming fuse flags them; nothing for a run file.
    pub fn flag_out_of_order(
        &self,
        estimates: &mut [strut_kf::strut::fusion::Estimate<f64>],
        latency_ns: u64,
    ) {
        if let Some(b) = self.bag.get() {
            pipeline::flag_dropped(estimates, &b.dropped, latency_ns);
        }
    }

    /// The strut name of a bag is its mapping's.
    fn ros2_strut_check(&self, strut: &str) -> Result<(), IoError> {
        match &self.ros2 {
            Some((m, _)) if m.strut != strut => Err(IoError::StrutNotFound {
                path: self.path.clone(),
                strut: strut.to_owned(),
                available: vec![m.strut.clone()],
            }),
            _ => Ok(()),
        }
    }

    /// The bag's merged events, streamed.
    fn ros2_events(
        &self,
        (m, o): &(Ros2Mapping, Ros2Options),
        strut: &str,
        opts: &ReadOptions,
    ) -> Result<Ros2Events, IoError> {
        self.ros2_strut_check(strut)?;
        let ro = Ros2Options {
            allow_truncated: opts.allow_truncated,
            ..*o
        };
        Ok(Ros2Events::open(&self.path, m, &ro, opts.background)?
            .report_to(Arc::clone(&self.report)))
    }

    fn cut(&self, b: &Ros2Run, allow_truncated: bool) -> Result<Option<String>, IoError> {
        match &b.truncated {
            Some(e) if !allow_truncated => Err(IoError::Ros2 {
                path: self.path.clone(),
                detail: e.to_string(),
            }),
            Some(e) => Ok(Some(e.to_string())),
            None => Ok(None),
        }
    }

    /// The strut a command uses when the user names none: a bag's mapped strut, or
    /// [`pipeline::default_strut`] of a run file.
    pub fn default_strut(&self) -> Result<String, IoError> {
        match &self.ros2 {
            Some((m, _)) => Ok(m.strut.clone()),
            None => pipeline::default_strut(&self.path).map_err(hint),
        }
    }

    /// The run of `strut` and, when `opts.allow_truncated` let one pass, where the input was
    /// cut.
    pub fn read_run_with(
        &self,
        strut: &str,
        opts: &ReadOptions,
    ) -> Result<(Run, Option<String>), IoError> {
        match self.bag()? {
            Some(b) => {
                self.ros2_strut_check(strut)?;
                let cut = self.cut(b, opts.allow_truncated)?;
                Ok((b.run.clone(), cut))
            }
            None => read_run_with(&self.path, strut, opts)
                .map(|(r, t)| (r, t.map(|e| e.to_string())))
                .map_err(hint),
        }
    }

    /// The first `window_s` seconds of `strut` ([`pipeline::read_window`]) and a read error
    /// inside the window, if one ended it.
    pub fn read_window(
        &self,
        strut: &str,
        window_s: f64,
    ) -> Result<(Run, Option<String>), IoError> {
        if let Some((m, o)) = &self.ros2 {
            self.ros2_strut_check(strut)?;
            let window_ns = if window_s.is_finite() && window_s >= 0.0 {
                (window_s * 1e9) as u64
            } else {
                u64::MAX
            };
            let opts = Ros2Options {
                allow_truncated: true,
                ..*o
            };
            let b = read_bag(&self.path, m, opts, Some(window_ns))?;
            return Ok((b.run, None));
        }
        pipeline::read_window(&self.path, strut, window_s)
            .map(|(r, e)| (r, e.map(|e| e.to_string())))
            .map_err(hint)
    }

    /// The merged events of `strut`, as [`crate::events`] yields them.
    pub fn events(&self, strut: &str, opts: &ReadOptions) -> Result<InputEvents, IoError> {
        if let Some(bag) = &self.ros2 {
            return Ok(InputEvents::Ros2(Box::new(
                self.ros2_events(bag, strut, opts)?,
            )));
        }
        events(&self.path, strut, opts)
            .map(|e| InputEvents::File(Box::new(e)))
            .map_err(hint)
    }

    /// [`inspect`] of every MCAP file of the input ([`inspect_recording`]).
    pub fn inspect(&self) -> Result<Vec<Inspection>, IoError> {
        inspect_recording(&self.path)
    }
}

/// [`inspect`] of every MCAP file of a recording: one file, or each file of a bag directory in
/// its `metadata.yaml`'s order. Needs no mapping.
pub fn inspect_recording(path: &Path) -> Result<Vec<Inspection>, IoError> {
    recording_files(path)?.iter().map(inspect).collect()
}

/// An error of the strut reader on a file that turns out to be a ROS 2 bag says how to map it.
fn hint(e: IoError) -> IoError {
    match e {
        IoError::NoStrut { path, topics } if is_ros2_file(&path) => IoError::Ros2 {
            detail: format!(
                "a ROS 2 bag: {MAP_HINT}; its topics: {}",
                if topics.is_empty() {
                    "none".to_owned()
                } else {
                    topics.join(", ")
                }
            ),
            path,
        },
        e => e,
    }
}

/// `topic (type)` of every channel of `file`, for an error.
fn topics_of(file: &Path) -> String {
    match inspect(file) {
        Ok(ins) if !ins.topics.is_empty() => ins
            .topics
            .iter()
            .map(|t| format!("{} ({})", t.topic, t.schema_name))
            .collect::<Vec<_>>()
            .join(", "),
        Ok(_) => "none".to_owned(),
        Err(e) => format!("unreadable ({e})"),
    }
}

/// A strut's events from an input, streamed: a strut run file's or a ROS 2 bag's.
pub enum InputEvents {
    /// A strut run file.
    File(Box<StrutEvents>),
    /// A ROS 2 bag.
    Ros2(Box<Ros2Events>),
}

impl InputEvents {
    /// The strut's user metadata ([`StrutEvents::metadata`], [`Ros2Events::metadata`]).
    pub fn metadata(&self) -> Vec<(String, String)> {
        match self {
            InputEvents::File(e) => e.metadata(),
            InputEvents::Ros2(e) => e.metadata(),
        }
    }

    /// Where the input was cut, once the iteration is done (with `allow_truncated`).
    pub fn truncated(&self) -> Option<String> {
        match self {
            InputEvents::File(e) => e.truncated().map(ToString::to_string),
            InputEvents::Ros2(e) => e.truncated().map(ToString::to_string),
        }
    }
}

impl Iterator for InputEvents {
    type Item = Result<Event, IoError>;
    fn next(&mut self) -> Option<Self::Item> {
        match self {
            InputEvents::File(e) => e.next(),
            InputEvents::Ros2(e) => e.next(),
        }
    }
}

/// Whether `path` is a ROS 2 bag: a bag directory, or an MCAP file with CDR/`ros2msg`
/// channels.
pub fn is_ros2(path: &Path) -> bool {
    is_bag_dir(path) || (path.is_file() && is_ros2_file(path))
}
