//! `tandem demo`: the whole paper on its seed plants (PI designs, identification, formation), as files.

use std::path::PathBuf;

use anyhow::{Context, Result};
use serde_json::json;
use tandem_plant::Fopdt;
use tandem_report::{line_plot_svg, HtmlReport};
use tandem_tuning::analysis::{Analysis, PlantContext};
use tandem_tuning::region::largest_feasible_sigma;
use tandem_tuning::{AnalysisOptions, Method, StabilityRegion};

use super::{analyse_methods, fastest_without_overshoot, responses_csv, write_file};
use crate::figures::{
    control_plot, disturbance_plot, fit_plots, region_plot, region_zoom_plot, step_plot,
};
use crate::table::num;
use tandem_ident::synth::{synthesize, to_csv, SynthSpec};
use tandem_ident::{identify, IdentOptions};
use tandem_report::stacked_svg;

/// Arguments of `tandem demo`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Output directory (created if missing).
    #[arg(long, default_value = "tandem-out")]
    out: PathBuf,
}

/// Overshoot below which a response counts as "no overshoot" [%]: the sampled-data
/// simulation of a non-overshooting continuous loop stays far below this.
const NO_OVERSHOOT_PCT: f64 = 0.5;

struct PlantResult {
    name: &'static str,
    plant: Fopdt,
    analyses: Vec<Analysis>,
    regions: Vec<StabilityRegion>,
    sigma_star: Option<f64>,
    d_partition: Option<f64>,
}

fn run_plant(name: &'static str) -> Result<PlantResult> {
    let plant = Fopdt::builtin(name)?;
    let ctx = PlantContext::new(&plant);
    let mut methods = Method::all_rules().to_vec();
    methods.push(Method::Fastest(tandem_tuning::FastestSpec::default()));
    let (analyses, _) = analyse_methods(&ctx, &methods, &AnalysisOptions::default())?;
    let levels = tandem_request::RegionRequest::default().levels(&plant)?;
    let regions = super::region::regions(&plant, &levels, 240)?
        .into_iter()
        .filter_map(|(_, r)| r)
        .collect();
    Ok(PlantResult {
        name,
        plant,
        analyses,
        regions,
        sigma_star: ctx.sigma_star,
        d_partition: largest_feasible_sigma(&plant, 1e-7)?,
    })
}

fn design_rows(r: &PlantResult) -> Vec<Vec<String>> {
    r.analyses
        .iter()
        .map(|x| {
            let d = &x.report;
            let s = d.step;
            vec![
                d.method.to_string(),
                num(Some(d.kp), 4),
                num(Some(d.ki), 3),
                num(d.ti, 4),
                num(d.decay_rate, 3),
                num(s.map(|s| s.overshoot_pct), 2),
                num(s.and_then(|s| s.rise_time_s), 4),
                num(s.and_then(|s| s.settling_time_s), 4),
                num(s.map(|s| s.iae), 4),
                num(d.disturbance.map(|d| d.peak_deviation), 4),
                num(d.disturbance.map(|d| d.iae), 4),
                num(d.margins.gain_margin, 2),
                num(d.margins.phase_margin_deg, 1),
                num(d.margins.delay_margin_s, 4),
                num(Some(d.margins.ms), 3),
            ]
        })
        .collect()
}

const HEADER: [&str; 15] = [
    "method",
    "Kp",
    "Ki",
    "Ti [s]",
    "decay [1/s]",
    "overshoot [%]",
    "rise [s]",
    "settling [s]",
    "IAE",
    "dist. peak [rad/s]",
    "dist. IAE",
    "GM",
    "PM [deg]",
    "DM [s]",
    "Ms",
];

fn verdict(r: &PlantResult) -> String {
    match fastest_without_overshoot(&r.analyses, NO_OVERSHOOT_PCT) {
        Some(best) => {
            let s = best
                .report
                .step
                .and_then(|s| s.settling_time_s)
                .unwrap_or(f64::NAN);
            let mut text = format!(
                "Fastest with no overshoot (overshoot <= {NO_OVERSHOOT_PCT} %, smallest 2 % settling time): \
                 {} with settling time {s:.4} s and overshoot {:.3} %.",
                best.report.method,
                best.report.step.map(|s| s.overshoot_pct).unwrap_or(0.0)
            );
            if let Some(sd) = best.report.sigma {
                text.push_str(&format!(
                    " Why: PI-sigma places a real root of multiplicity three at s0 = {:.4} 1/s, the largest \
                     decay rate any PI controller can give this plant (sigma* = {:.4} 1/s, confirmed by the \
                     D-partition: the largest sigma with a non-empty region is {}). The dominant mode is \
                     real, so there is no oscillatory overshoot, and every other root lies further left \
                     (next at Re s = {}).",
                    sd.s0,
                    sd.sigma_star,
                    num(r.d_partition, 4),
                    num(sd.next_root_re, 4)
                ));
            }
            let sigma_ts = r
                .analyses
                .iter()
                .find(|a| a.report.sigma.is_some())
                .and_then(|a| a.report.step.and_then(|s| s.settling_time_s));
            if let (true, Some(st)) = (best.report.fastest.is_some(), sigma_ts) {
                text.push_str(&format!(
                    " It minimises the settling time directly (no overshoot, with Kp and Ki each \
                     perturbed by 1 %), and settles {:.0} % sooner than PI-sigma ({st:.4} s), which \
                     maximises the decay rate instead.",
                    100.0 * (1.0 - s / st)
                ));
            }
            text
        }
        None => format!("No design stays below {NO_OVERSHOOT_PCT} % overshoot for this plant."),
    }
}

pub fn run(a: &Args) -> Result<()> {
    let _staging = crate::interrupt::Staging::begin();
    let out_dir = tandem_run::OutputDir::begin(&a.out)?;
    let out = out_dir.path();
    let results = ["seed-right", "seed-left"]
        .into_iter()
        .map(run_plant)
        .collect::<Result<Vec<_>>>()?;

    let mut html = HtmlReport::new(
        "tandem demo: fastest with no-overshoot PI velocity control of a two-robot formation",
    );
    html.paragraph(
        "Wheel-speed plants G(s) = k e^(-hs)/(Ts+1) of the paper's eq. (3), PI controllers \
         C(s) = Kp + Ki/s tuned by sigma-stability (PI-sigma), lambda tuning (lambda = 3T), Haalman, \
         SIMC (tau_c = h) and AMIGO. Every analysis is exact in the delay: closed-loop roots by a \
         spectral method verified by the argument principle, stability regions by D-partition \
         verified by root counting, responses by exact sampled-data simulation of the digital PI \
         at dt = (h+|T|)/2000. Then each wheel is identified from a noisy record by PSO \
         (paper section 3), and the two-robot formation runs on the PI-sigma loops (sections 2, \
         4 and 5). Units: m, s, rad, rad/s, V.",
    );
    html.code("reproduce: tandem demo --out tandem-out");
    let mut json_plants = Vec::new();
    let mut written = Vec::new();
    for r in &results {
        let n = r.name;
        html.heading(
            2,
            &format!(
                "Plant {n}: k = {}, h = {} s, T = {} s",
                r.plant.k(),
                r.plant.h(),
                r.plant.t()
            ),
        );
        html.table(&HEADER, &design_rows(r));
        html.paragraph(&verdict(r));
        let figs = [
            (format!("step_{n}.svg"), line_plot_svg(&step_plot(&format!("Unit reference step, {n}"), &r.analyses))?,
             "Unit reference step responses (paper Fig. 5)."),
            (format!("control_{n}.svg"), line_plot_svg(&control_plot(&format!("Controller output, {n}"), &r.analyses))?,
             "Controller output (voltage) for the unit reference step."),
            (format!("disturbance_{n}.svg"),
             line_plot_svg(&disturbance_plot(&format!("Unit load disturbance, {n}"), &r.analyses))?,
             "Response to a unit step load disturbance at the plant input."),
            (format!("region_{n}.svg"), {
                let marks: Vec<(&str, f64, f64)> =
                    r.analyses.iter().map(|x| (x.report.method.name(), x.report.kp, x.report.ki)).collect();
                line_plot_svg(&region_plot(&format!("Stability regions and decay levels, {n}"), &r.regions, &marks))?
            }, "Stability regions in the (Kp, Ki) plane for decay levels 0, 25, 50, 75, 95 % of sigma*; \
                the PI-sigma gains sit where the regions shrink to a point (paper Fig. 2)."),
            (format!("region_zoom_{n}.svg"), {
                let marks: Vec<(&str, f64, f64)> =
                    r.analyses.iter().map(|x| (x.report.method.name(), x.report.kp, x.report.ki)).collect();
                line_plot_svg(&region_zoom_plot(&format!("Decay levels around the designs, {n}"), &r.regions, &marks))?
            }, "The same regions zoomed onto the designs: only PI-sigma lies in the innermost (95 %) level."),
        ];
        for (file, svg, caption) in &figs {
            write_file(&out.join(file), svg)?;
            html.figure(svg, caption, Some(file));
            written.push(file.clone());
        }
        let csv_name = format!("responses_{n}.csv");
        write_file(
            &out.join(&csv_name),
            &responses_csv(&r.analyses, Some(1e-3))?,
        )?;
        written.push(csv_name);
        let designs: Vec<_> = r.analyses.iter().map(|x| &x.report).collect();
        json_plants.push(json!({
            "plant": {"name": n, "k": r.plant.k(), "h": r.plant.h(), "T": r.plant.t()},
            "designs": designs,
            "checks": {"sigma_star_formula": r.sigma_star, "sigma_star_d_partition": r.d_partition},
        }));
    }
    // Section 3 of the paper: identification of the wheel plants from (synthetic) step data.
    html.heading(
        2,
        "Identification (paper section 3): PSO fit of noisy step records",
    );
    html.paragraph(
        "For each seed plant, a 1.5 s record at 1 kHz is synthesised: a 1 V step at 0.15 s on a \
         2 V operating point, an output offset of 0.3 rad/s, and white noise of 1 % of k. tandem \
         then identifies k, h, T and the offset by PSO over (h, ln T) with k and the offset solved \
         by least squares, followed by Levenberg-Marquardt. The intervals are 95 % (Jacobian).",
    );
    let mut ident_rows = Vec::new();
    let mut json_ident = Vec::new();
    for (i, r) in results.iter().enumerate() {
        let n = r.name;
        let spec = SynthSpec {
            u0: 2.0,
            y0: 0.3,
            noise: 0.01 * r.plant.k(),
            seed: 100 + i as u64,
            ..SynthSpec::step(r.plant)
        };
        let data = synthesize(&spec)?;
        let id = identify(&data, &IdentOptions::default(), |_, _| {})?;
        let data_name = format!("ident_data_{n}.csv");
        write_file(&out.join(&data_name), &to_csv(&data))?;
        written.push(data_name.clone());
        let fit_name = format!("ident_fit_{n}.svg");
        let svg = stacked_svg(&fit_plots(&data_name, &data, &id))?;
        write_file(&out.join(&fit_name), &svg)?;
        written.push(fit_name.clone());
        let ci = id.ci95;
        for (label, truth, est, c) in [
            ("k [(rad/s)/V]", r.plant.k(), id.plant.k(), ci.map(|c| c.k)),
            ("h [s]", r.plant.h(), id.plant.h(), ci.map(|c| c.h)),
            ("T [s]", r.plant.t(), id.plant.t(), ci.map(|c| c.t)),
            ("y0 [rad/s]", 0.3, id.offsets.y0, ci.map(|c| c.y0)),
        ] {
            ident_rows.push(vec![
                n.to_string(),
                label.to_string(),
                format!("{truth}"),
                format!("{est:.5}"),
                c.map_or("-".into(), |c| format!("[{:.5}, {:.5}]", c[0], c[1])),
                format!("{:+.3} %", 100.0 * (est / truth - 1.0)),
            ]);
        }
        html.figure(
            &svg,
            &format!(
                "{n}: measured vs identified model, and residuals (fit {:.2} %)",
                id.fit_percent
            ),
            Some(&fit_name),
        );
        println!(
            "identified {n}: k = {:.5}, h = {:.5} s, T = {:.5} s (truth {}, {}, {}), fit {:.2} %, {:.3} s",
            id.plant.k(),
            id.plant.h(),
            id.plant.t(),
            r.plant.k(),
            r.plant.h(),
            r.plant.t(),
            id.fit_percent,
            id.time_s
        );
        json_ident.push(json!({
            "plant_name": n,
            "truth": {"k": r.plant.k(), "h": r.plant.h(), "T": r.plant.t(), "y0": 0.3},
            "identification": id,
        }));
    }
    html.table(
        &[
            "plant",
            "parameter",
            "truth",
            "estimate",
            "95 % interval",
            "error",
        ],
        &ident_rows,
    );
    // Sections 2, 4 and 5 of the paper: the formation on the PI-sigma wheel loops.
    let (source, valid) = super::simulate::load(None, &[])?;
    let fdir = out.join("formation");
    std::fs::create_dir(&fdir).with_context(|| format!("cannot create {}", fdir.display()))?;
    crate::interrupt::check(&a.out)?;
    let formation = tandem_run::write_run_until(
        &valid,
        &source,
        &fdir,
        true,
        |_| {},
        crate::interrupt::flag(),
    );
    crate::interrupt::check(&a.out)?;
    let formation = formation?;
    let pair = formation.report.clone();
    if pair.summary.pair().is_none() {
        anyhow::bail!("the built-in scenario is not a two-robot pair");
    }
    for name in &formation.files {
        written.push(format!("formation/{name}"));
    }
    let mut ideal_scn = tandem_scenario::Scenario::builtin()?;
    ideal_scn.simulation.inner_loop = tandem_robot::InnerLoop::Ideal;
    let ideal = tandem_run::run(
        &ideal_scn.validate()?,
        "built-in default, ideal inner loop",
        &mut tandem_robot::engine::Discard,
        |_| {},
    )?;
    formation_section(&mut html, &pair, &formation.figures, &ideal);
    write_file(
        &out.join("designs.json"),
        &super::json_text(
            &json!({"schema": "tandem.demo/1", "plants": json_plants, "identification": json_ident,
                    "formation": formation.report, "formation_ideal_inner_loop": ideal}),
        )?,
    )?;
    written.push("designs.json".into());
    write_file(&out.join("report.html"), &html.render())?;
    written.push("report.html".into());

    for r in &results {
        println!(
            "plant {}: k = {}, h = {} s, T = {} s",
            r.name,
            r.plant.k(),
            r.plant.h(),
            r.plant.t()
        );
        print!("{}", super::tune::design_table(&r.analyses));
        println!("{}\n", verdict(r));
    }
    crate::interrupt::check(&a.out)?;
    out_dir.commit()?;
    print!("{}", super::simulate::summary_text(&pair));
    println!();
    println!(
        "wrote {} files to {}: {}",
        written.len(),
        a.out.display(),
        written.join(", ")
    );
    println!("open {}", a.out.join("report.html").display());
    Ok(())
}

/// The formation part of the report: the default scenario with PI-sigma wheels, compared with
/// ideal wheels, every figure and the verdict.
fn formation_section(
    html: &mut HtmlReport,
    run: &tandem_run::RunReport,
    figures: &[tandem_run::Figure],
    ideal: &tandem_run::RunReport,
) {
    html.heading(
        2,
        "Formation (paper sections 2, 4, 5): two robots on PI-sigma wheel loops",
    );
    html.paragraph(&format!(
        "The built-in scenario (`tandem scenario` prints it): two differential-drive robots \
         (wheel radius 35 mm, wheel separation 200 mm, controlled point 100 mm ahead of the axle, \
         12 V motors) whose wheels are the seed plants with PI-sigma controllers, follow the \
         paper's path x = 0.1 t, y = 0.5 sin(0.1 t) as a formation with D = 0.5 m and bearing \
         pi/2, gains K = diag(1, 1, 1, 1). The cascade runs at a 1 ms step: formation law \
         q_ref' = J^+ (p_d' + K e), inverse kinematics, wheel-speed references, digital PI, \
         voltage limit, FOPDT wheel plants with exact delay, robot kinematics. {} s simulated \
         in {:.3} s. The last column of the error table is the same run with ideal wheels \
         (speeds equal their references at once): the difference is what the wheel dynamics \
         cost.",
        run.duration_s, run.compute_time_s
    ));
    tandem_run::html_section(html, run, figures, Some(ideal), "formation/");
}
