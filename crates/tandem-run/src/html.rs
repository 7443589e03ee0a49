//! `report.html` of a formation run (either kind of law), and the section the demo report
//! reuses.

use tandem_report::HtmlReport;
use tandem_robot::engine::{Check, FormationErrors};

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
    let Some(pair) = s.pair() else {
        fleet_section(html, report, figures, prefix);
        return;
    };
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
    let pick = |e: &FormationErrors| {
        [
            ("x_C [m]", e.xc),
            ("y_C [m]", e.yc),
            ("D [m]", e.distance),
            ("Phi_C [rad]", e.bearing),
        ]
    };
    let ideal_rows = ideal.and_then(|i| i.summary.pair().map(|p| pick(&p.errors)));
    let rows: Vec<Vec<String>> = pick(&pair.errors)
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
        s.verdict.name().to_uppercase(),
        s.min_distance_m,
        pair.collision_distance_m,
        100.0 * s.saturation_fraction,
        100.0 * s.reference_scaled_fraction
    ));
    checks_table(html, &s.checks);
    for f in figures {
        html.figure(&f.svg, &f.caption, Some(&format!("{prefix}{}", f.file)));
    }
}

/// The verdict's checks as a table.
pub fn checks_table(html: &mut HtmlReport, checks: &[Check]) {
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
    let s = &report.summary;
    let title = if s.pair().is_some() {
        "tandem simulate: two-robot formation".to_string()
    } else {
        format!(
            "tandem simulate: {} robots, {} law",
            s.robots.len(),
            s.law.name()
        )
    };
    let mut html = HtmlReport::new(&title);
    html.paragraph(&format!(
        "Scenario: {}. {} s at a {} s step, control period {} s, inner loop {}, formation \
         gains K = diag({}) 1/s, safety filter {}; robots {}. Simulated in {:.3} s. Units: m, s, \
         rad, rad/s, V.",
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
        safety_words(s),
        report.robot_names().join(", "),
        report.compute_time_s
    ));
    html_section(&mut html, report, figures, None, "");
    extra(&mut html);
    html.render()
}

/// The safety filter in words.
#[must_use]
pub fn safety_words(s: &tandem_robot::Summary) -> String {
    s.safety.as_ref().map_or("off".to_string(), |f| {
        format!(
            "on (margin {} m, gamma {} 1/s, deadlock rule {})",
            f.margin_m,
            f.gamma,
            match f.deadlock {
                tandem_robot::safety::Deadlock::None => "none".to_string(),
                tandem_robot::safety::Deadlock::RightHand { gain } =>
                    format!("right-hand, gain {gain}"),
            }
        )
    })
}

/// One table row per robot: name, kind, RMS, max and max-after-settling of `|P − P_d|` \[m\],
/// the percentages of control periods with a limit active and with the filter holding it
/// (each followed by `pct_suffix`), and whether it stalled.
#[must_use]
pub fn robot_rows(s: &tandem_robot::Summary, pct_suffix: &str) -> Vec<Vec<String>> {
    s.robots
        .iter()
        .map(|b| {
            vec![
                b.name.clone(),
                b.kind.name().to_string(),
                format!("{:.3e}", b.rms),
                format!("{:.3e}", b.max_abs),
                format!("{:.3e}", b.max_abs_after_settling),
                format!("{:.2}{pct_suffix}", 100.0 * b.limits_fraction),
                format!("{:.2}{pct_suffix}", 100.0 * b.filter_fraction),
                if b.stalled { "STALLED" } else { "no" }.to_string(),
            ]
        })
        .collect()
}

/// The N-robot laws' section: designs, robots, verdict, the filter's record, figures.
fn fleet_section(html: &mut HtmlReport, report: &RunReport, figures: &[Figure], prefix: &str) {
    let s = &report.summary;
    html.table(
        &[
            "actuator",
            "design plant",
            "tuning",
            "Kp",
            "Ki",
            "sigma* [1/s]",
        ],
        &design_rows(report, true),
    );
    let rows = robot_rows(s, " %");
    let after = format!("max after {} s [m]", s.settling_time_s);
    html.table(
        &[
            "robot",
            "kind",
            "RMS |P - P_d| [m]",
            "max [m]",
            after.as_str(),
            "limits active",
            "held by the filter",
            "stalled",
        ],
        &rows,
    );
    html.paragraph(&format!(
        "Verdict: {}. Closest bodies {} and {}: {:.3} m between centres, clearance {:.3} m; \
         safety filter {}, active in {:.2} % of the control periods{}.",
        s.verdict.name().to_uppercase(),
        s.closest_pair[0],
        s.closest_pair[1],
        s.min_distance_m,
        s.min_clearance_m,
        safety_words(s),
        100.0 * s.safety_active_fraction,
        s.safety.as_ref().map_or(String::new(), |f| format!(
            " (QP: {} inactive, {} solved, {} unconverged, {} infeasible periods)",
            f.qp.inactive, f.qp.solved, f.qp.unconverged, f.qp.infeasible
        ))
    ));
    checks_table(html, &s.checks);
    for f in figures {
        html.figure(&f.svg, &f.caption, Some(&format!("{prefix}{}", f.file)));
    }
}
