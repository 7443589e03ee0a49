//! Which plant: a built-in one or `k, h, T`.

use serde::Deserialize;
use tandem_plant::{Fopdt, PlantError};

use crate::{Field, RequestError};

/// The built-in plant's name.
const NAME: Field = Field::new("--plant", "plant.name");
const K: Field = Field::new("--k", "plant.k");
const H: Field = Field::new("--h", "plant.h");
const T: Field = Field::new("--T", "plant.T");

/// A plant `G(s) = k e^{-hs} / (T s + 1)`: a built-in one by name (`seed-right`,
/// `seed-left`, eq. (3) of the paper) or its three parameters. JSON:
/// `{"name": "seed-right"}` or `{"k": 2.2, "h": 0.1, "T": 0.25}`; CLI: `--plant NAME` or
/// `--k K --h H --T T`.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
#[serde(deny_unknown_fields)]
pub struct PlantRequest {
    /// Built-in plant: seed-right or seed-left (eq. (3) of the paper).
    #[cfg_attr(
        feature = "clap",
        arg(long = "plant", id = "plant", conflicts_with_all = ["k", "h", "t"])
    )]
    pub name: Option<String>,
    /// Static gain k [(rad/s)/V], finite and non-zero.
    #[cfg_attr(
        feature = "clap",
        arg(long, allow_negative_numbers = true, requires_all = ["h", "t"])
    )]
    pub k: Option<f64>,
    /// Dead time h (s), >= 0.
    #[cfg_attr(
        feature = "clap",
        arg(long, allow_negative_numbers = true, requires_all = ["k", "t"])
    )]
    pub h: Option<f64>,
    /// Time constant T (s), non-zero (T < 0: unstable plant).
    #[serde(rename = "T")]
    #[cfg_attr(
        feature = "clap",
        arg(long = "T", id = "t", allow_negative_numbers = true, requires_all = ["k", "h"])
    )]
    pub t: Option<f64>,
}

impl PlantRequest {
    /// A request for the built-in plant `name`.
    #[must_use]
    pub fn named(name: &str) -> Self {
        Self {
            name: Some(name.to_string()),
            ..Self::default()
        }
    }

    /// Whether any plant was given.
    #[must_use]
    pub fn is_given(&self) -> bool {
        self.name.is_some() || self.k.is_some() || self.h.is_some() || self.t.is_some()
    }

    /// The validated plant and its display name (the built-in name, or `custom`).
    pub fn resolve(&self) -> Result<(String, Fopdt), RequestError> {
        match (&self.name, self.k, self.h, self.t) {
            (Some(name), None, None, None) => Fopdt::builtin(name)
                .map(|p| (name.clone(), p))
                .map_err(|e| NAME.error(e.to_string())),
            (None, Some(k), Some(h), Some(t)) => Fopdt::new(k, h, t)
                .map(|p| ("custom".to_string(), p))
                .map_err(parameter_error),
            _ => Err(RequestError::Request(
                "no plant given: --plant seed-right|seed-left / plant.name, or --k K --h H --T T \
                 / plant.k, plant.h, plant.T (k != 0, h >= 0 s, T != 0 s)"
                    .into(),
            )),
        }
    }
}

/// A plant parameter's error on its field.
fn parameter_error(e: PlantError) -> RequestError {
    let field = match &e {
        PlantError::NotFinite { name, .. } | PlantError::OutOfRange { name, .. } => match *name {
            "k" => K,
            "h" => H,
            _ => T,
        },
        _ => return RequestError::Request(format!("invalid plant: {e}")),
    };
    field.error(e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn named_and_parametric_plants_resolve() {
        let (n, p) = PlantRequest::named("seed-right").resolve().unwrap();
        assert_eq!(
            (n.as_str(), p),
            ("seed-right", Fopdt::builtin("seed-right").unwrap())
        );
        let r: PlantRequest = serde_json::from_str(r#"{"k": 2, "h": 0.1, "T": 0.3}"#).unwrap();
        assert_eq!(r.resolve().unwrap().1, Fopdt::new(2.0, 0.1, 0.3).unwrap());
    }

    #[test]
    fn errors_name_the_parameter_in_both_spellings() {
        let r: PlantRequest = serde_json::from_str(r#"{"k": 1, "h": -1, "T": 1}"#).unwrap();
        let e = r.resolve().unwrap_err().to_string();
        assert!(e.starts_with("--h / plant.h: "), "{e}");
        let e = PlantRequest::named("nope")
            .resolve()
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("--plant / plant.name: unknown plant"), "{e}");
        let r: PlantRequest = serde_json::from_str(r#"{"k": 1}"#).unwrap();
        assert!(r
            .resolve()
            .unwrap_err()
            .to_string()
            .contains("no plant given"));
        assert!(serde_json::from_str::<PlantRequest>(r#"{"kk": 1}"#).is_err());
    }
}
