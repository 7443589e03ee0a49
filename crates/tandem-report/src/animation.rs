//! An animated SVG of bodies moving in the plane (SMIL `animateTransform`, no scripts): static
//! paths drawn underneath, each body a disc with a heading tick, moving through keyframes.
//! Opens in any browser; the animation loops. Viewers without SMIL show the first frame.

use std::fmt::Write;

use crate::html::escape;
use crate::ReportError;

/// A moving body: keyframes `(x, y, heading)` \[m, m, rad\], equally spaced in time.
#[derive(Debug, Clone)]
pub struct Body {
    /// Label shown in the legend.
    pub name: String,
    /// Keyframes.
    pub frames: Vec<(f64, f64, f64)>,
    /// Disc radius \[m\].
    pub radius: f64,
    /// Palette index.
    pub color: usize,
}

/// A static background path.
#[derive(Debug, Clone)]
pub struct Track {
    /// Name (shown as a tooltip).
    pub name: String,
    /// Points \[m\].
    pub points: Vec<(f64, f64)>,
    /// Dashed line.
    pub dashed: bool,
    /// Palette index.
    pub color: usize,
}

/// The animation.
#[derive(Debug, Clone)]
pub struct Animation {
    /// Title.
    pub title: String,
    /// Static background paths.
    pub paths: Vec<Track>,
    /// Moving bodies (same number of keyframes each).
    pub bodies: Vec<Body>,
    /// Duration of one loop of the animation in the browser \[s\].
    pub play_seconds: f64,
    /// Simulated time spanned by the keyframes \[s\], shown as a caption.
    pub sim_seconds: f64,
}

const COLORS: [&str; 6] = [
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#7f7f7f",
];

/// Render `anim` as a standalone SVG of `width × height` pixels.
pub fn animation_svg(anim: &Animation, width: u32, height: u32) -> Result<String, ReportError> {
    let all = anim
        .paths
        .iter()
        .flat_map(|p| p.points.iter().copied())
        .chain(
            anim.bodies
                .iter()
                .flat_map(|b| b.frames.iter().map(|f| (f.0, f.1))),
        )
        .filter(|p| p.0.is_finite() && p.1.is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (x, y) in all {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    let n = anim.bodies.first().map_or(0, |b| b.frames.len());
    if !x0.is_finite() || n == 0 || anim.bodies.iter().any(|b| b.frames.len() != n) {
        return Err(ReportError::Empty(anim.title.clone()));
    }
    let pad = anim.bodies.iter().map(|b| b.radius).fold(0.0, f64::max) * 1.5 + 0.02;
    let (x0, x1, y0, y1) = (x0 - pad, x1 + pad, y0 - pad, y1 + pad);
    let (top, bottom, side) = (40.0, 30.0, 20.0);
    let (w, h) = (
        f64::from(width) - 2.0 * side,
        f64::from(height) - top - bottom,
    );
    let scale = (w / (x1 - x0)).min(h / (y1 - y0));
    let ox = side + 0.5 * (w - scale * (x1 - x0));
    let oy = top + 0.5 * (h - scale * (y1 - y0));
    let px = |x: f64| ox + (x - x0) * scale;
    let py = |y: f64| oy + (y1 - y) * scale;

    let mut s = String::new();
    let fmt_err = |_| ReportError::Draw {
        title: anim.title.clone(),
        message: "formatting".into(),
    };
    write!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" viewBox="0 0 {width} {height}" font-family="DejaVu Sans, sans-serif"><rect width="100%" height="100%" fill="white"/><text x="{}" y="24" font-size="18" text-anchor="middle">{}</text>"#,
        width / 2,
        escape(&anim.title)
    )
    .map_err(fmt_err)?;
    // 1 m scale bar.
    let bar = scale.min(f64::from(width) / 3.0);
    let bar_m = bar / scale;
    write!(
        s,
        r#"<line x1="{side}" y1="{y}" x2="{x2:.1}" y2="{y}" stroke="black" stroke-width="2"/><text x="{side}" y="{ty}" font-size="12">{bar_m:.2} m</text>"#,
        y = f64::from(height) - 12.0,
        x2 = side + bar,
        ty = f64::from(height) - 16.0,
    )
    .map_err(fmt_err)?;
    for Track {
        name,
        points: pts,
        dashed,
        color,
    } in &anim.paths
    {
        let mut d = String::new();
        for (i, (x, y)) in pts.iter().enumerate() {
            let _ = write!(
                d,
                "{}{:.1},{:.1} ",
                if i == 0 { "M" } else { "L" },
                px(*x),
                py(*y)
            );
        }
        write!(
            s,
            r#"<path d="{d}" fill="none" stroke="{}" stroke-width="1.5"{}><title>{}</title></path>"#,
            COLORS[color % COLORS.len()],
            if *dashed { r#" stroke-dasharray="6 4""# } else { "" },
            escape(name)
        )
        .map_err(fmt_err)?;
    }
    let dur = anim.play_seconds;
    for b in &anim.bodies {
        let mut tr = String::new();
        let mut rot = String::new();
        for (i, (x, y, phi)) in b.frames.iter().enumerate() {
            let sep = if i == 0 { "" } else { ";" };
            let _ = write!(tr, "{sep}{:.1} {:.1}", px(*x), py(*y));
            // SVG y points down: a heading φ is a rotation by −φ.
            let _ = write!(rot, "{sep}{:.2}", -phi.to_degrees());
        }
        let r = b.radius * scale;
        let c = COLORS[b.color % COLORS.len()];
        write!(
            s,
            r#"<g transform="translate({x0:.1} {y0:.1})"><animateTransform attributeName="transform" type="translate" dur="{dur}s" repeatCount="indefinite" values="{tr}"/><g transform="rotate({r0:.2})"><animateTransform attributeName="transform" type="rotate" dur="{dur}s" repeatCount="indefinite" values="{rot}"/><circle r="{r:.1}" fill="{c}" fill-opacity="0.35" stroke="{c}" stroke-width="1.5"/><line x1="0" y1="0" x2="{r:.1}" y2="0" stroke="{c}" stroke-width="2"/></g><text y="{ty:.1}" font-size="12" text-anchor="middle">{}</text></g>"#,
            escape(&b.name),
            ty = -r - 4.0,
            x0 = px(b.frames[0].0),
            y0 = py(b.frames[0].1),
            r0 = -b.frames[0].2.to_degrees(),
        )
        .map_err(fmt_err)?;
    }
    write!(
        s,
        r#"<text x="{}" y="{}" font-size="12" text-anchor="end">{:.0} s of simulation in {:.0} s, looping</text></svg>"#,
        f64::from(width) - side,
        f64::from(height) - 12.0,
        anim.sim_seconds,
        dur
    )
    .map_err(fmt_err)?;
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_keyframes_and_rejects_empty() {
        let a = Animation {
            title: "t".into(),
            paths: vec![Track {
                name: "p".into(),
                points: vec![(0.0, 0.0), (1.0, 1.0)],
                dashed: true,
                color: 0,
            }],
            bodies: vec![Body {
                name: "r1".into(),
                frames: vec![(0.0, 0.0, 0.0), (1.0, 1.0, 1.0)],
                radius: 0.1,
                color: 0,
            }],
            play_seconds: 10.0,
            sim_seconds: 100.0,
        };
        let s = animation_svg(&a, 600, 400).unwrap();
        assert_eq!(s.matches("animateTransform").count(), 2);
        assert!(s.contains("-57.30"), "heading 1 rad as -57.30 deg");
        let mut e = a.clone();
        e.bodies[0].frames.clear();
        assert!(animation_svg(&e, 600, 400).is_err());
    }
}
