//! Fleet runs (shapes, car-like robots, the safety filter): the typed report, the CSV sink,
//! a bounded decimated copy of the rows, the figures and `report.html`.

use std::io::Write;
use std::time::{Duration, Instant};

use serde::Serialize;
use tandem_report::{
    animation_svg, line_plot_svg, Animation, Body, HtmlReport, LinePlot, Marker, ReportError,
    Series, Track,
};
use tandem_robot::cascade::fleet::{
    simulate_fleet, FleetConfig, FleetRobotSample, FleetSample, FleetSink, FleetSummary,
    ValidFleet, VehicleSetup,
};
use tandem_robot::safety::SafetyFilter;
use tandem_robot::{InnerLoop, RobotError};
use tandem_scenario::WheelDesign;

use crate::figures::Figure;
use crate::report::inner_loop_words;
use crate::RunError;

/// `summary.json` of a fleet run: the [`FleetSummary`] (flattened: `robots[i].{rms,
/// max_abs_after_settling}`, `min_distance_m`, `closest_pair`, `collision`,
/// `safety_active_fraction`, `checks`, `verdict`, ...) and what was run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FleetReport {
    /// What the run measured, and the verdict.
    #[serde(flatten)]
    pub summary: FleetSummary,
    /// Where the scenario came from.
    pub scenario: String,
    /// Actuator model.
    pub inner_loop: InnerLoop,
    /// Simulated time \[s\].
    pub duration_s: f64,
    /// Integration step \[s\].
    pub step_s: f64,
    /// Control period \[s\].
    pub control_period_s: f64,
    /// Period of the recorded rows \[s\].
    pub sample_period_s: f64,
    /// Rows recorded.
    pub rows: usize,
    /// Diagonal of K \[1/s\].
    pub formation_gains: Vec<f64>,
    /// The safety filter, when enabled.
    pub safety: Option<SafetyFilter>,
    /// Each actuator's PI design.
    pub wheel_designs: Vec<WheelDesign>,
    /// Wall time of the simulation without the sinks \[s\].
    pub compute_time_s: f64,
    /// Wall time in the sinks \[s\].
    pub sink_time_s: f64,
}

struct Timed<'a, S: ?Sized> {
    inner: &'a mut S,
    spent: Duration,
}

impl<S: FleetSink + ?Sized> FleetSink for Timed<'_, S> {
    fn record(&mut self, s: &FleetSample<'_>) -> Result<(), RobotError> {
        let t0 = Instant::now();
        let r = self.inner.record(s);
        self.spent += t0.elapsed();
        r
    }
}

/// Simulate a validated fleet, streaming every row to `sink`.
pub fn run_fleet(
    valid: &ValidFleet,
    designs: &[WheelDesign],
    source: &str,
    sink: &mut (impl FleetSink + ?Sized),
    progress: impl FnMut(f64),
) -> Result<FleetReport, RunError> {
    let cfg = valid.config();
    let mut timed = Timed {
        inner: sink,
        spent: Duration::ZERO,
    };
    let start = Instant::now();
    let summary = simulate_fleet(valid, &mut timed, progress)?;
    let total = start.elapsed();
    Ok(FleetReport {
        summary,
        scenario: source.to_string(),
        inner_loop: cfg.inner_loop,
        duration_s: cfg.duration,
        step_s: cfg.step,
        control_period_s: cfg.control_period,
        sample_period_s: cfg.sample_period,
        rows: valid.rows(),
        formation_gains: cfg.law.gains(),
        safety: cfg.safety,
        wheel_designs: designs.to_vec(),
        compute_time_s: total.saturating_sub(timed.spent).as_secs_f64(),
        sink_time_s: timed.spent.as_secs_f64(),
    })
}

/// The actuator columns of a robot kind, after `x, y, phi, v, w, x_d, y_d`.
fn actuator_columns(v: &VehicleSetup) -> [&'static str; 6] {
    match v {
        VehicleSetup::Differential(_) => ["wr_ref", "wl_ref", "wr", "wl", "ur", "ul"],
        VehicleSetup::Ackermann(_) => ["wd_ref", "delta_ref", "wd", "delta", "ud", "us"],
    }
}

/// The columns of a fleet's `timeseries.csv`: `t, xc, yc, xc_d, yc_d` (the centroid), then
/// per robot `i = 1..N`: `x_i, y_i, phi_i, v_i, w_i, x_i_d, y_i_d`, its actuator columns
/// (`wr_ref, wl_ref, wr, wl, ur, ul` for a differential robot, `wd_ref, delta_ref, wd, delta,
/// ud, us` for a car: drive speed, steering angle, voltages) and `saturated_i`.
#[must_use]
pub fn fleet_header(cfg: &FleetConfig) -> Vec<String> {
    let mut h: Vec<String> = ["t", "xc", "yc", "xc_d", "yc_d"]
        .iter()
        .map(|s| (*s).to_string())
        .collect();
    for (i, v) in cfg.robots.iter().enumerate() {
        let i = i + 1;
        for c in ["x", "y", "phi", "v", "w"] {
            h.push(format!("{c}_{i}"));
        }
        h.push(format!("x_{i}_d"));
        h.push(format!("y_{i}_d"));
        for c in actuator_columns(v) {
            h.push(format!("{c}_{i}"));
        }
        h.push(format!("saturated_{i}"));
    }
    h
}

#[derive(Serialize)]
struct RobotRow {
    x: f64,
    y: f64,
    phi: f64,
    v: f64,
    w: f64,
    x_d: f64,
    y_d: f64,
    refs: [f64; 2],
    outputs: [f64; 2],
    inputs: [f64; 2],
    saturated: u8,
}

/// Writes each fleet row through `csv::Writer::serialize`, header first.
#[derive(Debug)]
pub struct FleetCsvSink<W: Write> {
    w: csv::Writer<W>,
    header: Option<Vec<String>>,
    row: Vec<f64>,
}

impl<W: Write> FleetCsvSink<W> {
    /// A sink for `cfg`'s columns writing to `out`.
    pub fn new(out: W, cfg: &FleetConfig) -> Self {
        Self {
            w: csv::WriterBuilder::new()
                .has_headers(false)
                .from_writer(out),
            header: Some(fleet_header(cfg)),
            row: Vec::new(),
        }
    }

    /// Flush and return the writer.
    pub fn finish(self) -> Result<W, RobotError> {
        self.w
            .into_inner()
            .map_err(|e| RobotError::Sink(e.error().to_string()))
    }
}

impl<W: Write> FleetSink for FleetCsvSink<W> {
    fn record(&mut self, s: &FleetSample<'_>) -> Result<(), RobotError> {
        let sink = |e: csv::Error| RobotError::Sink(e.to_string());
        if let Some(h) = self.header.take() {
            self.w.write_record(h).map_err(sink)?;
        }
        self.row.clear();
        self.row.extend([
            s.t,
            s.centroid[0],
            s.centroid[1],
            s.centroid_d[0],
            s.centroid_d[1],
        ]);
        let robots: Vec<RobotRow> = s
            .robots
            .iter()
            .map(|r| RobotRow {
                x: r.x,
                y: r.y,
                phi: r.phi,
                v: r.v,
                w: r.w,
                x_d: r.x_d,
                y_d: r.y_d,
                refs: r.refs,
                outputs: r.outputs,
                inputs: r.inputs,
                saturated: u8::from(r.saturated),
            })
            .collect();
        self.w.serialize((&self.row, robots)).map_err(sink)
    }
}

/// An owned fleet row.
#[derive(Debug, Clone, PartialEq)]
pub struct FleetRow {
    /// Time \[s\].
    pub t: f64,
    /// Centroid \[m\].
    pub centroid: [f64; 2],
    /// Desired centroid \[m\].
    pub centroid_d: [f64; 2],
    /// The robots.
    pub robots: Vec<FleetRobotSample>,
}

/// At most `capacity` evenly spaced rows of a fleet run plus the last (a
/// [`crate::sinks::Thinned`] of rows).
#[derive(Debug, Clone)]
pub struct FleetDecimated(crate::sinks::Thinned<FleetRow>);

impl FleetDecimated {
    /// A buffer of at most `capacity` (at least 2) rows.
    #[must_use]
    pub fn new(capacity: usize) -> Self {
        Self(crate::sinks::Thinned::new(capacity))
    }

    /// The kept rows in time order, ending with the last.
    #[must_use]
    pub fn into_rows(self) -> Vec<FleetRow> {
        self.0.into_items()
    }
}

impl FleetSink for FleetDecimated {
    fn record(&mut self, s: &FleetSample<'_>) -> Result<(), RobotError> {
        self.0.push(|| FleetRow {
            t: s.t,
            centroid: s.centroid,
            centroid_d: s.centroid_d,
            robots: s.robots.to_vec(),
        });
        Ok(())
    }
}

/// Two fleet sinks in turn.
pub struct FleetTee<'a, A: ?Sized, B: ?Sized>(pub &'a mut A, pub &'a mut B);

impl<A: FleetSink + ?Sized, B: FleetSink + ?Sized> FleetSink for FleetTee<'_, A, B> {
    fn record(&mut self, s: &FleetSample<'_>) -> Result<(), RobotError> {
        self.0.record(s)?;
        self.1.record(s)
    }
}

fn thin<T: Clone>(v: &[T], max: usize) -> Vec<T> {
    let stride = v.len().div_ceil(max).max(1);
    let mut out: Vec<T> = v.iter().step_by(stride).cloned().collect();
    if let Some(l) = v.last() {
        if !(v.len() - 1).is_multiple_of(stride) {
            out.push(l.clone());
        }
    }
    out
}

/// The figures of a fleet run: paths, per-robot errors, the closest distance, the animation.
pub fn fleet_figures(cfg: &FleetConfig, rows: &[FleetRow]) -> Result<Vec<Figure>, ReportError> {
    let rows = thin(rows, 1500);
    let mut figs = Vec::new();
    let mut paths = LinePlot::new("Paths in the plane", "x [m]", "y [m]");
    paths.equal_aspect = true;
    paths.series.push(
        Series::new(
            "desired centroid",
            rows.iter()
                .map(|r| (r.centroid_d[0], r.centroid_d[1]))
                .collect(),
        )
        .dashed()
        .color(7),
    );
    for (i, v) in cfg.robots.iter().enumerate() {
        paths.series.push(
            Series::new(
                format!("{} (P)", v.name()),
                rows.iter()
                    .map(|r| (r.robots[i].x, r.robots[i].y))
                    .collect(),
            )
            .color(i),
        );
        if let Some(first) = rows.first() {
            paths.markers.push(Marker {
                name: format!("{} start", v.name()),
                x: first.robots[i].x,
                y: first.robots[i].y,
                color: i,
            });
        }
    }
    figs.push(Figure {
        file: "paths.svg".into(),
        caption: "Paths of every robot's point P and the desired centroid.".into(),
        svg: line_plot_svg(&paths)?,
    });
    let mut err = LinePlot::new(
        "Tracking error of each robot",
        "time t [s]",
        "|P_i - P_i,d| [m]",
    );
    for (i, v) in cfg.robots.iter().enumerate() {
        err.series.push(
            Series::new(
                v.name(),
                rows.iter()
                    .map(|r| {
                        let b = &r.robots[i];
                        (r.t, (b.x - b.x_d).hypot(b.y - b.y_d))
                    })
                    .collect(),
            )
            .color(i),
        );
    }
    figs.push(Figure {
        file: "errors.svg".into(),
        caption: "Distance of each robot's point P from its place in the formation.".into(),
        svg: line_plot_svg(&err)?,
    });
    let center = |i: usize, b: &FleetRobotSample| {
        let back = cfg.robots[i].body_behind_point();
        (b.x - back * b.phi.cos(), b.y - back * b.phi.sin())
    };
    let mut dist = LinePlot::new(
        "Smallest clearance between bodies",
        "time t [s]",
        "clearance [m]",
    );
    dist.series.push(
        Series::new(
            "min over pairs of (distance - sum of radii)",
            rows.iter()
                .map(|r| {
                    let mut m = f64::INFINITY;
                    for i in 0..cfg.robots.len() {
                        for j in i + 1..cfg.robots.len() {
                            let (a, b) = (center(i, &r.robots[i]), center(j, &r.robots[j]));
                            m = m.min(
                                (a.0 - b.0).hypot(a.1 - b.1)
                                    - cfg.robots[i].radius()
                                    - cfg.robots[j].radius(),
                            );
                        }
                    }
                    (r.t, m)
                })
                .collect(),
        )
        .color(0),
    );
    if let (Some(a), Some(b)) = (rows.first(), rows.last()) {
        dist.series.push(
            Series::new("collision", vec![(a.t, 0.0), (b.t, 0.0)])
                .dashed()
                .color(1),
        );
    }
    figs.push(Figure {
        file: "distance.svg".into(),
        caption: "The smallest clearance between two bodies: below 0 is a collision.".into(),
        svg: line_plot_svg(&dist)?,
    });
    let frames = thin(&rows, 400);
    let anim = Animation {
        title: "The fleet moving (bodies at their centres)".into(),
        paths: std::iter::once(Track {
            name: "desired centroid".into(),
            points: rows
                .iter()
                .map(|r| (r.centroid_d[0], r.centroid_d[1]))
                .collect(),
            dashed: true,
            color: 7,
        })
        .chain(cfg.robots.iter().enumerate().map(|(i, v)| {
            Track {
                name: format!("{} (P)", v.name()),
                points: rows
                    .iter()
                    .map(|r| (r.robots[i].x, r.robots[i].y))
                    .collect(),
                dashed: false,
                color: i,
            }
        }))
        .collect(),
        bodies: cfg
            .robots
            .iter()
            .enumerate()
            .map(|(i, v)| Body {
                name: v.name().to_string(),
                frames: frames
                    .iter()
                    .map(|r| {
                        let (x, y) = center(i, &r.robots[i]);
                        (x, y, r.robots[i].phi)
                    })
                    .collect(),
                radius: v.radius(),
                color: i,
            })
            .collect(),
        play_seconds: 20.0,
        sim_seconds: cfg.duration,
    };
    figs.push(Figure {
        file: "animation.svg".into(),
        caption: "Animation of every robot along its path (opens in a browser, loops).".into(),
        svg: animation_svg(&anim, 900, 560)?,
    });
    Ok(figs)
}

/// One table row per robot: name, kind, RMS, max and max-after-settling of `|P − P_d|` \[m\],
/// and the percentage of control periods with a limit active (followed by `pct_suffix`).
#[must_use]
pub fn robot_rows(s: &FleetSummary, pct_suffix: &str) -> Vec<Vec<String>> {
    s.robots
        .iter()
        .map(|b| {
            vec![
                b.name.clone(),
                b.kind.to_string(),
                format!("{:.3e}", b.rms),
                format!("{:.3e}", b.max_abs),
                format!("{:.3e}", b.max_abs_after_settling),
                format!("{:.2}{pct_suffix}", 100.0 * b.saturation_fraction),
            ]
        })
        .collect()
}

/// `report.html` of a fleet run.
#[must_use]
pub fn fleet_report_html(r: &FleetReport, figures: &[Figure]) -> String {
    fleet_report_html_with(r, figures, |_| {})
}

/// [`fleet_report_html`] with `extra` sections appended.
pub fn fleet_report_html_with(
    r: &FleetReport,
    figures: &[Figure],
    extra: impl FnOnce(&mut HtmlReport),
) -> String {
    let s = &r.summary;
    let mut html = HtmlReport::new(&format!(
        "tandem simulate: {} robots, {} formation",
        s.robots.len(),
        s.formation
    ));
    html.paragraph(&format!(
        "Scenario: {}. {} s at a {} s step, control period {} s, inner loop {}, safety filter \
         {}. Simulated in {:.3} s. Units: m, s, rad, rad/s, V.",
        r.scenario,
        r.duration_s,
        r.step_s,
        r.control_period_s,
        inner_loop_words(r.inner_loop),
        r.safety.map_or("off".to_string(), |f| format!(
            "on (margin {} m, gamma {} 1/s)",
            f.margin(),
            f.gamma()
        )),
        r.compute_time_s
    ));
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
        ],
        &rows,
    );
    html.paragraph(&format!(
        "Verdict: {}. Closest bodies {} and {}: {:.3} m between centres, clearance {:.3} m; \
         safety filter active in {:.2} % of the control periods.",
        s.verdict.to_uppercase(),
        s.closest_pair[0],
        s.closest_pair[1],
        s.min_distance_m,
        s.min_clearance_m,
        100.0 * s.safety_active_fraction
    ));
    crate::html::checks_table(&mut html, &s.checks);
    for f in figures {
        html.figure(&f.svg, &f.caption, Some(&f.file));
    }
    extra(&mut html);
    html.render()
}
