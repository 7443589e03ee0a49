//! OMG CDR (XCDR1, "plain CDR") as ROS 2 uses it on the wire: a 4-byte encapsulation header
//! (`00 01 00 00` for little-endian, `00 00 00 00` for big-endian), then the fields in
//! declaration order, each primitive aligned to its own size (at most 8) counted from the
//! byte after the header. Strings are a `u32` length that counts the terminating NUL, the
//! UTF-8 bytes and the NUL; fixed arrays (`float64[36]`) carry no length; sequences carry a
//! `u32` element count.

use thiserror::Error;

/// Encapsulation header of a little-endian CDR payload (representation id `CDR_LE`).
pub const HEADER_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// Encapsulation header of a big-endian CDR payload (representation id `CDR_BE`).
pub const HEADER_BE: [u8; 4] = [0x00, 0x00, 0x00, 0x00];
/// Longest string accepted when decoding \[bytes\] (a frame id is a few dozen).
pub const MAX_STRING: usize = 1 << 16;
/// Most elements accepted in a decoded sequence (joint names, transforms).
pub const MAX_SEQUENCE: usize = 1024;

/// Why a payload does not decode.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum CdrError {
    /// Fewer than 4 bytes, or an encapsulation other than plain CDR.
    #[error("bad CDR encapsulation header {found:02x?} (accepted: 00 01 00 00 little-endian or 00 00 00 00 big-endian plain CDR)")]
    Header {
        /// The first bytes found (up to 4).
        found: Vec<u8>,
    },
    /// The payload ended inside a field.
    #[error(
        "CDR payload truncated reading {field}: needs {needed} bytes at offset {offset}, has {len}"
    )]
    Truncated {
        /// The field being read.
        field: &'static str,
        /// Bytes needed.
        needed: usize,
        /// Offset in the payload (after the header).
        offset: usize,
        /// Bytes in the payload (after the header).
        len: usize,
    },
    /// A string is not a NUL-terminated UTF-8 string of accepted length.
    #[error("CDR string {field}: {why}")]
    BadString {
        /// The field.
        field: &'static str,
        /// What is wrong.
        why: String,
    },
    /// Bytes are left over after the last field.
    #[error(
        "CDR payload has {extra} unexpected trailing bytes after the last field of {type_name}"
    )]
    Trailing {
        /// The message type.
        type_name: &'static str,
        /// How many.
        extra: usize,
    },
    /// A sequence longer than accepted.
    #[error("CDR sequence {field} has {len} elements (accepted at most {max})")]
    BadSequence {
        /// The field.
        field: &'static str,
        /// Its element count.
        len: usize,
        /// The most accepted.
        max: usize,
    },
    /// A decoded number is NaN or infinite.
    #[error("field {field} is {value}: accepted only finite numbers")]
    NotFinite {
        /// The field.
        field: &'static str,
        /// The value.
        value: f64,
    },
}

/// Appends CDR fields to a buffer that starts with the little-endian header.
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
    /// An empty little-endian payload (the header only).
    #[must_use]
    pub fn new() -> Self {
        let mut buf = Vec::with_capacity(128);
        buf.extend_from_slice(&HEADER_LE);
        Self { buf }
    }

    fn align(&mut self, n: usize) {
        while !(self.buf.len() - 4).is_multiple_of(n) {
            self.buf.push(0);
        }
    }

    /// A `uint32`.
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// An `int32`.
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A `float64`.
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A `float32`.
    pub fn f32(&mut self, v: f32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// The element count of a sequence (`u32`; this crate writes short sequences only).
    pub fn seq_len(&mut self, n: usize) {
        self.u32(u32::try_from(n).unwrap_or(u32::MAX));
    }

    /// A `string`: `u32` length including the NUL, the bytes, the NUL.
    pub fn string(&mut self, s: &str) {
        // A string longer than u32::MAX cannot be built by this crate (frame ids are short).
        self.u32(u32::try_from(s.len() + 1).unwrap_or(u32::MAX));
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    /// The payload, header included.
    #[must_use]
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

/// Reads CDR fields from a payload, checking the header, bounds and alignment.
#[derive(Debug, Clone)]
pub struct CdrReader<'a> {
    body: &'a [u8],
    pos: usize,
    little: bool,
}

impl<'a> CdrReader<'a> {
    /// Check the encapsulation header and start after it.
    pub fn new(payload: &'a [u8]) -> Result<Self, CdrError> {
        let little = match payload.get(..4) {
            Some(h) if h[..2] == HEADER_LE[..2] => true,
            Some(h) if h[..2] == HEADER_BE[..2] => false,
            _ => {
                return Err(CdrError::Header {
                    found: payload.iter().take(4).copied().collect(),
                })
            }
        };
        Ok(Self {
            body: &payload[4..],
            pos: 0,
            little,
        })
    }

    fn take<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], CdrError> {
        // Align to the primitive's size first (N is 4 or 8 here).
        let aligned = self.pos.next_multiple_of(N);
        let end = aligned + N;
        match self.body.get(aligned..end) {
            Some(b) => {
                self.pos = end;
                let mut a = [0u8; N];
                a.copy_from_slice(b);
                Ok(a)
            }
            None => Err(CdrError::Truncated {
                field,
                needed: N,
                offset: aligned,
                len: self.body.len(),
            }),
        }
    }

    /// A `uint32`.
    pub fn u32(&mut self, field: &'static str) -> Result<u32, CdrError> {
        let b = self.take::<4>(field)?;
        Ok(if self.little {
            u32::from_le_bytes(b)
        } else {
            u32::from_be_bytes(b)
        })
    }

    /// An `int32`.
    pub fn i32(&mut self, field: &'static str) -> Result<i32, CdrError> {
        let b = self.take::<4>(field)?;
        Ok(if self.little {
            i32::from_le_bytes(b)
        } else {
            i32::from_be_bytes(b)
        })
    }

    /// A `float64` (any value, NaN included: see [`finite_f64`](Self::finite_f64)).
    pub fn f64(&mut self, field: &'static str) -> Result<f64, CdrError> {
        let b = self.take::<8>(field)?;
        Ok(if self.little {
            f64::from_le_bytes(b)
        } else {
            f64::from_be_bytes(b)
        })
    }

    /// A `float32`.
    pub fn f32(&mut self, field: &'static str) -> Result<f32, CdrError> {
        let b = self.take::<4>(field)?;
        Ok(if self.little {
            f32::from_le_bytes(b)
        } else {
            f32::from_be_bytes(b)
        })
    }

    /// A `float32` that must be finite, widened.
    pub fn finite_f32(&mut self, field: &'static str) -> Result<f64, CdrError> {
        let v = f64::from(self.f32(field)?);
        if v.is_finite() {
            Ok(v)
        } else {
            Err(CdrError::NotFinite { field, value: v })
        }
    }

    /// The element count of a sequence, at most [`MAX_SEQUENCE`] (so a hostile count cannot
    /// make the decoder allocate).
    pub fn seq_len(&mut self, field: &'static str) -> Result<usize, CdrError> {
        let n = self.u32(field)? as usize;
        if n > MAX_SEQUENCE {
            return Err(CdrError::BadSequence {
                field,
                len: n,
                max: MAX_SEQUENCE,
            });
        }
        Ok(n)
    }

    /// A `float64` that must be finite.
    pub fn finite_f64(&mut self, field: &'static str) -> Result<f64, CdrError> {
        let v = self.f64(field)?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(CdrError::NotFinite { field, value: v })
        }
    }

    /// A `string` of at most [`MAX_STRING`] bytes.
    pub fn string(&mut self, field: &'static str) -> Result<String, CdrError> {
        let n = self.u32(field)? as usize;
        let bad = |why: String| CdrError::BadString { field, why };
        if n == 0 {
            return Err(bad(
                "length 0 (a CDR string counts its terminating NUL)".into()
            ));
        }
        if n > MAX_STRING + 1 {
            return Err(bad(format!("length {n} exceeds {} bytes", MAX_STRING + 1)));
        }
        let bytes = self
            .body
            .get(self.pos..self.pos + n)
            .ok_or(CdrError::Truncated {
                field,
                needed: n,
                offset: self.pos,
                len: self.body.len(),
            })?;
        self.pos += n;
        let (text, nul) = bytes.split_at(n - 1);
        if nul != [0] {
            return Err(bad("not NUL-terminated".into()));
        }
        if text.contains(&0) {
            return Err(bad("contains a NUL byte".into()));
        }
        String::from_utf8(text.to_vec()).map_err(|e| bad(format!("not UTF-8: {e}")))
    }

    /// Bytes not yet read (after the last field; CDR allows up to 3 bytes of final padding).
    #[must_use]
    pub fn remaining(&self) -> usize {
        self.body.len() - self.pos
    }

    /// Check that nothing but padding (fewer than 8 bytes) follows the last field.
    pub fn end(&self, type_name: &'static str) -> Result<(), CdrError> {
        let extra = self.remaining();
        if extra >= 8 {
            Err(CdrError::Trailing { type_name, extra })
        } else {
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alignment_counts_from_after_the_header() {
        // u32 then f64: the f64 starts at body offset 8, after 4 bytes of padding.
        let mut w = CdrWriter::new();
        w.u32(7);
        w.f64(1.0);
        let b = w.finish();
        assert_eq!(b.len(), 4 + 4 + 4 + 8);
        assert_eq!(&b[..8], &[0, 1, 0, 0, 7, 0, 0, 0]);
        assert_eq!(&b[8..12], &[0, 0, 0, 0]);
        assert_eq!(&b[12..], &1.0f64.to_le_bytes());
        let mut r = CdrReader::new(&b).unwrap();
        assert_eq!(r.u32("a").unwrap(), 7);
        assert_eq!(r.f64("b").unwrap(), 1.0);
        assert_eq!(r.remaining(), 0);
    }

    #[test]
    fn strings_count_their_nul() {
        let mut w = CdrWriter::new();
        w.string("ab");
        let b = w.finish();
        assert_eq!(&b[4..], &[3, 0, 0, 0, b'a', b'b', 0]);
        assert_eq!(CdrReader::new(&b).unwrap().string("s").unwrap(), "ab");
        // No NUL, zero length, truncated.
        let e = CdrReader::new(&[0, 1, 0, 0, 2, 0, 0, 0, b'a', b'b'])
            .unwrap()
            .string("s")
            .unwrap_err();
        assert!(e.to_string().contains("NUL-terminated"), "{e}");
        assert!(CdrReader::new(&[0, 1, 0, 0, 0, 0, 0, 0])
            .unwrap()
            .string("s")
            .is_err());
        assert!(matches!(
            CdrReader::new(&[0, 1, 0, 0, 9, 0, 0, 0, b'a'])
                .unwrap()
                .string("s"),
            Err(CdrError::Truncated { .. })
        ));
    }

    #[test]
    fn big_endian_is_read_too_and_other_headers_refused() {
        let b = [0, 0, 0, 0, 0, 0, 0, 5];
        assert_eq!(CdrReader::new(&b).unwrap().u32("x").unwrap(), 5);
        let e = CdrReader::new(&[0, 7, 0, 0]).unwrap_err().to_string();
        assert!(e.contains("00 01 00 00"), "{e}");
        assert!(CdrReader::new(&[0, 1]).is_err());
    }
}
