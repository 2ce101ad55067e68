//! Figures of the paper's section 6 (Figs. 3-8), drawn from records, never
//! from live state (docs/design.md, section Architecture and data flow),
//! with plotters and an embedded font: DejaVu Sans is registered as
//! "sans-serif", so plots render on a machine without system fonts.
//!
//! A [`Figure`] is a grid of [`Panel`]s; [`Figure::write`] writes
//! `DIR/figures/NAME.png` and `NAME.svg` and returns the SVG text (the
//! report inlines it).

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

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

/// The palette (colour-blind friendly, Okabe-Ito).
const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
    RGBColor(240, 228, 66),
];

/// Colour of palette index `i`.
fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

static FONT: Once = Once::new();

/// Registers the embedded DejaVu Sans as "sans-serif" (once per process).
pub fn register_font() {
    FONT.call_once(|| {
        // The bytes are a valid TrueType font shipped by the crate; a
        // failure would leave text undrawn, which the tests catch.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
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

    /// Total size (px).
    fn size(&self) -> (u32, u32) {
        let cols = self.cols.clamp(1, self.panels.len().max(1));
        let rows = self.panels.len().div_ceil(cols).max(1);
        (
            self.panel_size.0 * cols as u32,
            self.panel_size.1 * rows as u32,
        )
    }

    /// The SVG text of the figure.
    pub fn svg(&self) -> Result<String, FigureError> {
        register_font();
        let mut s = String::new();
        {
            let root = SVGBackend::with_string(&mut s, self.size()).into_drawing_area();
            self.draw(&root)?;
            root.present().map_err(|e| self.err(e))?;
        }
        Ok(s)
    }

    /// Writes `dir/NAME.png` and `dir/NAME.svg` (creating `dir`); returns
    /// the SVG text.
    pub fn write(&self, dir: &Path) -> Result<String, FigureError> {
        register_font();
        std::fs::create_dir_all(dir).map_err(|e| FigureError::Io {
            path: dir.display().to_string(),
            reason: e.to_string(),
        })?;
        let png = dir.join(format!("{}.png", self.name));
        {
            let root = BitMapBackend::new(&png, self.size()).into_drawing_area();
            self.draw(&root)?;
            root.present().map_err(|e| self.err(e))?;
        }
        let svg = self.svg()?;
        let path = dir.join(format!("{}.svg", self.name));
        std::fs::write(&path, &svg).map_err(|e| FigureError::Io {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
        Ok(svg)
    }

    fn err(&self, e: impl std::fmt::Display) -> FigureError {
        FigureError::Draw {
            name: self.name.clone(),
            reason: e.to_string(),
        }
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), FigureError> {
        root.fill(&WHITE).map_err(|e| self.err(e))?;
        let cols = self.cols.clamp(1, self.panels.len().max(1));
        let rows = self.panels.len().div_ceil(cols).max(1);
        let areas = root.split_evenly((rows, cols));
        for (p, area) in self.panels.iter().zip(areas.iter()) {
            draw_panel(p, area).map_err(|e| self.err(e))?;
        }
        Ok(())
    }
}

/// Data range of a panel along x (`true`) or y.
fn range(p: &Panel, along_x: bool) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    let mut take = |v: f64| {
        if v.is_finite() {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    };
    for s in &p.series {
        for &(x, y) in &s.points {
            take(if along_x { x } else { y });
        }
        for &(x, a, b) in &s.band {
            if along_x {
                take(x);
            } else {
                take(a);
                take(b);
            }
        }
    }
    for &((x0, y0), (x1, y1)) in &p.rects {
        if along_x {
            take(x0);
            take(x1);
        } else {
            take(y0);
            take(y1);
        }
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if !along_x && lo >= 0.0 {
        lo = 0.0;
    }
    let pad = if along_x { 0.0 } else { 0.05 * (hi - lo) };
    if hi - lo < 1e-9 {
        return (lo - 1.0, hi + 1.0);
    }
    (lo - if lo == 0.0 { 0.0 } else { pad }, hi + pad)
}

/// The parts of polyline `seg` within `x0 <= x <= x1`, cut by linear
/// interpolation where it crosses either bound.
fn clip_x(seg: &[(f64, f64)], x0: f64, x1: f64) -> Vec<Vec<(f64, f64)>> {
    let inside = |p: &(f64, f64)| p.0 >= x0 && p.0 <= x1;
    let cut = |a: (f64, f64), b: (f64, f64), x: f64| {
        let t = (x - a.0) / (b.0 - a.0);
        (x, a.1 + t * (b.1 - a.1))
    };
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    for (i, &p) in seg.iter().enumerate() {
        if i > 0 {
            let q = seg[i - 1];
            match (inside(&q), inside(&p)) {
                (true, false) => {
                    cur.push(cut(q, p, if p.0 > x1 { x1 } else { x0 }));
                    out.push(std::mem::take(&mut cur));
                }
                (false, true) => cur.push(cut(q, p, if q.0 > x1 { x1 } else { x0 })),
                _ => {}
            }
        }
        if inside(&p) {
            cur.push(p);
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

type DrawResult<E> = Result<(), DrawingAreaErrorKind<E>>;

fn draw_panel<DB: DrawingBackend>(
    p: &Panel,
    area: &DrawingArea<DB, Shift>,
) -> DrawResult<DB::ErrorType> {
    let (x0, x1) = p.x_range.unwrap_or_else(|| range(p, true));
    let (y0, y1) = p.y_range.unwrap_or_else(|| range(p, false));
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(58)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc(p.x_label.as_str())
        .y_desc(p.y_label.as_str())
        .label_style(("sans-serif", 13))
        .x_label_formatter(&|v| tick(*v, x1 - x0))
        .y_label_formatter(&|v| tick(*v, y1 - y0))
        .axis_desc_style(("sans-serif", 14))
        .light_line_style(WHITE.mix(0.0))
        .bold_line_style(BLACK.mix(0.08))
        .draw()?;
    for &((a, b), (c, d)) in &p.rects {
        chart.draw_series(std::iter::once(Rectangle::new(
            [(a, b), (c, d)],
            RGBColor(120, 120, 120).mix(0.15).filled(),
        )))?;
        chart.draw_series(std::iter::once(Rectangle::new(
            [(a, b), (c, d)],
            RGBColor(90, 90, 90).stroke_width(1),
        )))?;
    }
    for s in &p.series {
        if s.band.len() >= 2 {
            let c = color(s.color);
            let mut pts: Vec<(f64, f64)> = s.band.iter().map(|&(x, lo, _)| (x, lo)).collect();
            pts.extend(s.band.iter().rev().map(|&(x, _, hi)| (x, hi)));
            chart.draw_series(std::iter::once(Polygon::new(pts, c.mix(0.2).filled())))?;
        }
    }
    for (x, _) in &p.markers {
        let style = RGBColor(150, 0, 0).mix(0.6).stroke_width(1);
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(*x, y0), (*x, y1)],
            style,
        )))?;
    }
    for s in &p.series {
        let c = color(s.color);
        let width = match s.style {
            Style::Thin => 1,
            _ => 2,
        };
        let anno = match s.style {
            Style::Points => chart.draw_series(
                s.points
                    .iter()
                    .filter(|(x, y)| x.is_finite() && y.is_finite())
                    .map(|&(x, y)| Circle::new((x, y), 3, c.filled())),
            )?,
            _ => {
                // NaN breaks the polyline into segments; each is cut at a
                // fixed x range (plotters would pin it to the edge)
                let segs = s
                    .points
                    .split(|(x, y)| !x.is_finite() || !y.is_finite())
                    .filter(|seg| !seg.is_empty())
                    .flat_map(|seg| clip_x(seg, x0, x1))
                    .map(|seg| PathElement::new(seg, c.stroke_width(width)));
                chart.draw_series(segs)?
            }
        };
        if !s.name.is_empty() {
            // the swatch is drawn as the series is: a dot or a line
            let a = anno.label(s.name.clone());
            match s.style {
                Style::Points => {
                    a.legend(move |(x, y)| Circle::new((x + 9, y), 4, c.filled()));
                }
                _ => {
                    a.legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(width + 1))
                    });
                }
            }
        }
    }
    // event labels on top of the data, at the top edge, beside their line
    for (x, label) in &p.markers {
        chart.draw_series(std::iter::once(Text::new(
            label.clone(),
            (*x + 0.006 * (x1 - x0), y0 + 0.97 * (y1 - y0)),
            ("sans-serif", 12).into_font().color(&RGBColor(150, 0, 0)),
        )))?;
    }
    if !p.no_legend && p.series.iter().any(|s| !s.name.is_empty()) {
        chart
            .configure_series_labels()
            .position(match p.legend {
                Legend::UpperRight => SeriesLabelPosition::UpperRight,
                Legend::UpperLeft => SeriesLabelPosition::UpperLeft,
                Legend::LowerRight => SeriesLabelPosition::LowerRight,
                Legend::LowerLeft => SeriesLabelPosition::LowerLeft,
                Legend::MiddleRight => SeriesLabelPosition::MiddleRight,
            })
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .label_font(("sans-serif", 12))
            .draw()?;
    }
    Ok(())
}

/// A tick label with as many decimals as an axis spanning `span` needs.
fn tick(v: f64, span: f64) -> String {
    let d = if span >= 20.0 {
        0
    } else if span >= 2.0 {
        1
    } else {
        2
    };
    format!("{v:.d$}")
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_polyline_is_cut_where_it_leaves_the_x_range() {
        // in, out past x1, back in: two parts, each ending on the bound
        let seg = [(0.0, 0.0), (10.0, 10.0), (30.0, 10.0), (10.0, 0.0)];
        let parts = clip_x(&seg, 0.0, 20.0);
        assert_eq!(
            parts,
            vec![
                vec![(0.0, 0.0), (10.0, 10.0), (20.0, 10.0)],
                vec![(20.0, 5.0), (10.0, 0.0)],
            ]
        );
        assert!(clip_x(&[(30.0, 1.0), (40.0, 2.0)], 0.0, 20.0).is_empty());
    }

    use super::*;

    #[test]
    fn a_figure_renders_text_with_the_embedded_font() {
        let fig = Figure::single(
            "t",
            Panel {
                title: "Title".into(),
                x_label: "trials".into(),
                y_label: "px".into(),
                series: vec![Series::line("a", 0, vec![(0.0, 1.0), (1.0, 2.0)])
                    .with_band(vec![(0.0, 0.5, 1.5), (1.0, 1.5, 2.5)])],
                markers: vec![(0.5, "shift".into())],
                ..Panel::default()
            },
        );
        let svg = fig.svg().expect("svg");
        assert!(svg.contains("Title") && svg.contains("shift"), "{svg}");
        let dir = std::env::temp_dir().join(format!("autoreach-fig-{}", std::process::id()));
        fig.write(&dir).expect("write");
        let png = std::fs::read(dir.join("t.png")).expect("png");
        assert!(png.starts_with(b"\x89PNG"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
