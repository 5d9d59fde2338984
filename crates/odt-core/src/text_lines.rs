//! The text headers of binary files (PCD, PLY, OctoMap's `.bt`/`.ot`): line by line, numbered,
//! and the offset of the bytes that follow the last line read (where the data begins).

/// The line, counted from 1, that byte `byte` of `text` lies on (the last line past the end).
pub(crate) fn line_at(text: &str, byte: u64) -> usize {
    let end = usize::try_from(byte).map_or(text.len(), |b| b.min(text.len()));
    1 + text.as_bytes()[..end]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
}

/// Lines of a byte buffer, each without its `\n`.
pub(crate) struct TextLines<'a> {
    bytes: &'a [u8],
    offset: usize,
    number: usize,
}

impl<'a> TextLines<'a> {
    pub fn new(bytes: &'a [u8]) -> Self {
        Self {
            bytes,
            offset: 0,
            number: 0,
        }
    }

    /// The next line and its number (from 1); `None` when the bytes are used up. The last line
    /// may lack its `\n`.
    pub fn next_line(&mut self) -> Option<(usize, &'a [u8])> {
        if self.offset >= self.bytes.len() {
            return None;
        }
        let rest = &self.bytes[self.offset..];
        let end = rest.iter().position(|&b| b == b'\n').unwrap_or(rest.len());
        self.offset = (self.offset + end + 1).min(self.bytes.len());
        self.number += 1;
        Some((self.number, &rest[..end]))
    }

    /// The next line of a header that must end with `last` (e.g. "a DATA line"): running out
    /// of bytes is an error that says where.
    pub fn header_line(&mut self, last: &str) -> Result<(usize, &'a [u8]), String> {
        self.next_line().ok_or_else(|| {
            if self.number == 0 {
                "the file is empty".to_string()
            } else {
                format!("the header ends at line {} without {last}", self.number)
            }
        })
    }

    /// Lines read so far.
    pub fn number(&self) -> usize {
        self.number
    }

    /// The offset of the byte after the last line read.
    pub fn offset(&self) -> usize {
        self.offset
    }
}

#[cfg(test)]
mod tests {
    use super::TextLines;

    #[test]
    fn lines_are_numbered_and_the_data_offset_follows_the_last() {
        let mut lines = TextLines::new(b"a\r\nbb\n\ndata\n\x00\x01");
        assert_eq!(lines.next_line(), Some((1, &b"a\r"[..])));
        assert_eq!(lines.next_line(), Some((2, &b"bb"[..])));
        assert_eq!(lines.next_line(), Some((3, &b""[..])));
        assert_eq!(lines.next_line(), Some((4, &b"data"[..])));
        assert_eq!(lines.offset(), 12);
        assert_eq!(lines.next_line(), Some((5, &b"\x00\x01"[..])));
        assert_eq!(lines.next_line(), None);
        assert_eq!(lines.number(), 5);
    }
}
