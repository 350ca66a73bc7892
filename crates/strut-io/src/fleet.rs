//! Many runs at once (`strut fuse DIR_OR_GLOB... -o OUTDIR/`, `strut_kf.fleet.fuse_many`):
//! which files a batch holds and where each one's outputs go ([`plan`]), the batch run on a
//! fixed number of threads, each file through the one-run application layer
//! ([`crate::app::fuse_input`]) ([`run_batch`], [`fuse_one`]), and the reports: one JSON file
//! a run ([`run_json`]) and one `summary.csv` ([`write_summary_csv`], columns
//! [`summary_columns`]).
//!
//! - **Inputs.** A directory is walked recursively for `*.mcap` files (sorted; symbolic links
//!   to directories are not followed; the output directory is skipped when it lies inside).
//!   A path that does not exist but holds `*`, `?` or `[` is a pattern, expanded here
//!   ([`glob`]), so that a quoted pattern works as the shell's would; a directory it matches
//!   is walked. Any other path is one file.
//! - **Outputs.** `OUTDIR/<name>.fused.mcap` and `OUTDIR/<name>.report.json`, where the
//!   run's *name* is its path relative to the directory given (a walked directory), the
//!   pattern's leading literal directories (a pattern), or its parent (a file), less a final
//!   `.mcap`. Two inputs that would write the same output are refused before anything runs;
//!   the same file reached twice is fused once.
//! - **Failures.** A file that cannot be fused is a row with its error; the others still run.
//!   A panic inside one run (a bug) is caught and reported as that run's error.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::io::Write as _;
use std::path::{Component, Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Instant;

use serde_json::Value;
use strut_kf::strut::fusion::FusionCounters;
use strut_kf::strut::metrics::ErrorStats;

use crate::app::{
    AppError, FuseOutcome, FuseRequest, counters_json, fuse_input, report_json, stats_json,
};
use crate::ros2::{Ros2Mapping, Ros2Options};
use crate::{Input, IoError};

/// The summary of a batch, beside the runs' outputs in the output directory.
pub const SUMMARY_CSV: &str = "summary.csv";
/// What a run's name gets for its fused output.
pub const FUSED_SUFFIX: &str = ".fused.mcap";
/// What a run's name gets for its JSON report.
pub const REPORT_SUFFIX: &str = ".report.json";

/// Characters that make a path that does not exist a pattern.
const GLOB_CHARS: [char; 3] = ['*', '?', '['];

/// Why a batch could not be planned or started (nothing was fused).
#[derive(Debug)]
#[non_exhaustive]
pub enum FleetError {
    /// No input was given.
    NoInputs,
    /// A path is neither a file, nor a directory, nor a pattern.
    NotFound(PathBuf),
    /// A pattern matched nothing.
    NoMatch(String),
    /// A directory (or what a pattern matched) holds no `.mcap` file.
    NoRuns(PathBuf),
    /// The output directory exists and is not a directory.
    OutDirNotDir(PathBuf),
    /// Two different inputs would write the same output.
    Collision {
        /// The output both would write.
        output: PathBuf,
        /// The first input.
        first: PathBuf,
        /// The second input.
        second: PathBuf,
    },
    /// A run's output is one of the batch's inputs.
    OverwritesInput(PathBuf),
    /// Zero threads were asked for.
    NoJobs,
    /// The request is wrong for every run (a bad option, a configuration file that cannot
    /// be read): the batch stopped at the first run that found it.
    Request(Box<AppError>),
    /// A directory could not be read or created, or the summary not written.
    Io {
        /// The path.
        path: PathBuf,
        /// What failed.
        error: std::io::Error,
    },
}

impl FleetError {
    /// Whether the request itself is wrong (a usage error), rather than the file system
    /// (a [`FleetError::Request`] counts: its own error says more).
    pub fn is_usage(&self) -> bool {
        matches!(
            self,
            FleetError::NoInputs
                | FleetError::Collision { .. }
                | FleetError::OverwritesInput(_)
                | FleetError::NoJobs
                | FleetError::Request(_)
        )
    }
}

impl fmt::Display for FleetError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FleetError::NoInputs => {
                f.write_str("no input given: name files, directories or patterns")
            }
            FleetError::NotFound(p) => write!(
                f,
                "{}: no such file or directory (and not a pattern: no *, ? or [)",
                p.display()
            ),
            FleetError::NoMatch(p) => write!(f, "{p}: the pattern matches no file"),
            FleetError::NoRuns(p) => write!(f, "{}: holds no .mcap file", p.display()),
            FleetError::OutDirNotDir(p) => write!(
                f,
                "{}: the output must be a directory for several runs, and this is a file",
                p.display()
            ),
            FleetError::Collision {
                output,
                first,
                second,
            } => write!(
                f,
                "{} and {} would both write {}: give their common parent directory (or a \
                 pattern from it) so that their relative paths differ",
                first.display(),
                second.display(),
                output.display()
            ),
            FleetError::OverwritesInput(p) => write!(
                f,
                "{}: a run's output would overwrite this input; choose another output directory",
                p.display()
            ),
            FleetError::NoJobs => f.write_str("the number of jobs must be at least 1"),
            FleetError::Request(e) => e.fmt(f),
            FleetError::Io { path, error } => write!(f, "{}: {error}", path.display()),
        }
    }
}

impl std::error::Error for FleetError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            FleetError::Io { error, .. } => Some(error),
            FleetError::Request(e) => Some(&**e),
            _ => None,
        }
    }
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> FleetError + '_ {
    move |error| FleetError::Io {
        path: path.to_owned(),
        error,
    }
}

/// Whether `s` is a pattern: it holds `*`, `?` or `[` (a path that exists is taken as it is).
pub fn is_pattern(s: &str) -> bool {
    s.contains(GLOB_CHARS)
}

/// Whether `strut fuse INPUTS -o OUTPUT` is a batch: more than one input, a pattern, or an
/// output that is a directory (it exists as one, or ends with a path separator). One file (or
/// one ROS 2 bag directory) into a file is the single-run form, exactly as before.
pub fn is_batch(inputs: &[PathBuf], output: &Path) -> bool {
    let out = output.as_os_str().to_string_lossy();
    if inputs.len() != 1 || output.is_dir() || out.ends_with('/') || out.ends_with('\\') {
        return true;
    }
    let p = &inputs[0];
    !p.exists() && is_pattern(&p.to_string_lossy())
}

/// One run of a batch: its input and where its outputs go.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlannedRun {
    /// The input, as found.
    pub input: PathBuf,
    /// The run's name: its path relative to the directory or pattern it came from, less a
    /// final `.mcap` (unique within the batch).
    pub name: PathBuf,
    /// `OUTDIR/<name>.fused.mcap`.
    pub output: PathBuf,
    /// `OUTDIR/<name>.report.json`.
    pub report: PathBuf,
}

/// The runs of a batch, in the order of the inputs given (each directory's files sorted).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Plan {
    /// The output directory (created by [`run_batch`]).
    pub out_dir: PathBuf,
    /// The runs.
    pub runs: Vec<PlannedRun>,
}

impl Plan {
    /// Where the summary goes.
    pub fn summary_path(&self) -> PathBuf {
        self.out_dir.join(SUMMARY_CSV)
    }
}

/// The file name without a final `.mcap` (any letter case).
fn strip_mcap(rel: &Path) -> PathBuf {
    let s = rel.as_os_str().to_string_lossy();
    match s.len().checked_sub(5) {
        Some(cut) if s.is_char_boundary(cut) && s[cut..].eq_ignore_ascii_case(".mcap") => {
            PathBuf::from(&s[..cut])
        }
        _ => rel.to_owned(),
    }
}

fn with_suffix(out_dir: &Path, name: &Path, suffix: &str) -> PathBuf {
    let mut p = out_dir.join(name).into_os_string();
    p.push(suffix);
    PathBuf::from(p)
}

fn is_mcap(p: &Path) -> bool {
    p.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
}

/// The `.mcap` files under `dir`, recursively and sorted, each with its path relative to
/// `base`; the subdirectory `skip` (the output directory, canonical) is not entered.
fn walk(
    dir: &Path,
    base: &Path,
    skip: Option<&Path>,
    out: &mut Vec<(PathBuf, PathBuf)>,
) -> Result<(), FleetError> {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .map_err(io_err(dir))?
        .collect::<Result<Vec<_>, _>>()
        .map_err(io_err(dir))?;
    entries.sort_by_key(std::fs::DirEntry::file_name);
    for e in entries {
        let path = e.path();
        let ft = e.file_type().map_err(io_err(&path))?;
        if ft.is_dir() {
            if !skip.is_some_and(|s| std::fs::canonicalize(&path).is_ok_and(|c| c == s)) {
                walk(&path, base, skip, out)?;
            }
        } else if is_mcap(&path) && (ft.is_file() || path.is_file()) {
            let rel = path.strip_prefix(base).unwrap_or(&path).to_owned();
            out.push((path, rel));
        }
    }
    Ok(())
}

/// Whether `name` matches the one-component pattern `pat`: `*` any run of characters, `?`
/// one character, `[abc]`, `[a-z]`, `[!abc]` (or `[^abc]`) one character of (not of) the
/// set; an unclosed `[` is itself. A leading `.` is matched only by a leading `.`, as the
/// shell does.
pub fn glob_match(pat: &str, name: &str) -> bool {
    let p: Vec<char> = pat.chars().collect();
    let n: Vec<char> = name.chars().collect();
    if n.first() == Some(&'.') && p.first() != Some(&'.') {
        return false;
    }
    // Iterative matching with one backtrack point (the last `*`).
    let (mut pi, mut ni) = (0, 0);
    let mut star: Option<(usize, usize)> = None;
    while ni < n.len() {
        let step = match p.get(pi) {
            Some('*') => {
                star = Some((pi, ni));
                pi += 1;
                continue;
            }
            Some('?') => Some(1),
            Some('[') => match class(&p[pi..], n[ni]) {
                Some((true, len)) => Some(len),
                Some((false, _)) => None,
                None => (n[ni] == '[').then_some(1),
            },
            Some(c) => (*c == n[ni]).then_some(1),
            None => None,
        };
        match (step, star) {
            (Some(len), _) => {
                pi += len;
                ni += 1;
            }
            (None, Some((sp, sn))) => {
                pi = sp + 1;
                ni = sn + 1;
                star = Some((sp, sn + 1));
            }
            (None, None) => return false,
        }
    }
    p[pi..].iter().all(|c| *c == '*')
}

/// A `[...]` class at the start of `p`: whether `c` is in it and the class's length; `None`
/// when it is not closed.
fn class(p: &[char], c: char) -> Option<(bool, usize)> {
    let mut i = 1;
    let negate = matches!(p.get(i), Some('!' | '^'));
    if negate {
        i += 1;
    }
    let mut hit = false;
    let mut first = true;
    while let Some(&x) = p.get(i) {
        if x == ']' && !first {
            return Some((hit != negate, i + 1));
        }
        first = false;
        if p.get(i + 1) == Some(&'-') && p.get(i + 2).is_some_and(|e| *e != ']') {
            hit |= (x..=p[i + 2]).contains(&c);
            i += 3;
        } else {
            hit |= x == c;
            i += 1;
        }
    }
    None
}

/// The paths a pattern matches (sorted), and its base: its leading components without a
/// pattern character. A `**` component matches any number of directories, itself included.
pub fn glob(pattern: &str) -> Result<(PathBuf, Vec<PathBuf>), FleetError> {
    let path = Path::new(pattern);
    let mut base = PathBuf::new();
    let mut rest: Vec<String> = Vec::new();
    for c in path.components() {
        let s = c.as_os_str().to_string_lossy();
        if rest.is_empty() && !(matches!(c, Component::Normal(_)) && is_pattern(&s)) {
            base.push(c);
        } else {
            rest.push(s.into_owned());
        }
    }
    let start = if base.as_os_str().is_empty() {
        PathBuf::from(".")
    } else {
        base.clone()
    };
    let mut found = BTreeSet::new();
    expand(&start, &rest, &mut found).map_err(io_err(&start))?;
    let strip = |p: PathBuf| {
        if base.as_os_str().is_empty() {
            p.strip_prefix(".").map(Path::to_owned).unwrap_or(p)
        } else {
            p
        }
    };
    let matches: Vec<PathBuf> = found.into_iter().map(strip).collect();
    Ok((base, matches))
}

fn expand(dir: &Path, rest: &[String], found: &mut BTreeSet<PathBuf>) -> std::io::Result<()> {
    let Some((head, tail)) = rest.split_first() else {
        found.insert(dir.to_owned());
        return Ok(());
    };
    if head == "**" {
        expand(dir, tail, found)?;
        for e in std::fs::read_dir(dir)? {
            let e = e?;
            if e.file_type()?.is_dir() && !e.file_name().to_string_lossy().starts_with('.') {
                expand(&e.path(), rest, found)?;
            }
        }
        return Ok(());
    }
    if !is_pattern(head) {
        let next = dir.join(head);
        if tail.is_empty() {
            if next.exists() {
                found.insert(next);
            }
        } else if next.is_dir() {
            expand(&next, tail, found)?;
        }
        return Ok(());
    }
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(()); // a file where a directory was wanted: no match there
    };
    for e in entries {
        let e = e?;
        if glob_match(head, &e.file_name().to_string_lossy()) {
            let p = e.path();
            if tail.is_empty() {
                found.insert(p);
            } else if p.is_dir() {
                expand(&p, tail, found)?;
            }
        }
    }
    Ok(())
}

/// Plans a batch: expands `inputs` (files, directories, patterns) into runs with their
/// outputs under `out_dir`, refusing what cannot work before anything runs (see the module's
/// documentation).
pub fn plan(inputs: &[PathBuf], out_dir: &Path) -> Result<Plan, FleetError> {
    if inputs.is_empty() {
        return Err(FleetError::NoInputs);
    }
    if out_dir.exists() && !out_dir.is_dir() {
        return Err(FleetError::OutDirNotDir(out_dir.to_owned()));
    }
    let skip = std::fs::canonicalize(out_dir).ok();
    let mut found: Vec<(PathBuf, PathBuf)> = Vec::new();
    for input in inputs {
        if input.is_dir() {
            let before = found.len();
            walk(input, input, skip.as_deref(), &mut found)?;
            if found.len() == before {
                return Err(FleetError::NoRuns(input.clone()));
            }
        } else if input.exists() {
            let rel = input
                .file_name()
                .map_or_else(|| input.clone(), PathBuf::from);
            found.push((input.clone(), rel));
        } else {
            let text = input.to_string_lossy();
            if !is_pattern(&text) {
                return Err(FleetError::NotFound(input.clone()));
            }
            let (base, matches) = glob(&text)?;
            if matches.is_empty() {
                return Err(FleetError::NoMatch(text.into_owned()));
            }
            let before = found.len();
            for m in matches {
                if m.is_dir() {
                    walk(&m, &base, skip.as_deref(), &mut found)?;
                } else {
                    let rel = m.strip_prefix(&base).unwrap_or(&m).to_owned();
                    found.push((m, rel));
                }
            }
            if found.len() == before {
                return Err(FleetError::NoRuns(PathBuf::from(text.as_ref())));
            }
        }
    }
    let mut runs: Vec<PlannedRun> = Vec::new();
    let mut by_output: BTreeMap<PathBuf, (usize, Option<PathBuf>)> = BTreeMap::new();
    let canonical: BTreeSet<PathBuf> = found
        .iter()
        .filter_map(|(p, _)| std::fs::canonicalize(p).ok())
        .collect();
    for (input, rel) in found {
        let name = strip_mcap(&rel);
        let output = with_suffix(out_dir, &name, FUSED_SUFFIX);
        let here = std::fs::canonicalize(&input).ok();
        if let Some((i, there)) = by_output.get(&output) {
            if here.is_some() && *there == here {
                continue; // the same file reached twice
            }
            return Err(FleetError::Collision {
                output,
                first: runs[*i].input.clone(),
                second: input,
            });
        }
        if std::fs::canonicalize(&output).is_ok_and(|c| canonical.contains(&c)) {
            return Err(FleetError::OverwritesInput(output));
        }
        by_output.insert(output.clone(), (runs.len(), here));
        runs.push(PlannedRun {
            report: with_suffix(out_dir, &name, REPORT_SUFFIX),
            input,
            name,
            output,
        });
    }
    Ok(Plan {
        out_dir: out_dir.to_owned(),
        runs,
    })
}

/// How a batch fuses each of its runs.
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct FleetOptions {
    /// The request each run gets (its `input` and `output` are the run's).
    pub request: FuseRequest,
    /// A ROS 2 mapping: every input is then a bag file read with it.
    pub ros2: Option<(Ros2Mapping, Ros2Options)>,
    /// Threads: runs fused at once (each run's pass has its own reader and writer threads).
    pub jobs: usize,
}

impl FleetOptions {
    /// Every run fused as `request` says (its paths ignored), one at a time per core.
    pub fn new(request: FuseRequest) -> Self {
        FleetOptions {
            request,
            ros2: None,
            jobs: std::thread::available_parallelism().map_or(1, std::num::NonZero::get),
        }
    }
}

/// How a run of a batch ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunStatus {
    /// Fused whole.
    Ok,
    /// The input was cut at its end; its intact part was fused and written.
    Truncated,
    /// The input broke in the middle; the part before the break was fused and written.
    Partial,
    /// Nothing was fused (the error says why).
    Failed,
}

impl RunStatus {
    /// The status as the reports write it.
    pub fn name(self) -> &'static str {
        match self {
            RunStatus::Ok => "ok",
            RunStatus::Truncated => "truncated",
            RunStatus::Partial => "partial",
            RunStatus::Failed => "failed",
        }
    }
}

/// What one run of a batch did.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// The run.
    pub run: PlannedRun,
    /// How it ended.
    pub status: RunStatus,
    /// Why it is not `Ok`: the failure, the break, or where the input was cut.
    pub message: Option<String>,
    /// The fuse, when one ran.
    pub outcome: Option<FuseOutcome>,
    /// Notes of the reading (a bag's dropped stamps).
    pub notes: Vec<String>,
    /// The run's report ([`run_json`]), as written to `run.report`.
    pub json: Value,
}

/// The report of one fuse with its paths and timings: `strut fuse --json`'s object
/// ([`report_json`] plus `input`, `output`, `messages_written`, `error`, `tuning_elapsed_s`,
/// `elapsed_s`, `accel_samples_per_s`).
pub fn outcome_json(out: &FuseOutcome, input: &Path, output: &Path, smooth: bool) -> Value {
    let r = &out.report;
    let mut obj = report_json(r, &out.resolved, smooth);
    if let Some(o) = obj.as_object_mut() {
        o.insert("input".into(), input.display().to_string().into());
        o.insert("output".into(), output.display().to_string().into());
        o.insert("messages_written".into(), r.messages.into());
        o.insert("error".into(), out.error.clone().into());
        o.insert("tuning_elapsed_s".into(), out.resolved.tuning_s.into());
        o.insert("elapsed_s".into(), out.elapsed_s.into());
        o.insert(
            "accel_samples_per_s".into(),
            (r.accel as f64 / out.elapsed_s.max(1e-9)).into(),
        );
    }
    obj
}

/// The report of a run of a batch: [`outcome_json`] (when a fuse ran) with the run's `run`
/// (name), `status`, `report` (this file's path) and `notes`; a run that failed has `input`,
/// `output` (`null`), `error` and these.
pub fn run_json(
    run: &PlannedRun,
    status: RunStatus,
    outcome: Option<&FuseOutcome>,
    error: Option<&str>,
    notes: &[String],
    smooth: bool,
) -> Value {
    let mut obj = match outcome {
        Some(out) => outcome_json(out, &run.input, &run.output, smooth),
        None => serde_json::json!({
            "input": run.input.display().to_string(),
            "output": null,
            "error": error,
        }),
    };
    if let Some(o) = obj.as_object_mut() {
        o.insert("run".into(), run.name.display().to_string().into());
        o.insert("status".into(), status.name().into());
        o.insert("report".into(), run.report.display().to_string().into());
        o.insert("notes".into(), notes.into());
    }
    obj
}

fn create_parent(p: &Path) -> Result<(), String> {
    match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => std::fs::create_dir_all(d)
            .map_err(|e| format!("{}: cannot create the directory: {e}", d.display())),
        _ => Ok(()),
    }
}

fn open(run: &PlannedRun, opts: &FleetOptions) -> Result<Input, IoError> {
    match &opts.ros2 {
        Some((m, o)) => Input::open(&run.input, Some(m.clone()), *o),
        None => Input::open(&run.input, None, Ros2Options::default()),
    }
}

/// Whether an error is the request's (every run would fail the same), not the run's.
fn is_request_error(e: &AppError) -> bool {
    matches!(e, AppError::Usage(_) | AppError::Config(_))
}

/// Fuses one run of a batch and writes its report file. A failure of the run is the
/// result's status and message; only an error of the request itself (a bad option, a
/// configuration file that cannot be read: every run would fail the same) is an `Err`.
pub fn fuse_one(run: &PlannedRun, opts: &FleetOptions) -> Result<RunResult, AppError> {
    let mut req = opts.request.clone();
    req.input.clone_from(&run.input);
    req.output.clone_from(&run.output);
    let fused = match create_parent(&run.output) {
        Err(e) => Err(e),
        Ok(()) => match open(run, opts) {
            Err(e) => Err(e.to_string()),
            Ok(input) => match fuse_input(&input, &req, &mut |_| {}) {
                Ok(out) => Ok((out, input.notes())),
                Err(e) if is_request_error(&e) => return Err(e),
                Err(e) => Err(e.to_string()),
            },
        },
    };
    let (status, message, outcome, mut notes) = match fused {
        Ok((out, notes)) => {
            let (status, message) = match (&out.error, &out.report.truncated) {
                (Some(e), _) => (RunStatus::Partial, Some(e.clone())),
                (None, Some(t)) => (RunStatus::Truncated, Some(t.clone())),
                (None, None) => (RunStatus::Ok, None),
            };
            (status, message, Some(out), notes)
        }
        Err(e) => (RunStatus::Failed, Some(e), None, Vec::new()),
    };
    if let Some(out) = &outcome {
        notes.extend(out.resolved.warnings.iter().cloned());
    }
    let json = run_json(
        run,
        status,
        outcome.as_ref(),
        message.as_deref(),
        &notes,
        req.smooth,
    );
    let mut result = RunResult {
        run: run.clone(),
        status,
        message,
        outcome,
        notes,
        json,
    };
    if let Err(e) = write_report(&run.report, &result.json) {
        result.status = RunStatus::Failed;
        result.message = Some(e);
    }
    Ok(result)
}

fn write_report(path: &Path, json: &Value) -> Result<(), String> {
    create_parent(path)?;
    let text = serde_json::to_string_pretty(json).unwrap_or_else(|_| json.to_string());
    std::fs::write(path, text + "\n")
        .map_err(|e| format!("{}: cannot write the report: {e}", path.display()))
}

/// A run that panicked (a bug): its result says so, and the batch goes on.
fn panicked(run: &PlannedRun, payload: &(dyn std::any::Any + Send)) -> RunResult {
    let what = payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_default();
    let msg = format!("internal error (a bug, please report it): {what}");
    let json = run_json(run, RunStatus::Failed, None, Some(&msg), &[], false);
    let _ = write_report(&run.report, &json);
    RunResult {
        run: run.clone(),
        status: RunStatus::Failed,
        message: Some(msg),
        outcome: None,
        notes: Vec::new(),
        json,
    }
}

impl RunResult {
    /// Whether the run counts as fused (`allow_truncated`: a run cut at its end does).
    pub fn fused(&self, allow_truncated: bool) -> bool {
        self.status == RunStatus::Ok || (allow_truncated && self.status == RunStatus::Truncated)
    }
}

/// A finished batch.
#[derive(Debug, Clone)]
pub struct Batch {
    /// One result a run, in the plan's order.
    pub results: Vec<RunResult>,
    /// The summary written.
    pub summary_csv: PathBuf,
    /// Wall seconds of the whole batch.
    pub elapsed_s: f64,
}

impl Batch {
    /// Runs that did not fuse whole (`allow_truncated`: a run cut at its end counts as fused).
    pub fn failed(&self, allow_truncated: bool) -> usize {
        self.results
            .iter()
            .filter(|r| !r.fused(allow_truncated))
            .count()
    }
}

/// Runs a planned batch on `opts.jobs` threads (at most one a run), each run through
/// [`fuse_one`]; `on_done(done, result)` is called on the calling thread as each run ends.
/// Writes `summary.csv` once all have ended. An error of the request stops the batch
/// ([`FleetError::Request`]; runs already under way finish).
pub fn run_batch(
    plan: &Plan,
    opts: &FleetOptions,
    on_done: &mut dyn FnMut(usize, &RunResult),
) -> Result<Batch, FleetError> {
    if opts.jobs == 0 {
        return Err(FleetError::NoJobs);
    }
    std::fs::create_dir_all(&plan.out_dir).map_err(io_err(&plan.out_dir))?;
    let t0 = Instant::now();
    let next = AtomicUsize::new(0);
    let mut slots: Vec<Option<RunResult>> = vec![None; plan.runs.len()];
    let mut request_error = None;
    std::thread::scope(|s| {
        let (tx, rx) = mpsc::channel::<(usize, Result<RunResult, AppError>)>();
        for _ in 0..opts.jobs.min(plan.runs.len()) {
            let tx = tx.clone();
            let next = &next;
            s.spawn(move || {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(run) = plan.runs.get(i) else { break };
                    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        fuse_one(run, opts)
                    }))
                    .unwrap_or_else(|p| Ok(panicked(run, p.as_ref())));
                    if r.is_err() {
                        next.store(plan.runs.len(), Ordering::Relaxed);
                    }
                    if tx.send((i, r)).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        let mut done = 0;
        for (i, r) in rx {
            match r {
                Ok(r) => {
                    done += 1;
                    on_done(done, &r);
                    slots[i] = Some(r);
                }
                Err(e) => {
                    if request_error.is_none() {
                        request_error = Some(e);
                    }
                }
            }
        }
    });
    if let Some(e) = request_error {
        return Err(FleetError::Request(Box::new(e)));
    }
    let results: Vec<RunResult> = slots.into_iter().flatten().collect();
    let reports: Vec<Value> = results.iter().map(|r| r.json.clone()).collect();
    let summary_csv = plan.summary_path();
    write_summary_csv(&summary_csv, &reports).map_err(io_err(&summary_csv))?;
    Ok(Batch {
        results,
        summary_csv,
        elapsed_s: t0.elapsed().as_secs_f64(),
    })
}

/// The columns of `summary.csv` (and of `strut_kf.fleet.fuse_many`'s DataFrame), in order:
/// each is a key of the run's JSON report, nested keys joined by `.` (`counters.fixes`,
/// `accuracy.position_mm.std`). The counters and the error statistics are the application
/// layer's own keys ([`counters_json`], [`stats_json`]), not a list kept here.
pub fn summary_columns() -> Vec<String> {
    let mut cols: Vec<String> = [
        "run",
        "status",
        "error",
        "truncated",
        "input",
        "output",
        "strut",
        "config",
        "encoder_latency_s",
        "samples.accel",
        "samples.encoder",
        "samples.reference",
        "samples.truth",
    ]
    .map(str::to_owned)
    .into();
    if let Value::Object(c) = counters_json(&FusionCounters::default()) {
        cols.extend(c.keys().map(|k| format!("counters.{k}")));
    }
    cols.extend(["nis_mean", "log_likelihood"].map(str::to_owned));
    for (what, scale) in [("position_mm", 1e3), ("velocity_mmps", 1e3)] {
        if let Value::Object(s) = stats_json(&ErrorStats::default(), scale) {
            cols.extend(s.keys().map(|k| format!("accuracy.{what}.{k}")));
        }
    }
    cols.extend(
        [
            "messages_written",
            "warnings",
            "tuning_elapsed_s",
            "elapsed_s",
        ]
        .map(str::to_owned),
    );
    cols
}

/// The value of `column` in a run's report (`null` where it has none).
fn cell<'a>(report: &'a Value, column: &str) -> &'a Value {
    column
        .split('.')
        .try_fold(report, |v, k| v.get(k))
        .unwrap_or(&Value::Null)
}

/// A run's row of the summary: the values of [`summary_columns`] in its report; a list (the
/// warnings) is joined with `"; "`.
pub fn summary_row(report: &Value) -> Vec<Value> {
    summary_columns()
        .iter()
        .map(|c| match cell(report, c) {
            Value::Array(items) => Value::String(
                items
                    .iter()
                    .map(|v| v.as_str().map_or_else(|| v.to_string(), str::to_owned))
                    .collect::<Vec<_>>()
                    .join("; "),
            ),
            v => v.clone(),
        })
        .collect()
}

/// A CSV field (RFC 4180): quoted when it holds a comma, a quote or a line break.
fn csv_field(v: &Value) -> String {
    let s = match v {
        Value::Null => return String::new(),
        Value::String(s) => s.clone(),
        v => v.to_string(),
    };
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s
    }
}

/// Writes `summary.csv`: a header of [`summary_columns`], then one row a report; an empty
/// field is a value the run does not have (no reference, no fix, a failed run).
pub fn write_summary_csv(path: &Path, reports: &[Value]) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(w, "{}", summary_columns().join(","))?;
    for r in reports {
        let row: Vec<String> = summary_row(r).iter().map(csv_field).collect();
        writeln!(w, "{}", row.join(","))?;
    }
    w.into_inner()
        .map_err(std::io::IntoInnerError::into_error)?
        .sync_all()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patterns_match_as_the_shell_does() {
        assert!(glob_match("*.mcap", "a.mcap"));
        assert!(!glob_match("*.mcap", "a.mcap.bak"));
        assert!(glob_match("run-?.mcap", "run-1.mcap"));
        assert!(!glob_match("run-?.mcap", "run-10.mcap"));
        assert!(glob_match("run-[0-9][!x].mcap", "run-1y.mcap"));
        assert!(!glob_match("run-[0-9][!x].mcap", "run-1x.mcap"));
        assert!(glob_match("[^a]*", "b"));
        assert!(glob_match("a*b*c", "aXXbYYc"));
        assert!(!glob_match("a*b*c", "aXXbYY"));
        assert!(glob_match("[]]", "]"));
        assert!(glob_match("x[", "x["), "an unclosed class is itself");
        assert!(!glob_match("*", ".hidden"));
        assert!(glob_match(".*", ".hidden"));
        assert!(glob_match("*", ""));
    }

    #[test]
    fn the_mcap_extension_is_stripped_from_a_name_once() {
        assert_eq!(strip_mcap(Path::new("a/b.mcap")), PathBuf::from("a/b"));
        assert_eq!(strip_mcap(Path::new("a/b.MCAP")), PathBuf::from("a/b"));
        assert_eq!(
            strip_mcap(Path::new("b.mcap.mcap")),
            PathBuf::from("b.mcap")
        );
        assert_eq!(strip_mcap(Path::new("bag")), PathBuf::from("bag"));
        assert_eq!(
            with_suffix(Path::new("out"), Path::new("a/b"), FUSED_SUFFIX),
            PathBuf::from("out/a/b.fused.mcap")
        );
    }

    #[test]
    fn one_file_into_a_file_is_not_a_batch() {
        let f = PathBuf::from("Cargo.toml");
        assert!(!is_batch(std::slice::from_ref(&f), Path::new("o.mcap")));
        assert!(is_batch(std::slice::from_ref(&f), Path::new("out/")));
        assert!(is_batch(&[f.clone(), f], Path::new("o")));
        assert!(is_batch(&[PathBuf::from("no-such-*.mcap")], Path::new("o")));
        assert!(!is_batch(&[PathBuf::from("no-such.mcap")], Path::new("o")));
    }

    #[test]
    fn summary_cells_are_quoted_where_csv_needs_it() {
        assert_eq!(csv_field(&Value::Null), "");
        assert_eq!(csv_field(&serde_json::json!(1.5)), "1.5");
        assert_eq!(csv_field(&serde_json::json!("a,b")), "\"a,b\"");
        assert_eq!(
            csv_field(&serde_json::json!("say \"x\"")),
            "\"say \"\"x\"\"\""
        );
    }

    #[test]
    fn the_columns_cover_every_counter_and_statistic_once() {
        let cols = summary_columns();
        let unique: BTreeSet<&String> = cols.iter().collect();
        assert_eq!(unique.len(), cols.len());
        for k in FusionCounters::NAMES {
            assert!(cols.contains(&format!("counters.{k}")), "{k}");
        }
        assert!(cols.contains(&"accuracy.position_mm.std".to_owned()));
        let row = summary_row(&serde_json::json!({
            "run": "a/b", "counters": {"fixes": 3}, "warnings": ["x", "y"]
        }));
        assert_eq!(row.len(), cols.len());
        assert_eq!(row[0], serde_json::json!("a/b"));
        let at = |c: &str| cols.iter().position(|x| x == c).unwrap();
        assert_eq!(row[at("counters.fixes")], serde_json::json!(3));
        assert_eq!(row[at("warnings")], serde_json::json!("x; y"));
        assert_eq!(row[at("nis_mean")], Value::Null);
    }
}
