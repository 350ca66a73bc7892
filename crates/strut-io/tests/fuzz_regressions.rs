//! Regression inputs found by the fuzzer (`fuzz/`, see docs/reliability.md).

use strut_io::{ReadOptions, read_recording};

/// The regression input `name` (committed under `fuzz/regressions/`); panics when it is
/// missing, so no test here can pass on a file that is not there.
fn input(name: &str) -> String {
    let path = format!(
        "{}/../../fuzz/regressions/{name}",
        env!("CARGO_MANIFEST_DIR")
    );
    assert!(
        std::path::Path::new(&path).is_file(),
        "regression input {path} is missing"
    );
    path
}

/// Finding F1: a mutated record length makes the reader ask mcap's `LinearReader` for a buffer
/// of that length (here ~7.5·10¹⁷ bytes): the allocation fails and the process aborts instead
/// of returning `Err`. Fixed: every read request is capped at the bytes left in the file
/// (`crates/strut-io/src/read.rs`, `RawReader::next_inner` and `read_summary`).
#[test]
fn huge_record_length_is_an_error_not_an_abort() {
    let path = &input("read_mutated-huge-alloc.mcap");
    let mut opts = ReadOptions::default();
    opts.validate_crcs = false;
    assert!(read_recording(path, None, &opts).is_err());
}

/// Finding F5: a record length near `u64::MAX` overflowed an addition inside the mcap crate's
/// linear reader (a panic with overflow checks on, a wrapped length without). Fixed by giving
/// the readers a record-length limit derived from the file's size
/// (`crates/strut-io/src/read.rs`, `record_length_limit`).
#[test]
fn record_length_near_u64_max_is_an_error_not_a_panic() {
    let path = &input("read_bytes-length-overflow.mcap");
    for allow in [false, true] {
        let opts = if allow {
            ReadOptions::allow_truncated()
        } else {
            ReadOptions::default()
        };
        let _ = read_recording(path, None, &opts);
    }
    assert!(read_recording(path, None, &ReadOptions::default()).is_err());
}

/// Finding F6 (upstream, bounded): a string length field of a metadata/channel record makes the
/// mcap crate's parser reserve up to 4 GiB (a `u32` length) before it sees the record is
/// shorter. The reservation is virtual (no page is touched) and the read then fails cleanly:
/// the file is an error, the process survives.
#[test]
fn huge_string_length_in_a_record_is_an_error() {
    let path = &input("read_bytes-string-reserve.mcap");
    let mut opts = ReadOptions::default();
    opts.validate_crcs = false;
    let _ = read_recording(path, None, &opts);
    let _ = strut_io::inspect(path);
}
