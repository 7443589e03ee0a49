//! The JSON text of tandem's reports and requests.
//!
//! * **Schema tags.** Every report carries `"schema": "tandem.<kind>/<version>"`, a
//!   [`Schema`] field whose type fixes the tag: it serialises to the tag and refuses any
//!   other on reading, so a tune report given where an identification is expected fails with
//!   both names instead of a missing-field error. A report without the key (written before
//!   tags existed) reads as version 1.
//! * **One formatter.** [`to_text`] is what the CLI prints with `--json`, what `tandem serve`
//!   answers and what run directories hold: pretty-printed, keys sorted at every level (a
//!   stable text for diffs), a final newline. serde_json writes a non-finite number as
//!   `null`, so no `NaN` reaches a file.
//! * **Strict reading.** [`from_text`] accepts a leading UTF-8 byte-order mark (editors on
//!   Windows write one) and refuses a key given twice in one object (serde_json keeps the
//!   last silently), naming the key and where it is.
//! * **Numbers in messages.** [`Num`] prints a user's value in an error line: plain decimal for
//!   ordinary magnitudes, exponent form for large and small ones, so `1e300` never prints as
//!   301 digits.
//!
//! ```
//! use serde::{Deserialize, Serialize};
//! tandem_json::schema!(
//!     /// Schema of [`Answer`].
//!     pub AnswerSchema = "tandem.answer/1"
//! );
//! #[derive(Serialize, Deserialize, Debug, PartialEq)]
//! struct Answer {
//!     #[serde(default)]
//!     schema: tandem_json::Schema<AnswerSchema>,
//!     value: f64,
//! }
//! let text = tandem_json::to_text(&Answer { schema: Default::default(), value: 2.5 }).unwrap();
//! assert_eq!(text, "{\n  \"schema\": \"tandem.answer/1\",\n  \"value\": 2.5\n}\n");
//! let back: Answer = tandem_json::from_text(&text).unwrap();
//! assert_eq!(back.value, 2.5);
//! assert!(tandem_json::from_text::<Answer>(r#"{"value": 1, "value": 2}"#).is_err());
//! assert!(tandem_json::from_text::<Answer>(r#"{"schema": "tandem.tune/1", "value": 1}"#).is_err());
//! ```

use std::collections::BTreeSet;
use std::fmt;
use std::marker::PhantomData;

use serde::de::{self, DeserializeOwned, DeserializeSeed, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// An `f64` for messages: the shortest text that reads back, in plain decimal when
/// `1e-4 <= |x| < 1e7` (or `x = 0`) and in exponent form (`1e300`, `-2.5e-9`) otherwise;
/// `NaN`, `inf` and `-inf` as such.
///
/// ```
/// use tandem_json::Num;
/// assert_eq!(Num(0.25).to_string(), "0.25");
/// assert_eq!(Num(1e300).to_string(), "1e300");
/// assert_eq!(Num(-3e-9).to_string(), "-3e-9");
/// assert_eq!(Num(f64::MAX).to_string(), "1.7976931348623157e308");
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Num(pub f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let x = self.0;
        let a = x.abs();
        if !x.is_finite() || a == 0.0 || (1e-4..1e7).contains(&a) {
            write!(f, "{x}")
        } else {
            write!(f, "{x:e}")
        }
    }
}

/// A report kind's schema tag, `tandem.<kind>/<version>`; declare one with [`schema!`].
pub trait SchemaId {
    /// The tag.
    const ID: &'static str;
}

/// Declare a schema tag type: `schema!(pub TuneSchema = "tandem.tune/1");` defines an
/// uninhabited `TuneSchema` implementing [`SchemaId`], for a [`Schema<TuneSchema>`] field.
#[macro_export]
macro_rules! schema {
    ($(#[$meta:meta])* $vis:vis $name:ident = $id:literal) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        $vis enum $name {}
        impl $crate::SchemaId for $name {
            const ID: &'static str = $id;
        }
    };
}

/// The `"schema"` field of a report of kind `S`: serialises to `S::ID`, reads only `S::ID`.
pub struct Schema<S: SchemaId>(PhantomData<fn() -> S>);

impl<S: SchemaId> Schema<S> {
    /// The tag, e.g. `tandem.tune/1`.
    #[must_use]
    pub fn id(&self) -> &'static str {
        S::ID
    }
}

impl<S: SchemaId> Default for Schema<S> {
    fn default() -> Self {
        Self(PhantomData)
    }
}

impl<S: SchemaId> Clone for Schema<S> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<S: SchemaId> Copy for Schema<S> {}

impl<S: SchemaId> PartialEq for Schema<S> {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl<S: SchemaId> Eq for Schema<S> {}

impl<S: SchemaId> fmt::Debug for Schema<S> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Schema({})", S::ID)
    }
}

impl<S: SchemaId> Serialize for Schema<S> {
    fn serialize<Se: Serializer>(&self, s: Se) -> Result<Se::Ok, Se::Error> {
        s.serialize_str(S::ID)
    }
}

impl<'de, S: SchemaId> Deserialize<'de> for Schema<S> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Tag<S>(PhantomData<fn() -> S>);
        impl<S: SchemaId> Visitor<'_> for Tag<S> {
            type Value = Schema<S>;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "the schema tag \"{}\"", S::ID)
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Schema<S>, E> {
                if v == S::ID {
                    Ok(Schema(PhantomData))
                } else {
                    Err(E::custom(format_args!(
                        "schema {:?} is not {:?}: this is a different kind of report or a \
                         version this build does not read",
                        short(v),
                        S::ID
                    )))
                }
            }
        }
        d.deserialize_str(Tag(PhantomData))
    }
}

/// The first 64 characters of a user's text, for an error message.
fn short(s: &str) -> String {
    let mut out: String = s.chars().take(64).collect();
    if out.len() < s.len() {
        out.push('…');
    }
    out
}

/// Errors of [`from_text`].
#[derive(Debug, thiserror::Error)]
pub enum JsonError {
    /// Not JSON (serde_json's message, with line and column).
    #[error(transparent)]
    Syntax(serde_json::Error),
    /// Not the expected shape: the JSON path of the value that does not fit (`plant.T`,
    /// `designs[2].kp`; empty at the top level) and serde_json's message.
    #[error("{}{source}", if path.is_empty() || path == "." { String::new() } else { format!("{path}: ") })]
    Invalid {
        /// Where.
        path: String,
        /// What.
        source: serde_json::Error,
    },
    /// A report of another kind or version.
    #[error("schema {found:?} is not {expected:?}: this is a different kind of report or a version this build does not read")]
    Schema {
        /// The tag read.
        found: String,
        /// The tag expected.
        expected: &'static str,
    },
    /// A key given twice in one object.
    #[error("key {key:?} is given twice in {path}: give it once")]
    DuplicateKey {
        /// The key.
        key: String,
        /// Where: `the top-level object` or a JSON path such as `robots[2]`.
        path: String,
    },
}

/// Pretty-printed JSON with the keys of every object sorted and a final newline: the one text
/// form of tandem's reports (CLI `--json`, `tandem serve` answers, `summary.json`).
pub fn to_text<T: Serialize + ?Sized>(value: &T) -> Result<String, serde_json::Error> {
    // Through a `Value`: its maps are ordered by key (serde_json without `preserve_order`).
    let mut s = serde_json::to_string_pretty(&serde_json::to_value(value)?)?;
    s.push('\n');
    Ok(s)
}

/// Read `T` from JSON text: a leading UTF-8 BOM is skipped, a key given twice in any object
/// is refused ([`JsonError::DuplicateKey`]), then `T` is read by its own `Deserialize`, an
/// error naming the JSON path of the value that does not fit.
pub fn from_text<T: DeserializeOwned>(text: &str) -> Result<T, JsonError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    check_duplicates(text)?;
    let mut de = serde_json::Deserializer::from_str(text);
    let value = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = e.path().to_string();
        let source = e.into_inner();
        if source.is_syntax() || source.is_eof() {
            JsonError::Syntax(source)
        } else {
            JsonError::Invalid { path, source }
        }
    })?;
    de.end().map_err(JsonError::Syntax)?;
    Ok(value)
}

/// [`from_text`] for a report of schema `S`: a top-level `"schema"` other than `S::ID` is
/// refused first ([`JsonError::Schema`]), whatever else does not fit.
pub fn from_report<T: DeserializeOwned, S: SchemaId>(text: &str) -> Result<T, JsonError> {
    #[derive(Deserialize)]
    struct Tag {
        schema: Option<serde_json::Value>,
    }
    let body = text.strip_prefix('\u{feff}').unwrap_or(text);
    if let Ok(Tag {
        schema: Some(found),
    }) = serde_json::from_str::<Tag>(body)
    {
        if found.as_str() != Some(S::ID) {
            return Err(JsonError::Schema {
                found: match found.as_str() {
                    Some(s) => short(s),
                    None => short(&found.to_string()),
                },
                expected: S::ID,
            });
        }
    }
    from_text(text)
}

/// Refuse a key given twice in one object anywhere in `text` (syntax errors are left to the
/// typed read, which reports them with its own line and column).
pub fn check_duplicates(text: &str) -> Result<(), JsonError> {
    let mut de = serde_json::Deserializer::from_str(text);
    let mut found = None;
    let r = Walk {
        path: String::new(),
        found: &mut found,
    }
    .deserialize(&mut de);
    match (found, r) {
        (Some((key, path)), _) => Err(JsonError::DuplicateKey {
            key,
            path: if path.is_empty() {
                "the top-level object".into()
            } else {
                path
            },
        }),
        _ => Ok(()),
    }
}

/// A visitor that walks any JSON value, recording the first duplicate key and its path.
struct Walk<'a> {
    path: String,
    found: &'a mut Option<(String, String)>,
}

/// The error that stops the walk at the first duplicate (the detail is in `found`).
const STOP: &str = "duplicate key";

impl<'de> de::DeserializeSeed<'de> for Walk<'_> {
    type Value = ();
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for Walk<'_> {
    type Value = ();
    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("any JSON value")
    }
    fn visit_bool<E>(self, _: bool) -> Result<(), E> {
        Ok(())
    }
    fn visit_i64<E>(self, _: i64) -> Result<(), E> {
        Ok(())
    }
    fn visit_u64<E>(self, _: u64) -> Result<(), E> {
        Ok(())
    }
    fn visit_f64<E>(self, _: f64) -> Result<(), E> {
        Ok(())
    }
    fn visit_str<E>(self, _: &str) -> Result<(), E> {
        Ok(())
    }
    fn visit_unit<E>(self) -> Result<(), E> {
        Ok(())
    }
    fn visit_none<E>(self) -> Result<(), E> {
        Ok(())
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        let mut i = 0usize;
        loop {
            let path = format!("{}[{i}]", self.path);
            let walk = Walk {
                path,
                found: &mut *self.found,
            };
            if seq.next_element_seed(walk)?.is_none() {
                return Ok(());
            }
            i += 1;
        }
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        let mut seen = BTreeSet::new();
        while let Some(key) = map.next_key::<String>()? {
            let path = if self.path.is_empty() {
                key.clone()
            } else {
                format!("{}.{key}", self.path)
            };
            if !seen.insert(key.clone()) {
                *self.found = Some((key, self.path.clone()));
                return Err(de::Error::custom(STOP));
            }
            map.next_value_seed(Walk {
                path,
                found: &mut *self.found,
            })?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    schema!(
        /// A test schema.
        pub TestSchema = "tandem.test/1"
    );

    #[derive(Serialize, Deserialize, Debug, PartialEq)]
    struct R {
        #[serde(default)]
        schema: Schema<TestSchema>,
        b: f64,
        a: Vec<u8>,
    }

    #[test]
    fn text_is_sorted_pretty_with_newline_and_null_for_nan() {
        let t = to_text(&R {
            schema: Schema::default(),
            b: f64::NAN,
            a: vec![1],
        })
        .unwrap();
        assert_eq!(
            t,
            "{\n  \"a\": [\n    1\n  ],\n  \"b\": null,\n  \"schema\": \"tandem.test/1\"\n}\n"
        );
    }

    #[test]
    fn duplicate_keys_are_refused_with_their_path() {
        let e = from_text::<serde_json::Value>(r#"{"x": {"r": [{"k": 1, "k": 2}]}}"#).unwrap_err();
        assert_eq!(
            e.to_string(),
            "key \"k\" is given twice in x.r[0]: give it once"
        );
        let e = from_text::<serde_json::Value>(r#"{"k": 1, "k": 1}"#).unwrap_err();
        assert!(e.to_string().contains("the top-level object"), "{e}");
        // Same key in two different objects is fine.
        from_text::<serde_json::Value>(r#"[{"k": 1}, {"k": 2}]"#).unwrap();
    }

    #[test]
    fn bom_is_skipped_and_missing_schema_reads_as_v1() {
        let r: R = from_text("\u{feff}{\"b\": 1, \"a\": []}").unwrap();
        assert_eq!(r.b, 1.0);
        let e = from_text::<R>(r#"{"schema": "tandem.test/2", "b": 1, "a": []}"#).unwrap_err();
        assert!(
            e.to_string()
                .contains("\"tandem.test/2\" is not \"tandem.test/1\""),
            "{e}"
        );
    }

    #[test]
    fn shape_errors_name_their_path_and_reports_their_schema() {
        #[derive(Deserialize, Debug)]
        #[allow(dead_code)]
        struct Outer {
            inner: Vec<R>,
        }
        let e = from_text::<Outer>(r#"{"inner": [{"b": 1, "a": []}, {"b": "x", "a": []}]}"#)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("inner[1].b: invalid type"), "{e}");
        let e = from_report::<R, TestSchema>(r#"{"schema": "tandem.other/1", "zzz": 1}"#)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("schema \"tandem.other/1\" is not \"tandem.test/1\""),
            "{e}"
        );
        let e = from_text::<R>(r#"{"b": 1, "a": []} trailing"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("trailing characters"), "{e}");
    }

    #[test]
    fn syntax_errors_keep_their_position() {
        let e = from_text::<serde_json::Value>("{\n  \"a\": 1,\n  \"b\": }").unwrap_err();
        assert!(e.to_string().contains("line 3"), "{e}");
    }

    proptest! {
        // The duplicate check agrees with a second route: serde_json's own map keeps one
        // entry per key, so the key count of a flat object shrinks exactly when a key repeats.
        #[test]
        fn duplicate_check_agrees_with_a_key_count(keys in proptest::collection::vec("[a-c]{1,2}", 0..6)) {
            let body: Vec<String> = keys.iter().enumerate().map(|(i, k)| format!("\"{k}\": {i}")).collect();
            let text = format!("{{{}}}", body.join(","));
            let unique: BTreeSet<&String> = keys.iter().collect();
            let refused = check_duplicates(&text).is_err();
            prop_assert_eq!(refused, unique.len() < keys.len());
        }
    }
}

/// `#[serde(with = "tandem_json::unbounded")]` for an `f64` that may be `+∞` (a cost of
/// nothing found): JSON has no infinity, so `+∞` is written as `null` (serde_json's own
/// choice for every non-finite number) and `null` reads back as `+∞`, so the report
/// round-trips. A NaN is written as `null` too and reads back as `+∞`: a NaN is a defect
/// upstream, and `+∞` the conservative cost.
pub mod unbounded {
    use serde::{Deserialize, Deserializer, Serializer};

    /// Write `v`, or `null` when it is not finite.
    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else {
            s.serialize_none()
        }
    }

    /// Read a number, or `null` as `+∞`.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
    }
}

#[cfg(test)]
mod unbounded_tests {
    use serde::{Deserialize, Serialize};

    #[derive(Serialize, Deserialize, PartialEq, Debug)]
    struct Cost {
        #[serde(with = "crate::unbounded")]
        sse: f64,
    }

    #[test]
    fn infinity_round_trips_through_null() {
        for v in [0.5, f64::INFINITY] {
            let text = crate::to_text(&Cost { sse: v }).unwrap();
            let back: Cost = crate::from_text(&text).unwrap();
            assert_eq!(back, Cost { sse: v }, "{text}");
        }
        assert!(crate::to_text(&Cost { sse: f64::INFINITY })
            .unwrap()
            .contains("null"));
    }
}
