//! Reading input files with a size limit, so that a device or a runaway
//! file (`/dev/zero`, a 50 GB log named `.csv`) is refused instead of
//! filling memory.

use crate::error::{Error, Result};
use std::io::Read;
use std::path::Path;

/// The largest take file read (a 10-minute 120 fps float C3D of 103
/// markers is about 120 MB).
pub const MAX_TAKE_BYTES: u64 = 1 << 30;
/// The largest alignment, ratings, jobs or model file read.
pub const MAX_DATA_BYTES: u64 = 256 << 20;

/// The whole file, or an error when it holds more than `limit` bytes.
pub fn read_limited(path: &Path, limit: u64) -> Result<Vec<u8>> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    read_prefix_limited(path, file, Vec::new(), limit)
}

/// Reads the first `n` bytes (fewer if the file is shorter), then lets
/// `check` refuse the file before the rest is read; else the whole file
/// up to `limit` bytes.
pub fn read_checked(
    path: &Path,
    n: usize,
    limit: u64,
    check: impl FnOnce(&[u8]) -> Result<()>,
) -> Result<Vec<u8>> {
    let mut file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut head = Vec::with_capacity(n);
    (&mut file)
        .take(n as u64)
        .read_to_end(&mut head)
        .map_err(|e| Error::io(path, e))?;
    check(&head)?;
    read_prefix_limited(path, file, head, limit)
}

fn read_prefix_limited(
    path: &Path,
    file: std::fs::File,
    mut bytes: Vec<u8>,
    limit: u64,
) -> Result<Vec<u8>> {
    let have = bytes.len() as u64;
    file.take((limit + 1).saturating_sub(have))
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(path, e))?;
    if bytes.len() as u64 > limit {
        return Err(Error::invalid(format!(
            "{}: larger than {} MB, more than facepem reads from one file",
            path.display(),
            limit >> 20
        )));
    }
    Ok(bytes)
}

/// Line numbers of CSV records from their byte offsets: the `csv` crate ends
/// a record at the CR of a CRLF line end (what Excel and Python's `csv`
/// module write) and does not count the line, so records would be reported
/// a line early.
/// Offsets come in increasing order (records are read in order).
pub(crate) struct Lines<'a> {
    bytes: &'a [u8],
    at: usize,
    line: usize,
}

impl<'a> Lines<'a> {
    pub(crate) fn new(bytes: &'a [u8]) -> Self {
        Lines {
            bytes,
            at: 0,
            line: 1,
        }
    }

    /// The line (1-based) a record starting at `pos` is on.
    pub(crate) fn of(&mut self, pos: Option<&csv::Position>) -> usize {
        let Some(mut byte) = pos.map(|p| (p.byte() as usize).min(self.bytes.len())) else {
            return 0;
        };
        // After a CRLF the crate puts the record at the LF.
        while matches!(self.bytes.get(byte), Some(b'\r' | b'\n')) {
            byte += 1;
        }
        // Records come in order; an earlier offset counts nothing new.
        let byte = byte.max(self.at);
        self.line += self.bytes[self.at..byte]
            .iter()
            .filter(|&&b| b == b'\n')
            .count();
        self.at = byte;
        self.line
    }
}

#[cfg(test)]
mod tests {
    use super::Lines;

    /// The line of every record, as the `csv` crate positions them.
    fn lines_of(text: &str) -> Vec<usize> {
        let mut rdr = csv::ReaderBuilder::new().from_reader(text.as_bytes());
        let mut lines = Lines::new(text.as_bytes());
        rdr.records()
            .map(|r| lines.of(r.unwrap().position()))
            .collect()
    }

    #[test]
    fn records_are_on_their_lines_with_lf_crlf_and_blank_lines() {
        assert_eq!(lines_of("a,b\n1,2\n3,4\n"), [2, 3]);
        assert_eq!(lines_of("a,b\r\n1,2\r\n3,4\r\n"), [2, 3]);
        assert_eq!(lines_of("a,b\r\n1,2\r\n\r\n3,4"), [2, 4]);
        assert_eq!(lines_of("a,b\n\n\n1,2\n"), [4]);
        // A position at the end, or before the last one, counts no line.
        let text = b"a\n1\n\n";
        let mut lines = Lines::new(text);
        let mut end = csv::Position::new();
        end.set_byte(text.len() as u64);
        assert_eq!(lines.of(Some(&end)), 4);
        let mut start = csv::Position::new();
        start.set_byte(0);
        assert_eq!(lines.of(Some(&start)), 4);
        assert_eq!(lines.of(None), 0);
    }
}
