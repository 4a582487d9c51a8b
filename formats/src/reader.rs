//! Sequences read as a stream: the header, then one frame at a time, each
//! line bounded in size, so that reading a file takes memory for one line
//! (plus the frames a caller keeps), never for the file.

use crate::format::{check_frame, check_header, err, parse_json, FormatError, FrameDesc, Header, Sequence};
use std::io::{BufRead, Read};

/// The longest line a sequence may have, in bytes (its newline excluded).
/// A frame with the most detections the tracker takes (32 of each kind per
/// camera) and its truth is a few kilobytes; a header with the largest robot
/// and feature set well under 100 KB.
pub const MAX_LINE_BYTES: usize = 4 << 20;

/// Reads a FORMATS.md sequence line by line: [`SequenceReader::new`] reads
/// and checks the header, then each call of `next` one frame, checked
/// against it, with its 1-based line number. Blank lines are skipped (their
/// number counts), a UTF-8 byte-order mark before the header is skipped,
/// `\r\n` line ends are read as `\n`. After an error the reader ends.
pub struct SequenceReader<R> {
    reader: R,
    header: Header,
    line: usize,
    buf: Vec<u8>,
    done: bool,
}

/// The next non-blank line of `reader` (`None` at the end) with its number,
/// at most [`MAX_LINE_BYTES`] long, as UTF-8 text.
pub(crate) fn next_line<R: BufRead>(reader: &mut R, buf: &mut Vec<u8>, line: &mut usize) -> Result<Option<String>, FormatError> {
    loop {
        buf.clear();
        let n = reader
            .by_ref()
            .take(MAX_LINE_BYTES as u64 + 1)
            .read_until(b'\n', buf)
            .map_err(|e| err(*line + 1, "", format!("cannot read: {e}")))?;
        if n == 0 {
            return Ok(None);
        }
        *line += 1;
        if buf.last() == Some(&b'\n') {
            buf.pop();
        } else if buf.len() > MAX_LINE_BYTES {
            return Err(err(*line, "", format!("line longer than {MAX_LINE_BYTES} bytes")));
        }
        if buf.last() == Some(&b'\r') {
            buf.pop();
        }
        let all = buf.as_slice();
        let bytes = if *line == 1 { all.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(all) } else { all };
        let text = std::str::from_utf8(bytes).map_err(|e| err(*line, "", format!("not UTF-8 text ({e})")))?;
        if !text.trim().is_empty() {
            return Ok(Some(text.to_string()));
        }
    }
}

/// The header line (the first non-blank one) with its number, and the
/// buffer the later lines reuse: what every sequence reader starts with.
pub(crate) fn header_line<R: BufRead>(reader: &mut R) -> Result<(String, usize, Vec<u8>), FormatError> {
    let (mut line, mut buf) = (0, Vec::new());
    let first = next_line(reader, &mut buf, &mut line)?.ok_or_else(|| err(1, "", "empty file: no header line"))?;
    Ok((first, line, buf))
}

/// A sequence file opened for reading, or the error naming it.
pub(crate) fn open_file(path: &std::path::Path) -> Result<std::io::BufReader<std::fs::File>, FormatError> {
    let file = std::fs::File::open(path).map_err(|e| err(0, "", format!("cannot read {}: {e}", path.display())))?;
    Ok(std::io::BufReader::new(file))
}

/// A sequence as JSON Lines text: the header line, then one line per frame.
pub(crate) fn jsonl<H: serde::Serialize, F: serde::Serialize>(header: &H, frames: &[F]) -> String {
    let mut out = serde_json::to_string(header).expect("a header serialises");
    out.push('\n');
    for f in frames {
        out.push_str(&serde_json::to_string(f).expect("a frame serialises"));
        out.push('\n');
    }
    out
}

impl<R: BufRead> SequenceReader<R> {
    /// Reads and checks the header (the first non-blank line).
    pub fn new(mut reader: R) -> Result<Self, FormatError> {
        let (first, line, buf) = header_line(&mut reader)?;
        let header: Header = parse_json(&first, line)?;
        check_header(&header, line)?;
        Ok(Self { reader, header, line, buf, done: false })
    }

    /// The header.
    pub fn header(&self) -> &Header {
        &self.header
    }

    /// Every frame, kept: the whole sequence.
    pub fn into_sequence(self) -> Result<Sequence, FormatError> {
        let header = self.header.clone();
        let frames = self.map(|r| r.map(|(_, f)| f)).collect::<Result<Vec<_>, _>>()?;
        Ok(Sequence { header, frames })
    }
}

impl SequenceReader<std::io::BufReader<std::fs::File>> {
    /// Opens a file and reads its header.
    pub fn open(path: &std::path::Path) -> Result<Self, FormatError> {
        Self::new(open_file(path)?)
    }
}

impl<R: BufRead> Iterator for SequenceReader<R> {
    type Item = Result<(usize, FrameDesc), FormatError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let frame = next_line(&mut self.reader, &mut self.buf, &mut self.line).and_then(|l| {
            l.map(|text| {
                let f: FrameDesc = parse_json(&text, self.line)?;
                check_frame(&self.header, self.line, &f)?;
                Ok((self.line, f))
            })
            .transpose()
        });
        match frame {
            Ok(Some(f)) => Some(Ok(f)),
            Ok(None) => {
                self.done = true;
                None
            }
            Err(e) => {
                self.done = true;
                Some(Err(e))
            }
        }
    }
}
