//! Plots of a formation run. The pair: paths, errors (the paper's Fig. 6), wheel speeds,
//! voltages, distances with the collision limit, and the animated SVG. The N-robot laws:
//! paths, each robot's tracking error, the smallest clearance, and the animation.

use serde::{Deserialize, Serialize};
use tandem_report::{
    animation_svg, line_plot_svg, stacked_svg, Animation, Body, LinePlot, Marker, ReportError,
    Series, Track,
};
use tandem_robot::engine::{OwnedSample as Sample, RobotSample};
use tandem_robot::{FormationConfig, Law};

type Result<T> = std::result::Result<T, ReportError>;

/// An SVG figure and the file it goes to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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

/// How far the body centre lies behind the point P, along the heading \[m\].
fn behind(cfg: &FormationConfig, i: usize) -> f64 {
    let k = cfg.robots[i].kinematics(cfg.control_period);
    k.point_offset() - k.body_offset()
}

/// The body centre of robot `i` in a row.
fn center(cfg: &FormationConfig, i: usize, b: &RobotSample) -> (f64, f64) {
    let back = behind(cfg, i);
    (b.x - back * b.phi.cos(), b.y - back * b.phi.sin())
}

/// Distance between the two bodies' centres (axle midpoints) of a sample.
fn body_distance(cfg: &FormationConfig, s: &Sample) -> f64 {
    let (p, q) = (center(cfg, 0, &s.robots[0]), center(cfg, 1, &s.robots[1]));
    (p.0 - q.0).hypot(p.1 - q.1)
}

fn pd(s: &Sample) -> tandem_robot::FormationState {
    s.pair.map_or(
        tandem_robot::FormationState {
            xc: s.centroid_d[0],
            yc: s.centroid_d[1],
            distance: 0.0,
            bearing: 0.0,
        },
        |p| p.desired,
    )
}

fn pa(s: &Sample) -> tandem_robot::FormationState {
    s.pair.map_or(
        tandem_robot::FormationState {
            xc: s.centroid[0],
            yc: s.centroid[1],
            distance: 0.0,
            bearing: 0.0,
        },
        |p| p.actual,
    )
}

fn pe(s: &Sample) -> [f64; 4] {
    s.pair.map_or([0.0; 4], |p| p.error)
}

/// Every figure of a run, from its (decimated) samples: the pair's or the N-robot laws'.
pub fn figures(cfg: &FormationConfig, s: &[Sample]) -> Result<Vec<Figure>> {
    match cfg.law {
        Law::Pair { .. } => pair_figures(cfg, s),
        _ => fleet_figures(cfg, s),
    }
}

/// The pair's figures.
fn pair_figures(cfg: &FormationConfig, s: &[Sample]) -> Result<Vec<Figure>> {
    let n1 = cfg.robots[0].name();
    let n2 = cfg.robots[1].name();
    let mut figs = Vec::new();

    let mut paths = LinePlot::new("Paths in the plane", "x [m]", "y [m]");
    paths.equal_aspect = true;
    paths.series.push(
        Series::new("desired centre", series(s, |r| (pd(r).xc, pd(r).yc)))
            .dashed()
            .color(7),
    );
    paths
        .series
        .push(Series::new("centre", series(s, |r| (pa(r).xc, pa(r).yc))).color(2));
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
            .push(Series::new(title, series(s, |r| (r.t, pe(r)[idx]))).color(color));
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
            Series::new("right reference", series(s, |r| (r.t, r.robots[i].refs[0])))
                .dashed()
                .color(0),
        );
        p.series
            .push(Series::new("right", series(s, |r| (r.t, r.robots[i].outputs[0]))).color(0));
        p.series.push(
            Series::new("left reference", series(s, |r| (r.t, r.robots[i].refs[1])))
                .dashed()
                .color(1),
        );
        p.series
            .push(Series::new("left", series(s, |r| (r.t, r.robots[i].outputs[1]))).color(1));
        p.size = (900, 340);
        p
    };
    let zoom = |i: usize, name: &str| {
        let mut p = wheel_plot(i, name);
        p.title = format!("{name}: wheel speeds, first 2 s");
        let early: Vec<&Sample> = s.iter().filter(|r| r.t <= 2.0).collect();
        for (series_i, f) in [
            (0usize, (|b: &RobotSample| b.refs[0]) as fn(&_) -> f64),
            (1, |b| b.outputs[0]),
            (2, |b| b.refs[1]),
            (3, |b| b.outputs[1]),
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
        let lim = cfg.robots[i].voltage_limit();
        let mut p = LinePlot::new(
            format!("{name}: motor voltages"),
            "time t [s]",
            "voltage [V]",
        );
        p.series
            .push(Series::new("right", series(s, |r| (r.t, r.robots[i].inputs[0]))).color(0));
        p.series
            .push(Series::new("left", series(s, |r| (r.t, r.robots[i].inputs[1]))).color(1));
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

    let limit = cfg.robots[0].radius() + cfg.robots[1].radius();
    let mut dist = LinePlot::new("Inter-robot distance", "time t [s]", "distance [m]");
    dist.series.push(
        Series::new(
            "bodies (axle midpoints)",
            series(s, |r| (r.t, body_distance(cfg, r))),
        )
        .color(0),
    );
    dist.series
        .push(Series::new("points P (D)", series(s, |r| (r.t, pa(r).distance))).color(2));
    dist.series.push(
        Series::new("desired D", series(s, |r| (r.t, pd(r).distance)))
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
        name: cfg.robots[i].name().to_string(),
        frames: s
            .iter()
            .step_by(stride)
            .map(|r| {
                let (x, y) = center(cfg, i, &r.robots[i]);
                (x, y, r.robots[i].phi)
            })
            .collect(),
        radius: cfg.robots[i].radius(),
        color: i,
    };
    let anim = Animation {
        title: "The formation moving (bodies at their axle midpoints)".into(),
        paths: vec![
            Track {
                name: "desired centre".into(),
                points: series(s, |r| (pd(r).xc, pd(r).yc)),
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
fn fleet_figures(cfg: &FormationConfig, rows: &[Sample]) -> Result<Vec<Figure>> {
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
    // A legend of more than 8 robots would not fit beside the plot.
    let named = cfg.robots.len() <= 8;
    let label = |s: String| if named { s } else { String::new() };
    for (i, v) in cfg.robots.iter().enumerate() {
        paths.series.push(
            Series::new(
                label(format!("{} (P)", v.name())),
                rows.iter()
                    .map(|r| (r.robots[i].x, r.robots[i].y))
                    .collect(),
            )
            .color(i),
        );
        if let Some(first) = rows.first() {
            paths.markers.push(Marker {
                name: label(format!("{} start", v.name())),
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
                label(v.name().to_string()),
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
    let center = |i: usize, b: &RobotSample| center(cfg, i, b);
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
