//! Vision: projection of the balls into both cameras (oracle mode) and a
//! tiny renderer plus colour segmentation (render mode: the paper's
//! attention system finds the green hand ball and the red target by colour
//! and centroid). docs/design.md, section Cameras and vision.

use crate::body::StereoPoint;
use crate::camera::Camera;
use crate::head::HeadFrames;
use nalgebra::{Isometry3, Vector2, Vector3};
use std::path::Path;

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
    #[error("writing {path}: {source}")]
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

/// Colour class of the segmentation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Colour {
    Green,
    Red,
}

/// Fewest pixels a blob needs to count as a detection (rejects specks).
const MIN_BLOB_PIXELS: u32 = 4;

/// Renderer and segmenter for one stereo pair; owns its frame buffers so a
/// frame costs no allocation.
#[derive(Debug, Clone)]
pub struct StereoRenderer {
    background: [RgbImage; 2],
    /// The last rendered left and right frames.
    pub frames: [RgbImage; 2],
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
        let background = [bg(&cameras[0]), bg(&cameras[1])];
        Self {
            frames: background.clone(),
            background,
        }
    }

    /// Render both eyes: background, then the balls far to near (so the nearer
    /// ball occludes), each drawn as a shaded disc of its apparent radius at
    /// its projected centre (the perspective ellipse of a sphere is ignored:
    /// the paper's detector locates the ball centre "with pixel precision").
    #[allow(clippy::needless_range_loop)] // i indexes cameras, eyes and frames
    pub fn render(
        &mut self,
        cameras: &[Camera; 2],
        frames: &HeadFrames,
        hand: &Ball,
        target: Option<&Ball>,
    ) {
        for i in 0..2 {
            let img = &mut self.frames[i];
            img.data.copy_from_slice(&self.background[i].data);
            let eye = &frames.eyes[i];
            let mut balls: Vec<(f64, Vector3<f64>, f64, Colour)> = Vec::with_capacity(2);
            for (b, c) in
                std::iter::once((hand, Colour::Green)).chain(target.map(|t| (t, Colour::Red)))
            {
                let pc = eye.inverse_transform_point(&b.centre.into()).coords;
                balls.push((pc.z, pc, b.radius, c));
            }
            balls.sort_by(|a, b| b.0.total_cmp(&a.0));
            for (_, pc, radius, colour) in balls {
                if let Some(uv) = cameras[i].project(&pc) {
                    draw_disc(img, uv, cameras[i].apparent_radius(radius, &pc), colour);
                }
            }
        }
    }

    /// Segment both frames: centroid of the green and of the red pixels in
    /// each image, relative to the nominal principal points `pp`.
    pub fn segment(&self, pp: &[Vector2<f64>; 2]) -> (StereoPoint, StereoPoint) {
        let (gl, rl) = segment(&self.frames[0]);
        let (gr, rr) = segment(&self.frames[1]);
        (
            StereoPoint {
                left: gl.map(|p| p - pp[0]),
                right: gr.map(|p| p - pp[1]),
            },
            StereoPoint {
                left: rl.map(|p| p - pp[0]),
                right: rr.map(|p| p - pp[1]),
            },
        )
    }
}

fn draw_disc(img: &mut RgbImage, c: Vector2<f64>, r: f64, colour: Colour) {
    if !(r.is_finite() && r > 0.0) {
        return;
    }
    let (w, h) = (img.width as i64, img.height as i64);
    let x0 = ((c.x - r).floor() as i64).max(0);
    let x1 = ((c.x + r).ceil() as i64).min(w - 1);
    let y0 = ((c.y - r).floor() as i64).max(0);
    let y1 = ((c.y + r).ceil() as i64).min(h - 1);
    let r2 = r * r;
    for y in y0..=y1 {
        let dy = y as f64 + 0.5 - c.y;
        for x in x0..=x1 {
            let dx = x as f64 + 0.5 - c.x;
            let d2 = dx * dx + dy * dy;
            if d2 <= r2 {
                // simple Lambert-like shading: bright centre, darker rim
                let s = 0.6 + 0.4 * (1.0 - d2 / r2).sqrt();
                let rgb = match colour {
                    Colour::Green => [30.0 * s, 225.0 * s, 45.0 * s],
                    Colour::Red => [230.0 * s, 30.0 * s, 35.0 * s],
                };
                let k = ((y * w + x) * 3) as usize;
                img.data[k] = rgb[0] as u8;
                img.data[k + 1] = rgb[1] as u8;
                img.data[k + 2] = rgb[2] as u8;
            }
        }
    }
}

/// Centroids (pixel centres, top-left origin) of the green and red classes.
fn segment(img: &RgbImage) -> (Option<Vector2<f64>>, Option<Vector2<f64>>) {
    let mut acc = [(0u64, 0u64, 0u32); 2];
    let w = img.width as usize;
    for (row, line) in img.data.chunks_exact(w * 3).enumerate() {
        for (col, px) in line.chunks_exact(3).enumerate() {
            let (r, g, b) = (i32::from(px[0]), i32::from(px[1]), i32::from(px[2]));
            let class = if g > 100 && g > r + 60 && g > b + 60 {
                0
            } else if r > 100 && r > g + 60 && r > b + 60 {
                1
            } else {
                continue;
            };
            let a = &mut acc[class];
            a.0 += col as u64;
            a.1 += row as u64;
            a.2 += 1;
        }
    }
    let centroid = |(sx, sy, n): (u64, u64, u32)| {
        (n >= MIN_BLOB_PIXELS).then(|| {
            Vector2::new(
                sx as f64 / f64::from(n) + 0.5,
                sy as f64 / f64::from(n) + 0.5,
            )
        })
    };
    (centroid(acc[0]), centroid(acc[1]))
}
