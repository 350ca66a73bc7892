//! [`Input`]: the one place where a command's input is opened, whatever recorded it — a strut
//! run file (this crate's MCAP format) or a ROS 2 bag (an `.mcap` file or a `ros2 bag record`
//! directory, read through a [`Ros2Mapping`]). Every command (`fuse`, `tune`, `calibrate`,
//! `allan`, `info`) asks it for the run, a window of it or its merged events, so every command
//! reads every kind of recording.
//!
//! A strut run file streams ([`crate::events`]). A ROS 2 bag is read whole into memory once
//! ([`crate::ros2::read_ros2`]) and its events are merged from that run ([`RunEvents`]): a
//! streaming `fuse` of a bag therefore holds the bag's samples in memory (about 17 bytes an
//! accelerometer sample), unlike a strut run file.

use std::cell::OnceCell;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use strut_kf::strut::run::Run;

use crate::error::IoError;
use crate::inspect::{Inspection, inspect};
use crate::read::{ReadOptions, StrutEvents, events, read_run_with};
use crate::ros2::{
    Ros2Mapping, Ros2Options, Ros2Report, Ros2Run, is_bag_dir, is_ros2_file, read_ros2,
    recording_files,
};
use crate::schema::{AccelSample, EncoderSample, ReferenceSample};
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
    /// The bag, read once.
    bag: OnceCell<Arc<Ros2Run>>,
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
            bag: OnceCell::new(),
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
            bag: OnceCell::new(),
        })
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

    fn bag(&self) -> Result<Option<&Arc<Ros2Run>>, IoError> {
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
        Ok(Some(self.bag.get_or_init(|| Arc::new(run))))
    }

    /// A ROS 2 bag's reading report (reads the bag if it was not read yet); `None` for a strut
    /// run file.
    pub fn ros2_report(&self) -> Result<Option<&Ros2Report>, IoError> {
        Ok(self.bag()?.map(|b| &b.report))
    }

    /// The notes a command prints about the reading (a bag's dropped or invalid samples);
    /// empty for a strut run file or a bag not read yet.
    pub fn notes(&self) -> Vec<String> {
        self.bag.get().map(|b| b.report.notes()).unwrap_or_default()
    }

    fn strut_check(&self, b: &Ros2Run, strut: &str) -> Result<(), IoError> {
        if b.run.strut == strut {
            Ok(())
        } else {
            Err(IoError::StrutNotFound {
                path: self.path.clone(),
                strut: strut.to_owned(),
                available: vec![b.run.strut.clone()],
            })
        }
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
                self.strut_check(b, strut)?;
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
        match self.bag()? {
            Some(b) => {
                self.strut_check(b, strut)?;
                let run = &b.run;
                let end = match run.accel.t_ns.first() {
                    Some(&t0) if window_s.is_finite() && window_s >= 0.0 => {
                        t0.saturating_add((window_s * 1e9) as u64)
                    }
                    _ => u64::MAX,
                };
                Ok((run.window(end), None))
            }
            None => pipeline::read_window(&self.path, strut, window_s)
                .map(|(r, e)| (r, e.map(|e| e.to_string())))
                .map_err(hint),
        }
    }

    /// The merged events of `strut`, as [`crate::events`] yields them.
    pub fn events(&self, strut: &str, opts: &ReadOptions) -> Result<InputEvents, IoError> {
        match self.bag()? {
            Some(b) => {
                self.strut_check(b, strut)?;
                let cut = self.cut(b, opts.allow_truncated)?;
                Ok(InputEvents::Memory(RunEvents::new(Arc::clone(b), cut)))
            }
            None => events(&self.path, strut, opts)
                .map(|e| InputEvents::File(Box::new(e)))
                .map_err(hint),
        }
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

/// A strut's events from an input: streamed from a run file, or merged from a run in memory.
pub enum InputEvents {
    /// A strut run file, streamed.
    File(Box<StrutEvents>),
    /// A run in memory (a ROS 2 bag).
    Memory(RunEvents),
}

impl InputEvents {
    /// The strut's user metadata ([`StrutEvents::metadata`]).
    pub fn metadata(&self) -> Vec<(String, String)> {
        match self {
            InputEvents::File(e) => e.metadata(),
            InputEvents::Memory(e) => e.run.run.metadata.clone(),
        }
    }

    /// Where the input was cut, once the iteration is done (with `allow_truncated`).
    pub fn truncated(&self) -> Option<String> {
        match self {
            InputEvents::File(e) => e.truncated().map(ToString::to_string),
            InputEvents::Memory(e) => e.cut.clone(),
        }
    }
}

impl Iterator for InputEvents {
    type Item = Result<Event, IoError>;
    fn next(&mut self) -> Option<Self::Item> {
        match self {
            InputEvents::File(e) => e.next(),
            InputEvents::Memory(e) => e.next().map(Ok),
        }
    }
}

/// The accelerometer, encoder and reference samples of a run in memory, merged in time order
/// as [`StrutEvents`] merges a file's (equal times: accelerometer, encoder, reference).
pub struct RunEvents {
    run: Arc<Ros2Run>,
    next: [usize; 3],
    cut: Option<String>,
}

impl RunEvents {
    fn new(run: Arc<Ros2Run>, cut: Option<String>) -> RunEvents {
        RunEvents {
            run,
            next: [0; 3],
            cut,
        }
    }
}

impl Iterator for RunEvents {
    type Item = Event;
    fn next(&mut self) -> Option<Event> {
        let run = &self.run.run;
        let streams = [
            &run.accel.t_ns,
            &run.encoder.t_ns,
            run.reference.as_ref().map_or(&NO_TIMES, |r| &r.t_ns),
        ];
        let mut best: Option<(u64, usize)> = None;
        for (k, t) in streams.iter().enumerate() {
            if let Some(&tk) = t.get(self.next[k])
                && best.is_none_or(|(bt, _)| tk < bt)
            {
                best = Some((tk, k));
            }
        }
        let (t_ns, k) = best?;
        let i = self.next[k];
        self.next[k] += 1;
        Some(match k {
            0 => Event::Accel {
                t_ns,
                sample: AccelSample {
                    accel_mps2: run.accel.accel_mps2[i],
                    cross_y_mps2: None,
                    cross_z_mps2: None,
                    temperature_c: None,
                    valid: run.accel.valid[i],
                },
            },
            1 => Event::Encoder {
                t_ns,
                sample: EncoderSample {
                    position_m: run.encoder.position_m[i],
                    count: None,
                    valid: run.encoder.valid[i],
                },
            },
            _ => {
                let r = run.reference.as_ref()?;
                Event::Reference {
                    t_ns,
                    sample: ReferenceSample {
                        position_m: r.position_m[i],
                        valid: r.valid[i],
                    },
                }
            }
        })
    }
}

/// The times of a stream the run does not have.
static NO_TIMES: Vec<u64> = Vec::new();

/// Whether `path` is a ROS 2 bag: a bag directory, or an MCAP file with CDR/`ros2msg`
/// channels.
pub fn is_ros2(path: &Path) -> bool {
    is_bag_dir(path) || (path.is_file() && is_ros2_file(path))
}
