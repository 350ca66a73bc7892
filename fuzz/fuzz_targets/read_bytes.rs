//! The MCAP run reader on arbitrary bytes (CRC checks on, as a user reads a file).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = strut_fuzz::write_scratch("bytes", data);
    strut_fuzz::exercise_file(&path, true);
});
