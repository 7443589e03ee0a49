//! Plant and method selection shared by the subcommands.

use anyhow::{bail, Context, Result};
use clap::Args;
use tandem_plant::Fopdt;
use tandem_tuning::Method;

/// `--plant NAME`, `--k K --h H --T T`, or `--from ident.json`.
#[derive(Args, Debug, Clone)]
pub struct PlantArgs {
    /// Built-in plant: seed-right or seed-left (eq. (3) of the paper).
    #[arg(long, conflicts_with_all = ["k", "h", "t", "from"])]
    pub plant: Option<String>,
    /// A saved identification (`tandem identify --json > ident.json`): uses its "plant".
    #[arg(long, conflicts_with_all = ["k", "h", "t"])]
    pub from: Option<std::path::PathBuf>,
    /// Static gain k [(rad/s)/V], finite and non-zero.
    #[arg(long, allow_negative_numbers = true, requires_all = ["h", "t"])]
    pub k: Option<f64>,
    /// Dead time h [s], >= 0.
    #[arg(long, allow_negative_numbers = true, requires_all = ["k", "t"])]
    pub h: Option<f64>,
    /// Time constant T [s], non-zero (T < 0: unstable plant).
    #[arg(long = "T", id = "t", allow_negative_numbers = true, requires_all = ["k", "h"])]
    pub t: Option<f64>,
}

impl PlantArgs {
    /// The validated plant, with its display name.
    pub fn resolve(&self) -> Result<(String, Fopdt)> {
        if let Some(path) = &self.from {
            return plant_from_json(path);
        }
        match (&self.plant, self.k, self.h, self.t) {
            (Some(name), ..) => Ok((name.clone(), Fopdt::builtin(name)?)),
            (None, Some(k), Some(h), Some(t)) => Ok((
                "custom".to_string(),
                Fopdt::new(k, h, t).context("invalid plant")?,
            )),
            _ => bail!(
                "no plant given: use --plant seed-right|seed-left, --k K --h H --T T \
                 (k != 0, h >= 0 s, T != 0 s), or --from ident.json"
            ),
        }
    }
}

/// Largest `--from` file accepted [bytes]: an identification's JSON is a few KiB.
pub const MAX_FROM_BYTES: u64 = 16 << 20;

/// The `plant` object `{k, h, T}` of a JSON file written by `tandem identify --json`. Read
/// with a size cap, so a device or FIFO cannot exhaust memory.
fn plant_from_json(path: &std::path::Path) -> Result<(String, Fopdt)> {
    use std::io::Read;
    let file =
        std::fs::File::open(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut bytes = Vec::new();
    file.take(MAX_FROM_BYTES + 1)
        .read_to_end(&mut bytes)
        .with_context(|| format!("cannot read {}", path.display()))?;
    if bytes.len() as u64 > MAX_FROM_BYTES {
        bail!(
            "{}: larger than {MAX_FROM_BYTES} bytes, the accepted maximum for --from",
            path.display()
        );
    }
    let text = String::from_utf8(bytes)
        .map_err(|_| anyhow::anyhow!("{} is not valid JSON (not UTF-8 text)", path.display()))?;
    let v: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{} is not valid JSON", path.display()))?;
    let get = |key: &str| {
        v["plant"][key]
            .as_f64()
            .with_context(|| format!("{}: no number at plant.{key}", path.display()))
    };
    let plant = Fopdt::new(get("k")?, get("h")?, get("T")?)
        .with_context(|| format!("{}: invalid plant", path.display()))?;
    Ok((path.display().to_string(), plant))
}

/// Rule parameters shared by the subcommands that tune.
#[derive(Args, Debug, Clone, Default)]
pub struct RuleArgs {
    /// Lambda tuning's closed-loop time constant λ [s], > 0 (default 3T).
    #[arg(long, allow_negative_numbers = true)]
    pub lambda: Option<f64>,
    /// SIMC's closed-loop time constant τc [s], > 0 (default h).
    #[arg(long = "tau-c", allow_negative_numbers = true)]
    pub tau_c: Option<f64>,
    /// Manual proportional gain Kp [V/(rad/s)] (method manual).
    #[arg(long, allow_negative_numbers = true, requires = "ki")]
    pub kp: Option<f64>,
    /// Manual integral gain Ki [V/rad] (method manual).
    #[arg(long, allow_negative_numbers = true, requires = "kp")]
    pub ki: Option<f64>,
}

impl RuleArgs {
    /// Methods named in a comma-separated list; `all` means every rule, plus `manual` when
    /// gains were given.
    pub fn methods(&self, list: &str) -> Result<Vec<Method>> {
        let mut out = Vec::new();
        for name in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            match name {
                "all" => {
                    for m in Method::all_rules() {
                        out.push(self.with_params(m));
                    }
                    if let (Some(kp), Some(ki)) = (self.kp, self.ki) {
                        out.push(Method::Manual { kp, ki });
                    }
                }
                "manual" => match (self.kp, self.ki) {
                    (Some(kp), Some(ki)) => out.push(Method::Manual { kp, ki }),
                    _ => bail!(
                        "method 'manual' needs --kp KP --ki KI (gains inside the stability region)"
                    ),
                },
                other => out.push(self.with_params(Method::parse_rule(other)?)),
            }
        }
        if out.is_empty() {
            bail!("no method given: accepted sigma, lambda, haalman, simc, amigo, manual, all");
        }
        out.dedup_by(|a, b| a.name() == b.name());
        Ok(out)
    }

    fn with_params(&self, m: Method) -> Method {
        match m {
            Method::Lambda { .. } => Method::Lambda {
                lambda: self.lambda,
            },
            Method::Simc { .. } => Method::Simc { tau_c: self.tau_c },
            m => m,
        }
    }
}

/// Simulation settings shared by the subcommands that simulate.
#[derive(Args, Debug, Clone, Default)]
pub struct SimArgs {
    /// Simulated time [s], > 0 (default 20 (h + |T|)).
    #[arg(long, allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Sample period of the digital PI and of the exact-delay simulation [s], > 0
    /// (default (h + |T|)/2000).
    #[arg(long, allow_negative_numbers = true)]
    pub dt: Option<f64>,
    /// Settling band as a fraction of the step, in (0, 1) (default 0.02).
    #[arg(long, default_value_t = 0.02, allow_negative_numbers = true)]
    pub settling_band: f64,
}

impl SimArgs {
    /// Validated analysis options.
    pub fn options(&self) -> Result<tandem_tuning::AnalysisOptions> {
        for (name, v) in [("--duration", self.duration), ("--dt", self.dt)] {
            if let Some(v) = v {
                if !(v.is_finite() && v > 0.0) {
                    bail!("{name} must be a finite number of seconds > 0, got {v}");
                }
            }
        }
        if !(self.settling_band > 0.0 && self.settling_band < 1.0) {
            bail!(
                "--settling-band must be in (0, 1), got {}",
                self.settling_band
            );
        }
        Ok(tandem_tuning::AnalysisOptions {
            duration: self.duration,
            dt: self.dt,
            settling_band: self.settling_band,
        })
    }
}
