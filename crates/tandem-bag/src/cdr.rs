//! CDR decoding driven by a [`Schema`]: one numeric field out of a serialized ROS 2
//! message, any type.
//!
//! The encoding is OMG CDR as ROS 2 middlewares write it (DDS-XTypes 1.3, §7.4.2 "XCDR1" for
//! plain types, with the 4-byte encapsulation header of DDS-RTPS 2.5 §10): the header
//! `00 00` (big-endian) or `00 01` (little-endian) and two option bytes; then each primitive
//! aligned to its own size, counted from the first byte after the header; a string is a u32
//! length that includes the terminating NUL, then the bytes; a sequence is a u32 element
//! count, then the elements; a fixed array is its elements alone; nested types are their
//! fields in order, with no padding of their own. The XCDR2 plain headers `00 06`/`00 07`
//! are also read: the same layout with 8-byte primitives aligned to 4.
//!
//! Reading stops at the field asked for: the fields before it are stepped over (sequence
//! counts checked against the bytes left, so an absurd count costs nothing), the fields
//! after it are not looked at.

use crate::schema::{Base, Field, FieldPath, Prim, Schema, Shape};

/// Why a payload does not decode.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum CdrError {
    /// The encapsulation header is missing or not plain CDR.
    #[error("encapsulation header {0} is not plain CDR (accepted: 00 00, 00 01, 00 06, 00 07)")]
    Header(String),
    /// The payload ends inside a field.
    #[error("truncated: {field} needs {need} bytes at offset {at}, {have} left")]
    Truncated {
        /// The field being read.
        field: String,
        /// Bytes needed.
        need: u64,
        /// Offset from the first byte after the header.
        at: usize,
        /// Bytes left from that offset.
        have: usize,
    },
    /// A sequence count or string length larger than the bytes left can hold.
    #[error("{field}: length {len} exceeds the {left} bytes left")]
    Length {
        /// The field.
        field: String,
        /// The length read.
        len: u32,
        /// Bytes left.
        left: usize,
    },
    /// A `wstring` lies before the field asked for.
    #[error("{0}: wstring fields are not decoded")]
    WString(String),
    /// A field path resolved against another schema.
    #[error("field path {path} belongs to {owner}, not to {schema}")]
    ForeignPath {
        /// The path.
        path: String,
        /// The type it was resolved against.
        owner: String,
        /// The type it was used with.
        schema: String,
    },
}

/// A cursor over a payload after its encapsulation header.
#[derive(Debug, Clone)]
pub struct Cursor<'a> {
    b: &'a [u8],
    pos: usize,
    le: bool,
    max_align: usize,
}

impl<'a> Cursor<'a> {
    /// Read the 4-byte encapsulation header of `payload` and start after it.
    pub fn new(payload: &'a [u8]) -> Result<Self, CdrError> {
        let (le, max_align) = match payload.get(..2) {
            Some([0, 0]) => (false, 8),
            Some([0, 1]) => (true, 8),
            Some([0, 6]) => (false, 4),
            Some([0, 7]) => (true, 4),
            _ => {
                let h: Vec<String> = payload.iter().take(2).map(|b| format!("{b:02x}")).collect();
                return Err(CdrError::Header(if h.is_empty() {
                    "(none)".into()
                } else {
                    h.join(" ")
                }));
            }
        };
        let b = payload
            .get(4..)
            .ok_or_else(|| CdrError::Header("(short)".into()))?;
        Ok(Self {
            b,
            pos: 0,
            le,
            max_align,
        })
    }

    /// Bytes left after the current position.
    #[must_use]
    pub fn remaining(&self) -> usize {
        self.b.len().saturating_sub(self.pos)
    }

    /// Skip to the next multiple of `align` (capped at the encoding's largest alignment),
    /// then take `n` bytes.
    fn take(
        &mut self,
        n: u64,
        align: usize,
        field: &dyn Fn() -> String,
    ) -> Result<&'a [u8], CdrError> {
        let a = align.min(self.max_align).max(1);
        let start = self.pos.next_multiple_of(a);
        let have = self.b.len().saturating_sub(start);
        let err = || CdrError::Truncated {
            field: field(),
            need: n,
            at: start,
            have,
        };
        let n = usize::try_from(n).map_err(|_| err())?;
        if n > have {
            return Err(err());
        }
        self.pos = start + n;
        Ok(&self.b[start..start + n])
    }

    fn u32(&mut self, field: &dyn Fn() -> String) -> Result<u32, CdrError> {
        let s = self.take(4, 4, field)?;
        let a = [s[0], s[1], s[2], s[3]];
        Ok(if self.le {
            u32::from_le_bytes(a)
        } else {
            u32::from_be_bytes(a)
        })
    }

    /// A length or count that must fit in the bytes left, each element taking at least
    /// `min_elem` bytes.
    fn count(&mut self, min_elem: usize, field: &dyn Fn() -> String) -> Result<usize, CdrError> {
        let n = self.u32(field)?;
        let left = self.remaining();
        if (n as u64).saturating_mul(min_elem as u64) > left as u64 {
            return Err(CdrError::Length {
                field: field(),
                len: n,
                left,
            });
        }
        Ok(n as usize)
    }

    /// Read one numeric primitive as `f64` (integers above 2^53 round to the nearest).
    fn number(&mut self, p: Prim, field: &dyn Fn() -> String) -> Result<f64, CdrError> {
        macro_rules! rd {
            ($t:ty, $n:expr) => {{
                let s = self.take($n, $n, field)?;
                let mut a = [0u8; $n];
                a.copy_from_slice(s);
                (if self.le {
                    <$t>::from_le_bytes(a)
                } else {
                    <$t>::from_be_bytes(a)
                }) as f64
            }};
        }
        Ok(match p {
            Prim::Bool | Prim::U8 => f64::from(self.take(1, 1, field)?[0]),
            Prim::I8 => f64::from(self.take(1, 1, field)?[0] as i8),
            Prim::I16 => rd!(i16, 2),
            Prim::U16 => rd!(u16, 2),
            Prim::I32 => rd!(i32, 4),
            Prim::U32 => rd!(u32, 4),
            Prim::I64 => rd!(i64, 8),
            Prim::U64 => rd!(u64, 8),
            Prim::F32 => rd!(f32, 4),
            Prim::F64 => rd!(f64, 8),
            // A `FieldPath` ends on a numeric primitive (checked in `Schema::path`).
            Prim::Str | Prim::WStr => return Err(CdrError::WString(field())),
        })
    }
}

impl Schema {
    /// Read the field at `path` from one CDR `payload` (with its encapsulation header).
    /// `Ok(None)` when a sequence on the path is shorter than the index asked for in this
    /// message (`velocity[1]` of a message with one velocity).
    pub fn read(&self, path: &FieldPath, payload: &[u8]) -> Result<Option<f64>, CdrError> {
        if path.type_name != self.name() {
            return Err(CdrError::ForeignPath {
                path: path.text().to_string(),
                owner: path.type_name.clone(),
                schema: self.name().to_string(),
            });
        }
        let mut c = Cursor::new(payload)?;
        self.read_at(&mut c, 0, path, 0)
    }

    fn read_at(
        &self,
        c: &mut Cursor<'_>,
        ty: usize,
        path: &FieldPath,
        k: usize,
    ) -> Result<Option<f64>, CdrError> {
        let Some(&(fi, idx)) = path.steps.get(k) else {
            return Ok(None);
        };
        let foreign = || CdrError::ForeignPath {
            path: path.text().to_string(),
            owner: path.type_name.clone(),
            schema: self.name().to_string(),
        };
        let t = self.types.get(ty).ok_or_else(foreign)?;
        let (before, rest) = t.fields.split_at(fi.min(t.fields.len()));
        let f = rest.first().ok_or_else(foreign)?;
        for g in before {
            self.skip_field(c, g, 0)?;
        }
        let name = || format!("{}.{}", t.name, f.name);
        if let Some(i) = idx {
            let n = match f.shape {
                Shape::Fixed(n) => n,
                Shape::Seq => c.count(self.min_size(&f.base), &name)?,
                Shape::One => return Ok(None),
            };
            if i >= n {
                return Ok(None);
            }
            self.skip_elems(c, &f.base, i, &name, 0)?;
        }
        match f.base {
            Base::Prim(p) => c.number(p, &name).map(Some),
            Base::Msg(j) => self.read_at(c, j, path, k + 1),
        }
    }

    /// Fewest bytes one element of `base` takes on the wire (at least 1), so a count read
    /// from the payload can be checked against the bytes left before any loop.
    fn min_size(&self, base: &Base) -> usize {
        match base {
            Base::Prim(p) => p.size().unwrap_or(4),
            Base::Msg(j) => self.types.get(*j).map_or(1, |t| t.min_bytes),
        }
    }

    fn skip_field(&self, c: &mut Cursor<'_>, f: &Field, depth: usize) -> Result<(), CdrError> {
        let name = || f.name.clone();
        let n = match f.shape {
            Shape::One => 1,
            Shape::Fixed(n) => n,
            Shape::Seq => c.count(self.min_size(&f.base), &name)?,
        };
        self.skip_elems(c, &f.base, n, &name, depth)
    }

    fn skip_elems(
        &self,
        c: &mut Cursor<'_>,
        base: &Base,
        n: usize,
        name: &dyn Fn() -> String,
        depth: usize,
    ) -> Result<(), CdrError> {
        if n == 0 {
            return Ok(());
        }
        match base {
            Base::Prim(Prim::WStr) => Err(CdrError::WString(name())),
            Base::Prim(Prim::Str) => {
                for _ in 0..n {
                    let len = c.count(1, name)?;
                    c.take(len as u64, 1, name)?;
                }
                Ok(())
            }
            Base::Prim(p) => {
                // Elements of a primitive array are contiguous after the first's alignment.
                let size = p.size().unwrap_or(1);
                c.take((n as u64).saturating_mul(size as u64), size, name)?;
                Ok(())
            }
            Base::Msg(j) => {
                let t = self
                    .types
                    .get(*j)
                    .filter(|_| depth <= crate::schema::MAX_DEPTH);
                let Some(t) = t else {
                    return Err(CdrError::Truncated {
                        field: name(),
                        need: 1,
                        at: c.pos,
                        have: c.remaining(),
                    });
                };
                // Each element takes at least `min_bytes` >= 1, so a count beyond the bytes
                // left fails on the first missing bytes rather than looping on.
                for _ in 0..n {
                    for f in &t.fields {
                        self.skip_field(c, f, depth + 1)?;
                    }
                }
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn schema(text: &str) -> Schema {
        Schema::parse("t/msg/T", text).unwrap()
    }

    fn read(s: &Schema, path: &str, bytes: &[u8]) -> Result<Option<f64>, CdrError> {
        s.read(&s.path(path).unwrap(), bytes)
    }

    #[test]
    fn u8_then_f64_pads_to_eight_after_the_header() {
        // uint8 a = 7 at offset 0, then 7 bytes of padding, float64 b = 1.5 at offset 8.
        let s = schema("uint8 a\nfloat64 b\n");
        let mut le = vec![0, 1, 0, 0, 7, 0xAA, 0xAA, 0xAA, 0xAA, 0xAA, 0xAA, 0xAA];
        le.extend_from_slice(&1.5f64.to_le_bytes());
        assert_eq!(read(&s, "a", &le), Ok(Some(7.0)));
        assert_eq!(read(&s, "b", &le), Ok(Some(1.5)));
        // Big-endian: 1.5 = 0x3FF8_0000_0000_0000.
        let be = [
            0, 0, 0, 0, 7, 0, 0, 0, 0, 0, 0, 0, 0x3F, 0xF8, 0, 0, 0, 0, 0, 0,
        ];
        assert_eq!(read(&s, "b", &be), Ok(Some(1.5)));
        // XCDR2 plain: 8-byte values align to 4, so b starts at offset 4.
        let mut x2 = vec![0, 7, 0, 0, 7, 0, 0, 0];
        x2.extend_from_slice(&1.5f64.to_le_bytes());
        assert_eq!(read(&s, "b", &x2), Ok(Some(1.5)));
        // One byte short.
        assert!(matches!(
            read(&s, "b", &le[..le.len() - 1]),
            Err(CdrError::Truncated {
                need: 8,
                at: 8,
                have: 7,
                ..
            })
        ));
    }

    #[test]
    fn strings_count_their_nul_and_realign_what_follows() {
        // string frame_id = "ab": length 3 (a, b, NUL) at 0, bytes at 4..7, int32 at 8.
        let s = schema("string frame_id\nint32 n\nint16 m\nint8 k\nuint64 big\n");
        let mut b = vec![0, 1, 0, 0, 3, 0, 0, 0, b'a', b'b', 0, 0xFF];
        b.extend_from_slice(&(-5i32).to_le_bytes()); // offset 8
        b.extend_from_slice(&300i16.to_le_bytes()); // offset 12
        b.push(0xFE); // int8 -2 at offset 14
        b.push(0); // pad to 16
        b.extend_from_slice(&(1u64 << 40).to_le_bytes()); // offset 16
        assert_eq!(read(&s, "n", &b), Ok(Some(-5.0)));
        assert_eq!(read(&s, "m", &b), Ok(Some(300.0)));
        assert_eq!(read(&s, "k", &b), Ok(Some(-2.0)));
        assert_eq!(read(&s, "big", &b), Ok(Some(2f64.powi(40))));
    }

    #[test]
    fn sequences_of_structs_and_of_strings() {
        // Point[] pts (u32 count 2; each Point: uint8 id, pad, float32 v), then float64 tail.
        let s = schema(
            "string[] names\nPoint[] pts\nfloat64 tail\n===\nMSG: t/Point\nuint8 id\nfloat32 v\n",
        );
        let mut b = vec![0, 1, 0, 0];
        b.extend_from_slice(&2u32.to_le_bytes()); // names: 2 strings, offset 0
        b.extend_from_slice(&2u32.to_le_bytes()); // "x\0" at 4
        b.extend_from_slice(&[b'x', 0, 0, 0]); // 8..10, pad to 12
        b.extend_from_slice(&1u32.to_le_bytes()); // "" (just NUL) at 12
        b.extend_from_slice(&[0, 0, 0, 0]); // 16, pad to 20
        b.extend_from_slice(&2u32.to_le_bytes()); // pts count at 20
        b.extend_from_slice(&[1, 0, 0, 0]); // id=1 at 24, pad to 28
        b.extend_from_slice(&0.25f32.to_le_bytes()); // v at 28
        b.extend_from_slice(&[2, 0, 0, 0]); // id=2 at 32
        b.extend_from_slice(&(-4.0f32).to_le_bytes()); // v at 36
        b.extend_from_slice(&9.0f64.to_le_bytes()); // tail at 40 (8-aligned)
        assert_eq!(read(&s, "pts[0].v", &b), Ok(Some(0.25)));
        assert_eq!(read(&s, "pts[1].id", &b), Ok(Some(2.0)));
        assert_eq!(read(&s, "pts[1].v", &b), Ok(Some(-4.0)));
        assert_eq!(read(&s, "pts[2].v", &b), Ok(None));
        assert_eq!(read(&s, "tail", &b), Ok(Some(9.0)));
    }

    #[test]
    fn absurd_counts_are_refused_without_allocating_or_looping() {
        let s =
            schema("float64[] v\nPoint[] p\nstring[] s\nfloat64 z\n===\nMSG: t/Point\nuint8 id\n");
        // A 4e9 count with 4 bytes left.
        let b = [0, 1, 0, 0, 0x00, 0x28, 0x6B, 0xEE, 1, 2, 3, 4];
        for path in ["v[0]", "p[0].id", "z"] {
            let e = read(&s, path, &b).unwrap_err();
            assert!(
                matches!(
                    e,
                    CdrError::Length {
                        len: 4_000_000_000,
                        ..
                    }
                ),
                "{path}: {e}"
            );
        }
        // An empty v, then p with a count of 2^32-1.
        let b = [0, 1, 0, 0, 0, 0, 0, 0, 0xFF, 0xFF, 0xFF, 0xFF, 0];
        assert!(matches!(read(&s, "z", &b), Err(CdrError::Length { .. })));
        // String length beyond the payload.
        let s2 = schema("string a\nfloat64 z\n");
        let b = [0, 1, 0, 0, 0xFF, 0xFF, 0xFF, 0x7F];
        assert!(matches!(read(&s2, "z", &b), Err(CdrError::Length { .. })));
    }

    #[test]
    fn bad_headers_and_wstrings() {
        let s = schema("wstring w\nfloat64 z\nint32 a\n");
        for h in [
            &[][..],
            &[0][..],
            &[0, 1, 0][..],
            &[0, 2, 0, 0][..],
            &[1, 0, 0, 0][..],
        ] {
            assert!(
                matches!(read(&s, "z", h), Err(CdrError::Header(_))),
                "{h:?}"
            );
        }
        let b = [0, 1, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0];
        assert!(matches!(read(&s, "z", &b), Err(CdrError::WString(_))));
        // Reading stops at the field: a wstring after it does not matter.
        let s = schema("int32 a\nwstring w\n");
        assert_eq!(read(&s, "a", &b), Ok(Some(1.0)));
    }

    #[test]
    fn fixed_arrays_have_no_count() {
        // float64[3] c after a bool: pad to 8; then uint16[2] and int64.
        let s = schema("bool ok\nfloat64[3] c\nuint16[2] u\nint64 t\n");
        let mut b = vec![0, 1, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0];
        for v in [1.0f64, 2.0, 3.0] {
            b.extend_from_slice(&v.to_le_bytes()); // 8, 16, 24
        }
        b.extend_from_slice(&[5, 0, 6, 0]); // 32
        b.extend_from_slice(&[0, 0, 0, 0]); // pad to 40
        b.extend_from_slice(&(-3i64).to_le_bytes());
        assert_eq!(read(&s, "ok", &b), Ok(Some(1.0)));
        assert_eq!(read(&s, "c[2]", &b), Ok(Some(3.0)));
        assert_eq!(read(&s, "u[1]", &b), Ok(Some(6.0)));
        assert_eq!(read(&s, "t", &b), Ok(Some(-3.0)));
    }
}
