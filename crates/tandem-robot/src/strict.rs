//! Fixed-length arrays that deserialise strictly.
//!
//! serde's `[f64; N]` reads the first `N` elements of a sequence, and some formats (TOML
//! among them) then drop the rest without a word: `gains = [1, 1, 1, 1, 9]` would be read as
//! four gains. These helpers refuse any other length, naming the expected one.

use serde::de::Error;
use serde::{Deserialize, Deserializer};

/// `#[serde(deserialize_with = "strict::array")]`: exactly `N` numbers.
pub fn array<'de, D: Deserializer<'de>, const N: usize>(d: D) -> Result<[f64; N], D::Error> {
    let v = Vec::<f64>::deserialize(d)?;
    to_array(&v).map_err(D::Error::custom)
}

/// `#[serde(deserialize_with = "strict::option_array")]`: absent, or exactly `N` numbers.
pub fn option_array<'de, D: Deserializer<'de>, const N: usize>(
    d: D,
) -> Result<Option<[f64; N]>, D::Error> {
    match Option::<Vec<f64>>::deserialize(d)? {
        None => Ok(None),
        Some(v) => to_array(&v).map(Some).map_err(D::Error::custom),
    }
}

fn to_array<const N: usize>(v: &[f64]) -> Result<[f64; N], String> {
    <[f64; N]>::try_from(v)
        .map_err(|_| format!("expected an array of {N} numbers, got {}", v.len()))
}

/// Rows of exactly `N` numbers each (`[[t, x, y], ...]`), for `#[serde(try_from)]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Rows<const N: usize>(pub Vec<[f64; N]>);

impl<'de, const N: usize> Deserialize<'de> for Rows<N> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let rows = Vec::<Vec<f64>>::deserialize(d)?;
        rows.iter()
            .enumerate()
            .map(|(i, r)| to_array(r).map_err(|e| D::Error::custom(format!("row {i}: {e}"))))
            .collect::<Result<Vec<_>, _>>()
            .map(Rows)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Deserialize, Debug)]
    struct T {
        #[serde(deserialize_with = "array")]
        a: [f64; 4],
        #[serde(default, deserialize_with = "option_array")]
        b: Option<[f64; 2]>,
        r: Rows<3>,
    }

    #[test]
    fn regression_issue7_extra_array_elements_refused() {
        let ok: T = serde_json::from_str(r#"{"a":[1,2,3,4],"b":[1,2],"r":[[0,1,2]]}"#).unwrap();
        assert_eq!(ok.a, [1.0, 2.0, 3.0, 4.0]);
        assert_eq!(ok.b, Some([1.0, 2.0]));
        let e = serde_json::from_str::<T>(r#"{"a":[1,1,1,1,9],"r":[]}"#).unwrap_err();
        assert!(
            e.to_string()
                .contains("expected an array of 4 numbers, got 5"),
            "{e}"
        );
        let e = serde_json::from_str::<T>(r#"{"a":[1,1,1,1],"b":[1,2,3],"r":[]}"#).unwrap_err();
        assert!(e.to_string().contains("of 2 numbers, got 3"), "{e}");
        assert_eq!(ok.r, Rows(vec![[0.0, 1.0, 2.0]]));
        let e = serde_json::from_str::<T>(r#"{"a":[1,1,1,1],"r":[[0,1,2],[1,2]]}"#).unwrap_err();
        assert!(e.to_string().contains("row 1"), "{e}");
    }
}
