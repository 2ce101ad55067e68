//! Gaze controller (paper section 5.1): the proportional law of eq. 1 on the
//! stereo visual state x of eq. 2, the fixation test, and the search pattern
//! of neck movements used while the object is not seen.

use autoreach_robot::StereoPoint;
use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::config::GazeConfig;

/// What the eyes report about the object being gazed at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Sight {
    /// Both images see it: the visual state x = [uL - uR, (uL + uR)/2,
    /// (vL + vR)/2] (eq. 2, px).
    Stereo(Vector3<f64>),
    /// Only one image sees it, at (u, v) px: enough to turn the neck.
    Mono(Vector2<f64>),
    /// Neither image sees it.
    Lost,
}

impl Sight {
    /// From one frame's detections of the object.
    pub fn of(p: &StereoPoint) -> Self {
        match (p.visual_state(), p.left, p.right) {
            (Some(x), _, _) => Sight::Stereo(x),
            (None, Some(l), None) => Sight::Mono(l),
            (None, None, Some(r)) => Sight::Mono(r),
            _ => Sight::Lost,
        }
    }
}

/// The proportional gaze law `qdot_head = -G x` (eq. 1) with diagonal G,
/// `G_ii = -sign_i * bandwidth_i / focal_px` (the signs that reduce x for the
/// body's encoders), and the search pattern.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GazeController {
    /// `-diag(G)`: rad/s of [vergence, yaw, pitch] per px of [x0, x1, x2].
    gain: Vector3<f64>,
    tol: f64,
    frames: u32,
    search: Vec<Vector2<f64>>,
    search_speed: f64,
    search_vergence: f64,
    /// Index of the next search way-point.
    next_point: usize,
    /// Consecutive frames under the tolerance.
    under_tol: u32,
}

impl GazeController {
    /// From the configuration (degrees converted to radians).
    pub fn new(c: &GazeConfig) -> Self {
        Self {
            gain: Vector3::from_fn(|i, _| c.sign[i] * c.bandwidth[i] / c.focal_px),
            tol: c.fixation_tol_px,
            frames: c.fixation_frames,
            search: c
                .search_points_deg
                .iter()
                .map(|p| Vector2::new(p[0].to_radians(), p[1].to_radians()))
                .collect(),
            search_speed: c.search_speed_deg_s.to_radians(),
            search_vergence: c.search_vergence_deg.to_radians(),
            next_point: 0,
            under_tol: 0,
        }
    }

    /// Eq. 1: head velocity that reduces the visual state x (px -> rad/s).
    pub fn velocity(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.gain.component_mul(x)
    }

    /// Head velocity for a sight: eq. 1 in stereo; with one image, the
    /// neck turns towards the point and vergence holds; `None` when lost.
    pub fn velocity_for(&self, sight: &Sight) -> Option<Vector3<f64>> {
        match sight {
            Sight::Stereo(x) => Some(self.velocity(x)),
            Sight::Mono(uv) => Some(self.velocity(&Vector3::new(0.0, uv.x, uv.y))),
            Sight::Lost => None,
        }
    }

    /// Feeds the fixation test one new frame; true once |x| has been under
    /// the tolerance on the configured number of consecutive frames.
    pub fn fixated(&mut self, sight: &Sight) -> bool {
        match sight {
            Sight::Stereo(x) if x.norm() < self.tol => self.under_tol += 1,
            _ => self.under_tol = 0,
        }
        self.under_tol >= self.frames
    }

    /// Forgets the fixation count and restarts the search pattern where it
    /// left off (a new object to look for).
    pub fn reset(&mut self) {
        self.under_tol = 0;
    }

    /// Search pattern (section 5.1): head velocity that moves the neck
    /// towards the current way-point at the search speed, vergence back to
    /// its default; the way-point advances when reached.
    pub fn search_velocity(&mut self, q_head: &Vector3<f64>) -> Vector3<f64> {
        let target = self.search[self.next_point % self.search.len()];
        let d = Vector3::new(
            self.search_vergence - q_head[0],
            target.x - q_head[1],
            target.y - q_head[2],
        );
        let neck = Vector2::new(d.y, d.z);
        if neck.norm() < 0.02 {
            self.next_point = (self.next_point + 1) % self.search.len();
        }
        // proportional with a speed cap: smooth arrival at each way-point
        let v = d * 4.0;
        let n = v.norm();
        if n > self.search_speed {
            v * (self.search_speed / n)
        } else {
            v
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gain_signs_follow_the_james_encoding() {
        let g = GazeController::new(&GazeConfig::default());
        // nearer target: positive disparity -> vergence up
        assert!(g.velocity(&Vector3::new(10.0, 0.0, 0.0))[0] > 0.0);
        // target right of centre -> encoder yaw up
        assert!(g.velocity(&Vector3::new(0.0, 10.0, 0.0))[1] > 0.0);
        // target below (v > 0) -> pitch down
        assert!(g.velocity(&Vector3::new(0.0, 0.0, 10.0))[2] < 0.0);
    }

    #[test]
    fn fixation_needs_consecutive_frames() {
        let mut g = GazeController::new(&GazeConfig::default());
        let near = Sight::Stereo(Vector3::new(0.5, 0.5, 0.5));
        let far = Sight::Stereo(Vector3::new(5.0, 0.0, 0.0));
        assert!(!g.fixated(&near));
        assert!(!g.fixated(&far));
        assert!(!g.fixated(&near));
        assert!(g.fixated(&near));
    }
}
