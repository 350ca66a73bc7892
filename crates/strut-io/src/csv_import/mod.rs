//! CSV import: a DAQ's CSV file (and optionally a second CSV with the encoder) streamed into a
//! strut run file (`strut import csv`, `docs/cli.md`). CSV enters the project only here; every
//! command then reads the MCAP file.
//!
//! Rows are split by `csv_core` (the `csv` crate's parser) one at a time, with the importer's own
//! line count (`records`), and written with [`RunWriter`] as they come (two files are merged
//! in time order on the fly), so memory does not grow with the file.
//!
//! What odd rows get, deliberately (each counted in [`ImportReport`]):
//! - an empty cell (or a row shorter than the header): no sample of that stream in that row
//!   (an encoder logged at a lower rate than the accelerometer leaves its cells empty);
//! - `NaN`, `inf`: a sample marked invalid (the format's `valid: false`);
//! - text where a number belongs: an error naming the file, line and column; the partial output
//!   is removed and the error says so;
//! - a row whose time is earlier than the stream's previous row: dropped (as the core drops an
//!   out-of-order sample), or an error naming the line with [`CsvImport::strict`]; equal times
//!   are kept (counted as duplicates);
//! - an empty time cell: an error (a sample cannot be placed without its time);
//! - CRLF line ends, a UTF-8 byte-order mark, a `#` before the header (Klipper), spaces and
//!   letter case in header names, quoted fields, blank lines: accepted.
//!
//! The run clock starts at the earliest first row of the files ([`ImportReport::time_origin_ns`],
//! also in the metadata as `import.time_origin_ns`).

mod records;
mod units;

use std::fmt;
use std::fs::File;
use std::path::{Path, PathBuf};

use records::{RecordError, Records};

pub use units::{AccelUnit, PositionUnit, STANDARD_GRAVITY_MPS2, TimeUnit};

use crate::error::IoError;
use crate::pipeline::writer_options;
use crate::read::{Batches, Produce, spawn};
use crate::schema::{AccelSample, EncoderSample, ReferenceSample};
use crate::{Compression, RunWriter};

/// Which kind of CSV a file is: its default columns and units.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum CsvFormat {
    /// Columns and units named by the options (defaults: `time` in s, `accel` in m/s²).
    #[default]
    Generic,
    /// Klipper's `ACCELEROMETER_MEASURE` file: `#time,accel_x,accel_y,accel_z`, time in s,
    /// acceleration in mm/s², no encoder. The accelerometer column defaults to `accel_x`.
    Klipper,
}

impl std::str::FromStr for CsvFormat {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "generic" => Ok(CsvFormat::Generic),
            "klipper" | "adxl345" => Ok(CsvFormat::Klipper),
            _ => Err(format!("CSV format {s:?}: expected generic or klipper")),
        }
    }
}

/// A second CSV file holding the encoder (merged by time into the run).
#[derive(Debug, Clone, PartialEq)]
pub struct EncoderCsv {
    /// The file.
    pub path: PathBuf,
    /// Its time column (name or 1-based number); default `time`.
    pub time_column: Option<String>,
    /// Its time unit; default the main file's.
    pub time_unit: Option<TimeUnit>,
    /// Its position column; default `position`.
    pub position_column: Option<String>,
    /// Its position unit; default the main options' `position_unit`.
    pub position_unit: Option<PositionUnit>,
}

/// Options of [`import_csv`].
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct CsvImport {
    /// The CSV file.
    pub input: PathBuf,
    /// Its kind (default columns and units).
    pub format: CsvFormat,
    /// Time column (a header name, or its 1-based number); default `time`.
    pub time_column: Option<String>,
    /// Time unit; default s.
    pub time_unit: Option<TimeUnit>,
    /// Accelerometer column (the strut's sensing axis); default `accel` (`accel_x` for
    /// Klipper).
    pub accel_column: Option<String>,
    /// Acceleration unit; default m/s² (mm/s² for Klipper).
    pub accel_unit: Option<AccelUnit>,
    /// Encoder position column of this file, if it has one.
    pub position_column: Option<String>,
    /// Unit of the encoder position (here or in [`EncoderCsv`]); default m.
    pub position_unit: PositionUnit,
    /// Laser reference column, if the file has one.
    pub reference_column: Option<String>,
    /// Unit of the reference; default m.
    pub reference_unit: PositionUnit,
    /// A second CSV with the encoder.
    pub encoder_csv: Option<EncoderCsv>,
    /// Field delimiter (default `,`).
    pub delimiter: u8,
    /// The file has no header row: columns are numbers only.
    pub no_header: bool,
    /// A row whose time goes backwards is an error instead of a dropped, counted row.
    pub strict: bool,
    /// The strut's name in the run (default `strut`).
    pub strut: String,
    /// Chunk compression of the output.
    pub compression: Compression,
    /// Accelerometer samples per block message (`None`: blocks above 2 kHz, as `simulate`).
    pub block: Option<usize>,
}

impl CsvImport {
    /// Options for `input` with every default.
    pub fn new(input: impl Into<PathBuf>) -> CsvImport {
        CsvImport {
            input: input.into(),
            format: CsvFormat::Generic,
            time_column: None,
            time_unit: None,
            accel_column: None,
            accel_unit: None,
            position_column: None,
            position_unit: PositionUnit::M,
            reference_column: None,
            reference_unit: PositionUnit::M,
            encoder_csv: None,
            delimiter: b',',
            no_header: false,
            strict: false,
            strut: crate::schema::DEFAULT_STRUT.to_owned(),
            compression: Compression::Zstd,
            block: None,
        }
    }
}

/// The streams of a run, in [`ImportReport`]'s arrays.
pub const STREAMS: [&str; 3] = ["accelerometer", "encoder", "reference"];

/// What an import read and wrote.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
#[non_exhaustive]
pub struct ImportReport {
    /// Data rows read (all files).
    pub rows: u64,
    /// Samples written per stream (accelerometer, encoder, reference).
    pub samples: [u64; 3],
    /// Empty cells per stream (no sample in that row).
    pub missing: [u64; 3],
    /// NaN or infinite values per stream (written as invalid samples).
    pub invalid: [u64; 3],
    /// Rows dropped per stream because their time went backwards.
    pub out_of_order: [u64; 3],
    /// Samples that share the previous sample's time, per stream (kept).
    pub duplicates: [u64; 3],
    /// The file time of the run clock's 0, ns on the file's clock (epoch ns for ISO 8601).
    pub time_origin_ns: i128,
    /// Messages written.
    pub messages: u64,
}

impl ImportReport {
    /// One line for each count a user should know about.
    pub fn notes(&self) -> Vec<String> {
        let mut out = Vec::new();
        for (k, name) in STREAMS.iter().enumerate() {
            for (n, what) in [
                (self.missing[k], "empty cells (no sample in those rows)"),
                (
                    self.invalid[k],
                    "NaN or infinite values (written as invalid samples)",
                ),
                (
                    self.out_of_order[k],
                    "rows dropped: their time went backwards (--strict makes this an error)",
                ),
                (
                    self.duplicates[k],
                    "samples share the previous one's time (kept)",
                ),
            ] {
                if n > 0 {
                    out.push(format!("{name}: {n} {what}"));
                }
            }
        }
        out
    }
}

/// Why an import failed.
#[derive(Debug)]
#[non_exhaustive]
pub enum ImportError {
    /// The options do not make an import (nothing was read or written).
    Options(String),
    /// A cell or row of a CSV file is bad.
    Data {
        /// The CSV file.
        path: PathBuf,
        /// Its line (1-based).
        line: u64,
        /// The column: its header name, or `column N`.
        column: String,
        /// What is wrong.
        detail: String,
        /// The partial output that was removed, if one had been started.
        removed: Option<PathBuf>,
    },
    /// Reading a file or writing the output failed.
    Io {
        /// What failed.
        error: Box<IoError>,
        /// The partial output that was removed, if one had been started.
        removed: Option<PathBuf>,
    },
}

impl fmt::Display for ImportError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let removed = match self {
            ImportError::Options(m) => return f.write_str(m),
            ImportError::Data {
                path,
                line,
                column,
                detail,
                removed,
            } => {
                write!(
                    f,
                    "{}: line {line}, column {column}: {detail}",
                    path.display()
                )?;
                removed
            }
            ImportError::Io { error, removed } => {
                write!(f, "{error}")?;
                removed
            }
        };
        if let Some(p) = removed {
            write!(f, " (the partial output {} was removed)", p.display())?;
        }
        Ok(())
    }
}

impl std::error::Error for ImportError {}

impl ImportError {
    fn with_removed(mut self, out: &Path) -> ImportError {
        match &mut self {
            ImportError::Data { removed, .. } | ImportError::Io { removed, .. } => {
                *removed = Some(out.to_path_buf());
            }
            ImportError::Options(_) => {}
        }
        self
    }
}

fn io(error: IoError) -> ImportError {
    ImportError::Io {
        error: Box::new(error),
        removed: None,
    }
}

/// How a column's cells become SI values.
#[derive(Debug, Clone, Copy)]
enum Conv {
    Scale(f64),
    Counts(f64),
}

/// A cell's value.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Cell {
    Missing,
    /// SI value, and the count for a counts column.
    Value(f64, Option<i64>),
}

/// One data row: line, time (file clock, ns), the cells of the file's streams.
struct Row {
    line: u64,
    t_ns: i128,
    cells: [Cell; 3],
}

/// A CSV file read row by row.
struct Table {
    path: PathBuf,
    rec: Records,
    time: (usize, String, TimeUnit),
    /// Per stream: column index, column label, conversion.
    cols: [Option<(usize, String, Conv)>; 3],
    /// Fields of the header (for short-row detection).
    width: Option<usize>,
}

fn normalise(name: &str) -> String {
    name.trim_start_matches('\u{feff}')
        .trim()
        .trim_start_matches('#')
        .trim()
        .to_lowercase()
}

impl Table {
    fn open(
        path: &Path,
        delimiter: u8,
        no_header: bool,
        time: (&str, TimeUnit),
        wanted: [Option<(&str, Conv)>; 3],
    ) -> Result<Table, ImportError> {
        let meta = std::fs::metadata(path).map_err(|source| {
            io(IoError::Open {
                path: path.to_path_buf(),
                source,
            })
        })?;
        if !meta.is_file() {
            return Err(io(IoError::NotAFile {
                path: path.to_path_buf(),
            }));
        }
        let file = File::open(path).map_err(|source| {
            io(IoError::Open {
                path: path.to_path_buf(),
                source,
            })
        })?;
        let mut rec = Records::new(file, delimiter);
        let names: Vec<String> = if no_header {
            Vec::new()
        } else {
            if !rec.read().map_err(|e| record_err(path, &e))? {
                return Err(ImportError::Options(format!(
                    "{}: empty file (no header)",
                    path.display()
                )));
            }
            (0..rec.len())
                .filter_map(|i| rec.get(i))
                .map(|f| normalise(&String::from_utf8_lossy(f)))
                .collect()
        };
        let resolve = |want: &str| -> Result<(usize, String), ImportError> {
            let w = normalise(want);
            if let Some(i) = names.iter().position(|n| *n == w) {
                return Ok((i, want.to_owned()));
            }
            match w.parse::<usize>() {
                Ok(n) if n >= 1 && (no_header || n <= names.len()) => {
                    Ok((n - 1, format!("column {n}")))
                }
                _ => Err(ImportError::Options(format!(
                    "{}: no column {want:?}; the header has: {}",
                    path.display(),
                    if names.is_empty() {
                        "no names (--no-header: give column numbers)".to_owned()
                    } else {
                        names.join(", ")
                    }
                ))),
            }
        };
        let (ti, tl) = resolve(time.0)?;
        let mut cols: [Option<(usize, String, Conv)>; 3] = [None, None, None];
        for (k, w) in wanted.iter().enumerate() {
            if let Some((name, conv)) = w {
                let (i, l) = resolve(name)?;
                cols[k] = Some((i, l, *conv));
            }
        }
        Ok(Table {
            path: path.to_path_buf(),
            rec,
            time: (ti, tl, time.1),
            cols,
            width: (!no_header).then_some(names.len()),
        })
    }

    fn data_err(&self, line: u64, column: &str, detail: String) -> ImportError {
        self.columns().data_err(line, column, detail)
    }

    /// What the writing needs of the table once its rows stream from the reading thread.
    fn columns(&self) -> Columns {
        Columns {
            path: self.path.clone(),
            time: self.time.1.clone(),
            has: self.cols.each_ref().map(Option::is_some),
        }
    }

    /// The rows after those read so far, parsed on the reading thread of `crate::read::feed`
    /// (in batches through a bounded queue) while the caller writes.
    fn spawn(self) -> Result<Rows, ImportError> {
        let path = self.path.clone();
        spawn(self, &path).map(Rows).map_err(io)
    }

    /// The next data row, or `None` at the end.
    fn next_row(&mut self) -> Result<Option<Row>, ImportError> {
        loop {
            let more = self.rec.read().map_err(|e| record_err(&self.path, &e))?;
            if !more {
                return Ok(None);
            }
            // A line of only delimiters is not a row.
            if (0..self.rec.len()).all(|i| self.rec.get(i).is_none_or(<[u8]>::is_empty)) {
                continue;
            }
            break;
        }
        let line = self.rec.start_line;
        if let Some(w) = self.width
            && self.rec.len() > w
        {
            return Err(self.data_err(
                line,
                &format!("column {}", w + 1),
                format!("the row has {} fields, the header {w}", self.rec.len()),
            ));
        }
        let (ti, tl, tu) = &self.time;
        let tcell = cell_str(&self.rec, *ti);
        let t_ns = match tcell {
            Some(Ok(s)) if !s.is_empty() => tu
                .parse_ns(s)
                .map_err(|d| self.data_err(line, tl, format!("time {d}")))?,
            Some(Err(())) => return Err(self.data_err(line, tl, "not UTF-8".into())),
            _ => return Err(self.data_err(line, tl, "the time is empty".into())),
        };
        let mut cells = [Cell::Missing; 3];
        for (k, c) in self.cols.iter().enumerate() {
            let Some((i, label, conv)) = c else { continue };
            cells[k] = match cell_str(&self.rec, *i) {
                None | Some(Ok("")) => Cell::Missing,
                Some(Err(())) => return Err(self.data_err(line, label, "not UTF-8".into())),
                Some(Ok(s)) => parse_value(s, *conv).map_err(|d| self.data_err(line, label, d))?,
            };
        }
        Ok(Some(Row { line, t_ns, cells }))
    }
}

/// A table's path, time column and streams: what an error found while writing names.
struct Columns {
    path: PathBuf,
    time: String,
    has: [bool; 3],
}

impl Columns {
    fn data_err(&self, line: u64, column: &str, detail: String) -> ImportError {
        ImportError::Data {
            path: self.path.clone(),
            line,
            column: column.to_owned(),
            detail,
            removed: None,
        }
    }
}

impl Produce for Table {
    type Out = Result<Row, ImportError>;
    fn produce(&mut self, out: &mut Vec<Self::Out>) -> (usize, bool) {
        match self.next_row() {
            Ok(Some(r)) => {
                out.push(Ok(r));
                (1, false)
            }
            Ok(None) => (0, true),
            Err(e) => {
                out.push(Err(e));
                (0, true)
            }
        }
    }
}

/// A table's rows from the reading thread ([`Table::spawn`]).
struct Rows(Batches<Result<Row, ImportError>>);

impl Rows {
    fn next_row(&mut self) -> Result<Option<Row>, ImportError> {
        self.0.next().transpose()
    }
}

fn cell_str(rec: &Records, i: usize) -> Option<Result<&str, ()>> {
    rec.get(i).map(|b| std::str::from_utf8(b).map_err(|_| ()))
}

fn parse_value(s: &str, conv: Conv) -> Result<Cell, String> {
    match conv {
        Conv::Scale(k) => {
            let v: f64 = s.parse().map_err(|_| format!("{s:?} is not a number"))?;
            Ok(Cell::Value(v * k, None))
        }
        Conv::Counts(step) => {
            if let Ok(c) = s.parse::<i64>() {
                return Ok(Cell::Value(c as f64 * step, Some(c)));
            }
            let v: f64 = s.parse().map_err(|_| format!("{s:?} is not a count"))?;
            if !v.is_finite() {
                return Ok(Cell::Value(f64::NAN, Some(0)));
            }
            if v.fract() != 0.0 || v.abs() > 9.0e15 {
                return Err(format!("{s:?} is not a whole number of counts"));
            }
            Ok(Cell::Value(v * step, Some(v as i64)))
        }
    }
}

fn record_err(path: &Path, e: &RecordError) -> ImportError {
    match e {
        RecordError::Io(source) => io(IoError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::new(source.kind(), source.to_string()),
        }),
        RecordError::TooLong(line) => ImportError::Data {
            path: path.to_path_buf(),
            line: *line,
            column: "-".to_owned(),
            detail: format!(
                "the row is longer than {} bytes (not a CSV line)",
                records::MAX_RECORD_BYTES
            ),
            removed: None,
        },
    }
}

fn conv_of(u: PositionUnit) -> Conv {
    match u {
        PositionUnit::Counts { step_m } => Conv::Counts(step_m),
        u => Conv::Scale(u.m_per_unit()),
    }
}

/// The import's state while rows stream through.
struct Pass {
    w: Option<RunWriter>,
    strut: String,
    strict: bool,
    origin: i128,
    last: [Option<u64>; 3],
    rep: ImportReport,
}

impl Pass {
    /// Writes the cells of `row` from `table` (streams `ks`).
    fn write(&mut self, table: &Columns, row: &Row, ks: &[usize]) -> Result<(), ImportError> {
        let t = row.t_ns - self.origin;
        for &k in ks {
            let Cell::Value(v, count) = row.cells[k] else {
                if table.has[k] {
                    self.rep.missing[k] += 1;
                }
                continue;
            };
            let t_ns = match u64::try_from(t) {
                Ok(t) if self.last[k].is_none_or(|l| t >= l) => t,
                _ => {
                    if self.strict {
                        return Err(table.data_err(
                            row.line,
                            &table.time,
                            format!(
                                "time went backwards ({} ns after the start, the previous {} sample at {} ns)",
                                t,
                                STREAMS[k],
                                self.last[k].unwrap_or(0)
                            ),
                        ));
                    }
                    self.rep.out_of_order[k] += 1;
                    continue;
                }
            };
            if self.last[k] == Some(t_ns) {
                self.rep.duplicates[k] += 1;
            }
            self.last[k] = Some(t_ns);
            let valid = v.is_finite();
            if !valid {
                self.rep.invalid[k] += 1;
            }
            self.rep.samples[k] += 1;
            let Some(w) = self.w.as_mut() else {
                continue;
            };
            let strut = self.strut.as_str();
            let r = match k {
                0 => w.write_accel(
                    strut,
                    t_ns,
                    &AccelSample {
                        accel_mps2: v,
                        cross_y_mps2: None,
                        cross_z_mps2: None,
                        temperature_c: None,
                        valid,
                    },
                ),
                1 => w.write_encoder(
                    strut,
                    t_ns,
                    &EncoderSample {
                        position_m: v,
                        count,
                        valid,
                    },
                ),
                _ => w.write_reference(
                    strut,
                    t_ns,
                    &ReferenceSample {
                        position_m: v,
                        valid,
                    },
                ),
            };
            r.map_err(io)?;
        }
        Ok(())
    }
}

/// Rows read ahead to find the accelerometer's rate (the output's layout) and the time origin.
const HEAD_ROWS: usize = 2;

/// Imports the CSV of `opts` into the strut run file `output` ([module docs](self)).
#[allow(clippy::too_many_lines)] // options, read-ahead, writer set-up, the pass, clean-up
pub fn import_csv(opts: &CsvImport, output: &Path) -> Result<ImportReport, ImportError> {
    let klipper = opts.format == CsvFormat::Klipper;
    let time_unit = opts.time_unit.unwrap_or(TimeUnit::S);
    let accel_unit = opts.accel_unit.unwrap_or(if klipper {
        AccelUnit::Mmps2
    } else {
        AccelUnit::Mps2
    });
    let accel_col = opts
        .accel_column
        .clone()
        .unwrap_or_else(|| if klipper { "accel_x" } else { "accel" }.to_owned());
    let time_col = opts.time_column.clone().unwrap_or_else(|| "time".into());
    if opts.position_column.is_some() && opts.encoder_csv.is_some() {
        return Err(ImportError::Options(
            "the encoder comes from a position column or from an encoder CSV, not both".into(),
        ));
    }
    if same_path(&opts.input, output)
        || opts
            .encoder_csv
            .as_ref()
            .is_some_and(|e| same_path(&e.path, output))
    {
        return Err(ImportError::Options(format!(
            "{}: the output would overwrite an input",
            output.display()
        )));
    }
    let mut main = Table::open(
        &opts.input,
        opts.delimiter,
        opts.no_header,
        (&time_col, time_unit),
        [
            Some((&accel_col, Conv::Scale(accel_unit.mps2_per_unit()))),
            opts.position_column
                .as_deref()
                .map(|c| (c, conv_of(opts.position_unit))),
            opts.reference_column
                .as_deref()
                .map(|c| (c, conv_of(opts.reference_unit))),
        ],
    )?;
    let enc_unit = opts
        .encoder_csv
        .as_ref()
        .and_then(|e| e.position_unit)
        .unwrap_or(opts.position_unit);
    let mut enc = match &opts.encoder_csv {
        Some(e) => Some(Table::open(
            &e.path,
            opts.delimiter,
            opts.no_header,
            (
                e.time_column.as_deref().unwrap_or("time"),
                e.time_unit.unwrap_or(time_unit),
            ),
            [
                None,
                Some((
                    e.position_column.as_deref().unwrap_or("position"),
                    conv_of(enc_unit),
                )),
                None,
            ],
        )?),
        None => None,
    };
    // Read ahead: the first rows give the rate and, with the encoder file's first row, the
    // time origin.
    let mut head = Vec::new();
    while head.len() < HEAD_ROWS {
        match main.next_row()? {
            Some(r) => head.push(r),
            None => break,
        }
    }
    let mut enc_next = match enc.as_mut() {
        Some(t) => t.next_row()?,
        None => None,
    };
    let Some(first) = head.first() else {
        return Err(ImportError::Options(format!(
            "{}: no data rows",
            opts.input.display()
        )));
    };
    let origin = enc_next
        .as_ref()
        .map_or(first.t_ns, |e| e.t_ns.min(first.t_ns));
    let rate = match head.as_slice() {
        [a, b, ..] if b.t_ns > a.t_ns => Some(1e9 / (b.t_ns - a.t_ns) as f64),
        _ => None,
    };
    let mut w = RunWriter::create(output, &writer_options(opts.compression, opts.block, rate))
        .map_err(io)?;
    let mut pass = Pass {
        w: None,
        strut: opts.strut.clone(),
        strict: opts.strict,
        origin,
        last: [None; 3],
        rep: ImportReport {
            time_origin_ns: origin,
            ..ImportReport::default()
        },
    };
    let setup = (|| -> Result<(), IoError> {
        w.add_strut(&opts.strut)?;
        w.set_metadata("import.source", &opts.input.display().to_string())?;
        if let Some(e) = &opts.encoder_csv {
            w.set_metadata("import.encoder_source", &e.path.display().to_string())?;
        }
        w.set_metadata("import.time_origin_ns", &origin.to_string())?;
        w.set_metadata("import.time_unit", &time_unit.to_string())?;
        w.set_metadata("import.accel_column", &accel_col)?;
        w.set_metadata("import.accel_unit", &accel_unit.to_string())?;
        let pos_unit = if opts.encoder_csv.is_some() {
            enc_unit
        } else {
            opts.position_unit
        };
        if opts.position_column.is_some() || opts.encoder_csv.is_some() {
            w.set_metadata("import.position_unit", &pos_unit.to_string())?;
            if let PositionUnit::Counts { step_m } = pos_unit {
                w.set_metadata("encoder.step_m", &format!("{step_m:?}"))?;
            }
        }
        Ok(())
    })();
    pass.w = Some(w);
    let result = setup.map_err(io).and_then(|()| {
        let cols = (main.columns(), enc.as_ref().map(Table::columns));
        let mut main = main.spawn()?;
        let mut enc = enc.map(Table::spawn).transpose()?;
        stream(
            &mut pass,
            &cols,
            &mut main,
            head,
            enc.as_mut(),
            &mut enc_next,
        )
    });
    let w = pass.w.take();
    match result {
        Ok(()) => {
            let stats = w.map(RunWriter::finish).transpose().map_err(io);
            match stats {
                Ok(s) => {
                    pass.rep.messages = s.map_or(0, |s| s.messages);
                    Ok(pass.rep)
                }
                Err(e) => Err(remove_partial(output, e)),
            }
        }
        Err(e) => {
            // Close the file before removing it (its error does not matter any more).
            drop(w.map(RunWriter::finish));
            Err(remove_partial(output, e))
        }
    }
}

fn same_path(a: &Path, b: &Path) -> bool {
    matches!((std::fs::canonicalize(a), std::fs::canonicalize(b)), (Ok(x), Ok(y)) if x == y)
}

fn remove_partial(output: &Path, e: ImportError) -> ImportError {
    match std::fs::remove_file(output) {
        Ok(()) => e.with_removed(output),
        Err(_) => e,
    }
}

/// Streams every row: the main file's, merged in time with the encoder file's.
fn stream(
    pass: &mut Pass,
    (main_cols, enc_cols): &(Columns, Option<Columns>),
    main: &mut Rows,
    head: Vec<Row>,
    mut enc: Option<&mut Rows>,
    enc_next: &mut Option<Row>,
) -> Result<(), ImportError> {
    let mut head = head.into_iter();
    loop {
        let row = match head.next() {
            Some(r) => Some(r),
            None => main.next_row()?,
        };
        // Encoder rows up to this row's time first (all of them at the end).
        if let (Some(t), Some(cols)) = (enc.as_deref_mut(), enc_cols) {
            while let Some(e) = enc_next.take() {
                if row.as_ref().is_some_and(|r| e.t_ns > r.t_ns) {
                    *enc_next = Some(e);
                    break;
                }
                pass.rep.rows += 1;
                pass.write(cols, &e, &[1])?;
                *enc_next = t.next_row()?;
            }
        }
        let Some(row) = row else { return Ok(()) };
        pass.rep.rows += 1;
        pass.write(main_cols, &row, &[0, 1, 2])?;
    }
}
