//! Plant and method selection shared by the subcommands.

use anyhow::{bail, Context, Result};
use clap::Args;
use tandem_ident::Identification;
use tandem_plant::{Fopdt, Uncertainty, UncertaintySpec};
use tandem_tuning::{FastestSpec, Method, PlantBox};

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

/// Largest `--from` file read \[bytes\] (an identification JSON is a few kB).
const MAX_FROM_BYTES: u64 = 16 << 20;

/// The identification of `--from` (`tandem identify --json` output), read through its type
/// with a size cap (FIFOs and devices cannot exhaust memory).
pub fn read_identification(path: &std::path::Path) -> Result<Identification> {
    use std::io::Read;
    let f = std::fs::File::open(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut text = String::new();
    f.take(MAX_FROM_BYTES + 1)
        .read_to_string(&mut text)
        .with_context(|| format!("cannot read {} as UTF-8 text", path.display()))?;
    if text.len() as u64 > MAX_FROM_BYTES {
        bail!(
            "--from {}: larger than the bound of {MAX_FROM_BYTES} bytes ({} MiB) for an \
             identification JSON",
            path.display(),
            MAX_FROM_BYTES >> 20
        );
    }
    tandem_json::from_report::<Identification, tandem_ident::IdentificationSchema>(&text)
        .with_context(|| {
            format!(
                "--from {}: not an identification (tandem identify --json output)",
                path.display()
            )
        })
}

/// The plant of a JSON file written by `tandem identify --json`, named by its path.
pub fn plant_from_json(path: &std::path::Path) -> Result<(String, Fopdt)> {
    Ok((path.display().to_string(), read_identification(path)?.plant))
}

/// `--uncertainty SPEC` (with `--from FILE` for `ci95` and `cov`) as the one uncertainty
/// model.
pub fn uncertainty(spec: &str, from: Option<&std::path::Path>) -> Result<Uncertainty> {
    let spec = UncertaintySpec::parse(spec).context("--uncertainty")?;
    let name = match spec {
        UncertaintySpec::Box(b) => return Ok(b.into()),
        UncertaintySpec::Ci95 => "ci95",
        UncertaintySpec::Covariance => "cov",
    };
    let Some(path) = from else {
        bail!("--uncertainty {name} needs --from ident.json (from tandem identify --json)");
    };
    let id = read_identification(path)?;
    id.uncertainty(&spec)
        .with_context(|| format!("--uncertainty {name} --from {}", path.display()))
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
    /// Method fastest: largest overshoot allowed [%], >= 0.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub max_overshoot: f64,
    /// Method fastest: largest maximum sensitivity Ms, > 1; method sigma: the largest decay
    /// rate with Ms at or below this.
    #[arg(long, allow_negative_numbers = true)]
    pub max_ms: Option<f64>,
    /// Method fastest: the constraints must hold with Kp and Ki each perturbed by this [%],
    /// in [0, 50).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub gain_tolerance: f64,
    /// Plant uncertainty box, e.g. k=10%,h=20%,T=20% (relative half-widths, each in
    /// [0, 100) %) or h=0.07:0.1 (an absolute range); ci95 for the 95 % intervals of --from
    /// ident.json, cov for the marginal 95 % box of its covariance. Method fastest meets its
    /// constraints on the whole box; every design gets a worst-case analysis over it.
    #[arg(long, allow_hyphen_values = true)]
    pub uncertainty: Option<String>,
    /// Report the decay cost of rounding each design's gains to this many significant digits
    /// (1 to 15).
    #[arg(long)]
    pub round_digits: Option<u32>,
}

impl RuleArgs {
    /// The uncertainty box around `plant` (`--uncertainty`, with `--from FILE` for `ci95`
    /// and `cov`; a Gaussian gives its marginal 95 % box).
    pub fn plant_box(
        &self,
        plant: &Fopdt,
        from: Option<&std::path::Path>,
    ) -> Result<Option<PlantBox>> {
        let Some(spec) = self.uncertainty.as_deref() else {
            return Ok(None);
        };
        let u = uncertainty(spec, from)?;
        Ok(Some(u.plant_box(plant).context("--uncertainty")?))
    }

    /// The `fastest` problem from the flags, for settling band `band` and box `plant_box`.
    pub fn fastest_spec(&self, band: f64, plant_box: Option<PlantBox>) -> Result<FastestSpec> {
        if !(self.max_overshoot.is_finite() && self.max_overshoot >= 0.0) {
            bail!(
                "--max-overshoot must be a finite percentage >= 0, got {}",
                tandem_json::Num(self.max_overshoot)
            );
        }
        if !(self.gain_tolerance.is_finite() && (0.0..50.0).contains(&self.gain_tolerance)) {
            bail!(
                "--gain-tolerance must be a percentage in [0, 50), got {}",
                tandem_json::Num(self.gain_tolerance)
            );
        }
        if let Some(m) = self.max_ms {
            if !(m.is_finite() && m > 1.0) {
                bail!(
                    "--max-ms must be a finite number > 1, got {}",
                    tandem_json::Num(m)
                );
            }
        }
        Ok(FastestSpec {
            max_overshoot_pct: self.max_overshoot,
            settling_band: band,
            max_ms: self.max_ms,
            gain_tolerance: self.gain_tolerance / 100.0,
            uncertainty: plant_box,
        })
    }

    /// [`RuleArgs::methods`] with `fastest` set up for band `band` and box `plant_box`.
    pub fn methods_for(
        &self,
        list: &str,
        band: f64,
        plant_box: Option<PlantBox>,
    ) -> Result<Vec<Method>> {
        if let Some(d) = self.round_digits {
            if !(1..=15).contains(&d) {
                bail!("--round-digits must be in 1..=15, got {d}");
            }
        }
        let spec = self.fastest_spec(band, plant_box)?;
        Ok(self
            .methods(list)?
            .into_iter()
            .map(|m| match m {
                Method::Fastest(_) => Method::Fastest(spec),
                Method::Sigma => match self.max_ms {
                    Some(max_ms) => Method::SigmaMs { max_ms },
                    None => Method::Sigma,
                },
                m => m,
            })
            .collect())
    }

    /// Methods named in a comma-separated list; `all` means every rule, plus `manual` when
    /// gains were given (`fastest` must be named). A method named twice, directly or through
    /// `all`, is designed once, where it first appears.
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
            bail!(
                "no method given: accepted sigma, lambda, haalman, simc, amigo, fastest, manual, all"
            );
        }
        // Repeats anywhere in the list, after `all` is expanded, are one design each.
        Ok(tandem_tuning::dedup_methods(out))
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
    /// Simulated time [s], > 0 and at most 10000 (h + |T|) (default 20 (h + |T|)).
    #[arg(long, allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Period of the recorded responses (CSV, SVG) [s], > 0 and below --duration, at most
    /// 1e6 samples per response (default (h + |T|)/2000). Metrics do not depend on it: they
    /// are converged on the continuous solution.
    #[arg(long, allow_negative_numbers = true)]
    pub dt: Option<f64>,
    /// Settling band as a fraction of the step, in (0, 1) (default 0.02).
    #[arg(long, default_value_t = 0.02, allow_negative_numbers = true)]
    pub settling_band: f64,
    /// Analyse the digital PI a robot runs, at this control period [s] (zero-order hold),
    /// instead of the continuous PI; > 0, below --duration and at least min(h, |T|)/1e4.
    #[arg(long, allow_negative_numbers = true)]
    pub control_period: Option<f64>,
}

/// Longest horizon, in units of `h + |T|` (compute bound: about 3e5 steps per unit at the
/// finest refinement).
pub const MAX_DURATION_SCALES: f64 = 1e4;

impl SimArgs {
    /// Validated options without a plant (only the per-flag ranges; for callers that learn
    /// the plant later).
    pub fn options(&self) -> Result<tandem_tuning::AnalysisOptions> {
        let p = Fopdt::new(1.0, 1.0, 1.0)?;
        let mut o = self.options_for(&p, true)?;
        o.duration = self.duration;
        Ok(o)
    }

    /// Validated analysis options for `plant`; `record` keeps the sampled responses.
    pub fn options_for(
        &self,
        plant: &Fopdt,
        record: bool,
    ) -> Result<tandem_tuning::AnalysisOptions> {
        for (name, v) in [
            ("--duration", self.duration),
            ("--dt", self.dt),
            ("--control-period", self.control_period),
        ] {
            if let Some(v) = v {
                if !(v.is_finite() && v > 0.0) {
                    bail!(
                        "{name} must be a finite number of seconds > 0, got {}",
                        tandem_json::Num(v)
                    );
                }
            }
        }
        if !(self.settling_band > 0.0 && self.settling_band < 1.0) {
            bail!(
                "--settling-band must be in (0, 1), got {}",
                tandem_json::Num(self.settling_band)
            );
        }
        let mut o = tandem_tuning::AnalysisOptions {
            duration: self.duration,
            dt: self.dt,
            settling_band: self.settling_band,
            control_period: self.control_period,
            record,
            ..Default::default()
        };
        let (duration, dt) = o.effective(plant);
        let scale = plant.h() + plant.t().abs();
        let dur_name = if self.duration.is_some() {
            "--duration".to_string()
        } else {
            format!(
                "the default duration 20 (h + |T|) = {} s",
                tandem_json::Num(duration)
            )
        };
        if duration > MAX_DURATION_SCALES * scale {
            bail!(
                "--duration must be at most {MAX_DURATION_SCALES:.0e} (h + |T|) = {} s for this plant \
                 (compute bound), got {}",
                crate::table::sig(MAX_DURATION_SCALES * scale),
                tandem_json::Num(duration)
            );
        }
        if self.dt.is_some() && dt >= duration {
            bail!(
                "--dt ({} s) must be shorter than {dur_name}",
                tandem_json::Num(dt)
            );
        }
        if record {
            let n = duration / dt + 1.0;
            if n > tandem_plant::continuous::MAX_RECORDED as f64 {
                bail!(
                    "--duration / --dt gives {n:.3e} recorded samples per response, above the \
                     bound of {} (memory <= 256 MiB): raise --dt",
                    tandem_plant::continuous::MAX_RECORDED
                );
            }
        }
        if let Some(tc) = self.control_period {
            if tc >= duration {
                bail!(
                    "--control-period ({} s) must be shorter than {dur_name}",
                    tandem_json::Num(tc)
                );
            }
            let fast = tandem_plant::continuous::fastest_scale(plant);
            if tc < fast / 1e4 {
                bail!(
                    "--control-period must be at least min(h, |T|)/1e4 = {} s for this plant, got {}",
                    crate::table::sig(fast / 1e4),
                    tandem_json::Num(tc)
                );
            }
        }
        o.duration = Some(duration);
        Ok(o)
    }
}
