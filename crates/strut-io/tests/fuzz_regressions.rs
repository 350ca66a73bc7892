//! Regression inputs found by the fuzzer (`fuzz/`, see docs/reliability.md).

use strut_io::{ReadOptions, read_recording};

/// Finding F1: a mutated record length makes the reader ask mcap's `LinearReader` for a buffer
/// of that length (here ~7.5·10¹⁷ bytes): the allocation fails and the process aborts instead
/// of returning `Err`. Fixed: every read request is capped at the bytes left in the file
/// (`crates/strut-io/src/read.rs`, `RawReader::next_inner` and `read_summary`).
#[test]
fn huge_record_length_is_an_error_not_an_abort() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../fuzz/regressions/read_mutated-huge-alloc.mcap"
    );
    let mut opts = ReadOptions::default();
    opts.validate_crcs = false;
    assert!(read_recording(path, None, &opts).is_err());
}
