//! PI tuning rules for FOPDT plants.

mod classic;
mod sigma;
mod sigma_ms;

use std::sync::atomic::AtomicBool;

use serde::{Deserialize, Serialize};
use tandem_pi::PiGains;
use tandem_plant::Fopdt;

pub use classic::{amigo, haalman, lambda, simc};
pub use sigma::{pi_sigma, Branch, SigmaDesign};
pub use sigma_ms::{round_significant, rounding_cost, sigma_max_ms, Rounding, SigmaMsDesign};

use crate::TuningError;

/// A tuning method and its parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// PI-sigma: maximum exponential decay (triple dominant root), [`pi_sigma`].
    Sigma,
    /// The largest decay rate with `Ms ≤ max_ms`, [`sigma_max_ms`] (named `sigma_ms`; the
    /// command line asks for it as `--method sigma --max-ms X`).
    SigmaMs {
        /// The Ms limit, > 1.
        max_ms: f64,
    },
    /// Lambda tuning, eq. (4); `lambda` \[s\] defaults to `3T`, [`lambda`].
    Lambda {
        /// Desired closed-loop time constant λ \[s\].
        lambda: Option<f64>,
    },
    /// Haalman, eq. (5), [`haalman`].
    Haalman,
    /// Skogestad's SIMC; `tau_c` \[s\] defaults to `h`, [`simc`].
    Simc {
        /// Desired closed-loop time constant τc \[s\].
        tau_c: Option<f64>,
    },
    /// Åström–Hägglund AMIGO, [`amigo`].
    Amigo,
    /// The smallest settling time under constraints, [`crate::fastest::fastest`].
    Fastest(crate::fastest::FastestSpec),
    /// Gains picked by hand inside the stability region (the paper's Remark 1).
    Manual {
        /// Proportional gain \[V/(rad/s)\].
        kp: f64,
        /// Integral gain \[V/rad\].
        ki: f64,
    },
}

impl Method {
    /// The method's name, as reports spell it.
    #[must_use]
    pub fn name(&self) -> MethodName {
        match self {
            Method::Sigma => MethodName::Sigma,
            Method::SigmaMs { .. } => MethodName::SigmaMs,
            Method::Lambda { .. } => MethodName::Lambda,
            Method::Haalman => MethodName::Haalman,
            Method::Simc { .. } => MethodName::Simc,
            Method::Amigo => MethodName::Amigo,
            Method::Fastest(_) => MethodName::Fastest,
            Method::Manual { .. } => MethodName::Manual,
        }
    }

    /// Every rule that needs no gains from the user, in the paper's order then the extras.
    #[must_use]
    pub fn all_rules() -> [Method; 5] {
        [
            Method::Sigma,
            Method::Lambda { lambda: None },
            Method::Haalman,
            Method::Simc { tau_c: None },
            Method::Amigo,
        ]
    }

    /// Parse a rule name; `manual` needs gains and is built with [`Method::Manual`] instead.
    pub fn parse_rule(name: &str) -> Result<Method, TuningError> {
        match name {
            "sigma" => Ok(Method::Sigma),
            "lambda" => Ok(Method::Lambda { lambda: None }),
            "haalman" => Ok(Method::Haalman),
            "simc" => Ok(Method::Simc { tau_c: None }),
            "amigo" => Ok(Method::Amigo),
            "fastest" => Ok(Method::Fastest(crate::fastest::FastestSpec::default())),
            other => Err(TuningError::UnknownMethod(other.to_string())),
        }
    }
}

/// A tuning method's name, as scenario files (`tuning = "..."`), the command line and JSON
/// spell it; [`MethodName::method`] gives the [`Method`] with its parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MethodName {
    /// [`Method::Sigma`] (the default).
    #[default]
    Sigma,
    /// [`Method::SigmaMs`]: PI-sigma under an Ms limit (needs the limit, so
    /// [`MethodName::method`] gives `None`).
    SigmaMs,
    /// [`Method::Lambda`].
    Lambda,
    /// [`Method::Haalman`].
    Haalman,
    /// [`Method::Simc`].
    Simc,
    /// [`Method::Amigo`].
    Amigo,
    /// [`Method::Fastest`] with the default [`crate::fastest::FastestSpec`] (no overshoot,
    /// 2 % settling band).
    Fastest,
    /// [`Method::Manual`]: gains given by hand.
    Manual,
}

impl MethodName {
    /// The name used in files and JSON.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Sigma => "sigma",
            Self::SigmaMs => "sigma_ms",
            Self::Lambda => "lambda",
            Self::Haalman => "haalman",
            Self::Simc => "simc",
            Self::Amigo => "amigo",
            Self::Fastest => "fastest",
            Self::Manual => "manual",
        }
    }

    /// The method with its parameters: `lambda` for lambda tuning, `tau_c` for SIMC (each
    /// `None` for the rule's default), `gains = [Kp, Ki]` for manual (`None`: the method
    /// needs gains, and this is `None`). `None` for [`MethodName::SigmaMs`], which needs an
    /// Ms limit ([`Method::SigmaMs`]).
    #[must_use]
    pub fn method(
        self,
        lambda: Option<f64>,
        tau_c: Option<f64>,
        gains: Option<[f64; 2]>,
    ) -> Option<Method> {
        Some(match self {
            Self::Sigma => Method::Sigma,
            Self::SigmaMs => return None,
            Self::Lambda => Method::Lambda { lambda },
            Self::Haalman => Method::Haalman,
            Self::Simc => Method::Simc { tau_c },
            Self::Amigo => Method::Amigo,
            Self::Fastest => Method::Fastest(crate::fastest::FastestSpec::default()),
            Self::Manual => {
                let [kp, ki] = gains?;
                Method::Manual { kp, ki }
            }
        })
    }
}

impl PartialEq<&str> for MethodName {
    fn eq(&self, other: &&str) -> bool {
        self.name() == *other
    }
}

impl std::fmt::Display for MethodName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A tuned controller with what the rule used to get it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Design {
    /// Method name.
    pub method: MethodName,
    /// The gains, serialised as `kp` \[V/(rad/s)\] and `ki` \[V/rad\].
    #[serde(flatten)]
    pub gains: PiGains,
    /// The rule's free parameter, when it has one (`max_ms`, or λ as `lambda_s` or τc as
    /// `tau_c_s` \[s\]).
    pub parameter: Option<(String, f64)>,
    /// PI-sigma details.
    pub sigma: Option<SigmaDesign>,
    /// How a `fastest` design was found.
    pub fastest: Option<crate::fastest::FastestInfo>,
    /// PI-sigma under an Ms limit.
    pub sigma_ms: Option<SigmaMsDesign>,
}

/// The methods of a list without repeats: the first of each name is kept, in order (`all`
/// named twice, or `sigma` next to `all`, is one design each). The CLI's `--method` and the
/// server's `methods` both use it, after `all` is expanded.
#[must_use]
pub fn dedup_methods(methods: Vec<Method>) -> Vec<Method> {
    let mut seen: Vec<MethodName> = Vec::with_capacity(methods.len());
    methods
        .into_iter()
        .filter(|m| {
            let fresh = !seen.contains(&m.name());
            if fresh {
                seen.push(m.name());
            }
            fresh
        })
        .collect()
}

/// Tune `plant` with `method`.
pub fn tune(plant: &Fopdt, method: &Method) -> Result<Design, TuningError> {
    tune_until(plant, method, &AtomicBool::new(false))
}

impl Design {
    /// The `sigma` design of a PI-sigma result (what [`tune`] gives for [`Method::Sigma`]).
    #[must_use]
    pub fn of_sigma(s: SigmaDesign) -> Self {
        Self {
            method: MethodName::Sigma,
            gains: s.gains(),
            parameter: None,
            sigma: Some(s),
            fastest: None,
            sigma_ms: None,
        }
    }
}

/// [`tune`] that stops a `fastest` search with [`TuningError::Cancelled`] soon after `stop`
/// is set ([`crate::fastest::fastest_until`]); the closed-form rules take microseconds and
/// are not interrupted.
pub fn tune_until(
    plant: &Fopdt,
    method: &Method,
    stop: &AtomicBool,
) -> Result<Design, TuningError> {
    let mut d = Design {
        method: method.name(),
        gains: PiGains::new(0.0, 0.0)?,
        parameter: None,
        sigma: None,
        fastest: None,
        sigma_ms: None,
    };
    match *method {
        Method::Sigma => return Ok(Design::of_sigma(pi_sigma(plant)?)),
        Method::SigmaMs { max_ms } => {
            let (g, info) = sigma_max_ms(plant, max_ms)?;
            d.gains = g;
            d.parameter = Some(("max_ms".into(), max_ms));
            d.sigma_ms = Some(info);
        }
        Method::Lambda { lambda: l } => {
            let l = l.unwrap_or(3.0 * plant.t());
            d.gains = lambda(plant, l)?;
            d.parameter = Some(("lambda_s".into(), l));
        }
        Method::Haalman => d.gains = haalman(plant)?,
        Method::Simc { tau_c } => {
            let tc = tau_c.unwrap_or(plant.h());
            d.gains = simc(plant, tc)?;
            d.parameter = Some(("tau_c_s".into(), tc));
        }
        Method::Amigo => d.gains = amigo(plant)?,
        Method::Fastest(spec) => {
            let (g, info) = crate::fastest::fastest_until(plant, &spec, stop)?;
            d.gains = g;
            d.fastest = Some(info);
        }
        Method::Manual { kp, ki } => d.gains = PiGains::new(kp, ki)?,
    }
    Ok(d)
}

#[cfg(test)]
mod dedup_tests {
    use super::*;

    #[test]
    fn repeats_are_dropped_after_expansion_keeping_the_first() {
        let all = Method::all_rules();
        let mut list: Vec<Method> = Vec::new();
        for _ in 0..16 {
            list.extend(all);
        }
        list.push(Method::Manual { kp: 1.0, ki: 2.0 });
        list.push(Method::Fastest(Default::default()));
        list.push(Method::Sigma);
        list.push(Method::Manual { kp: 3.0, ki: 4.0 });
        let names: Vec<MethodName> = dedup_methods(list.clone())
            .iter()
            .map(Method::name)
            .collect();
        assert_eq!(
            names,
            ["sigma", "lambda", "haalman", "simc", "amigo", "manual", "fastest"]
        );
        // The first manual gains are the ones kept.
        assert!(dedup_methods(list).contains(&Method::Manual { kp: 1.0, ki: 2.0 }));
    }
}
