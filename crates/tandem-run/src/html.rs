//! `report.html` of a formation run, and the section the demo report reuses.

use tandem_report::HtmlReport;
use tandem_robot::Summary;

use crate::figures::Figure;
use crate::report::{inner_loop_words, RunReport};

/// One row per wheel: name, (design plant,) tuning, Kp, Ki, σ*.
#[must_use]
pub fn design_rows(report: &RunReport, with_plant: bool) -> Vec<Vec<String>> {
    report
        .wheel_designs
        .iter()
        .map(|d| {
            let mut r = vec![format!("{} {}", d.robot, d.wheel)];
            if with_plant {
                r.push(format!(
                    "k = {}, h = {} s, T = {} s",
                    d.plant.k(),
                    d.plant.h(),
                    d.plant.t()
                ));
            }
            r.extend([
                d.method.to_string(),
                format!("{:.4}", d.kp),
                format!("{:.4}", d.ki),
                d.sigma_star.map_or("-".into(), |x| format!("{x:.3}")),
            ]);
            r
        })
        .collect()
}

/// The run's tables, verdict and figures; `ideal`, when given, adds a column with the same
/// run on ideal wheels; figure links get `prefix`.
pub fn html_section(
    html: &mut HtmlReport,
    report: &RunReport,
    figures: &[Figure],
    ideal: Option<&RunReport>,
    prefix: &str,
) {
    let s = &report.summary;
    html.table(
        &[
            "wheel",
            "design plant",
            "tuning",
            "Kp",
            "Ki",
            "sigma* [1/s]",
        ],
        &design_rows(report, true),
    );
    let pick = |o: &Summary| {
        [
            ("x_C [m]", o.errors.xc),
            ("y_C [m]", o.errors.yc),
            ("D [m]", o.errors.distance),
            ("Phi_C [rad]", o.errors.bearing),
        ]
    };
    let ideal_rows = ideal.map(|i| pick(&i.summary));
    let rows: Vec<Vec<String>> = pick(s)
        .iter()
        .enumerate()
        .map(|(k, (n, p))| {
            let mut r = vec![
                (*n).to_string(),
                format!("{:.3e}", p.rms),
                format!("{:.3e}", p.max_abs),
                format!("{:.3e}", p.rms_after_settling),
                format!("{:.3e}", p.max_abs_after_settling),
            ];
            if let Some(ir) = &ideal_rows {
                r.push(format!("{:.3e}", ir[k].1.max_abs_after_settling));
            }
            r
        })
        .collect();
    let rms_after = format!("RMS after {} s", s.settling_time_s);
    let after = format!("max |e| after {} s", s.settling_time_s);
    let after_ideal = format!("ideal wheels: max |e| after {} s", s.settling_time_s);
    let mut header = vec![
        "error",
        "RMS",
        "max |e|",
        rms_after.as_str(),
        after.as_str(),
    ];
    if ideal.is_some() {
        header.push(after_ideal.as_str());
    }
    html.table(&header, &rows);
    html.paragraph(&format!(
        "Verdict: {}. Minimum distance between the robot bodies {:.3} m (collision below {:.3} m); \
         wheel voltages saturated in {:.2} % of the control periods, references scaled in {:.2} %.",
        s.verdict.to_uppercase(),
        s.min_distance_m,
        s.collision_distance_m,
        100.0 * s.saturation_fraction,
        100.0 * s.reference_scaled_fraction
    ));
    checks_table(html, &s.checks);
    for f in figures {
        html.figure(&f.svg, &f.caption, Some(&format!("{prefix}{}", f.file)));
    }
}

/// The verdict's checks as a table.
pub fn checks_table(html: &mut HtmlReport, checks: &[tandem_robot::cascade::Check]) {
    let rows: Vec<Vec<String>> = checks
        .iter()
        .map(|c| {
            vec![
                c.name.clone(),
                format!("{:.4e}", c.value),
                format!("{:.4e}", c.limit),
                if c.pass { "pass" } else { "FAIL" }.to_string(),
            ]
        })
        .collect();
    html.table(&["check", "value", "limit", "result"], &rows);
}

/// `report.html` of a `simulate` run: what was run, then [`html_section`].
#[must_use]
pub fn report_html(report: &RunReport, figures: &[Figure]) -> String {
    report_html_with(report, figures, |_| {})
}

/// [`report_html`] with `extra` sections appended (e.g. a Monte Carlo study).
pub fn report_html_with(
    report: &RunReport,
    figures: &[Figure],
    extra: impl FnOnce(&mut HtmlReport),
) -> String {
    let mut html = HtmlReport::new("tandem simulate: two-robot formation");
    html.paragraph(&format!(
        "Scenario: {}. {} s at a {} s step, control period {} s, inner loop {}, formation \
         gains K = diag({}) 1/s; robots {}. Simulated in {:.3} s. Units: m, s, rad, rad/s, V.",
        report.scenario,
        report.duration_s,
        report.step_s,
        report.control_period_s,
        inner_loop_words(report.inner_loop),
        report
            .formation_gains
            .iter()
            .map(|k| k.to_string())
            .collect::<Vec<_>>()
            .join(", "),
        report.robots.join(" and "),
        report.compute_time_s
    ));
    html_section(&mut html, report, figures, None, "");
    extra(&mut html);
    html.render()
}
