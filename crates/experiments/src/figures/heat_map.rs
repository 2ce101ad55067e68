//! Figs. 9-10: slices of the reachable-space map as grey-level heat maps
//! with the ground-truth boundary, a colour bar and a key (feature
//! `figures`).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::draw::{
    left_middle, register_font, tick_count, tick_decimals, AXIS_FONT, TEXT_FONT, TITLE_FONT,
};
use super::FigureError;
use crate::reachable_space::Slice;

const JOINTS: [&str; 3] = ["vergence", "yaw", "pitch"];

/// The ground-truth boundary.
const BOUNDARY: RGBColor = RGBColor(220, 0, 0);
/// Hatching of the truly unreachable cells: visible on black and on white.
const HATCH: RGBColor = RGBColor(86, 180, 233);
/// Width of the key (colour bar and legend) when no grid slot is free.
const KEY_W: u32 = 250;
/// Height of the figure's title.
const TITLE_H: u32 = 40;

/// Grey of probability `p`: white at 0, black at 1.
fn grey(p: f64) -> RGBColor {
    let g = (255.0 * (1.0 - p.clamp(0.0, 1.0))).round() as u8;
    RGBColor(g, g, g)
}

/// Writes `dir/NAME.png` and `dir/NAME.svg`: `slices` as heat maps of the
/// map's P(reachable) (null cells as 0), `cols` per row, each of
/// `panel` px, with the ground-truth boundary drawn along the cell edges,
/// the truly unreachable cells hatched, and a key (colour bar, legend) in
/// the grid's free slot or, if there is none, at the right.
pub fn heat_maps(
    dir: &Path,
    name: &str,
    title: &str,
    slices: &[&Slice],
    cols: usize,
    panel: (u32, u32),
) -> Result<(), FigureError> {
    register_font();
    let err = |e: &dyn std::fmt::Display| FigureError::Draw {
        name: name.to_string(),
        reason: e.to_string(),
    };
    std::fs::create_dir_all(dir).map_err(|e| FigureError::Io {
        path: dir.display().to_string(),
        reason: e.to_string(),
    })?;
    let n = slices.len().max(1);
    let cols = cols.clamp(1, n);
    let rows = n.div_ceil(cols);
    let free_slot = rows * cols > n;
    let width = panel.0 * cols as u32 + if free_slot { 0 } else { KEY_W };
    let size = (width, TITLE_H + panel.1 * rows as u32);
    let png = dir.join(format!("{name}.png"));
    draw(
        BitMapBackend::new(&png, size).into_drawing_area(),
        title,
        slices,
        (rows, cols),
        free_slot,
    )
    .map_err(|e| err(&e))?;
    let svg = dir.join(format!("{name}.svg"));
    draw(
        SVGBackend::new(&svg, size).into_drawing_area(),
        title,
        slices,
        (rows, cols),
        free_slot,
    )
    .map_err(|e| err(&e))
}

type DrawResult<E> = Result<(), DrawingAreaErrorKind<E>>;

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    slices: &[&Slice],
    (rows, cols): (usize, usize),
    free_slot: bool,
) -> DrawResult<DB::ErrorType> {
    root.fill(&WHITE)?;
    let (title_area, body) = root.split_vertically(TITLE_H);
    title_area.draw(&Text::new(
        title.to_string(),
        (title_area.dim_in_pixel().0 as i32 / 2, 10),
        ("sans-serif", TITLE_FONT)
            .into_font()
            .into_text_style(&title_area)
            .pos(plotters::style::text_anchor::Pos::new(
                plotters::style::text_anchor::HPos::Center,
                plotters::style::text_anchor::VPos::Top,
            )),
    ))?;
    let (grid, key) = if free_slot {
        (body, None)
    } else {
        let (w, _) = body.dim_in_pixel();
        let (g, k) = body.split_horizontally(w - KEY_W);
        (g, Some(k))
    };
    let areas = grid.split_evenly((rows, cols));
    for (area, s) in areas.iter().zip(slices) {
        draw_slice(area, s)?;
    }
    match key {
        Some(k) => draw_key(&k),
        None => match areas.get(slices.len()) {
            Some(k) => draw_key(k),
            None => Ok(()),
        },
    }
}

fn draw_slice<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    s: &Slice,
) -> DrawResult<DB::ErrorType> {
    let (nx, ny) = (s.xs_deg.len(), s.ys_deg.len());
    let (x0, x1) = (s.xs_deg[0], s.xs_deg[nx - 1]);
    let (y0, y1) = (s.ys_deg[0], s.ys_deg[ny - 1]);
    let (dx, dy) = (
        (x1 - x0) / (nx.max(2) - 1) as f64,
        (y1 - y0) / (ny.max(2) - 1) as f64,
    );
    let (lx, hx) = (x0 - dx / 2.0, x1 + dx / 2.0);
    let (ly, hy) = (y0 - dy / 2.0, y1 + dy / 2.0);
    let (w, h) = area.dim_in_pixel();
    let (tx, ty) = (tick_count(w), tick_count(h));
    let (ddx, ddy) = (tick_decimals(lx, hx, tx), tick_decimals(ly, hy, ty));
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("{} = {} deg", JOINTS[s.fixed.0], s.fixed.1),
            ("sans-serif", TITLE_FONT),
        )
        .margin(10)
        .x_label_area_size(50)
        .y_label_area_size(62)
        .build_cartesian_2d(lx..hx, ly..hy)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(format!("{} (deg)", JOINTS[s.x_joint]))
        .y_desc(format!("{} (deg)", JOINTS[s.y_joint]))
        .x_labels(tx)
        .y_labels(ty)
        .x_label_formatter(&|v| format!("{v:.ddx$}"))
        .y_label_formatter(&|v| format!("{v:.ddy$}"))
        .label_style(("sans-serif", TEXT_FONT))
        .axis_desc_style(("sans-serif", AXIS_FONT))
        .draw()?;
    let cell = |x: f64, y: f64| [(x - dx / 2.0, y - dy / 2.0), (x + dx / 2.0, y + dy / 2.0)];
    chart.draw_series(s.ys_deg.iter().enumerate().flat_map(|(iy, &y)| {
        s.xs_deg.iter().enumerate().map(move |(ix, &x)| {
            Rectangle::new(cell(x, y), grey(s.p[iy][ix].unwrap_or(0.0)).filled())
        })
    }))?;
    // hatching: one diagonal per cell on every k-th diagonal, so the
    // lines run on across cells about 12 px apart
    let (pw, _) = chart.plotting_area().dim_in_pixel();
    let cell_px = pw as f64 / nx as f64;
    let k = (12.0 / cell_px).round().max(1.0) as usize;
    let mut hatch = Vec::new();
    for iy in 0..ny {
        for ix in 0..nx {
            if !s.truth[iy][ix] && (ix + ny - iy) % k == 0 {
                let [a, b] = cell(s.xs_deg[ix], s.ys_deg[iy]);
                hatch.push(PathElement::new(vec![a, b], HATCH.stroke_width(1)));
            }
        }
    }
    chart.draw_series(hatch)?;
    // the boundary: every cell edge between truths that differ
    let mut edges = Vec::new();
    for iy in 0..ny {
        for ix in 0..nx {
            let (x, y) = (s.xs_deg[ix], s.ys_deg[iy]);
            if ix + 1 < nx && s.truth[iy][ix + 1] != s.truth[iy][ix] {
                let e = x + dx / 2.0;
                edges.push(vec![(e, y - dy / 2.0), (e, y + dy / 2.0)]);
            }
            if iy + 1 < ny && s.truth[iy + 1][ix] != s.truth[iy][ix] {
                let e = y + dy / 2.0;
                edges.push(vec![(x - dx / 2.0, e), (x + dx / 2.0, e)]);
            }
        }
    }
    chart.draw_series(
        edges
            .into_iter()
            .map(|e| PathElement::new(e, BOUNDARY.stroke_width(2))),
    )?;
    Ok(())
}

/// The colour bar (P(reachable), 0 white to 1 black) and the legend of
/// the boundary and the hatching.
fn draw_key<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>) -> DrawResult<DB::ErrorType> {
    let text = left_middle(TEXT_FONT);
    let left = 24i32;
    let top = 86i32;
    let (bar_w, bar_h) = (26i32, 170i32);
    area.draw(&Text::new(
        "map's P(reachable)".to_string(),
        (left, 34),
        left_middle(AXIS_FONT),
    ))?;
    area.draw(&Text::new(
        "(no receptive field: 0)".to_string(),
        (left, 58),
        text.clone(),
    ))?;
    let steps = 100;
    for i in 0..steps {
        let (a, b) = (top + bar_h * i / steps, top + bar_h * (i + 1) / steps);
        let p = 1.0 - (i as f64 + 0.5) / steps as f64;
        area.draw(&Rectangle::new(
            [(left, a), (left + bar_w, b)],
            grey(p).filled(),
        ))?;
    }
    area.draw(&Rectangle::new(
        [(left, top), (left + bar_w, top + bar_h)],
        BLACK.stroke_width(1),
    ))?;
    for (i, v) in ["1.0", "0.75", "0.5", "0.25", "0.0"].iter().enumerate() {
        let y = top + bar_h * i as i32 / 4;
        area.draw(&PathElement::new(
            vec![(left + bar_w, y), (left + bar_w + 6, y)],
            BLACK.stroke_width(1),
        ))?;
        area.draw(&Text::new(
            v.to_string(),
            (left + bar_w + 10, y),
            text.clone(),
        ))?;
    }
    // the legend under the bar
    let mut y = top + bar_h + 30;
    area.draw(&PathElement::new(
        vec![(left, y + 8), (left + bar_w, y + 8)],
        BOUNDARY.stroke_width(3),
    ))?;
    area.draw(&Text::new(
        "true boundary".to_string(),
        (left + bar_w + 10, y + 8),
        text.clone(),
    ))?;
    y += 30;
    area.draw(&Rectangle::new(
        [(left, y), (left + bar_w, y + 18)],
        BLACK.mix(0.5).stroke_width(1),
    ))?;
    for i in 0..4 {
        let a = left + 7 * i - 10;
        let seg = [(a, y + 18), (a + 18, y)];
        // clipped by hand to the swatch
        let clip = |(px, py): (i32, i32)| {
            let c = px.clamp(left, left + bar_w);
            (c, py + (px - c))
        };
        area.draw(&PathElement::new(
            vec![clip(seg[0]), clip(seg[1])],
            HATCH.stroke_width(1),
        ))?;
    }
    area.draw(&Text::new(
        "truly unreachable".to_string(),
        (left + bar_w + 10, y + 9),
        text.clone(),
    ))?;
    area.draw(&Text::new(
        "(unhatched: reachable)".to_string(),
        (left + bar_w + 10, y + 31),
        text,
    ))?;
    Ok(())
}
