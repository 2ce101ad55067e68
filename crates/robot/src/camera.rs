//! Pinhole cameras with optional radial distortion (docs/design.md, section
//! Cameras and vision).

use nalgebra::{Vector2, Vector3};

/// A pinhole camera with radial distortion `k1, k2`. Image coordinates have
/// their origin at the top-left corner of the image; pixel `(i, j)` covers
/// `[i, i+1) x [j, j+1)`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Camera {
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// Focal length along u (px).
    pub fx: f64,
    /// Focal length along v (px).
    pub fy: f64,
    /// Principal point u (px from the left edge).
    pub cx: f64,
    /// Principal point v (px from the top edge).
    pub cy: f64,
    /// First radial distortion coefficient.
    pub k1: f64,
    /// Second radial distortion coefficient.
    pub k2: f64,
}

/// Points closer than this to the camera plane are not projected (m).
const MIN_DEPTH: f64 = 1e-6;

impl Camera {
    /// Image coordinates of a point in the camera frame, or None when it is
    /// not in front of the camera (or where distortion would fold the image).
    /// Not bounded by the image: see [`Camera::contains`].
    pub fn project(&self, p: &Vector3<f64>) -> Option<Vector2<f64>> {
        if p.z.is_nan() || p.z <= MIN_DEPTH {
            return None;
        }
        let (x, y) = (p.x / p.z, p.y / p.z);
        let factor = self.distortion(x * x + y * y)?;
        Some(Vector2::new(
            self.fx * x * factor + self.cx,
            self.fy * y * factor + self.cy,
        ))
    }

    /// Radial factor `1 + k1 r^2 + k2 r^4`, None past the fold radius where
    /// the distorted radius stops growing.
    fn distortion(&self, r2: f64) -> Option<f64> {
        if self.k1 == 0.0 && self.k2 == 0.0 {
            return Some(1.0);
        }
        if 1.0 + 3.0 * self.k1 * r2 + 5.0 * self.k2 * r2 * r2 <= 0.0 {
            return None;
        }
        Some(1.0 + self.k1 * r2 + self.k2 * r2 * r2)
    }

    /// Image-plane radius (px, along u) of a sphere of radius `r` at depth
    /// `z` seen at normalised radius `r2` (apparent size `f r / z`, scaled by
    /// the local distortion).
    pub fn apparent_radius(&self, radius: f64, p: &Vector3<f64>) -> f64 {
        let r2 = (p.x * p.x + p.y * p.y) / (p.z * p.z);
        let factor = self.distortion(r2).unwrap_or(1.0);
        self.fx * radius / p.z * factor
    }

    /// Whether image coordinates lie inside the image.
    pub fn contains(&self, uv: &Vector2<f64>) -> bool {
        uv.x >= 0.0 && uv.y >= 0.0 && uv.x < f64::from(self.width) && uv.y < f64::from(self.height)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam() -> Camera {
        Camera {
            width: 320,
            height: 240,
            fx: 257.34,
            fy: 257.34,
            cx: 160.0,
            cy: 120.0,
            k1: 0.0,
            k2: 0.0,
        }
    }

    #[test]
    fn optical_axis_hits_principal_point_and_behind_is_invisible() {
        let c = cam();
        let uv = c.project(&Vector3::new(0.0, 0.0, 1.0)).expect("in front");
        assert_eq!(uv, Vector2::new(160.0, 120.0));
        assert!(c.project(&Vector3::new(0.0, 0.0, -1.0)).is_none());
        // 25 deg off axis vertically is the image edge (50 deg vertical FOV)
        let edge = c
            .project(&Vector3::new(0.0, (25.0f64).to_radians().tan(), 1.0))
            .expect("in front");
        assert!((edge.y - 240.0).abs() < 0.01);
        assert!(!c.contains(&edge) || edge.y < 240.0);
    }

    #[test]
    fn barrel_distortion_pulls_points_inwards() {
        let mut c = cam();
        c.k1 = -0.38;
        let p = Vector3::new(0.3, 0.2, 1.0);
        let d = c.project(&p).expect("in front");
        let u = cam().project(&p).expect("in front");
        assert!((d - Vector2::new(160.0, 120.0)).norm() < (u - Vector2::new(160.0, 120.0)).norm());
    }
}
