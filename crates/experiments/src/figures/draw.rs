//! Drawing of [`Figure`]s with plotters (feature `figures`).

use std::path::Path;
use std::sync::Once;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{Figure, FigureError, Legend, Panel, Series, Style};

/// Font sizes in plotters' units: its SVG backend writes size / 1.24 px,
/// so at the report's 1:1 display the smallest text is about 12.9 px.
pub(super) const TITLE_FONT: f64 = 20.0;
/// Axis descriptions.
pub(super) const AXIS_FONT: f64 = 17.0;
/// Tick labels, legends and event labels.
pub(super) const TEXT_FONT: f64 = 16.0;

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
        let free = areas.get(self.panels.len());
        for (p, area) in self.panels.iter().zip(areas.iter()) {
            draw_panel(p, area, free).map_err(|e| self.err(e))?;
        }
        Ok(())
    }
}

/// Data range of a panel along x (`true`) or y; `top` is the fraction of
/// the y range left free above the data (for event labels).
fn range(p: &Panel, along_x: bool, top: f64) -> (f64, f64) {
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
    if hi - lo < 1e-9 {
        return (lo - 1.0, hi + 1.0);
    }
    if along_x {
        return (lo, hi);
    }
    let pad = 0.05 * (hi - lo);
    let lo = lo - if lo == 0.0 { 0.0 } else { pad };
    // hi + head is at (1 - top) of the range
    let head = (top * (hi - lo) / (1.0 - top)).max(pad);
    (lo, hi + head)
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

/// Row (0: top) of each event label so that none overlaps another: each
/// label spans `[x, x + width]` px and goes into the first row where it
/// is clear of the labels already there.
fn label_rows(spans: &[(f64, f64)]) -> Vec<usize> {
    let mut rows: Vec<Vec<(f64, f64)>> = Vec::new();
    spans
        .iter()
        .map(|&(a, w)| {
            let gap = 6.0;
            let free = |row: &Vec<(f64, f64)>| {
                row.iter()
                    .all(|&(b, v)| a + w + gap <= b || b + v + gap <= a)
            };
            let r = rows.iter().position(free).unwrap_or(rows.len());
            if r == rows.len() {
                rows.push(Vec::new());
            }
            rows[r].push((a, w));
            r
        })
        .collect()
}

/// Tick labels along an axis of a panel `px` pixels wide or high: at
/// most one per 60 px.
pub(super) fn tick_count(px: u32) -> usize {
    (px as usize / 60).clamp(3, 10)
}

/// Decimals the tick labels of `lo..hi` (`n` of them at most) need, the
/// same for every label of the axis.
pub(super) fn tick_decimals(lo: f64, hi: f64, n: usize) -> usize {
    let pts = RangedCoordf64::from(lo..hi).key_points(n);
    (0..4)
        .find(|&d| {
            let s = 10f64.powi(d as i32);
            pts.iter().all(|v| ((v * s).round() - v * s).abs() < 1e-6)
        })
        .unwrap_or(4)
}

type DrawResult<E> = Result<(), DrawingAreaErrorKind<E>>;

/// Space for the x axis ticks and description (px).
const X_LABEL_AREA: u32 = 52;
/// Space for the y axis ticks and description (px).
const Y_LABEL_AREA: u32 = 72;
/// Panel margin (px).
const MARGIN: u32 = 10;

/// Black text of `size` anchored at its left end, middle: both back ends
/// then put it level with a swatch at the same y.
pub(super) fn left_middle(size: f64) -> TextStyle<'static> {
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    ("sans-serif", size)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center))
}

/// The legend of `p`'s named series, centred in `area` (a free slot).
fn draw_slot_legend<DB: DrawingBackend>(
    p: &Panel,
    area: &DrawingArea<DB, Shift>,
) -> DrawResult<DB::ErrorType> {
    let named: Vec<&Series> = p.series.iter().filter(|s| !s.name.is_empty()).collect();
    let text = left_middle(TEXT_FONT);
    let (w, h) = area.dim_in_pixel();
    let line = 26i32;
    let text_w = named
        .iter()
        .filter_map(|s| area.estimate_text_size(&s.name, &text).ok())
        .map(|(tw, _)| tw as i32)
        .max()
        .unwrap_or(0);
    let (bw, bh) = (text_w + 52, line * named.len() as i32 + 12);
    let (x0, y0) = ((w as i32 - bw) / 2, (h as i32 - bh) / 2);
    area.draw(&Rectangle::new(
        [(x0, y0), (x0 + bw, y0 + bh)],
        BLACK.mix(0.4).stroke_width(1),
    ))?;
    for (i, s) in named.iter().enumerate() {
        let c = color(s.color);
        let y = y0 + 6 + line * i as i32 + line / 2;
        let x = x0 + 10;
        match s.style {
            Style::Points => area.draw(&Circle::new((x + 9, y), 4, c.filled()))?,
            Style::Thin => area.draw(&PathElement::new(
                vec![(x, y), (x + 18, y)],
                c.stroke_width(2),
            ))?,
            Style::Line => area.draw(&PathElement::new(
                vec![(x, y), (x + 18, y)],
                c.stroke_width(3),
            ))?,
        }
        area.draw(&Text::new(s.name.clone(), (x + 30, y), text.clone()))?;
    }
    Ok(())
}

/// The legend box's size (px) as plotters lays it out: the widest label
/// plus the swatch area (30) and twice the margin (10), the lines' height
/// plus twice the margin.
fn legend_size<DB: DrawingBackend>(p: &Panel, area: &DrawingArea<DB, Shift>) -> (i32, i32) {
    let font: TextStyle = ("sans-serif", TEXT_FONT).into();
    let (mut w, mut h) = (0, 0);
    for s in p.series.iter().filter(|s| !s.name.is_empty()) {
        let (tw, th) = area.estimate_text_size(&s.name, &font).unwrap_or((0, 0));
        w = w.max(tw as i32);
        h += (th as i32).max((1.2 * TEXT_FONT) as i32);
    }
    (w + 30 + 20, h + 20)
}

/// Upper-left corner (plot-area px) of the legend box of `size` among eight
/// places 5 px inside the edges of a plot of `dim` (the upper row starting
/// at `top`), the one with the fewest of `pts` inside; ties go to the
/// earlier place (right before left, top before bottom).
fn clearest_place(pts: &[(i32, i32)], size: (i32, i32), dim: (i32, i32), top: i32) -> (i32, i32) {
    let (w, h) = size;
    let xs = [dim.0 - w - 5, 5, (dim.0 - w) / 2];
    let ys = [top.max(5), (dim.1 - h) / 2, dim.1 - h - 5];
    let mut best = (usize::MAX, (xs[0], ys[0]));
    for &y in &ys {
        for (i, &x) in xs.iter().enumerate() {
            // the centre of the plot is never a legend's place
            if i == 2 && y == ys[1] {
                continue;
            }
            let n = pts
                .iter()
                .filter(|&&(px, py)| px >= x && px <= x + w && py >= y && py <= y + h)
                .count();
            if n < best.0 {
                best = (n, (x, y));
            }
        }
    }
    best.1
}

fn draw_panel<DB: DrawingBackend>(
    p: &Panel,
    area: &DrawingArea<DB, Shift>,
    free: Option<&DrawingArea<DB, Shift>>,
) -> DrawResult<DB::ErrorType> {
    let (w, h) = area.dim_in_pixel();
    let event_font = ("sans-serif", TEXT_FONT)
        .into_font()
        .color(&RGBColor(150, 0, 0));
    let (x0, x1) = p.x_range.unwrap_or_else(|| range(p, true, 0.0));
    // event labels go left to right into as many rows as keep them apart
    let plot_w = w.saturating_sub(3 * MARGIN + 4 + Y_LABEL_AREA) as f64;
    let spans: Vec<(f64, f64)> = p
        .markers
        .iter()
        .map(|(x, label)| {
            let tw = area
                .estimate_text_size(label, &event_font)
                .map_or(0.0, |s| s.0 as f64);
            ((x - x0) / (x1 - x0) * plot_w + 4.0, tw)
        })
        .collect();
    let rows = label_rows(&spans);
    let n_rows = rows.iter().max().map_or(0, |r| r + 1);
    let line = 1.3 * TEXT_FONT;
    let plot_h = h.saturating_sub(2 * MARGIN + X_LABEL_AREA + 30) as f64;
    // the data stays below the label rows
    let top = ((n_rows as f64 * line + 20.0) / plot_h.max(1.0)).min(0.5);
    let (y0, y1) = p
        .y_range
        .unwrap_or_else(|| range(p, false, if n_rows > 0 { top } else { 0.0 }));
    let (nx, ny) = (tick_count(w), tick_count(h));
    let (dx, dy) = (tick_decimals(x0, x1, nx), tick_decimals(y0, y1, ny));
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, ("sans-serif", TITLE_FONT))
        .margin(MARGIN)
        // room for half of the last x tick label
        .margin_right(2 * MARGIN + 4)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc(p.x_label.as_str())
        .y_desc(p.y_label.as_str())
        .x_labels(nx)
        .y_labels(ny)
        .label_style(("sans-serif", TEXT_FONT))
        .x_label_formatter(&|v| format!("{v:.dx$}"))
        .y_label_formatter(&|v| format!("{v:.dy$}"))
        .axis_desc_style(("sans-serif", AXIS_FONT))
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
    // event labels on top of the data, in rows under the top edge, each
    // beside its line
    let base = area.get_base_pixel();
    for ((x, label), &r) in p.markers.iter().zip(&rows) {
        let (px, py) = chart.backend_coord(&(*x, y1));
        area.draw(&Text::new(
            label.clone(),
            (
                px - base.0 + 4,
                py - base.1 + 4 + (r as f64 * line).round() as i32,
            ),
            event_font.clone(),
        ))?;
    }
    if !p.no_legend && p.series.iter().any(|s| !s.name.is_empty()) {
        if let (Legend::FreeSlot, Some(slot)) = (p.legend, free) {
            return draw_slot_legend(p, slot);
        }
        let position = match p.legend {
            Legend::UpperRight | Legend::FreeSlot => SeriesLabelPosition::UpperRight,
            Legend::UpperLeft => SeriesLabelPosition::UpperLeft,
            Legend::LowerRight => SeriesLabelPosition::LowerRight,
            Legend::LowerLeft => SeriesLabelPosition::LowerLeft,
            Legend::MiddleRight => SeriesLabelPosition::MiddleRight,
            Legend::Clearest => {
                let plot = chart.plotting_area();
                let base = plot.get_pixel_range();
                let pts: Vec<(i32, i32)> = p
                    .series
                    .iter()
                    .flat_map(|s| s.points.iter())
                    .filter(|(x, y)| x.is_finite() && y.is_finite())
                    .map(|pt| {
                        let (px, py) = chart.backend_coord(pt);
                        (px - base.0.start, py - base.1.start)
                    })
                    .collect();
                let size = legend_size(p, area);
                let dim = (base.0.end - base.0.start, base.1.end - base.1.start);
                let below_events = (n_rows as f64 * line).round() as i32 + 8;
                let (x, y) = clearest_place(&pts, size, dim, below_events);
                SeriesLabelPosition::Coordinate(x, y)
            }
        };
        chart
            .configure_series_labels()
            .position(position)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .label_font(("sans-serif", TEXT_FONT))
            .draw()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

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

    #[test]
    fn the_clearest_legend_place_avoids_the_points() {
        // a 100 x 100 plot with points everywhere but the lower-left corner
        let pts: Vec<(i32, i32)> = (0..100)
            .step_by(5)
            .flat_map(|x| (0..100).step_by(5).map(move |y| (x, y)))
            .filter(|&(x, y)| !(x < 40 && y > 60))
            .collect();
        assert_eq!(clearest_place(&pts, (30, 30), (100, 100), 5), (5, 65));
        // no points: the first place, upper right, below the event rows
        assert_eq!(clearest_place(&[], (30, 30), (100, 100), 20), (65, 20));
    }

    #[test]
    fn event_labels_that_would_overlap_go_into_another_row() {
        // the second starts inside the first; the third is clear of both
        assert_eq!(
            label_rows(&[(0.0, 100.0), (50.0, 100.0), (300.0, 100.0)]),
            vec![0, 1, 0]
        );
    }

    #[test]
    fn tick_labels_have_the_decimals_their_step_needs() {
        // integer iterations: none; 0..1.9 in steps of 0.2: one; 0..0.25
        // in steps of 0.05: two
        assert_eq!(tick_decimals(1.0, 16.0, 8), 0);
        assert_eq!(tick_decimals(0.0, 1.9, 10), 1);
        assert_eq!(tick_decimals(0.0, 0.25, 10), 2);
    }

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
