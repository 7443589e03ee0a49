//! `tandem tune`: designs by every method, each analysed exactly.

use anyhow::Result;
use tandem_tuning::analysis::{Analysis, PlantContext};

use super::Skipped;
use crate::plant_args::{self, AnalysisRequest, DesignRequest, PlantArgs};
use crate::table::{fixed_or_sci, num, render};

/// Arguments of `tandem tune`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    plant: PlantArgs,
    /// sigma, lambda, haalman, simc, amigo, fastest, manual, all (comma-separated list allowed;
    /// all = the five rules, plus manual when gains are given).
    #[arg(long, default_value = "all")]
    method: String,
    #[command(flatten)]
    rules: DesignRequest,
    #[command(flatten)]
    sim: AnalysisRequest,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    export: ExportArgs,
}

/// `--export TARGET`: the one design as a file for the controller that runs it.
#[derive(clap::Args, Debug)]
struct ExportArgs {
    /// Print the design as a file for its target instead of a table: ros2-control (a
    /// pid_controller parameter YAML), tandem-pi (TOML), rust (consts) or c-header. Needs
    /// exactly one stable design and a loop period (--control-period or --export-period).
    #[arg(long, value_name = "TARGET")]
    export: Option<String>,
    /// Write the export to this file (atomically) instead of stdout.
    #[arg(long, value_name = "FILE", requires = "export")]
    export_out: Option<std::path::PathBuf>,
    /// The target's loop period [s] (default: --control-period, the period the design was
    /// analysed at); a warning when the two differ by more than 10 %.
    #[arg(
        long,
        value_name = "TS",
        requires = "export",
        allow_negative_numbers = true
    )]
    export_period: Option<f64>,
    /// The command's limit [V]: the output clamp and the integral clamp, > 0.
    #[arg(
        long,
        default_value_t = 12.0,
        requires = "export",
        allow_negative_numbers = true
    )]
    voltage_limit: f64,
    /// The wheel's joint name in the exported file (an identifier).
    #[arg(long, default_value = "wheel", requires = "export")]
    joint: String,
}

pub fn run(a: &Args) -> Result<()> {
    // A --from file is read once: one identification, or every wheel of an experiment.
    let resolved = match &a.plant.from {
        Some(from) => match plant_args::read_from(from)? {
            plant_args::FromFile::Wheels(exp) => return run_wheels(a, &exp),
            plant_args::FromFile::One(id) => plant_args::resolve_wheel_design(
                &from.display().to_string(),
                &id,
                &a.rules,
                &a.sim,
                &a.method,
            )?,
        },
        None => plant_args::resolve_design(&a.plant, &a.rules, &a.sim, &a.method, false)?,
    };
    let plant_args::Resolved {
        name,
        plant,
        opts,
        pbox,
        methods,
    } = resolved;
    let ctx = PlantContext::new(&plant);
    let m = tandem_tuning::pipeline::analyse_methods(&ctx, &methods, &opts, pbox.as_ref())
        .map_err(super::explain)?;
    if let Some(target) = &a.export.export {
        return export(a, target, &plant, &m.analyses, opts.control_period);
    }
    let report = tandem_tuning::pipeline::TuneReport::new(&name, &ctx, &m, &opts)?;
    if a.json {
        print!("{}", super::json_text(&report)?);
        return Ok(());
    }
    let (analyses, skipped) = (m.analyses, m.skipped);
    let d_partition = report.checks.sigma_star_d_partition;
    println!(
        "plant {name}: G(s) = {} e^(-{} s) / ({} s + 1)   [k (rad/s)/V, h s, T s]\n",
        crate::table::sig(plant.k()),
        crate::table::sig(plant.h()),
        crate::table::sig(plant.t())
    );
    print!("{}", design_table(&analyses));
    if analyses.iter().any(|x| x.report.robust.is_some()) {
        println!();
        print!("{}", robust_table(&analyses));
    }
    print_notes(&analyses, &skipped, ctx.sigma_star, d_partition);
    Ok(())
}

/// Worst case over the uncertainty box, one row per design.
pub fn robust_table(analyses: &[Analysis]) -> String {
    let header = [
        "method",
        "worst overshoot [%]",
        "worst settle [s]",
        "worst plant k",
        "h [s]",
        "T [s]",
        "plants checked",
    ];
    let rows: Vec<Vec<String>> = analyses
        .iter()
        .filter_map(|x| {
            let r = x.report.robust.as_ref()?;
            Some(vec![
                x.report.method.to_string(),
                num(r.worst_overshoot_pct, 2),
                num(r.worst_settling_time_s, 4),
                fixed_or_sci(r.worst_plant.k, 4),
                fixed_or_sci(r.worst_plant.h, 4),
                fixed_or_sci(r.worst_plant.t, 4),
                r.plants_checked.to_string(),
            ])
        })
        .collect();
    let b = analyses.iter().find_map(|x| x.report.robust.as_ref());
    let mut out = render(&header, &rows);
    if let Some(r) = b {
        out.push_str(&format!(
            "box: k [{}, {}], h [{}, {}] s, T [{}, {}] s; 5x5x5 grid plus a compass search inside the \
             box; '-' means a plant of the box is unstable (or never settles)\n",
            fixed_or_sci(r.plant_box.k[0], 4),
            fixed_or_sci(r.plant_box.k[1], 4),
            fixed_or_sci(r.plant_box.h[0], 4),
            fixed_or_sci(r.plant_box.h[1], 4),
            fixed_or_sci(r.plant_box.t[0], 4),
            fixed_or_sci(r.plant_box.t[1], 4),
        ));
    }
    out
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
        if let Some(f) = &r.fastest {
            println!(
                "fastest: smallest {} % settling time with overshoot <= {} %{}, constraints held with \
                 Kp and Ki each perturbed by {} %{}; global search of the sigma=0 region's box \
                 Kp [{}, {}], Ki [{}, {}]: {}x{} grid with edge bisection per column, {} zooms of \
                 {}x{} x {} levels, {} gain pairs evaluated; converged re-check: worst overshoot {} %, \
                 worst Ms {}",
                fixed_or_sci(100.0 * f.spec.settling_band, 1),
                f.spec.max_overshoot_pct,
                f.spec.max_ms.map(|m| format!(" and Ms <= {m}")).unwrap_or_default(),
                fixed_or_sci(100.0 * f.spec.gain_tolerance, 2),
                if f.spec.uncertainty.is_some() {
                    format!(" on {} plants of the uncertainty box", f.plants_in_search)
                } else {
                    String::new()
                },
                fixed_or_sci(f.search_box[0][0], 4),
                fixed_or_sci(f.search_box[0][1], 4),
                fixed_or_sci(f.search_box[1][0], 3),
                fixed_or_sci(f.search_box[1][1], 3),
                f.grid[0],
                f.grid[1],
                f.zoom[0],
                f.zoom[1],
                f.zoom[1],
                f.zoom[2],
                f.evaluations,
                fixed_or_sci(f.worst_constraint_overshoot_pct, 4),
                fixed_or_sci(f.worst_ms, 3),
            );
        }
        if let Some(s) = &r.sigma_ms {
            println!(
                "sigma: largest decay with Ms <= {}: level {} 1/s ({} % of sigma* = {} 1/s), Ms {}",
                s.max_ms,
                fixed_or_sci(s.sigma_level, 4),
                fixed_or_sci(100.0 * s.sigma_level / s.sigma_star, 1),
                fixed_or_sci(s.sigma_star, 4),
                fixed_or_sci(s.ms, 3)
            );
        }
        if let Some(q) = &r.rounding {
            println!(
                "{}: gains rounded to {} significant digits (Kp {}, Ki {}): decay {} 1/s, cost {} % \
                 of the decay rate, Ms {}",
                r.method,
                q.digits,
                crate::table::sig(q.kp),
                crate::table::sig(q.ki),
                num(q.decay_rate, 4),
                num(q.decay_cost_pct, 3),
                fixed_or_sci(q.ms, 3)
            );
        }
        if let Some(nm) = &r.numerics {
            if !(nm.step.converged && nm.disturbance.converged) {
                println!(
                    "{}: warning: the metrics did not converge to 0.01 pp / 0.1 % (last change {} pp, {} relative)",
                    r.method,
                    num(Some(nm.step.overshoot_change_pp), 4),
                    num(Some(nm.step.relative_change.max(nm.disturbance.relative_change)), 2)
                );
            }
        }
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
        match &r.stability {
            tandem_tuning::closed_loop::Stability::Marginal { re, im } => println!(
                "{}: MARGINAL closed loop: a root on the imaginary axis at {} {} {}i (not \
                 asymptotically stable)",
                r.method,
                fixed_or_sci(*re, 4),
                if *im < 0.0 { "-" } else { "+" },
                fixed_or_sci(im.abs(), 4)
            ),
            tandem_tuning::closed_loop::Stability::Unverifiable { reason } => {
                println!("{}: stability UNVERIFIABLE: {reason}", r.method)
            }
            _ if !r.stable => println!(
                "{}: UNSTABLE closed loop (spectral abscissa {})",
                r.method,
                num(r.spectral_abscissa, 4)
            ),
            _ => {}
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
         (input) step of the {} PI, exact delay, metrics converged to 0.01 pp of overshoot and \
         0.1 % of time; margins of L(jw) = C(jw) G(jw).",
        analyses
            .iter()
            .find_map(|x| x.report.numerics)
            .map(|n| match n.control_period_s {
                Some(tc) => format!(
                    "digital (period {} s, zero-order hold)",
                    crate::table::sig(tc)
                ),
                None => "continuous".to_string(),
            })
            .unwrap_or_else(|| "continuous".to_string())
    );
}

/// `--from` an experiment's identification (`tandem identify DIR --experiment --json`):
/// each wheel designed from its own identification (plant and, with `--uncertainty
/// from-ident`, its intervals); with `--export`, one file holding every wheel (C symbols and
/// YAML keys named after the joints).
fn run_wheels(a: &Args, exp: &tandem_ident::experiment::ExperimentIdentification) -> Result<()> {
    use anyhow::bail;
    if exp.wheels.is_empty() {
        bail!("--from: the experiment's identification has no wheels");
    }
    if let Some(t) = &a.export.export {
        export_target(t)?;
    }
    let mut loops = Vec::with_capacity(exp.wheels.len());
    let mut reports = Vec::with_capacity(exp.wheels.len());
    for w in &exp.wheels {
        let r = plant_args::resolve_wheel_design(
            &w.joint,
            &w.identification,
            &a.rules,
            &a.sim,
            &a.method,
        )?;
        let ctx = PlantContext::new(&r.plant);
        let m =
            tandem_tuning::pipeline::analyse_methods(&ctx, &r.methods, &r.opts, r.pbox.as_ref())
                .map_err(super::explain)?;
        if a.export.export.is_some() {
            loops.push(export_loop(
                a,
                &tandem_export::identifier(&w.joint),
                &r.plant,
                &m.analyses,
                r.opts.control_period,
            )?);
        } else {
            reports.push((
                w.joint.clone(),
                r.plant,
                tandem_tuning::pipeline::TuneReport::new(&w.joint, &ctx, &m, &r.opts)?,
                m.analyses,
            ));
        }
    }
    if let Some(target) = &a.export.export {
        return write_export(a, target, &loops);
    }
    if a.json {
        let list: Vec<&tandem_tuning::pipeline::TuneReport> =
            reports.iter().map(|(_, _, r, _)| r).collect();
        print!("{}", super::json_text(&list)?);
        return Ok(());
    }
    for (joint, plant, _, analyses) in &reports {
        println!(
            "wheel {joint}: G(s) = {} e^(-{} s) / ({} s + 1)   [k (rad/s)/V, h s, T s]\n",
            crate::table::sig(plant.k()),
            crate::table::sig(plant.h()),
            crate::table::sig(plant.t())
        );
        print!("{}", design_table(analyses));
        println!();
    }
    Ok(())
}

/// `--export`: the one stable design written for its target.
fn export(
    a: &Args,
    target: &str,
    plant: &tandem_plant::Fopdt,
    analyses: &[Analysis],
    design_period: Option<f64>,
) -> Result<()> {
    export_target(target)?;
    let wheel = export_loop(a, &a.export.joint, plant, analyses, design_period)?;
    write_export(a, target, &[wheel])
}

/// The one stable design of `analyses` as the loop an export target runs.
fn export_loop(
    a: &Args,
    name: &str,
    plant: &tandem_plant::Fopdt,
    analyses: &[Analysis],
    design_period: Option<f64>,
) -> Result<tandem_export::WheelLoop> {
    use anyhow::bail;
    let [design] = analyses else {
        bail!(
            "--export needs exactly one design, got {}: name one method (e.g. --method fastest)",
            analyses.len()
        );
    };
    if !design.report.stable {
        bail!(
            "--export: the {} design is not stable",
            design.report.method
        );
    }
    let e = &a.export;
    if let Some(p) = e.export_period {
        if !(p.is_finite() && p > 0.0) {
            bail!("--export-period must be a finite number of seconds > 0, got {p}");
        }
    }
    let period = match (e.export_period, design_period) {
        (Some(p), Some(d)) => {
            if let Some(rel) = tandem_export::period_mismatch(d, p) {
                eprintln!(
                    "warning: the target's loop period {p} s differs from the {d} s the design \
                     was analysed at by {:.0} %: its margins and settling time hold for {d} s",
                    100.0 * rel
                );
            }
            p
        }
        (Some(p), None) => {
            eprintln!(
                "warning: the design was analysed as a continuous PI; add --control-period {p} \
                 to analyse the digital loop the target runs"
            );
            p
        }
        (None, Some(d)) => d,
        (None, None) => bail!(
            "--export needs the loop period: --control-period TS (the design is then analysed \
             at it) or --export-period TS"
        ),
    };
    Ok(tandem_export::WheelLoop {
        name: name.to_string(),
        plant: *plant,
        method: design.report.method.to_string(),
        gains: tandem_pi::PiGains::new(design.report.kp, design.report.ki)?,
        sample_period: period,
        voltage_limit: e.voltage_limit,
    })
}

/// The target named `target`, or a one-line error listing the targets.
fn export_target(target: &str) -> Result<tandem_export::Target> {
    let names: Vec<&str> = tandem_export::Target::ALL.iter().map(|t| t.0).collect();
    tandem_export::Target::parse(target).ok_or_else(|| {
        anyhow::anyhow!(
            "--export: unknown target '{target}': accepted {}",
            names.join(", ")
        )
    })
}

/// Write the loops for `target` (to `--export-out`, atomically, or stdout).
fn write_export(a: &Args, target: &str, wheels: &[tandem_export::WheelLoop]) -> Result<()> {
    use anyhow::Context;
    let t = export_target(target)?;
    let text = tandem_export::export(t, wheels).context("--export")?;
    match &a.export.export_out {
        Some(path) => {
            super::write_file(path, &text)?;
            eprintln!("wrote {target} export: {}", path.display());
        }
        None => print!("{text}"),
    }
    Ok(())
}
