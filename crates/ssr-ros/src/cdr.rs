//! The OMG CDR encoding of ROS 2 messages (XCDR1, as `rmw` writes them):
//! a four-byte encapsulation header, then each primitive aligned to its
//! own size counted from the end of that header, strings as a `u32`
//! length that counts a closing NUL, sequences as a `u32` count.
//!
//! The writer always writes little-endian (`CDR_LE`, header `00 01 00 00`);
//! the reader takes either byte order, so a big-endian recorder's bag
//! decodes too.

/// Why a CDR payload could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CdrError {
    /// The payload ended inside a field.
    #[error("the message ends after {len} bytes, inside `{field}` (needs {need} more)")]
    Truncated {
        /// The field being read.
        field: String,
        /// Bytes in the payload.
        len: usize,
        /// Bytes the field still needed.
        need: usize,
    },
    /// The encapsulation header is not plain CDR.
    #[error("encapsulation header {found:02x?} is not CDR (expected 00 00 or 00 01)")]
    Encapsulation {
        /// The first two bytes found.
        found: [u8; 2],
    },
    /// A string is not NUL-terminated UTF-8.
    #[error("string `{field}` is not NUL-terminated UTF-8")]
    BadString {
        /// The field being read.
        field: String,
    },
    /// A fixed-size array or a field holds a value the message type rules out.
    #[error("`{field}`: {reason}")]
    Invalid {
        /// The field being read.
        field: String,
        /// What was wrong.
        reason: String,
    },
}

/// Writes one CDR payload.
#[derive(Debug, Clone)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl CdrWriter {
    /// A payload holding only the little-endian encapsulation header.
    pub fn new() -> Self {
        Self {
            buf: vec![0x00, 0x01, 0x00, 0x00],
        }
    }

    fn align(&mut self, n: usize) {
        // Alignment counts from the end of the 4-byte header.
        while !(self.buf.len() - 4).is_multiple_of(n) {
            self.buf.push(0);
        }
    }

    /// Appends a `uint8` (or `bool`, `char`).
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }

    /// Appends a `uint32`.
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// Appends an `int32`.
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// Appends a `float64`.
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// Appends a `string`. A length beyond `u32` cannot occur in a message
    /// that fits memory twice over; it saturates.
    pub fn string(&mut self, s: &str) {
        self.u32(u32::try_from(s.len() + 1).unwrap_or(u32::MAX));
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    /// Appends a sequence's element count.
    pub fn len(&mut self, n: usize) {
        self.u32(u32::try_from(n).unwrap_or(u32::MAX));
    }

    /// Appends a `uint8[]` sequence.
    pub fn bytes(&mut self, data: &[u8]) {
        self.len(data.len());
        self.buf.extend_from_slice(data);
    }

    /// Appends a `float64[]` sequence.
    pub fn f64_seq(&mut self, values: &[f64]) {
        self.len(values.len());
        for &v in values {
            self.f64(v);
        }
    }

    /// The payload.
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

/// Reads one CDR payload, naming the field that fails.
#[derive(Debug, Clone)]
pub struct CdrReader<'a> {
    buf: &'a [u8],
    pos: usize,
    little: bool,
}

impl<'a> CdrReader<'a> {
    /// A reader past the encapsulation header of `buf`.
    pub fn new(buf: &'a [u8]) -> Result<Self, CdrError> {
        if buf.len() < 4 {
            return Err(CdrError::Truncated {
                field: "encapsulation header".into(),
                len: buf.len(),
                need: 4 - buf.len(),
            });
        }
        let little = match [buf[0], buf[1]] {
            [0x00, 0x00] => false,
            [0x00, 0x01] => true,
            found => return Err(CdrError::Encapsulation { found }),
        };
        Ok(Self {
            buf,
            pos: 4,
            little,
        })
    }

    fn take(&mut self, n: usize, align: usize, field: &str) -> Result<&'a [u8], CdrError> {
        let pad = (align - (self.pos - 4) % align) % align;
        let start = self.pos + pad;
        let end = start.checked_add(n).filter(|&e| e <= self.buf.len());
        match end {
            Some(end) => {
                self.pos = end;
                Ok(&self.buf[start..end])
            }
            None => Err(CdrError::Truncated {
                field: field.into(),
                len: self.buf.len(),
                need: (start + n).saturating_sub(self.buf.len()),
            }),
        }
    }

    /// Reads a `uint8`.
    pub fn u8(&mut self, field: &str) -> Result<u8, CdrError> {
        Ok(self.take(1, 1, field)?[0])
    }

    /// Reads a `uint32`.
    pub fn u32(&mut self, field: &str) -> Result<u32, CdrError> {
        let b: [u8; 4] = self.take(4, 4, field)?.try_into().unwrap_or_default();
        Ok(if self.little {
            u32::from_le_bytes(b)
        } else {
            u32::from_be_bytes(b)
        })
    }

    /// Reads an `int32`.
    pub fn i32(&mut self, field: &str) -> Result<i32, CdrError> {
        let b: [u8; 4] = self.take(4, 4, field)?.try_into().unwrap_or_default();
        Ok(if self.little {
            i32::from_le_bytes(b)
        } else {
            i32::from_be_bytes(b)
        })
    }

    /// Reads a `float64`.
    pub fn f64(&mut self, field: &str) -> Result<f64, CdrError> {
        let b: [u8; 8] = self.take(8, 8, field)?.try_into().unwrap_or_default();
        Ok(if self.little {
            f64::from_le_bytes(b)
        } else {
            f64::from_be_bytes(b)
        })
    }

    /// Reads a sequence's element count, checked against the bytes left
    /// (each element takes at least `min_element_size` bytes), so that a
    /// corrupt count cannot ask for gigabytes.
    pub fn len(&mut self, field: &str, min_element_size: usize) -> Result<usize, CdrError> {
        let n = self.u32(field)? as usize;
        let left = self.buf.len() - self.pos;
        if n.saturating_mul(min_element_size.max(1)) > left {
            return Err(CdrError::Truncated {
                field: field.into(),
                len: self.buf.len(),
                need: n * min_element_size.max(1) - left,
            });
        }
        Ok(n)
    }

    /// Reads a `string`.
    pub fn string(&mut self, field: &str) -> Result<String, CdrError> {
        let n = self.len(field, 1)?;
        if n == 0 {
            // Some writers encode "" as length 0 with no NUL.
            return Ok(String::new());
        }
        let raw = self.take(n, 1, field)?;
        match raw.split_last() {
            Some((0, text)) => {
                std::str::from_utf8(text)
                    .map(str::to_string)
                    .map_err(|_| CdrError::BadString {
                        field: field.into(),
                    })
            }
            _ => Err(CdrError::BadString {
                field: field.into(),
            }),
        }
    }

    /// Reads a `uint8[]` sequence.
    pub fn bytes(&mut self, field: &str) -> Result<&'a [u8], CdrError> {
        let n = self.len(field, 1)?;
        self.take(n, 1, field)
    }

    /// Reads a `float64[]` sequence.
    pub fn f64_seq(&mut self, field: &str) -> Result<Vec<f64>, CdrError> {
        let n = self.len(field, 8)?;
        (0..n).map(|_| self.f64(field)).collect()
    }

    /// Reads a fixed `float64[N]` array (no count on the wire).
    pub fn f64_array<const N: usize>(&mut self, field: &str) -> Result<[f64; N], CdrError> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64(field)?;
        }
        Ok(out)
    }

    /// Whether the big-endian flag of an image (`is_bigendian`) must be
    /// honoured: the payload's own byte order.
    pub fn is_little_endian(&self) -> bool {
        self.little
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alignment_counts_from_the_end_of_the_header() -> Result<(), CdrError> {
        let mut w = CdrWriter::new();
        w.u8(7);
        w.f64(1.5);
        w.string("ab");
        w.u32(9);
        let buf = w.finish();
        // header 4, u8 1, pad 7, f64 8, len 4, "ab\0" 3, pad 1, u32 4.
        assert_eq!(buf.len(), 4 + 1 + 7 + 8 + 4 + 3 + 1 + 4);
        assert_eq!(&buf[..4], &[0, 1, 0, 0]);
        let mut r = CdrReader::new(&buf)?;
        assert_eq!(r.u8("a")?, 7);
        assert_eq!(r.f64("b")?, 1.5);
        assert_eq!(r.string("c")?, "ab");
        assert_eq!(r.u32("d")?, 9);
        Ok(())
    }

    #[test]
    fn big_endian_payloads_decode() -> Result<(), CdrError> {
        let mut buf = vec![0x00, 0x00, 0x00, 0x00];
        buf.extend_from_slice(&0x0102_0304u32.to_be_bytes());
        buf.extend_from_slice(&[0; 4]);
        buf.extend_from_slice(&2.25f64.to_be_bytes());
        let mut r = CdrReader::new(&buf)?;
        assert_eq!(r.u32("x")?, 0x0102_0304);
        assert_eq!(r.f64("y")?, 2.25);
        Ok(())
    }

    #[test]
    fn truncation_and_corrupt_counts_name_the_field() {
        let mut w = CdrWriter::new();
        w.bytes(&[1, 2, 3, 4]);
        let mut buf = w.finish();
        buf.truncate(buf.len() - 2);
        let err = CdrReader::new(&buf).and_then(|mut r| r.bytes("data").map(<[u8]>::len));
        assert!(
            matches!(&err, Err(CdrError::Truncated { field, .. }) if field == "data"),
            "{err:?}"
        );

        let mut huge = vec![0, 1, 0, 0];
        huge.extend_from_slice(&u32::MAX.to_le_bytes());
        let err = CdrReader::new(&huge).and_then(|mut r| r.f64_seq("d"));
        assert!(matches!(err, Err(CdrError::Truncated { .. })), "{err:?}");

        let err = CdrReader::new(&[0x00, 0x03, 0, 0]).map(|_| ());
        assert!(
            matches!(err, Err(CdrError::Encapsulation { .. })),
            "{err:?}"
        );
    }
}
