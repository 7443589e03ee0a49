//! What a design asks for: the rule parameters, the `fastest` constraints, the uncertainty
//! and the method list.

use serde::Deserialize;
use tandem_ident::Identification;
use tandem_plant::{Fopdt, Uncertainty, UncertaintySpec};
use tandem_tuning::{dedup_methods, FastestSpec, Method, PlantBox};

use crate::{num, Field, RequestError};

const LAMBDA: Field = Field::new("--lambda", "lambda");
const TAU_C: Field = Field::new("--tau-c", "tau_c");
const KP: Field = Field::new("--kp", "kp");
const KI: Field = Field::new("--ki", "ki");
const MAX_OVERSHOOT: Field = Field::new("--max-overshoot", "max_overshoot");
const MAX_MS: Field = Field::new("--max-ms", "max_ms");
const GAIN_TOLERANCE: Field = Field::new("--gain-tolerance", "gain_tolerance");
const UNCERTAINTY: Field = Field::new("--uncertainty", "uncertainty");
const ROUND_DIGITS: Field = Field::new("--round-digits", "round_digits");

/// The method list's field (`--method` in `tune`, `--methods` elsewhere).
pub const METHODS: Field = Field::new("--method(s)", "methods");

/// The names a method list accepts.
pub const METHOD_NAMES: &str = "sigma, lambda, haalman, simc, amigo, fastest, manual, all";

fn zero() -> f64 {
    0.0
}

fn one() -> f64 {
    1.0
}

/// Rule parameters, manual gains, `fastest` constraints and the plant uncertainty of a
/// design. JSON keys are the CLI flags' names with `_` for `-`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
#[serde(deny_unknown_fields)]
pub struct DesignRequest {
    /// Lambda tuning's closed-loop time constant λ (s), > 0 (default 3T).
    #[cfg_attr(feature = "clap", arg(long, allow_negative_numbers = true))]
    #[serde(default)]
    pub lambda: Option<f64>,
    /// SIMC's closed-loop time constant τc (s), > 0 (default h).
    #[cfg_attr(feature = "clap", arg(long = "tau-c", allow_negative_numbers = true))]
    #[serde(default)]
    pub tau_c: Option<f64>,
    /// Manual proportional gain Kp [V/(rad/s)] (method manual).
    #[cfg_attr(
        feature = "clap",
        arg(long, allow_negative_numbers = true, requires = "ki")
    )]
    #[serde(default)]
    pub kp: Option<f64>,
    /// Manual integral gain Ki [V/rad] (method manual).
    #[cfg_attr(
        feature = "clap",
        arg(long, allow_negative_numbers = true, requires = "kp")
    )]
    #[serde(default)]
    pub ki: Option<f64>,
    /// Method fastest: largest overshoot allowed (%), >= 0.
    #[cfg_attr(
        feature = "clap",
        arg(long, default_value_t = 0.0, allow_negative_numbers = true)
    )]
    #[serde(default = "zero")]
    pub max_overshoot: f64,
    /// Method fastest: largest maximum sensitivity Ms, > 1; method sigma: the largest decay
    /// rate with Ms at or below this.
    #[cfg_attr(feature = "clap", arg(long, allow_negative_numbers = true))]
    #[serde(default)]
    pub max_ms: Option<f64>,
    /// Method fastest: the constraints must hold with Kp and Ki each perturbed by this (%),
    /// in [0, 50).
    #[cfg_attr(
        feature = "clap",
        arg(long, default_value_t = 1.0, allow_negative_numbers = true)
    )]
    #[serde(default = "one")]
    pub gain_tolerance: f64,
    /// Plant uncertainty box, e.g. k=10%,h=20%,T=20% (relative half-widths, each in
    /// [0, 100) %) or h=0.07:0.1 (an absolute range); ci95 for the 95 % intervals of an
    /// identification (--from ident.json), cov for the marginal 95 % box of its covariance.
    /// Method fastest meets its constraints on the whole box; every design gets a worst-case
    /// analysis over it.
    #[cfg_attr(feature = "clap", arg(long, allow_hyphen_values = true))]
    #[serde(default)]
    pub uncertainty: Option<String>,
    /// Report the decay cost of rounding each design's gains to this many significant digits
    /// (1 to 15).
    #[cfg_attr(feature = "clap", arg(long))]
    #[serde(default)]
    pub round_digits: Option<u32>,
}

impl Default for DesignRequest {
    fn default() -> Self {
        Self {
            lambda: None,
            tau_c: None,
            kp: None,
            ki: None,
            max_overshoot: 0.0,
            max_ms: None,
            gain_tolerance: 1.0,
            uncertainty: None,
            round_digits: None,
        }
    }
}

/// The names of a comma-separated list, trimmed, empty items left out.
#[must_use]
pub fn split_list(list: &str) -> Vec<&str> {
    list.split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .collect()
}

impl DesignRequest {
    /// Every key a JSON design request may hold.
    pub const KEYS: [&'static str; 9] = [
        "lambda",
        "tau_c",
        "kp",
        "ki",
        "max_overshoot",
        "max_ms",
        "gain_tolerance",
        "uncertainty",
        "round_digits",
    ];

    /// Check the ranges of every field that does not need the plant.
    pub fn check(&self) -> Result<(), RequestError> {
        for (field, v) in [(LAMBDA, self.lambda), (TAU_C, self.tau_c)] {
            if let Some(v) = v {
                if !(v.is_finite() && v > 0.0) {
                    return Err(field.error(format!(
                        "must be a finite number of seconds > 0, got {}",
                        num(v)
                    )));
                }
            }
        }
        for (field, v) in [(KP, self.kp), (KI, self.ki)] {
            if let Some(v) = v {
                if !v.is_finite() {
                    return Err(field.error(format!("must be finite, got {}", num(v))));
                }
            }
        }
        if self.kp.is_some() != self.ki.is_some() {
            return Err(RequestError::Request(
                "--kp / kp and --ki / ki go together: give both or neither".into(),
            ));
        }
        if !(self.max_overshoot.is_finite() && self.max_overshoot >= 0.0) {
            return Err(MAX_OVERSHOOT.error(format!(
                "must be a finite percentage >= 0, got {}",
                num(self.max_overshoot)
            )));
        }
        if !(self.gain_tolerance.is_finite() && (0.0..50.0).contains(&self.gain_tolerance)) {
            return Err(GAIN_TOLERANCE.error(format!(
                "must be a percentage in [0, 50), got {}",
                num(self.gain_tolerance)
            )));
        }
        if let Some(m) = self.max_ms {
            if !(m.is_finite() && m > 1.0) {
                return Err(MAX_MS.error(format!("must be a finite number > 1, got {}", num(m))));
            }
        }
        if let Some(d) = self.round_digits {
            if !(1..=15).contains(&d) {
                return Err(ROUND_DIGITS.error(format!("must be in 1..=15, got {d}")));
            }
        }
        self.uncertainty_spec()?;
        Ok(())
    }

    /// The uncertainty asked for, parsed (`None` without one).
    pub fn uncertainty_spec(&self) -> Result<Option<UncertaintySpec>, RequestError> {
        self.uncertainty
            .as_deref()
            .map(|s| UncertaintySpec::parse(s).map_err(|e| UNCERTAINTY.error(e.to_string())))
            .transpose()
    }

    /// Whether the uncertainty is taken from an identification (`ci95`, `cov`).
    pub fn needs_identification(&self) -> Result<bool, RequestError> {
        Ok(matches!(
            self.uncertainty_spec()?,
            Some(UncertaintySpec::Ci95 | UncertaintySpec::Covariance)
        ))
    }

    /// The one uncertainty model for this request: a box as given, or the intervals or
    /// covariance of `ident` for `ci95` and `cov`.
    pub fn uncertainty(
        &self,
        ident: Option<&Identification>,
    ) -> Result<Option<Uncertainty>, RequestError> {
        let Some(spec) = self.uncertainty_spec()? else {
            return Ok(None);
        };
        resolve_uncertainty(&spec, ident).map(Some)
    }

    /// The uncertainty box around `plant` (a Gaussian gives its marginal 95 % box).
    pub fn plant_box(
        &self,
        plant: &Fopdt,
        ident: Option<&Identification>,
    ) -> Result<Option<PlantBox>, RequestError> {
        self.uncertainty(ident)?
            .map(|u| {
                u.plant_box(plant)
                    .map_err(|e| UNCERTAINTY.error(e.to_string()))
            })
            .transpose()
    }

    /// The `fastest` problem for settling band `band` and box `plant_box`.
    pub fn fastest_spec(
        &self,
        band: f64,
        plant_box: Option<PlantBox>,
    ) -> Result<FastestSpec, RequestError> {
        self.check()?;
        Ok(FastestSpec {
            max_overshoot_pct: self.max_overshoot,
            settling_band: band,
            max_ms: self.max_ms,
            gain_tolerance: self.gain_tolerance / 100.0,
            uncertainty: plant_box,
        })
    }

    /// The methods of a list of names, the one parser of method lists: `all` is the five
    /// rules (plus `manual` when gains were given; `fastest` must be named), `manual` needs
    /// the gains, `sigma` with `max_ms` is the Ms-limited PI-sigma, `fastest` gets this
    /// request's constraints for band `band` and box `plant_box`. A method named twice,
    /// directly or through `all`, is designed once, where it first appears.
    pub fn methods(
        &self,
        names: &[&str],
        band: f64,
        plant_box: Option<PlantBox>,
    ) -> Result<Vec<Method>, RequestError> {
        let spec = self.fastest_spec(band, plant_box)?;
        let gains = self.kp.zip(self.ki);
        let param = |m: Method| match m {
            Method::Lambda { .. } => Method::Lambda {
                lambda: self.lambda,
            },
            Method::Simc { .. } => Method::Simc { tau_c: self.tau_c },
            Method::Fastest(_) => Method::Fastest(spec),
            Method::Sigma => match self.max_ms {
                Some(max_ms) => Method::SigmaMs { max_ms },
                None => Method::Sigma,
            },
            m => m,
        };
        let mut out = Vec::new();
        for name in names.iter().map(|s| s.trim()).filter(|s| !s.is_empty()) {
            match name {
                "all" => {
                    out.extend(Method::all_rules().into_iter().map(param));
                    if let Some((kp, ki)) = gains {
                        out.push(Method::Manual { kp, ki });
                    }
                }
                "manual" => match gains {
                    Some((kp, ki)) => out.push(Method::Manual { kp, ki }),
                    None => {
                        return Err(METHODS.error(
                            "method 'manual' needs --kp KP --ki KI / kp, ki (gains inside the \
                             stability region)",
                        ))
                    }
                },
                other => out.push(param(Method::parse_rule(other).map_err(|_| {
                    METHODS.error(format!("unknown method '{other}': accepted {METHOD_NAMES}"))
                })?)),
            }
        }
        if out.is_empty() {
            return Err(METHODS.error(format!("no method given: accepted {METHOD_NAMES}")));
        }
        Ok(dedup_methods(out))
    }
}

/// `spec` as the one uncertainty model, with `ident` for `ci95` and `cov`.
pub fn resolve_uncertainty(
    spec: &UncertaintySpec,
    ident: Option<&Identification>,
) -> Result<Uncertainty, RequestError> {
    let name = match spec {
        UncertaintySpec::Box(b) => return Ok((*b).into()),
        UncertaintySpec::Ci95 => "ci95",
        UncertaintySpec::Covariance => "cov",
    };
    let Some(id) = ident else {
        return Err(UNCERTAINTY.error(format!(
            "{name} needs an identification: --from ident.json (from tandem identify --json)"
        )));
    };
    id.uncertainty(spec)
        .map_err(|e| UNCERTAINTY.error(format!("{name}: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_tuning::rules::MethodName;

    #[test]
    fn all_expands_and_repeats_are_designed_once() {
        let r = DesignRequest {
            kp: Some(1.0),
            ki: Some(2.0),
            ..DesignRequest::default()
        };
        let names = ["all", "sigma", "all", "manual", "fastest", "fastest"];
        let m = r.methods(&names, 0.02, None).unwrap();
        let got: Vec<MethodName> = m.iter().map(Method::name).collect();
        assert_eq!(
            got,
            ["sigma", "lambda", "haalman", "simc", "amigo", "manual", "fastest"]
        );
    }

    #[test]
    fn sigma_with_an_ms_limit_is_sigma_ms() {
        let r = DesignRequest {
            max_ms: Some(1.4),
            ..DesignRequest::default()
        };
        assert_eq!(
            r.methods(&["sigma"], 0.02, None).unwrap(),
            [Method::SigmaMs { max_ms: 1.4 }]
        );
    }

    #[test]
    fn json_and_defaults_agree_with_the_cli_defaults() {
        let r: DesignRequest = serde_json::from_str("{}").unwrap();
        assert_eq!(r, DesignRequest::default());
        let e = serde_json::from_str::<DesignRequest>(r#"{"max_mss": 2}"#).unwrap_err();
        assert!(e.to_string().contains("max_mss"), "{e}");
    }

    #[test]
    fn each_bad_field_is_named_both_ways() {
        let cases = [
            (r#"{"max_ms": 0.5}"#, "--max-ms / max_ms"),
            (
                r#"{"max_overshoot": -1}"#,
                "--max-overshoot / max_overshoot",
            ),
            (
                r#"{"gain_tolerance": 50}"#,
                "--gain-tolerance / gain_tolerance",
            ),
            (r#"{"round_digits": 16}"#, "--round-digits / round_digits"),
            (r#"{"lambda": -1}"#, "--lambda / lambda"),
            (r#"{"uncertainty": "k=10"}"#, "--uncertainty / uncertainty"),
            (r#"{"uncertainty": "ci95"}"#, "--uncertainty / uncertainty"),
        ];
        let p = Fopdt::builtin("seed-right").unwrap();
        for (json, needle) in cases {
            let r: DesignRequest = serde_json::from_str(json).unwrap();
            let e = r
                .check()
                .and_then(|()| r.plant_box(&p, None).map(|_| ()))
                .unwrap_err()
                .to_string();
            assert!(e.starts_with(needle), "{json}: {e}");
        }
        let e = DesignRequest::default()
            .methods(&["nope"], 0.02, None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown method 'nope'"), "{e}");
    }

    #[test]
    fn a_box_is_the_same_box_on_both_routes() {
        let p = Fopdt::builtin("seed-right").unwrap();
        let r = DesignRequest {
            uncertainty: Some("k=10%,h=0.07:0.1".into()),
            ..DesignRequest::default()
        };
        let b = r.plant_box(&p, None).unwrap().unwrap();
        // Independent route: the closed form of the relative half-width and the range.
        assert!((b.k[0] - 0.9 * p.k()).abs() < 1e-12 && (b.k[1] - 1.1 * p.k()).abs() < 1e-12);
        assert_eq!(b.h, [0.07, 0.1]);
    }
}
