//! Plots of a formation run: paths, errors (the paper's Fig. 6), wheel speeds, voltages,
//! distances with the collision limit, and the animated SVG.

use serde::Serialize;
use tandem_report::{
    animation_svg, line_plot_svg, stacked_svg, Animation, Body, LinePlot, Marker, ReportError,
    Series, Track,
};
use tandem_robot::cascade::Sample;
use tandem_robot::CascadeConfig;

type Result<T> = std::result::Result<T, ReportError>;

/// An SVG figure and the file it goes to.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Figure {
    /// File name.
    pub file: String,
    /// What it shows.
    pub caption: String,
    /// SVG text.
    pub svg: String,
}

const MAX_POINTS: usize = 1500;

fn series(s: &[Sample], f: impl Fn(&Sample) -> (f64, f64)) -> Vec<(f64, f64)> {
    let stride = s.len().div_ceil(MAX_POINTS).max(1);
    let mut v: Vec<(f64, f64)> = s.iter().step_by(stride).map(&f).collect();
    if let Some(last) = s.last() {
        if !(s.len() - 1).is_multiple_of(stride) {
            v.push(f(last));
        }
    }
    v
}

/// Distance between the two bodies' centres (axle midpoints) of a sample.
fn body_distance(cfg: &CascadeConfig, s: &Sample) -> f64 {
    let c = |i: usize| {
        let a = cfg.robots[i].drive.point_offset();
        let r = &s.robots[i];
        (r.x - a * r.phi.cos(), r.y - a * r.phi.sin())
    };
    let (p, q) = (c(0), c(1));
    (p.0 - q.0).hypot(p.1 - q.1)
}

/// Every figure of a run, from its (decimated) samples.
pub fn figures(cfg: &CascadeConfig, s: &[Sample]) -> Result<Vec<Figure>> {
    let n1 = &cfg.robots[0].name;
    let n2 = &cfg.robots[1].name;
    let mut figs = Vec::new();

    let mut paths = LinePlot::new("Paths in the plane", "x [m]", "y [m]");
    paths.equal_aspect = true;
    paths.series.push(
        Series::new(
            "desired centre",
            series(s, |r| (r.desired.xc, r.desired.yc)),
        )
        .dashed()
        .color(7),
    );
    paths
        .series
        .push(Series::new("centre", series(s, |r| (r.actual.xc, r.actual.yc))).color(2));
    paths.series.push(
        Series::new(
            format!("{n1} (point P)"),
            series(s, |r| (r.robots[0].x, r.robots[0].y)),
        )
        .color(0),
    );
    paths.series.push(
        Series::new(
            format!("{n2} (point P)"),
            series(s, |r| (r.robots[1].x, r.robots[1].y)),
        )
        .color(1),
    );
    if let Some(first) = s.first() {
        for (i, name) in [n1, n2].iter().enumerate() {
            paths.markers.push(Marker {
                name: format!("{name} start"),
                x: first.robots[i].x,
                y: first.robots[i].y,
                color: i,
            });
        }
    }
    figs.push(Figure {
        file: "paths.svg".into(),
        caption: "Paths of the two controlled points, the formation centre and the desired centre."
            .into(),
        svg: line_plot_svg(&paths)?,
    });

    let err_plot = |title: &str, unit: &str, idx: usize, color: usize| {
        let mut p = LinePlot::new(title, "time t [s]", unit);
        p.series
            .push(Series::new(title, series(s, |r| (r.t, r.error[idx]))).color(color));
        p.size = (900, 260);
        p
    };
    figs.push(Figure {
        file: "errors.svg".into(),
        caption: "Formation errors e = p_d − p versus time (the paper's Fig. 6).".into(),
        svg: stacked_svg(&[
            err_plot("error of x_C", "e_xc [m]", 0, 0),
            err_plot("error of y_C", "e_yc [m]", 1, 1),
            err_plot("error of D", "e_D [m]", 2, 2),
            err_plot("error of Phi_C", "e_Phi [rad]", 3, 3),
        ])?,
    });

    let wheel_plot = |i: usize, name: &str| {
        let mut p = LinePlot::new(
            format!("{name}: wheel speeds"),
            "time t [s]",
            "wheel speed [rad/s]",
        );
        p.series.push(
            Series::new("right reference", series(s, |r| (r.t, r.robots[i].wr_ref)))
                .dashed()
                .color(0),
        );
        p.series
            .push(Series::new("right", series(s, |r| (r.t, r.robots[i].wr))).color(0));
        p.series.push(
            Series::new("left reference", series(s, |r| (r.t, r.robots[i].wl_ref)))
                .dashed()
                .color(1),
        );
        p.series
            .push(Series::new("left", series(s, |r| (r.t, r.robots[i].wl))).color(1));
        p.size = (900, 340);
        p
    };
    let zoom = |i: usize, name: &str| {
        let mut p = wheel_plot(i, name);
        p.title = format!("{name}: wheel speeds, first 2 s");
        let early: Vec<Sample> = s.iter().filter(|r| r.t <= 2.0).copied().collect();
        for (series_i, f) in [
            (
                0usize,
                (|b: &tandem_robot::cascade::RobotSample| b.wr_ref) as fn(&_) -> f64,
            ),
            (1, |b| b.wr),
            (2, |b| b.wl_ref),
            (3, |b| b.wl),
        ] {
            p.series[series_i].points = early.iter().map(|r| (r.t, f(&r.robots[i]))).collect();
        }
        p
    };
    figs.push(Figure {
        file: "wheels_start.svg".into(),
        caption: "The first 2 s of the wheel speeds: the PI-sigma loops follow the references \
                  the formation law sends while the initial errors are removed."
            .into(),
        svg: stacked_svg(&[zoom(0, n1), zoom(1, n2)])?,
    });
    figs.push(Figure {
        file: "wheels.svg".into(),
        caption: "Wheel speeds: references from the formation law (dashed) and actual speeds."
            .into(),
        svg: stacked_svg(&[wheel_plot(0, n1), wheel_plot(1, n2)])?,
    });

    let volt_plot = |i: usize, name: &str| {
        let lim = cfg.robots[i].voltage_limit;
        let mut p = LinePlot::new(
            format!("{name}: motor voltages"),
            "time t [s]",
            "voltage [V]",
        );
        p.series
            .push(Series::new("right", series(s, |r| (r.t, r.robots[i].ur))).color(0));
        p.series
            .push(Series::new("left", series(s, |r| (r.t, r.robots[i].ul))).color(1));
        if let (Some(a), Some(b)) = (s.first(), s.last()) {
            p.series.push(
                Series::new(format!("limit +-{lim} V"), vec![(a.t, lim), (b.t, lim)])
                    .dashed()
                    .color(7),
            );
            p.series.push(
                Series::new("", vec![(a.t, -lim), (b.t, -lim)])
                    .dashed()
                    .color(7),
            );
        }
        p.size = (900, 300);
        p
    };
    figs.push(Figure {
        file: "voltages.svg".into(),
        caption: "Motor voltages with the saturation limits.".into(),
        svg: stacked_svg(&[volt_plot(0, n1), volt_plot(1, n2)])?,
    });

    let limit = cfg.robots[0].radius + cfg.robots[1].radius;
    let mut dist = LinePlot::new("Inter-robot distance", "time t [s]", "distance [m]");
    dist.series.push(
        Series::new(
            "bodies (axle midpoints)",
            series(s, |r| (r.t, body_distance(cfg, r))),
        )
        .color(0),
    );
    dist.series
        .push(Series::new("points P (D)", series(s, |r| (r.t, r.actual.distance))).color(2));
    dist.series.push(
        Series::new("desired D", series(s, |r| (r.t, r.desired.distance)))
            .dashed()
            .color(7),
    );
    if let (Some(a), Some(b)) = (s.first(), s.last()) {
        dist.series.push(
            Series::new(
                format!("collision limit {limit:.3} m"),
                vec![(a.t, limit), (b.t, limit)],
            )
            .dashed()
            .color(1),
        );
    }
    figs.push(Figure {
        file: "distance.svg".into(),
        caption: "Distance between the robots with the collision limit (sum of the body radii)."
            .into(),
        svg: line_plot_svg(&dist)?,
    });

    let frames = 400usize;
    let stride = s.len().div_ceil(frames).max(1);
    let body = |i: usize| Body {
        name: cfg.robots[i].name.clone(),
        frames: s
            .iter()
            .step_by(stride)
            .map(|r| {
                let a = cfg.robots[i].drive.point_offset();
                let b = &r.robots[i];
                (b.x - a * b.phi.cos(), b.y - a * b.phi.sin(), b.phi)
            })
            .collect(),
        radius: cfg.robots[i].radius,
        color: i,
    };
    let anim = Animation {
        title: "The formation moving (bodies at their axle midpoints)".into(),
        paths: vec![
            Track {
                name: "desired centre".into(),
                points: series(s, |r| (r.desired.xc, r.desired.yc)),
                dashed: true,
                color: 5,
            },
            Track {
                name: format!("{n1} (point P)"),
                points: series(s, |r| (r.robots[0].x, r.robots[0].y)),
                dashed: false,
                color: 0,
            },
            Track {
                name: format!("{n2} (point P)"),
                points: series(s, |r| (r.robots[1].x, r.robots[1].y)),
                dashed: false,
                color: 1,
            },
        ],
        bodies: vec![body(0), body(1)],
        play_seconds: 20.0,
        sim_seconds: cfg.duration,
    };
    figs.push(Figure {
        file: "animation.svg".into(),
        caption: "Animation of the two robots along their paths (opens in a browser, loops)."
            .into(),
        svg: animation_svg(&anim, 900, 560)?,
    });
    Ok(figs)
}
