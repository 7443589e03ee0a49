//! `tandem tune`: designs by every method, each analysed exactly.

use anyhow::Result;
use serde_json::json;
use tandem_tuning::analysis::{Analysis, PlantContext};
use tandem_tuning::region::largest_feasible_sigma;

use super::{analyse_methods, Skipped};
use crate::plant_args::{PlantArgs, RuleArgs, SimArgs};
use crate::table::{num, render};

/// Arguments of `tandem tune`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    plant: PlantArgs,
    /// sigma, lambda, haalman, simc, amigo, manual, all (comma-separated list allowed).
    #[arg(long, default_value = "all")]
    method: String,
    #[command(flatten)]
    rules: RuleArgs,
    #[command(flatten)]
    sim: SimArgs,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

pub fn run(a: &Args) -> Result<()> {
    let (name, plant) = a.plant.resolve()?;
    let methods = a.rules.methods(&a.method)?;
    let opts = a.sim.options()?;
    let ctx = PlantContext::new(&plant);
    let (analyses, skipped) = analyse_methods(&ctx, &methods, &opts)?;
    let d_partition = if analyses.iter().any(|x| x.report.sigma.is_some()) {
        largest_feasible_sigma(&plant, 1e-7)?
    } else {
        None
    };
    if a.json {
        let designs: Vec<_> = analyses.iter().map(|x| &x.report).collect();
        let (duration, dt) = effective_sim(&plant, &opts);
        let v = json!({
            "plant": {"name": name, "k": plant.k(), "h": plant.h(), "T": plant.t()},
            "designs": designs,
            "skipped": skipped,
            "simulation": {"duration_s": duration, "dt_s": dt, "settling_band": opts.settling_band},
            "checks": {
                "sigma_star_formula": ctx.sigma_star,
                "sigma_star_d_partition": d_partition,
            },
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!(
        "plant {name}: G(s) = {} e^(-{} s) / ({} s + 1)   [k (rad/s)/V, h s, T s]\n",
        crate::table::sig(plant.k()),
        crate::table::sig(plant.h()),
        crate::table::sig(plant.t())
    );
    print!("{}", design_table(&analyses));
    print_notes(&analyses, &skipped, ctx.sigma_star, d_partition);
    Ok(())
}

/// (duration, dt) actually used.
pub fn effective_sim(
    plant: &tandem_plant::Fopdt,
    o: &tandem_tuning::AnalysisOptions,
) -> (f64, f64) {
    let (d, dt) = tandem_plant::LoopSpec::default_for(plant);
    (o.duration.unwrap_or(d), o.dt.unwrap_or(dt))
}

/// The design table shared with `step`.
pub fn design_table(analyses: &[Analysis]) -> String {
    let header = [
        "method",
        "Kp",
        "Ki",
        "Ti [s]",
        "decay [1/s]",
        "overshoot [%]",
        "rise [s]",
        "settle [s]",
        "IAE",
        "dist peak",
        "GM",
        "PM [deg]",
        "DM [s]",
        "Ms",
    ];
    let rows: Vec<Vec<String>> = analyses
        .iter()
        .map(|x| {
            let r = &x.report;
            let s = r.step;
            vec![
                r.method.to_string(),
                num(Some(r.kp), 4),
                num(Some(r.ki), 3),
                num(r.ti, 4),
                num(r.decay_rate, 3),
                num(s.map(|s| s.overshoot_pct), 2),
                num(s.and_then(|s| s.rise_time_s), 4),
                num(s.and_then(|s| s.settling_time_s), 4),
                num(s.map(|s| s.iae), 4),
                num(r.disturbance.map(|d| d.peak_deviation), 4),
                num(r.margins.gain_margin, 2),
                num(r.margins.phase_margin_deg, 1),
                num(r.margins.delay_margin_s, 4),
                num(Some(r.margins.ms), 3),
            ]
        })
        .collect();
    render(&header, &rows)
}

fn print_notes(analyses: &[Analysis], skipped: &[Skipped], star: Option<f64>, dpart: Option<f64>) {
    println!();
    for x in analyses {
        let r = &x.report;
        if let Some(s) = r.sigma {
            println!(
                "sigma: triple root s0 = {:.6} 1/s, found numerically with multiplicity {} \
                 (|error| {:.1e}); {}",
                s.s0,
                s.numerical_multiplicity,
                s.root_error,
                match s.next_root_re {
                    Some(re) => format!("next root at Re s = {re:.4}"),
                    None => format!("no other root right of Re s = {:.4}", s.search_re_min),
                }
            );
            if let (Some(a), Some(b)) = (star, dpart) {
                println!(
                    "       D-partition check: largest sigma with a non-empty region = {b:.6} 1/s \
                     (formula {a:.6}, rel. diff {:.1e})",
                    (a - b).abs() / a
                );
            }
        }
        if !r.stable {
            println!(
                "{}: UNSTABLE closed loop (spectral abscissa {})",
                r.method,
                num(r.spectral_abscissa, 4)
            );
        }
        if let Some(p) = r.region {
            if r.method == "manual" {
                println!(
                    "manual: {} the sigma=0 stability region, {:.4} from its boundary in the (Kp, Ki) plane, \
                     decay {} of the PI-sigma optimum",
                    if p.inside_stability_region { "inside" } else { "OUTSIDE" },
                    p.distance_to_boundary,
                    p.decay_fraction_of_optimum
                        .map(|f| format!("{:.1} %", 100.0 * f))
                        .unwrap_or_else(|| "-".into())
                );
            }
        }
        if !r.roots_verified {
            println!(
                "{}: warning: the closed-loop root list could not be verified complete",
                r.method
            );
        }
    }
    for s in skipped {
        println!("{}: skipped: {}", s.method, s.reason);
    }
    println!(
        "\nUnits: Kp V/(rad/s), Ki V/rad; responses to a unit reference step and a unit load \
         (input) step; margins of L(jw) = C(jw) G(jw), exact delay."
    );
}
