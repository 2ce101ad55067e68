//! Figures of the paper's section 6 (Figs. 3-10), drawn from records, never
//! from live state (docs/design.md, section Architecture and data flow).
//!
//! A [`Figure`] is a grid of [`Panel`]s. With the `figures` feature (on by
//! default) `Figure::write` draws it with plotters and an embedded font
//! (DejaVu Sans, registered as "sans-serif", so plots render on a machine
//! without system fonts), writes `DIR/figures/NAME.png` and `NAME.svg` and
//! returns the SVG text (the report inlines it); `heat_maps` draws Figs.
//! 9-10. Without the feature nothing is drawn: [`render`] returns no SVG.
//!
//! Sizes are for the report, which shows a figure at 1:1 up to
//! [`MAX_WIDTH_PX`]: every text is then at least 12 px.

use std::path::Path;

#[cfg(feature = "figures")]
mod draw;
#[cfg(feature = "figures")]
mod heat_map;
#[cfg(feature = "figures")]
pub use draw::register_font;
#[cfg(feature = "figures")]
pub use heat_map::heat_maps;

/// The widest figure (px): the report's column at a 1280 px window is
/// some 1250 px, so figures up to this width are shown unscaled.
pub const MAX_WIDTH_PX: u32 = 1200;

/// Why a figure could not be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// The plotting backend failed.
    #[error("drawing figure {name}: {reason}")]
    Draw {
        /// Figure name.
        name: String,
        /// The backend's message.
        reason: String,
    },
    /// Writing the file failed.
    #[error("writing {path}: {reason}")]
    Io {
        /// The file.
        path: String,
        /// The error.
        reason: String,
    },
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// A polyline through the points (a `NaN` point breaks it).
    Line,
    /// A dot per point.
    Points,
    /// A dashed-looking thin line (drawn thinner, for secondary series).
    Thin,
}

/// One data series of a panel.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend entry (empty: none).
    pub name: String,
    /// Palette index.
    pub color: usize,
    /// The points.
    pub points: Vec<(f64, f64)>,
    /// Optional band (x, low, high) drawn shaded behind the series:
    /// mean +- s.d. over seeds or over the 8 Table 1 configurations.
    pub band: Vec<(f64, f64, f64)>,
    /// Drawing style.
    pub style: Style,
}

impl Series {
    /// A line series without band.
    pub fn line(name: impl Into<String>, color: usize, points: Vec<(f64, f64)>) -> Self {
        Self {
            name: name.into(),
            color,
            points,
            band: Vec::new(),
            style: Style::Line,
        }
    }

    /// The same series with a band.
    pub fn with_band(mut self, band: Vec<(f64, f64, f64)>) -> Self {
        self.band = band;
        self
    }

    /// The same series in another style.
    pub fn styled(mut self, style: Style) -> Self {
        self.style = style;
        self
    }
}

/// One chart of a figure.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Panel {
    /// Caption.
    pub title: String,
    /// X axis label.
    pub x_label: String,
    /// Y axis label.
    pub y_label: String,
    /// Series, drawn in order.
    pub series: Vec<Series>,
    /// Vertical markers (x, label), e.g. the marker shift at trial 500.
    pub markers: Vec<(f64, String)>,
    /// Shaded rectangles ((x0, y0), (x1, y1)), e.g. Fig. 4's central square.
    pub rects: Vec<((f64, f64), (f64, f64))>,
    /// Fixed x range; default: the data's.
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range; default: the data's (from 0 when all data >= 0).
    pub y_range: Option<(f64, f64)>,
    /// Where the legend goes.
    pub legend: Legend,
    /// No legend in this panel (another panel of the figure has it).
    pub no_legend: bool,
}

/// Corner of a panel's legend.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Legend {
    /// Upper right (default).
    #[default]
    UpperRight,
    /// Upper left.
    UpperLeft,
    /// Lower right.
    LowerRight,
    /// Lower left.
    LowerLeft,
    /// Middle of the right edge (clear of event labels at the top).
    MiddleRight,
    /// In the figure's first free grid slot, off the data (upper right
    /// when the grid has none).
    FreeSlot,
    /// Whichever of eight places along the edges (the upper ones below
    /// the event labels) covers the fewest data points: for scatters that
    /// leave no corner empty.
    Clearest,
}

/// A grid of panels written as PNG and SVG.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// File stem (`NAME.png`, `NAME.svg`).
    pub name: String,
    /// Panels, row-major.
    pub panels: Vec<Panel>,
    /// Panels per row.
    pub cols: usize,
    /// Size of one panel (px).
    pub panel_size: (u32, u32),
}

impl Figure {
    /// A one-panel figure.
    pub fn single(name: impl Into<String>, panel: Panel) -> Self {
        Self {
            name: name.into(),
            panels: vec![panel],
            cols: 1,
            panel_size: (720, 440),
        }
    }
}

/// Writes `fig` under `dir` (see `Figure::write`) and returns its SVG text;
/// without the `figures` feature, writes nothing and returns an empty text
/// (the report then shows the section without a figure).
pub fn render(fig: &Figure, dir: &Path) -> Result<String, FigureError> {
    #[cfg(feature = "figures")]
    return fig.write(dir);
    #[cfg(not(feature = "figures"))]
    {
        let _ = (fig, dir);
        Ok(String::new())
    }
}
