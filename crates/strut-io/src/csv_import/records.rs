//! CSV records with the line each starts on, streamed with bounded memory.
//!
//! Fields are split by `csv_core` (the parser of the `csv` crate: quotes, delimiters, CRLF, a
//! byte-order mark). The lines are counted here: the `csv` crate's record positions skip blank
//! lines (and, with CRLF line ends, the header's), so an error would name the wrong line.

use std::fs::File;
use std::io::{BufRead, BufReader, Read};

use csv_core::{ReadRecordResult, Reader, ReaderBuilder};

/// The longest record accepted, bytes (a corrupt file without line ends stops here).
pub const MAX_RECORD_BYTES: usize = 1 << 20;

/// Why a record could not be read.
#[derive(Debug)]
pub enum RecordError {
    /// Reading the file failed.
    Io(std::io::Error),
    /// The record starting on this line is longer than [`MAX_RECORD_BYTES`].
    TooLong(u64),
}

/// A CSV file's records, one at a time.
pub struct Records {
    src: BufReader<File>,
    core: Reader,
    /// The current line's bytes, and how far `core` has consumed them.
    line: Vec<u8>,
    pos: usize,
    /// Lines read so far.
    line_no: u64,
    eof: bool,
    /// The record's field bytes and end offsets.
    out: Vec<u8>,
    ends: Vec<usize>,
    nfields: usize,
    /// The line the current record starts on (1-based).
    pub start_line: u64,
}

fn blank(b: &[u8]) -> bool {
    b.iter().all(u8::is_ascii_whitespace)
}

impl Records {
    /// Records of `file` split at `delimiter`.
    pub fn new(file: File, delimiter: u8) -> Records {
        Records {
            src: BufReader::with_capacity(64 << 10, file),
            core: ReaderBuilder::new().delimiter(delimiter).build(),
            line: Vec::with_capacity(256),
            pos: 0,
            line_no: 0,
            eof: false,
            out: vec![0; 256],
            ends: vec![0; 16],
            nfields: 0,
            start_line: 0,
        }
    }

    /// Reads the next line into `self.line`; false at the end of the file.
    fn next_line(&mut self) -> Result<bool, RecordError> {
        self.line.clear();
        self.pos = 0;
        if self.eof {
            return Ok(false);
        }
        let n = (&mut self.src)
            .take(MAX_RECORD_BYTES as u64 + 1)
            .read_until(b'\n', &mut self.line)
            .map_err(RecordError::Io)?;
        if n == 0 {
            self.eof = true;
            return Ok(false);
        }
        if n > MAX_RECORD_BYTES {
            return Err(RecordError::TooLong(self.line_no + 1));
        }
        self.line_no += 1;
        Ok(true)
    }

    /// Reads the next record (blank lines are skipped); false at the end.
    pub fn read(&mut self) -> Result<bool, RecordError> {
        // The record starts on the first line with something left on it that is not blank.
        loop {
            if self.pos < self.line.len() && !blank(&self.line[self.pos..]) {
                break;
            }
            if !self.next_line()? {
                return Ok(false);
            }
        }
        self.start_line = self.line_no;
        let (mut nout, mut nend) = (0, 0);
        loop {
            let input = &self.line[self.pos..];
            let (res, nin, o, e) =
                self.core
                    .read_record(input, &mut self.out[nout..], &mut self.ends[nend..]);
            self.pos += nin;
            nout += o;
            nend += e;
            match res {
                ReadRecordResult::Record => {
                    self.nfields = nend;
                    return Ok(true);
                }
                ReadRecordResult::End => return Ok(false),
                ReadRecordResult::OutputFull => {
                    if self.out.len() >= MAX_RECORD_BYTES {
                        return Err(RecordError::TooLong(self.start_line));
                    }
                    let n = self.out.len() * 2;
                    self.out.resize(n, 0);
                }
                ReadRecordResult::OutputEndsFull => {
                    if self.ends.len() >= MAX_RECORD_BYTES / 8 {
                        return Err(RecordError::TooLong(self.start_line));
                    }
                    let n = self.ends.len() * 2;
                    self.ends.resize(n, 0);
                }
                ReadRecordResult::InputEmpty => {
                    // A quoted field spans lines, or the file ends without a line end: an empty
                    // input tells the parser it is the end.
                    if !self.next_line()? {
                        continue;
                    }
                    if nout > MAX_RECORD_BYTES {
                        return Err(RecordError::TooLong(self.start_line));
                    }
                }
            }
        }
    }

    /// Fields of the current record.
    pub fn len(&self) -> usize {
        self.nfields
    }

    /// Field `i` of the current record, trimmed of ASCII spaces.
    pub fn get(&self, i: usize) -> Option<&[u8]> {
        if i >= self.nfields {
            return None;
        }
        let start = if i == 0 { 0 } else { self.ends[i - 1] };
        Some(self.out[start..self.ends[i]].trim_ascii())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn records(bytes: &[u8]) -> Vec<(u64, Vec<String>)> {
        let p = std::env::temp_dir().join(format!(
            "strut-io-records-{}-{}",
            std::process::id(),
            bytes.len()
        ));
        std::fs::File::create(&p).unwrap().write_all(bytes).unwrap();
        let mut r = Records::new(File::open(&p).unwrap(), b',');
        let mut out = Vec::new();
        while r.read().unwrap() {
            let f = (0..r.len())
                .map(|i| String::from_utf8(r.get(i).unwrap().to_vec()).unwrap())
                .collect();
            out.push((r.start_line, f));
        }
        std::fs::remove_file(&p).unwrap();
        out
    }

    #[test]
    fn lines_are_counted_across_crlf_blank_lines_and_quotes() {
        let got = records(b"\xef\xbb\xbfh,k\r\n1,2\r\n\r\n3, 4 \r\n\"a\nb\",5\n6,7");
        let lines: Vec<u64> = got.iter().map(|r| r.0).collect();
        assert_eq!(lines, vec![1, 2, 4, 5, 7]);
        assert_eq!(got[0].1, vec!["h", "k"]);
        assert_eq!(got[2].1, vec!["3", "4"]);
        assert_eq!(got[3].1, vec!["a\nb", "5"]);
        assert_eq!(got[4].1, vec!["6", "7"]);
    }
}
