//! Vision: projection of the balls into both cameras (oracle mode) and a
//! tiny renderer plus colour segmentation (render mode: the paper's
//! attention system, section 5.4, finds the green hand ball and the red
//! target by colour; here each centre is the circle fitted to the ball's
//! visible rim, so one ball partly hiding the other does not bias it).

use crate::body::StereoPoint;
use crate::camera::Camera;
use crate::head::HeadFrames;
use nalgebra::{Isometry3, Matrix3, Vector2, Vector3};
use std::path::Path;
use std::sync::Arc;

/// A ball in the world: centre (root frame, m) and radius (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ball {
    /// Centre in the root frame.
    pub centre: Vector3<f64>,
    /// Radius.
    pub radius: f64,
}

/// Image coordinates (top-left origin) of a root-frame point seen by a camera
/// with pose `eye` (camera -> root); None when behind the camera.
pub fn project(camera: &Camera, eye: &Isometry3<f64>, p: &Vector3<f64>) -> Option<Vector2<f64>> {
    camera.project(&eye.inverse_transform_point(&(*p).into()).coords)
}

/// The two cameras' view of a point, relative to the *nominal* principal
/// points `pp` (what the robot believes the image centre is). With `bounded`
/// only points inside the image are reported (detection); without, every
/// point in front of the camera (ground-truth metrics).
pub fn perceive(
    cameras: &[Camera; 2],
    frames: &HeadFrames,
    pp: &[Vector2<f64>; 2],
    p: &Vector3<f64>,
    bounded: bool,
) -> StereoPoint {
    let see = |i: usize| {
        let uv = project(&cameras[i], &frames.eyes[i], p)?;
        (!bounded || cameras[i].contains(&uv)).then(|| uv - pp[i])
    };
    StereoPoint {
        left: see(0),
        right: see(1),
    }
}

/// Rotate the visual state's (x1, x2) by `angle` (docs/design.md, section
/// Perturbations: a true rotation) keeping the disparity x0 and the vertical disparity: both
/// images are shifted by the same vector. A point seen by one eye only is
/// rotated about the principal point.
pub fn rotate_visual(s: &StereoPoint, angle: f64) -> StereoPoint {
    if angle == 0.0 {
        return *s;
    }
    let rot = nalgebra::Rotation2::new(angle);
    match (s.left, s.right) {
        (Some(l), Some(r)) => {
            let m = 0.5 * (l + r);
            let shift = rot * m - m;
            StereoPoint {
                left: Some(l + shift),
                right: Some(r + shift),
            }
        }
        (l, r) => StereoPoint {
            left: l.map(|p| rot * p),
            right: r.map(|p| rot * p),
        },
    }
}

/// An 8-bit RGB image, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct RgbImage {
    /// Width (px).
    pub width: u32,
    /// Height (px).
    pub height: u32,
    /// `width * height * 3` bytes.
    pub data: Vec<u8>,
}

/// Error writing an image.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    /// File system error.
    #[error("writing {path}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// PNG encoder error.
    #[error("encoding {path}: {message}")]
    Png {
        /// The file.
        path: String,
        /// The cause.
        message: String,
    },
}

impl RgbImage {
    /// Write as an 8-bit RGB PNG.
    pub fn write_png(&self, path: &Path) -> Result<(), ImageError> {
        let name = path.display().to_string();
        let file = std::fs::File::create(path).map_err(|source| ImageError::Io {
            path: name.clone(),
            source,
        })?;
        let mut enc = png::Encoder::new(std::io::BufWriter::new(file), self.width, self.height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let png_err = |e: png::EncodingError| ImageError::Png {
            path: name.clone(),
            message: e.to_string(),
        };
        let mut w = enc.write_header().map_err(png_err)?;
        w.write_image_data(&self.data).map_err(png_err)?;
        w.finish().map_err(png_err)
    }
}

/// Colour of a ball: the paper's green hand marker or the red target.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BallColour {
    /// The hand marker.
    Green,
    /// The target.
    Red,
}

impl BallColour {
    fn index(self) -> usize {
        match self {
            Self::Green => 0,
            Self::Red => 1,
        }
    }
}

/// Pixel classes of the segmentation (`classify`).
const BACKGROUND: u8 = 0;
const GREEN: u8 = 1;
const RED: u8 = 2;
/// Beyond the image edge: no boundary evidence either way.
const OUTSIDE: u8 = 3;
/// Flag on a coarse sample already assigned to a blob.
const VISITED: u8 = 0x80;

/// Colour class of one RGB pixel: a saturated green or red, else background
/// (the textured background is grey-brown, never in either class).
#[inline]
fn classify(px: &[u8]) -> u8 {
    let (r, g, b) = (px[0], px[1], px[2]);
    // x > 100 && x > y + 60 <=> x > 100 && x - 60 > y; evaluated without
    // branches (`&` on bools): the textured background would mispredict
    let green = (g > 100) & (g.wrapping_sub(60) > r) & (g.wrapping_sub(60) > b);
    let red = (r > 100) & (r.wrapping_sub(60) > g) & (r.wrapping_sub(60) > b);
    // GREEN = 1, RED = 2; both at once is impossible
    u8::from(green) | (u8::from(red) << 1)
}

/// Steps of the shading table over `d^2 / r^2` in [0, 1].
const SHADE_STEPS: usize = 256;

/// Shaded colours by `d^2 / r^2` (Lambert-like: bright centre, rim at 0.6
/// of full brightness, which keeps the rim inside its colour class).
fn shade_table() -> &'static [[[u8; 3]; SHADE_STEPS + 1]; 2] {
    static TABLE: std::sync::OnceLock<[[[u8; 3]; SHADE_STEPS + 1]; 2]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let full = [[30.0, 225.0, 45.0], [230.0, 30.0, 35.0]];
        let mut t = [[[0u8; 3]; SHADE_STEPS + 1]; 2];
        for (c, rgb) in full.iter().enumerate() {
            for (k, e) in t[c].iter_mut().enumerate() {
                let s = 0.6 + 0.4 * (1.0 - k as f64 / SHADE_STEPS as f64).sqrt();
                *e = rgb.map(|v: f64| (v * s) as u8);
            }
        }
        t
    })
}

/// A pixel rectangle `[x0, x1) x [y0, y1)` (the default is empty).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Rect {
    /// First column.
    pub x0: usize,
    /// One past the last column.
    pub x1: usize,
    /// First row.
    pub y0: usize,
    /// One past the last row.
    pub y1: usize,
}

/// Draw a shaded disc of radius `r` (px) centred at `c` (image coordinates,
/// top-left origin); a pixel is painted when its centre lies in the disc.
/// Returns the rectangle of rows and columns it may have painted (None when
/// nothing lies in the image), so a renderer can undo it cheaply.
pub fn draw_ball(img: &mut RgbImage, c: Vector2<f64>, r: f64, colour: BallColour) -> Option<Rect> {
    draw_ball_rows(img, c, r, colour, 1)
}

/// [`draw_ball`] painting only the rows whose index is a multiple of
/// `row_step` (the rectangle returned still spans every row).
fn draw_ball_rows(
    img: &mut RgbImage,
    c: Vector2<f64>,
    r: f64,
    colour: BallColour,
    row_step: usize,
) -> Option<Rect> {
    if !(r.is_finite() && r > 0.0 && c.x.is_finite() && c.y.is_finite()) {
        return None;
    }
    let (w, h) = (f64::from(img.width), f64::from(img.height));
    let x0 = (c.x - r).floor().max(0.0);
    let x1 = (c.x + r).ceil().min(w);
    let y0 = (c.y - r).floor().max(0.0);
    let y1 = (c.y + r).ceil().min(h);
    if x0 >= x1 || y0 >= y1 {
        return None;
    }
    let rect = Rect {
        x0: x0 as usize,
        x1: x1 as usize,
        y0: y0 as usize,
        y1: y1 as usize,
    };
    let table = &shade_table()[colour.index()];
    let (r2, inv_r2) = (r * r, 1.0 / (r * r));
    let stride = img.width as usize * 3;
    for y in (rect.y0.next_multiple_of(row_step)..rect.y1).step_by(row_step) {
        let dy = y as f64 + 0.5 - c.y;
        let rem = r2 - dy * dy;
        if rem < 0.0 {
            continue;
        }
        // the columns whose centres lie within the chord of this row
        let half = rem.sqrt();
        let xa = ceil(c.x - half - 0.5).max(x0) as usize;
        let xb = (floor(c.x + half - 0.5) + 1.0).min(x1).max(0.0) as usize;
        let row = &mut img.data[y * stride..(y + 1) * stride];
        if xa >= xb {
            continue;
        }
        // k = SHADE_STEPS d^2 / r^2 in 16.16 fixed point, stepped along the
        // row by its first and (constant) second difference
        let scale = SHADE_STEPS as f64 * inv_r2 * 65536.0;
        let dx = xa as f64 + 0.5 - c.x;
        let mut k = ((dx * dx + dy * dy) * scale) as i64;
        let mut dk = ((2.0 * dx + 1.0) * scale) as i64;
        let ddk = (2.0 * scale) as i64;
        for px in row[xa * 3..xb * 3].chunks_exact_mut(3) {
            px.copy_from_slice(&table[(k >> 16).clamp(0, SHADE_STEPS as i64) as usize]);
            k += dk;
            dk += ddk;
        }
    }
    Some(rect)
}

/// `v.floor()` for |v| < 2^52 without a libm call (per disc row).
#[inline]
fn floor(v: f64) -> f64 {
    let t = v as i64 as f64;
    if t > v {
        t - 1.0
    } else {
        t
    }
}

/// `v.ceil()` for |v| < 2^52 without a libm call.
#[inline]
fn ceil(v: f64) -> f64 {
    -floor(-v)
}

/// Copy `rect` of `src` into `dst` (same size), in the rows painted with
/// `row_step` (the others still hold `src`).
fn restore(dst: &mut RgbImage, src: &RgbImage, rect: &Rect, row_step: usize) {
    let stride = dst.width as usize * 3;
    for y in (rect.y0.next_multiple_of(row_step)..rect.y1).step_by(row_step) {
        let (a, b) = (y * stride + rect.x0 * 3, y * stride + rect.x1 * 3);
        dst.data[a..b].copy_from_slice(&src.data[a..b]);
    }
}

/// Renderer and segmenter for one stereo pair; owns its frame buffers and
/// scratch space so a frame costs no allocation, and repaints only the
/// pixels the previous frame's balls covered.
#[derive(Debug, Clone)]
pub struct StereoRenderer {
    /// Shared between clones (never written).
    background: Arc<[RgbImage; 2]>,
    /// Copied on a clone's first render only: cloning a simulator to ask
    /// it a ground-truth question costs no image copy.
    frames: Arc<[RgbImage; 2]>,
    /// Rectangles painted over the background in each frame, and the row
    /// step they were painted with.
    drawn: [[Option<(Rect, usize)>; 2]; 2],
    /// Whether no background pixel is green or red (true for the texture
    /// of [`Self::new`]): then the segmenter need scan only `drawn`.
    colourless: [bool; 2],
    segmenter: Segmenter,
}

impl StereoRenderer {
    /// Buffers for the two cameras, with a textured, low-saturation background
    /// (grey-brown tiles and stripes: never inside a ball's colour class).
    pub fn new(cameras: &[Camera; 2]) -> Self {
        let bg = |c: &Camera| {
            let (w, h) = (c.width, c.height);
            let mut data = Vec::with_capacity((w * h * 3) as usize);
            for y in 0..h {
                for x in 0..w {
                    let tile = ((x / 20) + (y / 20)) % 2;
                    let stripe = ((f64::from(x) * 0.21 + f64::from(y) * 0.13).sin() * 18.0) as i32;
                    let base = if tile == 0 { 150 } else { 105 } + stripe;
                    let v = base.clamp(40, 220);
                    data.extend_from_slice(&[(v + 12) as u8, (v + 4) as u8, v as u8]);
                }
            }
            RgbImage {
                width: w,
                height: h,
                data,
            }
        };
        let background = Arc::new([bg(&cameras[0]), bg(&cameras[1])]);
        let colourless = |img: &RgbImage| {
            img.data
                .chunks_exact(3)
                .all(|px| classify(px) == BACKGROUND)
        };
        Self {
            colourless: [colourless(&background[0]), colourless(&background[1])],
            frames: Arc::clone(&background),
            background,
            drawn: [[None; 2]; 2],
            segmenter: Segmenter::default(),
        }
    }

    /// The last rendered left and right frames.
    pub fn frames(&self) -> &[RgbImage; 2] {
        &self.frames
    }

    /// Render both eyes: the background, then the balls far to near by their
    /// centres' distance from the eye (for two spheres that do not
    /// interpenetrate, the nearer one is in front where they overlap), each
    /// a shaded disc of its apparent radius at its projected centre (the
    /// perspective ellipse of a sphere is ignored: the paper's detector
    /// locates the ball centre "with pixel precision").
    pub fn render(
        &mut self,
        cameras: &[Camera; 2],
        frames: &HeadFrames,
        hand: &Ball,
        target: Option<&Ball>,
    ) {
        self.render_rows(cameras, frames, hand, target, 1);
    }

    /// Render the rows the segmenter reads ([`READ_ROW_STEP`]) and detect
    /// the balls in them ([`Self::segment`]): what the attention system
    /// needs, at half the painting. [`Self::frames`] then holds the balls in
    /// those rows only; [`Self::render`] paints whole images.
    pub fn render_and_segment(
        &mut self,
        cameras: &[Camera; 2],
        frames: &HeadFrames,
        hand: &Ball,
        target: Option<&Ball>,
        pp: &[Vector2<f64>; 2],
    ) -> (StereoPoint, StereoPoint) {
        self.render_rows(cameras, frames, hand, target, READ_ROW_STEP);
        let mut found = [[None; 2]; 2];
        for (i, f) in found.iter_mut().enumerate() {
            let img = &self.frames[i];
            *f = if self.colourless[i] {
                let mut regions = [Rect::default(); 2];
                let painted = self.drawn[i].iter().flatten().map(|(rect, _)| *rect);
                let n = regions.iter_mut().zip(painted).map(|(r, p)| *r = p).count();
                self.segmenter.detect_in(img, &regions[..n])
            } else {
                self.segmenter.detect(img)
            };
        }
        stereo_pair(found, pp)
    }

    #[allow(clippy::needless_range_loop)] // i indexes cameras, eyes and frames
    fn render_rows(
        &mut self,
        cameras: &[Camera; 2],
        frames: &HeadFrames,
        hand: &Ball,
        target: Option<&Ball>,
        row_step: usize,
    ) {
        let images = Arc::make_mut(&mut self.frames);
        for i in 0..2 {
            let img = &mut images[i];
            for (rect, step) in self.drawn[i].iter_mut().filter_map(Option::take) {
                restore(img, &self.background[i], &rect, step);
            }
            let eye = &frames.eyes[i];
            let mut balls = [None, None];
            for (k, (b, c)) in std::iter::once((hand, BallColour::Green))
                .chain(target.map(|t| (t, BallColour::Red)))
                .enumerate()
            {
                let pc = eye.inverse_transform_point(&b.centre.into()).coords;
                balls[k] = Some((pc.norm(), pc, b.radius, c));
            }
            if let [Some(a), Some(b)] = &balls {
                if b.0 > a.0 {
                    balls.swap(0, 1);
                }
            }
            for (k, (_, pc, radius, colour)) in balls.into_iter().flatten().enumerate() {
                if let Some(uv) = cameras[i].project(&pc) {
                    let r = cameras[i].apparent_radius(radius, &pc);
                    self.drawn[i][k] =
                        draw_ball_rows(img, uv, r, colour, row_step).map(|rect| (rect, row_step));
                }
            }
        }
    }

    /// Detect the balls in both frames ([`Segmenter::detect`]): the green
    /// (hand) and the red (target) centres, relative to the nominal
    /// principal points `pp`.
    pub fn segment(&mut self, pp: &[Vector2<f64>; 2]) -> (StereoPoint, StereoPoint) {
        let left = self.segmenter.detect(&self.frames[0]);
        let right = self.segmenter.detect(&self.frames[1]);
        stereo_pair([left, right], pp)
    }
}

/// The hand's and the target's stereo points from the left and the right
/// image's detections, relative to the nominal principal points `pp`.
fn stereo_pair(
    [[gl, rl], [gr, rr]]: [[Option<BallDetection>; 2]; 2],
    pp: &[Vector2<f64>; 2],
) -> (StereoPoint, StereoPoint) {
    let rel = |d: Option<BallDetection>, i: usize| d.map(|d| d.centre - pp[i]);
    (
        StereoPoint {
            left: rel(gl, 0),
            right: rel(gr, 1),
        },
        StereoPoint {
            left: rel(rl, 0),
            right: rel(rr, 1),
        },
    )
}

/// One ball found in an image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BallDetection {
    /// Centre (image coordinates, top-left origin, px).
    pub centre: Vector2<f64>,
    /// Radius of the fitted circle (px); None when too little of the
    /// rim borders the background and the centre is the middle of the
    /// blob's bounding box (a small unoccluded blob).
    pub radius: Option<f64>,
    /// Estimated pixels of the blob: between the ends of the traced rows
    /// (for a partly hidden ball, including the occluder's pixels between
    /// them).
    pub pixels: u32,
    /// Rim points that border the background (used for the fit).
    pub rim_points: u32,
}

/// Spacing of the coarse scan (px) along a row and between rows. The cost
/// of the scan is the image rows it reads (a row's samples share its cache
/// lines), hence dense along rows and sparse across: every unoccluded ball
/// of radius above half the cell diagonal (4.5 px; balls within reach are
/// 10-35 px) contains a sample, and a partly hidden ball is found while its
/// visible part is about 4 px wide or 8 px tall (two touching 25 px balls:
/// up to ~80% hidden).
const GRID_X: usize = 4;
/// See [`GRID_X`].
const GRID_Y: usize = 8;
/// The row scans of the refinement cover this much (px) beyond the
/// outermost samples of a blob: a disc reaches at most about one grid step
/// further.
const WINDOW_MARGIN: usize = GRID_X + 2;
/// Rows traced per rim row: every other row gives ~2 r rim points for a
/// ball of radius r, plenty to average the pixel quantisation.
const ROW_STEP: isize = 2;
/// The segmenter reads only the image rows whose index is a multiple of
/// this: its coarse rows (from row `GRID_Y / 2`, every `GRID_Y`), the rows
/// it traces (`ROW_STEP` apart from a coarse row) and the points it checks
/// inside a fitted circle. A renderer feeding it need paint no other row.
pub const READ_ROW_STEP: usize = ROW_STEP as usize;
const _: () =
    assert!(GRID_Y.is_multiple_of(READ_ROW_STEP) && (GRID_Y / 2).is_multiple_of(READ_ROW_STEP));
/// Fewest pixels a blob needs to count as a detection (rejects specks).
const MIN_BLOB_PIXELS: u32 = 4;
/// Fewest rim points for a circle fit (3 determine a circle; more
/// average the pixel quantisation).
const MIN_RIM_POINTS: usize = 8;

/// A grid cell's coordinates packed into one word (x low, y high).
#[inline]
fn pack(x: usize, y: usize) -> u32 {
    (x as u32) | ((y as u32) << 16)
}

#[inline]
fn unpack(p: u32) -> (usize, usize) {
    ((p & 0xffff) as usize, (p >> 16) as usize)
}

/// Offsets (plus one) of the 8 neighbours of a grid cell.
const NEIGHBOURS: [(usize, usize); 8] = [
    (0, 0),
    (1, 0),
    (2, 0),
    (0, 1),
    (2, 1),
    (0, 2),
    (1, 2),
    (2, 2),
];

/// The attention system's ball finder. A coarse scan of the whole image
/// (every `GRID_X`-th pixel of every `GRID_Y`-th row) finds the blobs of each
/// colour; then, from a sample of the largest blob of each colour, the blob
/// is traced in every `ROW_STEP`-th row: its left and right ends, found by
/// walking from the ends in the previous row (a few pixels per row; a row
/// where the ball meets the other colour is scanned whole). The ends that
/// border the *background* are points of the ball's rim; ends that border
/// the other colour (one ball occluding the other) or the image edge are
/// not and are left out. The centre is the least-squares circle through the
/// rim points, so a partly hidden ball is located by its visible rim where
/// a centroid would be pulled away from the occluder. Holds scratch
/// buffers only: nothing carries over from one image to the next.
#[derive(Debug, Clone, Default)]
pub struct Segmenter {
    /// Classes of the coarse samples (`VISITED` marks those in a blob).
    grid: Vec<u8>,
    /// The coarse samples of either colour.
    hits: Vec<u32>,
    stack: Vec<u32>,
    rim: Vec<Vector2<f64>>,
}

/// A connected set of coarse samples of one colour.
#[derive(Debug, Clone, Copy)]
struct GridBlob {
    samples: u32,
    /// One sample of the blob (pixel coordinates).
    seed: (usize, usize),
    gx0: usize,
    gx1: usize,
}

/// Class of pixel `x` of an image row; `OUTSIDE` past either end (`x`
/// may be `usize::MAX` for the pixel left of the first).
#[inline]
fn class_in(row: &[u8], x: usize) -> u8 {
    if x < row.len() / 3 {
        classify(&row[x * 3..x * 3 + 3])
    } else {
        OUTSIDE
    }
}

impl Segmenter {
    /// A segmenter with empty scratch buffers.
    pub fn new() -> Self {
        Self::default()
    }

    /// The green (index 0) and the red (index 1) ball in `img`, if seen.
    pub fn detect(&mut self, img: &RgbImage) -> [Option<BallDetection>; 2] {
        self.detect_regions(img, None)
    }

    /// [`Self::detect`] for an image whose pixels outside `regions` are all
    /// background (not green, not red): a renderer that paints balls over a
    /// colourless background knows where it painted. The answer is the
    /// same as `detect`'s; the coarse scan reads only the regions' samples.
    /// A coloured pixel outside the regions is not seen.
    pub fn detect_in(&mut self, img: &RgbImage, regions: &[Rect]) -> [Option<BallDetection>; 2] {
        self.detect_regions(img, Some(regions))
    }

    fn detect_regions(
        &mut self,
        img: &RgbImage,
        regions: Option<&[Rect]>,
    ) -> [Option<BallDetection>; 2] {
        let (w, h) = (img.width as usize, img.height as usize);
        if w == 0 || h == 0 || img.data.len() != w * h * 3 {
            return [None, None];
        }
        let (gw, gh) = (w.div_ceil(GRID_X), h.div_ceil(GRID_Y));
        let sample_x = |g: usize| (g * GRID_X + GRID_X / 2).min(w - 1);
        // the last read row, for images shorter than a grid row
        let last_row = (h - 1) / READ_ROW_STEP * READ_ROW_STEP;
        let sample_y = |g: usize| (g * GRID_Y + GRID_Y / 2).min(last_row);
        // the grid has a one-cell background border, so that the flood
        // fill's neighbours need no bounds checks
        let pw = gw + 2;
        self.grid.clear();
        self.grid.resize(pw * (gh + 2), BACKGROUND);
        self.hits.clear();
        if let Some(regions) = regions {
            for gy in 0..gh {
                let y = sample_y(gy);
                // the cells whose samples lie in a region covering this row
                // (and those between two such regions: background anyway)
                let (mut ga, mut gb) = (gw, 0);
                for r in regions.iter().filter(|r| r.y0 <= y && y < r.y1) {
                    let mut a = r.x0.saturating_sub(GRID_X / 2) / GRID_X;
                    while a < gw && sample_x(a) < r.x0 {
                        a += 1;
                    }
                    let mut b = a;
                    while b < gw && sample_x(b) < r.x1 {
                        b += 1;
                    }
                    if a < b {
                        (ga, gb) = (ga.min(a), gb.max(b));
                    }
                }
                let row = &img.data[y * w * 3..(y + 1) * w * 3];
                let base = (gy + 1) * pw + 1;
                for gx in ga..gb {
                    let x = sample_x(gx) * 3;
                    let c = classify(&row[x..x + 3]);
                    self.grid[base + gx] = c;
                    if c != BACKGROUND {
                        self.hits.push(pack(gx, gy));
                    }
                }
            }
        } else {
            // whole grid cells of a row, then the last (clamped) sample
            let full = w / GRID_X;
            for gy in 0..gh {
                let y = sample_y(gy);
                let row = &img.data[y * w * 3..(y + 1) * w * 3];
                let base = (gy + 1) * pw + 1;
                let cells = &mut self.grid[base..base + gw];
                let samples = row
                    .chunks_exact(GRID_X * 3)
                    .map(|cell| &cell[GRID_X / 2 * 3..GRID_X / 2 * 3 + 3]);
                for (c, px) in cells[..full].iter_mut().zip(samples) {
                    *c = classify(px);
                }
                for (gx, c) in cells.iter_mut().enumerate().skip(full) {
                    let x = sample_x(gx) * 3;
                    *c = classify(&row[x..x + 3]);
                }
                for (gx, &c) in cells.iter().enumerate() {
                    if c != BACKGROUND {
                        self.hits.push(pack(gx, gy));
                    }
                }
            }
        }
        let blobs = self.grid_blobs(gw, w, h);
        let mut out = [None, None];
        for (k, blob) in blobs.iter().enumerate() {
            if let Some(b) = blob {
                let span = (
                    sample_x(b.gx0).saturating_sub(WINDOW_MARGIN),
                    (sample_x(b.gx1) + WINDOW_MARGIN + 1).min(w),
                );
                out[k] = self.locate(img, b.seed, span, k as u8 + 1);
            }
        }
        out
    }

    /// The largest 8-connected blob of coarse samples of each colour.
    fn grid_blobs(&mut self, gw: usize, w: usize, h: usize) -> [Option<GridBlob>; 2] {
        let pw = gw + 2;
        let at = |p: u32| {
            let (x, y) = unpack(p);
            (y + 1) * pw + x + 1
        };
        let mut best: [Option<GridBlob>; 2] = [None, None];
        for i in 0..self.hits.len() {
            let start = self.hits[i];
            let class = self.grid[at(start)];
            if class & VISITED != 0 {
                continue;
            }
            let (sx, sy) = unpack(start);
            let mut b = GridBlob {
                samples: 0,
                seed: (
                    (sx * GRID_X + GRID_X / 2).min(w - 1),
                    (sy * GRID_Y + GRID_Y / 2).min((h - 1) / READ_ROW_STEP * READ_ROW_STEP),
                ),
                gx0: sx,
                gx1: sx,
            };
            self.grid[at(start)] |= VISITED;
            self.stack.clear();
            self.stack.push(start);
            while let Some(g) = self.stack.pop() {
                let (x, y) = unpack(g);
                b.samples += 1;
                b.gx0 = b.gx0.min(x);
                b.gx1 = b.gx1.max(x);
                // the 8 neighbours: padded coordinates (x + dx, y + dy)
                for (dx, dy) in NEIGHBOURS {
                    let n = (y + dy) * pw + x + dx;
                    // a visited sample no longer equals its class; the
                    // border is background, so a match is inside the grid
                    if self.grid[n] == class {
                        self.grid[n] |= VISITED;
                        self.stack.push(pack(x + dx - 1, y + dy - 1));
                    }
                }
            }
            let slot = &mut best[usize::from(class - 1)];
            if slot.is_none_or(|s| b.samples > s.samples) {
                *slot = Some(b);
            }
        }
        best
    }

    /// Locate the ball of `class` whose blob contains pixel `seed`: trace
    /// the blob's rows up and down from the seed row (the rows of a
    /// connected blob are contiguous), collect the rim points (midpoints of
    /// the pixel edges between an end pixel and the background beyond it),
    /// fit a circle. `span` bounds the whole-row scans.
    fn locate(
        &mut self,
        img: &RgbImage,
        seed: (usize, usize),
        span: (usize, usize),
        class: u8,
    ) -> Option<BallDetection> {
        let (w, h) = (img.width as usize, img.height as usize);
        let other = if class == GREEN { RED } else { GREEN };
        self.rim.clear();
        let (mut n, mut occluded, mut clipped) = (0u32, false, false);
        let (mut x0, mut x1, mut y0, mut y1) = (usize::MAX, 0, usize::MAX, 0);
        let row_of = |y: usize| &img.data[y * w * 3..(y + 1) * w * 3];
        let mut record = |y: usize, (l, r): (usize, usize)| {
            let row = row_of(y);
            n += ((r - l + 1) * ROW_STEP as usize) as u32;
            (x0, x1, y0, y1) = (x0.min(l), x1.max(r), y0.min(y), y1.max(y));
            let (bl, br) = (class_in(row, l.wrapping_sub(1)), class_in(row, r + 1));
            let yc = y as f64 + 0.5;
            if bl == BACKGROUND {
                self.rim.push(Vector2::new(l as f64, yc));
            }
            if br == BACKGROUND {
                self.rim.push(Vector2::new(r as f64 + 1.0, yc));
            }
            occluded |= bl == other || br == other;
            clipped |= bl == OUTSIDE || br == OUTSIDE;
        };
        let first = row_ends(row_of(seed.1), seed.0, seed.0, class, other, span)?;
        record(seed.1, first);
        for dir in [-1isize, 1] {
            let (mut y, mut ends) = (seed.1 as isize, first);
            loop {
                y += dir * ROW_STEP;
                if y < 0 || y >= h as isize {
                    break;
                }
                match row_ends(row_of(y as usize), ends.0, ends.1, class, other, span) {
                    Some(e) => {
                        ends = e;
                        record(y as usize, e);
                    }
                    None => break,
                }
            }
        }
        if n < MIN_BLOB_PIXELS {
            return None;
        }
        let extent = (x1 - x0).max(y1 - y0) as f64 + 1.0;
        let rim_mean = if self.rim.is_empty() {
            Vector2::zeros()
        } else {
            self.rim.iter().sum::<Vector2<f64>>() / self.rim.len() as f64
        };
        // The rim must constrain the circle: the fitted circle may not be
        // much larger than the visible blob, and must contain the mean of
        // its rim points (the middle of the visible arc's chord).
        let fit = (self.rim.len() >= MIN_RIM_POINTS)
            .then(|| fit_circle(&self.rim))
            .flatten()
            .filter(|(c, r)| *r < 1.5 * extent + 2.0 && (c - rim_mean).norm() < *r)
            .filter(|(c, r)| !background_inside(img, c, 0.8 * r));
        // rows within one step of the top or bottom edge may run off it
        clipped |= y0 < ROW_STEP as usize || y1 + ROW_STEP as usize >= h;
        let centre = match fit {
            Some((c, _)) => c,
            // the middle of a partly hidden or cut-off ball is off its
            // centre: better no detection than a biased one
            None if occluded || clipped => return None,
            None => Vector2::new(0.5 * (x0 + x1 + 1) as f64, 0.5 * (y0 + y1 + 1) as f64),
        };
        // as in oracle mode, a ball is seen when its centre is in the image
        let inside =
            centre.x >= 0.0 && centre.y >= 0.0 && centre.x < w as f64 && centre.y < h as f64;
        inside.then_some(BallDetection {
            centre,
            radius: fit.map(|f| f.1),
            pixels: n,
            rim_points: self.rim.len() as u32,
        })
    }
}

/// Whether any of 16 points on the circle of radius `r` about `c` (those in
/// the image) is background: inside a correctly fitted ball every point is
/// the ball's colour or its occluder's, while a circle fitted to a short,
/// noisy arc of a mostly hidden ball strays over the background.
fn background_inside(img: &RgbImage, c: &Vector2<f64>, r: f64) -> bool {
    // the 16 directions, computed once (a sin/cos pair per point and frame
    // was a visible part of render mode's cost)
    static DIRS: std::sync::OnceLock<[(f64, f64); 16]> = std::sync::OnceLock::new();
    let dirs = DIRS.get_or_init(|| {
        std::array::from_fn(|k| {
            let a = k as f64 * std::f64::consts::TAU / 16.0;
            (a.cos(), a.sin())
        })
    });
    let (w, h) = (img.width as usize, img.height as usize);
    dirs.iter().any(|&(cos, sin)| {
        let (x, y) = (c.x + r * cos, c.y + r * sin);
        if x < 0.0 || y < 0.0 || x >= w as f64 || y >= h as f64 {
            return false;
        }
        // the nearest read row at or above
        let (x, y) = (x as usize, y as usize / READ_ROW_STEP * READ_ROW_STEP);
        classify(&img.data[(y * w + x) * 3..(y * w + x) * 3 + 3]) == BACKGROUND
    })
}

/// First and last pixel of `class` in an image row, from the previous
/// row's ends `(gl, gr)`: each end walks outwards while the class goes on,
/// or inwards over background until the class starts. Where the walk meets
/// the other colour (`other`), an end may lie beyond it, and the whole
/// `span` of the row is scanned instead. None when the row has no pixel of
/// the class.
fn row_ends(
    row: &[u8],
    gl: usize,
    gr: usize,
    class: u8,
    other: u8,
    span: (usize, usize),
) -> Option<(usize, usize)> {
    // the first pixel of the class from the left and the last from the
    // right (the pixels between are not read)
    let scan = || {
        let (a, b) = (span.0, span.1.min(row.len() / 3));
        let l = (a..b).find(|&x| classify(&row[x * 3..x * 3 + 3]) == class)?;
        let r = (l..b)
            .rev()
            .find(|&x| classify(&row[x * 3..x * 3 + 3]) == class)?;
        Some((l, r))
    };
    let l = match class_in(row, gl) {
        c if c == class => {
            let mut x = gl;
            while x > 0 && class_in(row, x - 1) == class {
                x -= 1;
            }
            if x > 0 && class_in(row, x - 1) == other {
                return scan();
            }
            x
        }
        BACKGROUND => {
            let mut x = gl;
            while x < gr && class_in(row, x) == BACKGROUND {
                x += 1;
            }
            match class_in(row, x) {
                c if c == class => x,
                // only background under the previous row: past the blob's
                // end (its rows overlap from one to the next)
                BACKGROUND => return None,
                _ => return scan(),
            }
        }
        _ => return scan(),
    };
    let r = match class_in(row, gr) {
        c if c == class => {
            let mut x = gr;
            while class_in(row, x + 1) == class {
                x += 1;
            }
            if class_in(row, x + 1) == other {
                return scan();
            }
            x
        }
        BACKGROUND => {
            let mut x = gr;
            while x > l && class_in(row, x) == BACKGROUND {
                x -= 1;
            }
            if class_in(row, x) != class {
                return scan();
            }
            x
        }
        _ => return scan(),
    };
    Some((l, r))
}

/// Least-squares circle through `pts`: the algebraic (Kasa) fit as a start,
/// then Gauss-Newton on the geometric distances (unbiased also for a short
/// arc, where the algebraic fit shrinks the circle). None if degenerate.
pub fn fit_circle(pts: &[Vector2<f64>]) -> Option<(Vector2<f64>, f64)> {
    if pts.len() < 3 {
        return None;
    }
    let m = pts.iter().sum::<Vector2<f64>>() / pts.len() as f64;
    // Kasa: u^2 + v^2 = a u + b v + c, linear least squares (centred at m)
    let (mut ata, mut atz) = (Matrix3::<f64>::zeros(), Vector3::<f64>::zeros());
    for p in pts {
        let d = p - m;
        let row = Vector3::new(d.x, d.y, 1.0);
        ata += row * row.transpose();
        atz += row * d.norm_squared();
    }
    let s = ata.lu().solve(&atz)?;
    let mut c = m + Vector2::new(0.5 * s.x, 0.5 * s.y);
    let mut r = (s.z + 0.25 * (s.x * s.x + s.y * s.y)).max(0.0).sqrt();
    for _ in 0..10 {
        let (mut jtj, mut jtr) = (Matrix3::<f64>::zeros(), Vector3::<f64>::zeros());
        for p in pts {
            let d = p - c;
            let rho = d.norm();
            if rho < 1e-12 {
                continue;
            }
            let j = Vector3::new(-d.x / rho, -d.y / rho, -1.0);
            jtj += j * j.transpose();
            jtr += j * (rho - r);
        }
        let step = jtj.lu().solve(&(-jtr))?;
        c += Vector2::new(step.x, step.y);
        r += step.z;
        if step.norm() < 1e-3 {
            break;
        }
    }
    (c.x.is_finite() && c.y.is_finite() && r.is_finite() && r > 0.0).then_some((c, r))
}
