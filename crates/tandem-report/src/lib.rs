//! Pictures and pages: SVG line plots drawn with plotters using a font shipped in this crate
//! (DejaVu Sans, see `assets/DejaVuSans-LICENSE.txt`), and a self-contained HTML report that
//! opens offline (figures are inlined SVG, no scripts, no external files).
//!
//! This crate knows nothing about control: callers hand it series of points.
#![warn(missing_docs)]

mod animation;
mod html;
mod plot;

pub use animation::{animation_svg, Animation, Body, Track};
pub use html::{escape, HtmlReport};
pub use plot::{line_plot_svg, stacked_svg, LinePlot, Marker, Series};

use thiserror::Error;

/// Why a picture or page could not be made.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ReportError {
    /// The shipped font could not be parsed (a corrupted checkout).
    #[error("the shipped font could not be loaded")]
    Font,
    /// plotters failed while drawing.
    #[error("plot '{title}' could not be drawn: {message}")]
    Draw {
        /// Plot title.
        title: String,
        /// plotters' message.
        message: String,
    },
    /// Nothing finite to plot.
    #[error("plot '{0}' has no finite data")]
    Empty(String),
}

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Register the shipped font under the family name `sans-serif` (idempotent). Called by every
/// plotting function, so callers need not.
pub fn init_fonts() -> Result<(), ReportError> {
    use std::sync::OnceLock;
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        plotters::style::register_font("sans-serif", plotters::style::FontStyle::Normal, FONT)
            .is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(ReportError::Font)
    }
}
