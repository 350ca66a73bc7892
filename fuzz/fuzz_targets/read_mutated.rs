//! The MCAP run reader on mutated valid files (seed corpus `seeds/read_mutated`, written by
//! `strut_io::write_run` from short simulated runs). CRC checks off, so that a flipped byte
//! inside a chunk reaches the decompressor, the record parser and the JSON decoder; every
//! input is also read once with CRCs on.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = strut_fuzz::write_scratch("mutated", data);
    strut_fuzz::exercise_file(&path, false);
    strut_fuzz::exercise_file(&path, true);
});
