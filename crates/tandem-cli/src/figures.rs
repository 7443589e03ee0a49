//! Plots shared by `step`, `region` and `demo`.

use tandem_report::{LinePlot, Marker, Series};
use tandem_tuning::analysis::Analysis;
use tandem_tuning::StabilityRegion;

/// At most this many points per curve in an SVG (responses are sampled much more finely).
const MAX_POINTS: usize = 1500;

fn decimate(t: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    let n = t.len().min(y.len());
    let stride = n.div_ceil(MAX_POINTS).max(1);
    let mut pts: Vec<(f64, f64)> = (0..n).step_by(stride).map(|i| (t[i], y[i])).collect();
    if n > 0 && !(n - 1).is_multiple_of(stride) {
        pts.push((t[n - 1], y[n - 1]));
    }
    pts
}

/// Time axis up to twice the slowest settling (or recovery) time, within the simulated span.
fn horizon(analyses: &[Analysis]) -> Option<(f64, f64)> {
    let t_end = analyses
        .iter()
        .filter_map(|a| a.servo.t.last().copied())
        .fold(0.0, f64::max);
    let slowest = analyses
        .iter()
        .flat_map(|a| {
            [
                a.report.step.and_then(|s| s.settling_time_s),
                a.report.disturbance.and_then(|d| d.recovery_time_s),
            ]
        })
        .flatten()
        .fold(0.0, f64::max);
    (t_end > 0.0).then(|| {
        (
            0.0,
            if slowest > 0.0 {
                t_end.min(2.0 * slowest)
            } else {
                t_end
            },
        )
    })
}

/// Unit reference step responses of every stable design, with the reference.
pub fn step_plot(title: &str, analyses: &[Analysis]) -> LinePlot {
    let mut p = LinePlot::new(title, "time t [s]", "wheel speed y [rad/s]");
    let mut t_end: f64 = 0.0;
    for (i, a) in analyses.iter().enumerate() {
        if a.servo.t.is_empty() {
            continue;
        }
        t_end = t_end.max(*a.servo.t.last().unwrap_or(&0.0));
        p.series
            .push(Series::new(a.report.method.name(), decimate(&a.servo.t, &a.servo.y)).color(i));
    }
    p.series.push(
        Series::new("reference", vec![(0.0, 1.0), (t_end, 1.0)])
            .dashed()
            .color(7),
    );
    p
}

/// Controller outputs for the reference step.
pub fn control_plot(title: &str, analyses: &[Analysis]) -> LinePlot {
    let mut p = LinePlot::new(title, "time t [s]", "controller output u [V]");
    for (i, a) in analyses.iter().enumerate() {
        if !a.servo.t.is_empty() {
            p.series.push(
                Series::new(a.report.method.name(), decimate(&a.servo.t, &a.servo.u)).color(i),
            );
        }
    }
    p.x_range = horizon(analyses);
    p
}

/// Responses to a unit load (input) disturbance step.
pub fn disturbance_plot(title: &str, analyses: &[Analysis]) -> LinePlot {
    let mut p = LinePlot::new(title, "time t [s]", "wheel speed y [rad/s]");
    for (i, a) in analyses.iter().enumerate() {
        if !a.regulator.t.is_empty() {
            p.series.push(
                Series::new(
                    a.report.method.name(),
                    decimate(&a.regulator.t, &a.regulator.y),
                )
                .color(i),
            );
        }
    }
    p.x_range = horizon(analyses);
    p
}

/// Nested σ-stability regions (the paper's Fig. 2) with every design marked.
pub fn region_plot(
    title: &str,
    regions: &[StabilityRegion],
    designs: &[(&str, f64, f64)],
) -> LinePlot {
    let mut p = LinePlot::new(title, "Kp [V/(rad/s)]", "Ki [V/rad]");
    for (i, r) in regions.iter().enumerate() {
        let pts = r.polygon.iter().map(|q| (q[0], q[1])).collect();
        p.series.push(
            Series::new(format!("sigma = {:.2} 1/s", r.sigma), pts)
                .closed()
                .color(i),
        );
    }
    for (i, (name, kp, ki)) in designs.iter().enumerate() {
        p.markers.push(Marker {
            name: (*name).to_string(),
            x: *kp,
            y: *ki,
            color: (i + 6) % 10,
        });
    }
    p
}

/// [`region_plot`] zoomed onto the designs (the inner levels and the markers).
pub fn region_zoom_plot(
    title: &str,
    regions: &[StabilityRegion],
    designs: &[(&str, f64, f64)],
) -> LinePlot {
    let mut p = region_plot(title, regions, designs);
    let (x0, x1) = designs
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), d| (a.min(d.1), b.max(d.1)));
    let (y0, y1) = designs
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), d| (a.min(d.2), b.max(d.2)));
    if x1 >= x0 && y1 >= y0 {
        let (wx, wy) = (
            (x1 - x0).max(1e-3 * x1.abs()),
            (y1 - y0).max(1e-3 * y1.abs()),
        );
        p.x_range = Some((x0 - 0.6 * wx, x1 + 0.6 * wx));
        p.y_range = Some((y0 - 0.6 * wy, y1 + 0.6 * wy));
    }
    p
}

/// Measured vs model output, and the residuals, for an identification.
pub fn fit_plots(
    title: &str,
    data: &tandem_ident::Dataset,
    id: &tandem_ident::Identification,
) -> [LinePlot; 3] {
    let u = &id.units;
    let time = format!("time t [{}]", u.time);
    let mut a = LinePlot::new(
        format!("{title}: measured vs model (fit {:.2} %)", id.fit_percent),
        time.clone(),
        format!("output y [{}]", u.output),
    );
    a.series
        .push(Series::new("measured", decimate(data.t(), data.y())).color(7));
    a.series
        .push(Series::new("model", decimate(data.t(), &id.fitted)).color(1));
    let e: Vec<f64> = data
        .y()
        .iter()
        .zip(&id.fitted)
        .map(|(y, f)| y - f)
        .collect();
    let mut b = LinePlot::new(
        format!("residuals (RMSE {:.3e} {})", id.rmse, u.output),
        time.clone(),
        format!("y - model [{}]", u.output),
    );
    b.series
        .push(Series::new("", decimate(data.t(), &e)).color(0));
    b.size.1 = 300;
    let mut c = LinePlot::new("input".to_string(), time, format!("input u [{}]", u.input));
    c.series
        .push(Series::new("input", decimate(data.t(), data.u())).color(2));
    c.size.1 = 300;
    [a, b, c]
}
