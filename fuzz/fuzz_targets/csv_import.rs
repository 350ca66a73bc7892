//! CSV import on arbitrary bytes: several option sets (generic with an encoder column, Klipper,
//! counts in ms, ISO 8601 times, the file merged with itself as the encoder CSV). Every import
//! must return `Ok` or an error, never panic, hang or allocate without bound; what comes back
//! `Ok` must read back as a valid run. Seeds: `fuzz/seeds/csv_import/` (the committed CSV test
//! files, `tools/csv_fixtures/generate.py`).
#![no_main]

use libfuzzer_sys::fuzz_target;
use strut_io::csv_import::{
    AccelUnit, CsvFormat, CsvImport, EncoderCsv, PositionUnit, TimeUnit, import_csv,
};

fuzz_target!(|data: &[u8]| {
    let input = strut_fuzz::write_scratch("csv-in", data);
    let output = strut_fuzz::scratch_path("csv-out");
    let mut sets = Vec::new();
    let mut o = CsvImport::new(&input);
    o.position_column = Some("position".into());
    o.reference_column = Some("4".into());
    sets.push(o);
    let mut o = CsvImport::new(&input);
    o.format = CsvFormat::Klipper;
    sets.push(o);
    let mut o = CsvImport::new(&input);
    o.time_unit = Some(TimeUnit::Ms);
    o.accel_unit = Some(AccelUnit::G);
    o.accel_column = Some("2".into());
    o.position_column = Some("3".into());
    o.position_unit = PositionUnit::Counts { step_m: 3.3e-6 };
    o.delimiter = b';';
    o.strict = true;
    sets.push(o);
    let mut o = CsvImport::new(&input);
    o.time_unit = Some(TimeUnit::Iso8601);
    o.no_header = true;
    o.time_column = Some("1".into());
    o.accel_column = Some("2".into());
    sets.push(o);
    let mut o = CsvImport::new(&input);
    o.encoder_csv = Some(EncoderCsv {
        path: input.clone(),
        time_column: None,
        time_unit: None,
        position_column: Some("accel".into()),
        position_unit: Some(PositionUnit::Mm),
    });
    sets.push(o);
    for o in &sets {
        if import_csv(o, &output).is_ok() {
            let run = strut_io::read_run(&output, "strut")
                .unwrap_or_else(|e| panic!("an imported file does not read back: {e}"));
            run.validate()
                .unwrap_or_else(|e| panic!("an imported run is invalid: {e}"));
        }
    }
});
