//! CSV import against the committed files of `tools/csv_fixtures/generate.py`: Klipper's
//! ADXL345 file with an encoder CSV merged in, and each odd case of a real DAQ file.
#![allow(clippy::float_cmp)] // the importer multiplies by the unit exactly as the test does

use std::path::{Path, PathBuf};

use strut_io::csv_import::{
    AccelUnit, CsvFormat, CsvImport, EncoderCsv, ImportError, PositionUnit, TimeUnit, import_csv,
};
use strut_io::read_run;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/csv")
        .join(name)
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("strut-io-csv-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The data rows of a committed CSV split by `sep` (header dropped), parsed by the test itself.
fn rows(name: &str, sep: char) -> Vec<Vec<String>> {
    std::fs::read_to_string(data(name))
        .unwrap()
        .lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split(sep).map(|c| c.trim().to_owned()).collect())
        .collect()
}

#[test]
fn klipper_with_an_encoder_csv_merged() {
    let d = scratch("klipper");
    let out = d.join("run.mcap");
    let mut o = CsvImport::new(data("klipper_adxl345.csv"));
    o.format = CsvFormat::Klipper;
    o.accel_column = Some("accel_z".into());
    o.encoder_csv = Some(EncoderCsv {
        path: data("encoder_mm.csv"),
        time_column: None,
        time_unit: None,
        position_column: None,
        position_unit: Some(PositionUnit::Mm),
    });
    let rep = import_csv(&o, &out).unwrap();
    let acc = rows("klipper_adxl345.csv", ',');
    let enc = rows("encoder_mm.csv", ',');
    assert_eq!(rep.samples, [acc.len() as u64, enc.len() as u64, 0]);
    assert_eq!(rep.rows, (acc.len() + enc.len()) as u64);
    // The encoder's first row is earlier: it is the run clock's 0.
    assert_eq!(rep.time_origin_ns, 1_234_499_000_000);
    let run = read_run(&out, "strut").unwrap();
    assert_eq!(run.accel.len(), acc.len());
    for (i, r) in acc.iter().enumerate() {
        // "%.6f" seconds: exact µs, less the origin.
        let (s, us) = r[0].split_once('.').unwrap();
        let t_us: u64 = s.parse::<u64>().unwrap() * 1_000_000 + us.parse::<u64>().unwrap();
        assert_eq!(
            run.accel.t_ns[i],
            t_us * 1000 - 1_234_499_000_000,
            "row {i}"
        );
        let mmps2: f64 = r[3].parse().unwrap();
        assert_eq!(run.accel.accel_mps2[i], mmps2 * 1e-3, "row {i}");
    }
    // Gravity, in m/s², from a file in mm/s².
    let mean = run.accel.accel_mps2.iter().sum::<f64>() / run.accel.len() as f64;
    assert!((mean - 9.806_65).abs() < 0.1, "{mean}");
    assert_eq!(run.encoder.len(), enc.len());
    for (i, r) in enc.iter().enumerate() {
        let mm: f64 = r[1].parse().unwrap();
        assert!((run.encoder.position_m[i] - mm * 1e-3).abs() < 1e-15);
    }
    assert_eq!(run.validate(), Ok(()));
    assert_eq!(run.meta("import.accel_unit"), Some("mm/s2"));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn the_odd_cases_of_a_daq_file_are_each_handled() {
    let d = scratch("odd");
    let out = d.join("run.mcap");
    let mut o = CsvImport::new(data("daq_odd.csv"));
    o.position_column = Some("position".into());
    let rep = import_csv(&o, &out).unwrap();
    // BOM, CRLF, " Time , Accel , Position " and a blank line read; 22 data rows.
    assert_eq!(rep.rows, 22);
    assert_eq!(rep.samples, [21, 4, 0]);
    assert_eq!(rep.invalid, [2, 0, 0], "NaN and inf");
    assert_eq!(rep.out_of_order, [1, 0, 0]);
    assert_eq!(rep.duplicates, [1, 0, 0]);
    assert_eq!(rep.missing, [0, 18, 0], "empty position cells");
    assert_eq!(rep.notes().len(), 4);
    let run = read_run(&out, "strut").unwrap();
    assert_eq!(run.accel.len(), 21);
    assert_eq!(run.accel.valid.iter().filter(|v| !**v).count(), 2);
    assert_eq!(run.encoder.t_ns, vec![0, 5_000_000, 10_000_000, 15_000_000]);
    assert_eq!(run.encoder.position_m, vec![0.0, 0.005, 0.01, 0.015]);
    assert_eq!(run.validate(), Ok(()));
    // --strict: the out-of-order row is an error naming its line; nothing is left behind.
    o.strict = true;
    let e = import_csv(&o, &out).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, ImportError::Data { line: 15, .. }), "{msg}");
    assert!(
        msg.contains("went backwards") && msg.contains("was removed"),
        "{msg}"
    );
    assert!(!out.exists());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn text_where_a_number_belongs_names_line_and_column_and_removes_the_output() {
    let d = scratch("text");
    let out = d.join("run.mcap");
    let e = import_csv(&CsvImport::new(data("daq_text.csv")), &out).unwrap_err();
    let msg = e.to_string();
    match &e {
        ImportError::Data {
            line,
            column,
            removed,
            ..
        } => {
            assert_eq!(*line, 4);
            assert_eq!(column, "accel");
            assert_eq!(removed.as_deref(), Some(out.as_path()));
        }
        other => panic!("{other}"),
    }
    assert!(
        msg.contains("\"n/a\"") && msg.contains("line 4, column accel"),
        "{msg}"
    );
    assert!(!out.exists(), "the partial output is removed");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn counts_ms_g_and_a_semicolon() {
    let d = scratch("counts");
    let out = d.join("run.mcap");
    let mut o = CsvImport::new(data("daq_counts.csv"));
    o.delimiter = b';';
    o.time_column = Some("t_ms".into());
    o.time_unit = Some(TimeUnit::Ms);
    o.accel_column = Some("a_g".into());
    o.accel_unit = Some(AccelUnit::G);
    o.position_column = Some("3".into()); // by number
    o.position_unit = PositionUnit::Counts { step_m: 5e-6 };
    import_csv(&o, &out).unwrap();
    let run = read_run(&out, "strut").unwrap();
    let r = rows("daq_counts.csv", ';');
    assert_eq!(run.accel.t_ns[3], 3_000_000);
    for (i, row) in r.iter().enumerate() {
        let g: f64 = row[1].parse().unwrap();
        assert_eq!(run.accel.accel_mps2[i], g * 9.806_65);
        let c: i64 = row[2].parse().unwrap();
        assert_eq!(run.encoder.count.as_ref().unwrap()[i], c);
        assert_eq!(run.encoder.position_m[i], c as f64 * 5e-6);
    }
    assert_eq!(run.encoder_step_m(), Some(5e-6));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn iso8601_times_with_offsets() {
    let d = scratch("iso");
    let out = d.join("run.mcap");
    let mut o = CsvImport::new(data("daq_iso.csv"));
    o.time_unit = Some(TimeUnit::Iso8601);
    let rep = import_csv(&o, &out).unwrap();
    // 2024-05-01T12:00:00Z.
    assert_eq!(rep.time_origin_ns, 1_714_564_800_000_000_000);
    let run = read_run(&out, "strut").unwrap();
    assert_eq!(run.accel.t_ns, vec![0, 1_000_000, 2_000_000]);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn options_that_make_no_import_say_why() {
    let d = scratch("opts");
    let out = d.join("run.mcap");
    let mut o = CsvImport::new(data("daq_odd.csv"));
    o.accel_column = Some("accel_q".into());
    let msg = import_csv(&o, &out).unwrap_err().to_string();
    assert!(
        msg.contains("accel_q") && msg.contains("time, accel, position"),
        "{msg}"
    );
    assert!(!out.exists());
    let o = CsvImport::new(data("daq_odd.csv"));
    let msg = import_csv(&o, &data("daq_odd.csv"))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("overwrite"), "{msg}");
    std::fs::remove_dir_all(&d).unwrap();
}
