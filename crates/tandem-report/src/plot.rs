use plotters::prelude::*;

use crate::{init_fonts, ReportError};

/// One curve.
#[derive(Debug, Clone, Default)]
pub struct Series {
    /// Legend label.
    pub name: String,
    /// `(x, y)` points; non-finite points are skipped.
    pub points: Vec<(f64, f64)>,
    /// Dashed line (e.g. references).
    pub dashed: bool,
    /// Join the last point to the first (polygons).
    pub closed: bool,
    /// Palette index (default: order of appearance).
    pub color: Option<usize>,
}

impl Series {
    /// A solid curve.
    #[must_use]
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            name: name.into(),
            points,
            ..Self::default()
        }
    }
    /// Builder: dashed.
    #[must_use]
    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }
    /// Builder: closed polygon.
    #[must_use]
    pub fn closed(mut self) -> Self {
        self.closed = true;
        self
    }
    /// Builder: colour from the palette.
    #[must_use]
    pub fn color(mut self, i: usize) -> Self {
        self.color = Some(i);
        self
    }
}

/// A labelled point.
#[derive(Debug, Clone)]
pub struct Marker {
    /// Label drawn next to the point.
    pub name: String,
    /// x coordinate.
    pub x: f64,
    /// y coordinate.
    pub y: f64,
    /// Palette index.
    pub color: usize,
}

/// A line plot.
#[derive(Debug, Clone)]
pub struct LinePlot {
    /// Title on top.
    pub title: String,
    /// x-axis label (with unit).
    pub x_label: String,
    /// y-axis label (with unit).
    pub y_label: String,
    /// Curves.
    pub series: Vec<Series>,
    /// Labelled points.
    pub markers: Vec<Marker>,
    /// Pixel size.
    pub size: (u32, u32),
    /// Fixed x range (default: data range).
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range (default: data range with 5 % padding).
    pub y_range: Option<(f64, f64)>,
    /// Equal scaling of both axes (paths in the plane).
    pub equal_aspect: bool,
}

impl LinePlot {
    /// An empty 900×540 plot.
    #[must_use]
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series: Vec::new(),
            markers: Vec::new(),
            size: (900, 540),
            x_range: None,
            y_range: None,
            equal_aspect: false,
        }
    }
}

const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

fn bounds(it: impl Iterator<Item = (f64, f64)>) -> Option<((f64, f64), (f64, f64))> {
    let mut b: Option<((f64, f64), (f64, f64))> = None;
    for (x, y) in it.filter(|(x, y)| x.is_finite() && y.is_finite()) {
        b = Some(match b {
            None => ((x, x), (y, y)),
            Some(((x0, x1), (y0, y1))) => ((x0.min(x), x1.max(x)), (y0.min(y), y1.max(y))),
        });
    }
    b
}

fn pad((a, b): (f64, f64), frac: f64) -> (f64, f64) {
    let w = b - a;
    let w = if w > 0.0 { w } else { a.abs().max(1.0) };
    (a - frac * w, b + frac * w)
}

/// Clip segment `a→b` to the rectangle (Liang–Barsky); `None` when fully outside.
fn clip(
    a: (f64, f64),
    b: (f64, f64),
    xr: (f64, f64),
    yr: (f64, f64),
) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - xr.0),
        (dx, xr.1 - a.0),
        (-dy, a.1 - yr.0),
        (dy, yr.1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    (t0 <= t1).then_some((
        (a.0 + t0 * dx, a.1 + t0 * dy),
        (a.0 + t1 * dx, a.1 + t1 * dy),
    ))
}

/// Split a polyline into the runs visible inside the rectangle.
fn visible_runs(pts: &[(f64, f64)], xr: (f64, f64), yr: (f64, f64)) -> Vec<Vec<(f64, f64)>> {
    let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    for w in pts.windows(2) {
        match clip(w[0], w[1], xr, yr) {
            Some((p, q)) => {
                if cur.last() != Some(&p) {
                    if !cur.is_empty() {
                        runs.push(std::mem::take(&mut cur));
                    }
                    cur.push(p);
                }
                cur.push(q);
            }
            None => {
                if !cur.is_empty() {
                    runs.push(std::mem::take(&mut cur));
                }
            }
        }
    }
    if !cur.is_empty() {
        runs.push(cur);
    }
    if pts.len() == 1 {
        runs.push(pts.to_vec());
    }
    runs
}

fn draw_err<E: std::fmt::Display>(title: &str) -> impl Fn(E) -> ReportError + '_ {
    move |e| ReportError::Draw {
        title: title.to_string(),
        message: e
            .to_string()
            .split_whitespace()
            .collect::<Vec<_>>()
            .join(" "),
    }
}

/// Axis ranges of a plot (data range, padding, equal aspect).
/// An axis interval `(lo, hi)`.
type Span = (f64, f64);

fn ranges(plot: &LinePlot, size: (u32, u32)) -> Result<(Span, Span), ReportError> {
    let all = plot
        .series
        .iter()
        .flat_map(|s| s.points.iter().copied())
        .chain(plot.markers.iter().map(|m| (m.x, m.y)));
    let ((x0, x1), (y0, y1)) = bounds(all).ok_or_else(|| ReportError::Empty(plot.title.clone()))?;
    let mut xr = plot.x_range.unwrap_or(pad((x0, x1), 0.0));
    let mut yr = plot.y_range.unwrap_or(pad((y0, y1), 0.05));
    if xr.1 <= xr.0 {
        xr = pad(xr, 0.05);
    }
    if plot.equal_aspect {
        // Widen the narrower axis so one metre is the same length on both.
        let (w, h) = (size.0 as f64 - 120.0, size.1 as f64 - 110.0);
        let (sx, sy) = ((xr.1 - xr.0) / w, (yr.1 - yr.0) / h);
        if sx > sy {
            let c = 0.5 * (yr.0 + yr.1);
            yr = (c - 0.5 * sx * h, c + 0.5 * sx * h);
        } else {
            let c = 0.5 * (xr.0 + xr.1);
            xr = (c - 0.5 * sy * w, c + 0.5 * sy * w);
        }
    }
    Ok((xr, yr))
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    plot: &LinePlot,
) -> Result<(), ReportError>
where
    DB::ErrorType: 'static,
{
    let e = draw_err(&plot.title);
    let (w, h) = root.dim_in_pixel();
    let (xr, yr) = ranges(plot, (w, h))?;
    let mut chart = ChartBuilder::on(root)
        .caption(&plot.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_desc(&plot.x_label)
        .y_desc(&plot.y_label)
        .label_style(("sans-serif", 13))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(&e)?;
    for (i, s) in plot.series.iter().enumerate() {
        let c = color(s.color.unwrap_or(i));
        let mut pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        if s.closed {
            if let Some(&p) = pts.first() {
                pts.push(p);
            }
        }
        let style = c.stroke_width(2);
        // plotters clamps out-of-range points onto the frame; clip instead.
        let runs = visible_runs(&pts, xr, yr);
        for (k, run) in runs.into_iter().enumerate() {
            let anno = if s.dashed {
                chart
                    .draw_series(DashedLineSeries::new(run, 8, 5, style))
                    .map_err(&e)?
            } else {
                chart.draw_series(LineSeries::new(run, style)).map_err(&e)?
            };
            if k == 0 && !s.name.is_empty() {
                // Two segments either way (one type for both); a gap shows a dashed series.
                let gap = if s.dashed { (7, 12) } else { (9, 9) };
                anno.label(s.name.clone()).legend(move |(x, y)| {
                    let seg =
                        |a: i32, b: i32| PathElement::new(vec![(a, 0), (b, 0)], c.stroke_width(2));
                    EmptyElement::at((x, y)) + seg(0, gap.0) + seg(gap.1, 19)
                });
            }
        }
    }
    for m in &plot.markers {
        // Named in the legend, not beside the point: design markers often crowd together.
        let c = color(m.color);
        let drawn = chart
            .draw_series(std::iter::once(Circle::new((m.x, m.y), 5, c.filled())))
            .map_err(&e)?;
        if !m.name.is_empty() {
            drawn
                .label(m.name.clone())
                .legend(move |(x, y)| Circle::new((x + 9, y), 4, c.filled()));
        }
    }
    if plot.markers.iter().any(|m| !m.name.is_empty())
        || plot.series.iter().any(|s| !s.name.is_empty())
    {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(200, 200, 200))
            .label_font(("sans-serif", 13))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(&e)?;
    }
    Ok(())
}

/// Render `plot` to an SVG document.
pub fn line_plot_svg(plot: &LinePlot) -> Result<String, ReportError> {
    stacked_svg(std::slice::from_ref(plot))
}

/// Render several plots stacked vertically in one SVG (each gets its own height).
pub fn stacked_svg(plots: &[LinePlot]) -> Result<String, ReportError> {
    init_fonts()?;
    let first = plots
        .first()
        .ok_or_else(|| ReportError::Empty("stacked plot".into()))?;
    let size = (first.size.0, plots.iter().map(|p| p.size.1).sum());
    let mut out = String::new();
    {
        let e = draw_err(&first.title);
        let root = SVGBackend::with_string(&mut out, size).into_drawing_area();
        root.fill(&WHITE).map_err(&e)?;
        let mut rest = root.clone();
        for p in plots {
            let (top, bottom) = rest.split_vertically(p.size.1);
            draw(&top, p)?;
            rest = bottom;
        }
        root.present().map_err(&e)?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_an_svg_with_text_and_paths() {
        let mut p = LinePlot::new("Step", "time t [s]", "speed [rad/s]");
        p.series.push(Series::new(
            "y",
            (0..50)
                .map(|i| (i as f64 * 0.1, (i as f64 * 0.1).sin()))
                .collect(),
        ));
        p.series
            .push(Series::new("ref", vec![(0.0, 1.0), (4.9, 1.0)]).dashed());
        p.markers.push(Marker {
            name: "design".into(),
            x: 1.0,
            y: 0.5,
            color: 2,
        });
        let svg = line_plot_svg(&p).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("</svg>"));
        assert!(svg.contains("Step") && svg.contains("time t [s]") && svg.contains("design"));
        assert!(svg.contains("<circle"));
        assert!(svg.matches("<polyline").count() >= 2);
    }

    #[test]
    fn clipping_keeps_only_the_visible_part() {
        let runs = visible_runs(
            &[(-1.0, 0.5), (0.5, 0.5), (2.0, 0.5), (2.0, 2.0), (0.5, 0.8)],
            (0.0, 1.0),
            (0.0, 1.0),
        );
        assert_eq!(runs.len(), 2);
        assert_eq!(runs[0], vec![(0.0, 0.5), (0.5, 0.5), (1.0, 0.5)]);
        let last = runs[1].last().unwrap();
        assert!((last.0 - 0.5).abs() < 1e-12 && (last.1 - 0.8).abs() < 1e-12);
        // Enters through the top edge y = 1 at x = 0.75.
        assert!((runs[1][0].0 - 0.75).abs() < 1e-12 && (runs[1][0].1 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn empty_plot_is_an_error() {
        let mut p = LinePlot::new("nothing", "x", "y");
        p.series.push(Series::new("nan", vec![(f64::NAN, 1.0)]));
        assert!(matches!(line_plot_svg(&p), Err(ReportError::Empty(_))));
    }
}
