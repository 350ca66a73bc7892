//! `strut import csv`: a DAQ's (or Klipper's) CSV file into a strut run file
//! ([`strut_io::csv_import`]); the command only parses the options and prints the report.

use std::path::PathBuf;
use std::time::Instant;

use clap::{Args, Subcommand};
use strut_io::csv_import::{
    AccelUnit, CsvFormat, CsvImport, EncoderCsv, ImportError, PositionUnit, TimeUnit, import_csv,
};

use crate::CompressionArg;
use crate::common::{CliError, CmdResult, Outcome};

/// Arguments of `strut import`.
#[derive(Debug, Args)]
pub struct ImportArgs {
    #[command(subcommand)]
    what: ImportKind,
}

#[derive(Debug, Subcommand)]
enum ImportKind {
    /// A CSV file (a DAQ's export, or Klipper's ADXL345 file with --format klipper) into a
    /// strut run file; an encoder CSV can be merged in.
    Csv(CsvArgs),
}

/// Arguments of `strut import csv`.
#[derive(Debug, Args)]
pub struct CsvArgs {
    /// The CSV file.
    pub input: PathBuf,
    /// The strut run file to write.
    #[arg(short, long, value_name = "RUN.mcap")]
    pub output: PathBuf,
    /// The file's kind: generic (columns by the options) or klipper (`#time,accel_x,accel_y,
    /// accel_z` in s and mm/s²).
    #[arg(long, default_value = "generic", value_name = "generic|klipper")]
    pub format: CsvFormat,
    /// Time column: a header name (case and spaces ignored, a leading `#` too) or a 1-based
    /// column number. Default `time`.
    #[arg(long, value_name = "COL")]
    pub time_column: Option<String>,
    /// Time unit: s, ms, us, ns or iso8601. Default s.
    #[arg(long, value_name = "UNIT")]
    pub time_unit: Option<TimeUnit>,
    /// The accelerometer column (the strut's sensing axis). Default `accel` (`accel_x` for
    /// klipper).
    #[arg(long, value_name = "COL")]
    pub accel_column: Option<String>,
    /// Acceleration unit: m/s2, mm/s2 or g. Default m/s2 (mm/s2 for klipper).
    #[arg(long, value_name = "UNIT")]
    pub accel_unit: Option<AccelUnit>,
    /// The encoder position column of this file (empty cells: no fix in that row).
    #[arg(long, value_name = "COL")]
    pub position_column: Option<String>,
    /// Position unit: m, mm, um or counts:STEP_M (encoder counts of STEP_M metres). Default m.
    #[arg(long, value_name = "UNIT", default_value = "m")]
    pub position_unit: PositionUnit,
    /// A laser reference column.
    #[arg(long, value_name = "COL")]
    pub reference_column: Option<String>,
    /// Unit of the reference column (as --position-unit). Default m.
    #[arg(long, value_name = "UNIT", default_value = "m")]
    pub reference_unit: PositionUnit,
    /// A second CSV with the encoder, on the same clock, merged by time.
    #[arg(long, value_name = "ENCODER.csv")]
    pub encoder_csv: Option<PathBuf>,
    /// Time column of the encoder CSV. Default `time`.
    #[arg(long, value_name = "COL", requires = "encoder_csv")]
    pub encoder_time_column: Option<String>,
    /// Time unit of the encoder CSV. Default: --time-unit.
    #[arg(long, value_name = "UNIT", requires = "encoder_csv")]
    pub encoder_time_unit: Option<TimeUnit>,
    /// Position column of the encoder CSV. Default `position`.
    #[arg(long, value_name = "COL", requires = "encoder_csv")]
    pub encoder_position_column: Option<String>,
    /// Field delimiter: a character, or `tab`. Default `,`.
    #[arg(long, default_value = ",", value_name = "CHAR")]
    pub delimiter: String,
    /// The files have no header row (columns by number).
    #[arg(long)]
    pub no_header: bool,
    /// A row whose time goes backwards is an error (default: dropped and counted).
    #[arg(long)]
    pub strict: bool,
    /// The strut's name in the run.
    #[arg(long, default_value = strut_io::schema::DEFAULT_STRUT, value_name = "S")]
    pub strut: String,
    /// Chunk compression.
    #[arg(long, value_enum, default_value_t = CompressionArg::Zstd)]
    pub compression: CompressionArg,
    /// Accelerometer samples per block message (0 = one a message). Default: blocks of 1000
    /// above 2 kHz.
    #[arg(long, value_name = "N")]
    pub block: Option<usize>,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

fn delimiter(s: &str) -> Result<u8, CliError> {
    match s {
        "tab" | "\\t" | "\t" => Ok(b'\t'),
        s if s.len() == 1 && s.is_ascii() => Ok(s.as_bytes()[0]),
        _ => Err(CliError::usage(format!(
            "--delimiter {s:?}: one ASCII character, or tab"
        ))),
    }
}

/// Runs `import`.
pub fn run(a: &ImportArgs) -> CmdResult {
    match &a.what {
        ImportKind::Csv(c) => csv(c),
    }
}

fn csv(a: &CsvArgs) -> CmdResult {
    let mut o = CsvImport::new(&a.input);
    o.format = a.format;
    o.time_column.clone_from(&a.time_column);
    o.time_unit = a.time_unit;
    o.accel_column.clone_from(&a.accel_column);
    o.accel_unit = a.accel_unit;
    o.position_column.clone_from(&a.position_column);
    o.position_unit = a.position_unit;
    o.reference_column.clone_from(&a.reference_column);
    o.reference_unit = a.reference_unit;
    o.encoder_csv = a.encoder_csv.as_ref().map(|p| EncoderCsv {
        path: p.clone(),
        time_column: a.encoder_time_column.clone(),
        time_unit: a.encoder_time_unit,
        position_column: a.encoder_position_column.clone(),
        position_unit: None,
    });
    o.delimiter = delimiter(&a.delimiter)?;
    o.no_header = a.no_header;
    o.strict = a.strict;
    o.strut.clone_from(&a.strut);
    o.compression = a.compression.into();
    o.block = a.block;
    let t0 = Instant::now();
    let rep = import_csv(&o, &a.output).map_err(|e| match e {
        ImportError::Options(m) => CliError::usage(m),
        e => CliError::data(e),
    })?;
    let elapsed = t0.elapsed().as_secs_f64();
    if a.json {
        println!(
            "{}",
            serde_json::json!({
                "input": a.input.display().to_string(),
                "output": a.output.display().to_string(),
                "rows": rep.rows,
                "samples": {"accel": rep.samples[0], "encoder": rep.samples[1], "reference": rep.samples[2]},
                "missing": rep.missing,
                "invalid": rep.invalid,
                "out_of_order": rep.out_of_order,
                "duplicates": rep.duplicates,
                "time_origin_ns": rep.time_origin_ns.to_string(),
                "messages_written": rep.messages,
                "elapsed_s": elapsed,
            })
        );
    } else {
        println!(
            "{} → {}: {} rows; {} accelerometer, {} encoder, {} reference samples; {} messages in {elapsed:.2} s",
            a.input.display(),
            a.output.display(),
            rep.rows,
            rep.samples[0],
            rep.samples[1],
            rep.samples[2],
            rep.messages
        );
    }
    for n in rep.notes() {
        eprintln!("strut: note: {n}");
    }
    Ok(Outcome::Ok)
}
