//! Deserializers that read a value from its JSON type or from text, so that one request type
//! serves JSON bodies and URL query strings (`serde_urlencoded` gives every value as text,
//! and `#[serde(flatten)]` buffers it as text too).

use std::fmt;
use std::marker::PhantomData;
use std::str::FromStr;

use serde::de::{self, Deserializer, Visitor};

/// A whole number or a float from a JSON number or from text.
pub fn number<'de, D, T>(d: D) -> Result<T, D::Error>
where
    D: Deserializer<'de>,
    T: Number,
{
    struct V<T>(PhantomData<T>);
    impl<T: Number> Visitor<'_> for V<T> {
        type Value = T;
        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.write_str("a number")
        }
        fn visit_u64<E: de::Error>(self, v: u64) -> Result<T, E> {
            T::from_u64(v).ok_or_else(|| E::custom(format!("{v} is out of range")))
        }
        fn visit_i64<E: de::Error>(self, v: i64) -> Result<T, E> {
            T::from_i64(v).ok_or_else(|| E::custom(format!("{v} is out of range")))
        }
        fn visit_f64<E: de::Error>(self, v: f64) -> Result<T, E> {
            T::from_f64(v).ok_or_else(|| E::custom(format!("{v} is not a whole number")))
        }
        fn visit_str<E: de::Error>(self, v: &str) -> Result<T, E> {
            v.trim()
                .parse()
                .map_err(|_| E::custom(format!("'{v}' is not a number of the accepted kind")))
        }
    }
    d.deserialize_any(V(PhantomData))
}

/// [`number`] for an optional field (`#[serde(default, deserialize_with = ...)]`).
pub fn option_number<'de, D, T>(d: D) -> Result<Option<T>, D::Error>
where
    D: Deserializer<'de>,
    T: Number,
{
    number(d).map(Some)
}

/// A flag: `true`/`false`, or the text `1`, `0`, `true`, `false`, or empty (present: true).
pub fn flag<'de, D: Deserializer<'de>>(d: D) -> Result<bool, D::Error> {
    struct V;
    impl Visitor<'_> for V {
        type Value = bool;
        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.write_str("true, false, 1 or 0")
        }
        fn visit_bool<E: de::Error>(self, v: bool) -> Result<bool, E> {
            Ok(v)
        }
        fn visit_u64<E: de::Error>(self, v: u64) -> Result<bool, E> {
            match v {
                0 => Ok(false),
                1 => Ok(true),
                _ => Err(E::custom(format!("{v} is not 1, 0, true or false"))),
            }
        }
        fn visit_str<E: de::Error>(self, v: &str) -> Result<bool, E> {
            match v {
                "" | "1" | "true" => Ok(true),
                "0" | "false" => Ok(false),
                _ => Err(E::custom(format!("'{v}' is not 1, 0, true or false"))),
            }
        }
    }
    d.deserialize_any(V)
}

/// A number a request field may hold, read from a JSON integer, a JSON float or text.
pub trait Number: FromStr + Sized {
    /// From a JSON unsigned integer, if in range.
    fn from_u64(v: u64) -> Option<Self>;
    /// From a JSON negative integer, if in range.
    fn from_i64(v: i64) -> Option<Self>;
    /// From a JSON float, if it is one of `Self` (whole for counts).
    fn from_f64(v: f64) -> Option<Self>;
}

impl Number for f64 {
    #[allow(clippy::cast_precision_loss)]
    fn from_u64(v: u64) -> Option<Self> {
        Some(v as f64)
    }
    #[allow(clippy::cast_precision_loss)]
    fn from_i64(v: i64) -> Option<Self> {
        Some(v as f64)
    }
    fn from_f64(v: f64) -> Option<Self> {
        Some(v)
    }
}

macro_rules! whole {
    ($($t:ty),*) => {$(
        impl Number for $t {
            fn from_u64(v: u64) -> Option<Self> {
                <$t>::try_from(v).ok()
            }
            fn from_i64(v: i64) -> Option<Self> {
                <$t>::try_from(v).ok()
            }
            fn from_f64(v: f64) -> Option<Self> {
                // Exactly whole and in range: 3.0 is 3, 3.5 and 1e300 are refused.
                (v.fract() == 0.0 && v >= 0.0 && v < <$t>::MAX as f64).then_some(v as $t)
            }
        }
    )*};
}
whole!(u32, u64, usize);

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Deserialize, Debug)]
    struct Q {
        #[serde(deserialize_with = "number")]
        n: usize,
        #[serde(deserialize_with = "number")]
        x: f64,
        #[serde(default, deserialize_with = "flag")]
        b: bool,
    }

    #[test]
    fn json_numbers_and_text_read_alike() {
        let a: Q = serde_json::from_str(r#"{"n": 3, "x": 1.5, "b": true}"#).unwrap();
        let b: Q = serde_json::from_str(r#"{"n": "3", "x": "1.5", "b": "1"}"#).unwrap();
        assert_eq!((a.n, a.x, a.b), (b.n, b.x, b.b));
        assert!(serde_json::from_str::<Q>(r#"{"n": 3.5, "x": 1}"#).is_err());
        assert!(serde_json::from_str::<Q>(r#"{"n": -1, "x": 1}"#).is_err());
        assert!(serde_json::from_str::<Q>(r#"{"n": "x", "x": 1}"#).is_err());
        assert!(serde_json::from_str::<Q>(r#"{"n": 1, "x": 1, "b": "yes"}"#).is_err());
    }
}
