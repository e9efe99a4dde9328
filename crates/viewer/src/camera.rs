//! An orbit camera with a pinhole projection, written out by hand.
//!
//! # Conventions
//! * World: the model's base frame, mm. The orbit's "up" is the world `+y` (for the nominal
//!   hand: along the forearm towards the fingers), so the default view, `yaw = pitch = 0`,
//!   looks at the back of the hand from `+x` (dorsal) with the fingers pointing up.
//! * Camera frame: `x` right, `y` up, looking along `−z` (OpenGL style); a point's depth is
//!   its distance in front of the eye along the view direction.
//! * Screen: egui points, `x` right, `y` down, origin at the viewport's top-left corner.
//!
//! Why hand-written: the viewer draws lines with egui's 2D painter (no GPU mesh pipeline),
//! so all it needs is a 3D→2D map of points; a few lines of pinhole maths are clearer than
//! pulling a graphics-maths crate next to nalgebra.

use egui::{Pos2, Rect, Vec2};
use nalgebra::{Matrix3, Vector3};

/// Nearest depth (mm) that still projects; points closer than this, or behind the eye, do not.
pub const NEAR: f64 = 1.0;

/// An orbit camera: it looks at `target` from `distance` away, at azimuth `yaw` about the
/// world `+y` axis and elevation `pitch` above the `x`-`z` plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrbitCamera {
    /// The point looked at (world, mm).
    pub target: Vector3<f64>,
    /// Distance from the eye to `target` (mm).
    pub distance: f64,
    /// Azimuth (rad): 0 puts the eye on `+x`, π/2 on `+z`.
    pub yaw: f64,
    /// Elevation (rad), kept inside ±[`OrbitCamera::MAX_PITCH`].
    pub pitch: f64,
    /// Vertical field of view (rad).
    pub fov_y: f64,
    home: (Vector3<f64>, f64, f64, f64),
}

impl Default for OrbitCamera {
    fn default() -> Self {
        Self::new(Vector3::zeros(), 400.0)
    }
}

impl OrbitCamera {
    /// Elevation limit (rad), just short of the poles where the orbit's frame would flip.
    pub const MAX_PITCH: f64 = 1.55;
    /// Orbit speed, radians per point dragged.
    pub const ORBIT_RAD_PER_POINT: f64 = 0.01;

    /// Looking at `target` from `distance`, the default direction (yaw 0.5, pitch 0.3), 40°
    /// field of view. This pose is what [`OrbitCamera::reset`] returns to.
    pub fn new(target: Vector3<f64>, distance: f64) -> Self {
        let (yaw, pitch) = (0.5, 0.3);
        Self {
            target,
            distance,
            yaw,
            pitch,
            fov_y: 40f64.to_radians(),
            home: (target, distance, yaw, pitch),
        }
    }

    /// A camera that frames the sphere `(centre, radius)` in a square viewport, with a margin.
    pub fn framing(centre: Vector3<f64>, radius: f64) -> Self {
        let mut c = Self::new(centre, 1.0);
        c.distance = (radius.max(1.0) / (0.5 * c.fov_y).sin()) * 1.15;
        c.home = (c.target, c.distance, c.yaw, c.pitch);
        c
    }

    /// Back to the pose given at construction (or the last [`OrbitCamera::set_home`]).
    pub fn reset(&mut self) {
        (self.target, self.distance, self.yaw, self.pitch) = self.home;
    }

    /// Makes the current pose the one [`OrbitCamera::reset`] returns to.
    pub fn set_home(&mut self) {
        self.home = (self.target, self.distance, self.yaw, self.pitch);
    }

    /// Unit vector from `target` to the eye.
    pub fn backward(&self) -> Vector3<f64> {
        let (cp, sp) = (self.pitch.cos(), self.pitch.sin());
        Vector3::new(cp * self.yaw.cos(), sp, cp * self.yaw.sin())
    }

    /// The eye position (world).
    pub fn eye(&self) -> Vector3<f64> {
        self.target + self.backward() * self.distance
    }

    /// `world_from_camera` rotation: columns are the camera's right, up and backward axes in
    /// world coordinates.
    pub fn rotation(&self) -> Matrix3<f64> {
        let z = self.backward();
        let right = Vector3::y().cross(&z).normalize();
        let up = z.cross(&right);
        Matrix3::from_columns(&[right, up, z])
    }

    /// A world point in camera coordinates (`x` right, `y` up, `−z` forward).
    pub fn to_camera(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation().transpose() * (p - self.eye())
    }

    /// Focal length in points for a viewport of the given height.
    pub fn focal_points(&self, viewport_height: f32) -> f64 {
        0.5 * f64::from(viewport_height) / (0.5 * self.fov_y).tan()
    }

    /// Projects a world point into `viewport`: the screen position and the depth (mm in front
    /// of the eye), or `None` when the point is closer than [`NEAR`] or behind the eye.
    pub fn project(&self, p: &Vector3<f64>, viewport: Rect) -> Option<(Pos2, f64)> {
        let c = self.to_camera(p);
        let depth = -c.z;
        if depth.is_nan() || depth < NEAR {
            return None;
        }
        let f = self.focal_points(viewport.height());
        let centre = viewport.center();
        let x = f64::from(centre.x) + f * c.x / depth;
        let y = f64::from(centre.y) - f * c.y / depth;
        Some((Pos2::new(x as f32, y as f32), depth))
    }

    /// Turns the orbit by a drag of `delta` points: right drags turn the eye left around the
    /// target (the scene follows the pointer), down drags raise the eye.
    pub fn orbit(&mut self, delta: Vec2) {
        self.yaw -= f64::from(delta.x) * Self::ORBIT_RAD_PER_POINT;
        self.pitch = (self.pitch + f64::from(delta.y) * Self::ORBIT_RAD_PER_POINT)
            .clamp(-Self::MAX_PITCH, Self::MAX_PITCH);
    }

    /// Moves the target in the view plane so that points at the target's depth follow a drag
    /// of `delta` points exactly, in a viewport of the given height.
    pub fn pan(&mut self, delta: Vec2, viewport_height: f32) {
        let s = self.distance / self.focal_points(viewport_height);
        let r = self.rotation();
        let right = r.column(0).into_owned();
        let up = r.column(1).into_owned();
        self.target -= right * (f64::from(delta.x) * s) - up * (f64::from(delta.y) * s);
    }

    /// Multiplies the distance by `factor` (below 1 moves closer), kept in `[1 mm, 1e6 mm]`.
    pub fn zoom(&mut self, factor: f64) {
        if factor.is_finite() && factor > 0.0 {
            self.distance = (self.distance * factor).clamp(1.0, 1e6);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn vp() -> Rect {
        Rect::from_min_size(Pos2::new(10.0, 20.0), Vec2::new(800.0, 600.0))
    }

    #[test]
    fn rotation_is_proper_orthonormal() {
        let mut c = OrbitCamera::new(Vector3::new(1.0, 2.0, 3.0), 100.0);
        for (yaw, pitch) in [(0.0, 0.0), (0.5, 0.3), (-2.0, 1.5), (3.0, -1.2)] {
            c.yaw = yaw;
            c.pitch = pitch;
            let r = c.rotation();
            assert_relative_eq!(r.transpose() * r, Matrix3::identity(), epsilon = 1e-12);
            assert_relative_eq!(r.determinant(), 1.0, epsilon = 1e-12);
        }
    }

    #[test]
    fn target_projects_to_viewport_centre_at_its_distance() {
        let c = OrbitCamera::new(Vector3::new(5.0, -3.0, 7.0), 250.0);
        let (p, depth) = c.project(&c.target, vp()).expect("in front");
        assert_relative_eq!(p.x, vp().center().x, epsilon = 1e-3);
        assert_relative_eq!(p.y, vp().center().y, epsilon = 1e-3);
        assert_relative_eq!(depth, 250.0, epsilon = 1e-9);
    }

    #[test]
    fn default_view_is_dorsal_with_y_up() {
        let mut c = OrbitCamera::new(Vector3::zeros(), 200.0);
        c.yaw = 0.0;
        c.pitch = 0.0;
        assert_relative_eq!(c.eye(), Vector3::new(200.0, 0.0, 0.0), epsilon = 1e-12);
        // +y (towards the fingers) goes up the screen.
        let (up, _) = c.project(&Vector3::new(0.0, 10.0, 0.0), vp()).unwrap();
        assert!(up.y < vp().center().y);
        assert_relative_eq!(up.x, vp().center().x, epsilon = 1e-3);
    }

    #[test]
    fn pinhole_scale_is_focal_times_offset_over_depth() {
        let mut c = OrbitCamera::new(Vector3::zeros(), 200.0);
        c.yaw = 0.0;
        c.pitch = 0.0;
        let f = c.focal_points(vp().height());
        assert_relative_eq!(f, 300.0 / (20f64.to_radians()).tan(), epsilon = 1e-9);
        // Right on screen is −z from this eye; 10 mm at depth 200 mm is f·10/200 points.
        let (p, d) = c.project(&Vector3::new(0.0, 0.0, -10.0), vp()).unwrap();
        assert_relative_eq!(d, 200.0, epsilon = 1e-9);
        assert_relative_eq!(
            f64::from(p.x - vp().center().x),
            f * 10.0 / 200.0,
            epsilon = 1e-3
        );
        // Halving the depth doubles the offset.
        let (q, d) = c.project(&Vector3::new(100.0, 0.0, -10.0), vp()).unwrap();
        assert_relative_eq!(d, 100.0, epsilon = 1e-9);
        assert_relative_eq!(
            f64::from(q.x - vp().center().x),
            f * 10.0 / 100.0,
            epsilon = 1e-3
        );
    }

    #[test]
    fn points_behind_or_too_near_do_not_project() {
        let c = OrbitCamera::new(Vector3::zeros(), 100.0);
        let eye = c.eye();
        assert!(c.project(&(eye + c.backward() * 5.0), vp()).is_none());
        assert!(c.project(&(eye - c.backward() * 0.5), vp()).is_none());
        assert!(c.project(&(eye - c.backward() * 2.0), vp()).is_some());
    }

    #[test]
    fn orbit_keeps_distance_and_target_and_clamps_pitch() {
        let mut c = OrbitCamera::new(Vector3::new(1.0, 1.0, 1.0), 150.0);
        c.orbit(Vec2::new(37.0, -12.0));
        assert_relative_eq!((c.eye() - c.target).norm(), 150.0, epsilon = 1e-9);
        c.orbit(Vec2::new(0.0, 10_000.0));
        assert_relative_eq!(c.pitch, OrbitCamera::MAX_PITCH);
        c.orbit(Vec2::new(0.0, -20_000.0));
        assert_relative_eq!(c.pitch, -OrbitCamera::MAX_PITCH);
        // Still a proper frame at the pole limit.
        assert_relative_eq!(c.rotation().determinant(), 1.0, epsilon = 1e-9);
    }

    #[test]
    fn pan_moves_points_at_target_depth_with_the_pointer() {
        let mut c = OrbitCamera::new(Vector3::new(3.0, 4.0, 5.0), 300.0);
        let p = c.target + Vector3::new(1.0, 2.0, -1.0);
        let (before, _) = c.project(&p, vp()).unwrap();
        let (t_before, _) = c.project(&c.target, vp()).unwrap();
        let old_target = c.target;
        c.pan(Vec2::new(40.0, -25.0), vp().height());
        // The old target moved by exactly the drag.
        let (t_after, _) = c.project(&old_target, vp()).unwrap();
        assert_relative_eq!(t_after.x - t_before.x, 40.0, epsilon = 1e-3);
        assert_relative_eq!(t_after.y - t_before.y, -25.0, epsilon = 1e-3);
        // Pan does not rotate: depth of the old target is unchanged.
        let (after, _) = c.project(&p, vp()).unwrap();
        assert!((after - before).length() > 30.0);
        assert_relative_eq!(c.to_camera(&old_target).z, -300.0, epsilon = 1e-9);
    }

    #[test]
    fn zoom_scales_distance_and_refuses_nonsense() {
        let mut c = OrbitCamera::new(Vector3::zeros(), 200.0);
        c.zoom(0.5);
        assert_relative_eq!(c.distance, 100.0);
        c.zoom(f64::NAN);
        c.zoom(-2.0);
        c.zoom(0.0);
        assert_relative_eq!(c.distance, 100.0);
        c.zoom(1e-9);
        assert_relative_eq!(c.distance, 1.0);
    }

    #[test]
    fn reset_restores_home_and_framing_fits_the_sphere() {
        let mut c = OrbitCamera::framing(Vector3::new(0.0, 100.0, 0.0), 120.0);
        let home = c;
        c.orbit(Vec2::new(100.0, 50.0));
        c.pan(Vec2::new(10.0, 10.0), 600.0);
        c.zoom(3.0);
        assert_ne!(c, home);
        c.reset();
        assert_eq!(c, home);
        // The framed sphere's silhouette fits inside the vertical field of view.
        let half = (120.0 / c.distance).asin();
        assert!(half < 0.5 * c.fov_y);
        assert!(half > 0.3 * c.fov_y);
    }
}
