//! Field names and errors.

use std::fmt;

/// A request field as the two front ends spell it: the CLI flag and the JSON key (or query
/// parameter) of the server.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    /// The CLI flag, e.g. `--max-ms`.
    pub flag: &'static str,
    /// The JSON key, e.g. `max_ms`.
    pub key: &'static str,
}

impl Field {
    /// A field named `flag` on the command line and `key` in JSON.
    #[must_use]
    pub const fn new(flag: &'static str, key: &'static str) -> Self {
        Self { flag, key }
    }

    /// An [`RequestError::Invalid`] on this field.
    pub fn error(self, message: impl Into<String>) -> RequestError {
        RequestError::Invalid {
            field: self,
            message: message.into(),
        }
    }
}

impl fmt::Display for Field {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} / {}", self.flag, self.key)
    }
}

/// Why a request was refused.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RequestError {
    /// One field is out of its accepted range or does not parse.
    #[error("{field}: {message}")]
    Invalid {
        /// The field.
        field: Field,
        /// What is wrong, with the accepted range.
        message: String,
    },
    /// The request as a whole is incomplete or contradictory.
    #[error("{0}")]
    Request(String),
}

impl RequestError {
    /// The field at fault, if one is.
    #[must_use]
    pub fn field(&self) -> Option<Field> {
        match self {
            Self::Invalid { field, .. } => Some(*field),
            Self::Request(_) => None,
        }
    }
}

/// A number as error messages print it: [`tandem_json::Num`], plain for magnitudes in
/// [1e-4, 1e7), else in exponent form, so that 1e300 never prints 301 digits; the shortest
/// text that reads back to the same `f64` either way.
#[must_use]
pub fn num(v: f64) -> String {
    tandem_json::Num(v).to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_read_back_and_stay_short() {
        for v in [
            0.0,
            1.0,
            -2.5,
            1e300,
            -1e-300,
            123456.789,
            1e6,
            9.99e-5,
            f64::MIN_POSITIVE,
        ] {
            let s = num(v);
            assert!(s.len() <= 24, "{s}");
            assert_eq!(s.parse::<f64>().unwrap(), v, "{s}");
        }
        assert_eq!(num(f64::NAN), "NaN");
        assert_eq!(num(f64::INFINITY), "inf");
    }

    #[test]
    fn both_names_are_shown() {
        let e = Field::new("--max-ms", "max_ms").error("must be > 1");
        assert_eq!(e.to_string(), "--max-ms / max_ms: must be > 1");
        assert_eq!(e.field().unwrap().key, "max_ms");
    }
}
