//! Plücker lines `S = s + ε s⁰` (thesis §4.7).

use nalgebra::Vector3;

/// Below this, two directions count as parallel when computing distances and common normals.
pub const PARALLEL_TOLERANCE: f64 = 1e-12;

/// A directed line in Plücker coordinates: unit direction `s` and moment `s⁰ = c × s` for any
/// point `c` on the line (eq. 4.6). The constraints of eq. (4.8), `‖s‖ = 1` and `s·s⁰ = 0`,
/// hold for every value built by the checked constructors.
///
/// `L` and `-L` ([`Line::flipped`]) are the same set of points; [`Line::same_line`],
/// [`Line::angle_to`] and [`Line::distance_to`] treat them as one line.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Line {
    dir: Vector3<f64>,
    moment: Vector3<f64>,
}

impl Line {
    /// The line through `point` with direction `dir` (normalised). `None` if `dir` is zero or
    /// not finite.
    pub fn try_from_point_dir(point: &Vector3<f64>, dir: &Vector3<f64>) -> Option<Self> {
        let n = dir.norm();
        if n <= 0.0 || !n.is_finite() || !point.iter().all(|c| c.is_finite()) {
            return None;
        }
        let s = dir / n;
        Some(Self {
            dir: s,
            moment: point.cross(&s),
        })
    }

    /// [`Line::try_from_point_dir`], panicking on a zero direction.
    #[track_caller]
    pub fn from_point_dir(point: &Vector3<f64>, dir: &Vector3<f64>) -> Self {
        Self::try_from_point_dir(point, dir).expect("line direction must be non-zero and finite")
    }

    /// The line from `a` through `b`; `None` if the points coincide.
    pub fn try_from_points(a: &Vector3<f64>, b: &Vector3<f64>) -> Option<Self> {
        Self::try_from_point_dir(a, &(b - a))
    }

    /// From any direction and moment: the direction is normalised, and the moment scaled with it
    /// and stripped of its component along the direction, so that eq. (4.8) holds.
    pub fn try_from_plucker(dir: &Vector3<f64>, moment: &Vector3<f64>) -> Option<Self> {
        let n = dir.norm();
        if n <= 0.0 || !n.is_finite() || !moment.iter().all(|c| c.is_finite()) {
            return None;
        }
        let s = dir / n;
        let m = moment / n;
        Some(Self {
            dir: s,
            moment: m - s * s.dot(&m),
        })
    }

    /// Direction and moment taken as they are: the caller guarantees eq. (4.8).
    pub fn from_plucker_unchecked(dir: Vector3<f64>, moment: Vector3<f64>) -> Self {
        debug_assert!((dir.norm() - 1.0).abs() < 1e-6, "line direction not unit");
        Self { dir, moment }
    }

    /// The unit direction `s`.
    pub fn direction(&self) -> &Vector3<f64> {
        &self.dir
    }

    /// The moment `s⁰`.
    pub fn moment(&self) -> &Vector3<f64> {
        &self.moment
    }

    /// The six Plücker coordinates `[s, s⁰]`.
    pub fn to_array(&self) -> [f64; 6] {
        [
            self.dir.x,
            self.dir.y,
            self.dir.z,
            self.moment.x,
            self.moment.y,
            self.moment.z,
        ]
    }

    /// The same line with the opposite direction: `(-s, -s⁰)`.
    pub fn flipped(&self) -> Self {
        Self {
            dir: -self.dir,
            moment: -self.moment,
        }
    }

    /// The point of the line nearest the origin, `s × s⁰`.
    pub fn point(&self) -> Vector3<f64> {
        self.dir.cross(&self.moment)
    }

    /// The point of the line nearest `p`.
    pub fn closest_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        let c = self.point();
        c + self.dir * self.dir.dot(&(p - c))
    }

    /// Distance from a point to the line.
    pub fn distance_to_point(&self, p: &Vector3<f64>) -> f64 {
        (p.cross(&self.dir) - self.moment).norm()
    }

    /// Residual of the constraints (4.8): `(‖s‖ − 1, s·s⁰)`.
    pub fn constraint_residual(&self) -> (f64, f64) {
        (self.dir.norm() - 1.0, self.dir.dot(&self.moment))
    }

    /// Angle between the two lines' directions, ignoring their sense: in `[0, π/2]`.
    pub fn angle_to(&self, other: &Self) -> f64 {
        let c = self.dir.cross(&other.dir).norm();
        let d = self.dir.dot(&other.dir).abs();
        c.atan2(d)
    }

    /// The shortest distance between the two lines (the length of their common normal).
    pub fn distance_to(&self, other: &Self) -> f64 {
        let cross = self.dir.cross(&other.dir);
        let sn = cross.norm();
        if sn < PARALLEL_TOLERANCE {
            // Parallel: distance from a point of `other` to `self`.
            self.distance_to_point(&other.point())
        } else {
            (self.dir.dot(other.moment()) + other.dir.dot(&self.moment)).abs() / sn
        }
    }

    /// The feet of the common normal, `(on self, on other)`. For parallel lines, the foot on
    /// `self` is its point nearest the origin.
    pub fn common_normal(&self, other: &Self) -> (Vector3<f64>, Vector3<f64>) {
        let (p1, d1) = (self.point(), self.dir);
        let (p2, d2) = (other.point(), other.dir);
        let n = d1.cross(&d2);
        let nn = n.norm_squared();
        if nn < PARALLEL_TOLERANCE * PARALLEL_TOLERANCE {
            return (p1, other.closest_point(&p1));
        }
        let r = p2 - p1;
        let t1 = r.cross(&d2).dot(&n) / nn;
        let t2 = r.cross(&d1).dot(&n) / nn;
        (p1 + d1 * t1, p2 + d2 * t2)
    }

    /// True when both are the same set of points, whatever their sense: angle below `ang_tol`
    /// (rad) and, near `near`, position error below `dist_tol`.
    pub fn same_line(&self, other: &Self, ang_tol: f64, dist_tol: f64) -> bool {
        self.angle_to(other) <= ang_tol && self.distance_to(other) <= dist_tol
    }

    /// `self` or its flip, whichever points the same way as `reference`.
    pub fn aligned_to(&self, reference: &Self) -> Self {
        if self.dir.dot(&reference.dir) < 0.0 {
            self.flipped()
        } else {
            *self
        }
    }

    /// Position error between two lines measured at a point of interest: the distance from
    /// `other` of the point of `self` nearest `near` (a joint centre, not the camera's origin,
    /// where lever arms would inflate it).
    pub fn position_error_near(&self, other: &Self, near: &Vector3<f64>) -> f64 {
        other.distance_to_point(&self.closest_point(near))
    }

    /// True when every coordinate is finite.
    pub fn is_finite(&self) -> bool {
        self.dir
            .iter()
            .chain(self.moment.iter())
            .all(|c| c.is_finite())
    }

    /// [`Line::try_from_points`], panicking when the points coincide.
    #[track_caller]
    pub fn from_points(a: &Vector3<f64>, b: &Vector3<f64>) -> Self {
        Self::try_from_points(a, b).expect("the two points of a line must differ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn constraints_and_point() {
        let l = Line::from_point_dir(&Vector3::new(1.0, 2.0, 3.0), &Vector3::new(0.0, 0.0, 2.0));
        let (a, b) = l.constraint_residual();
        assert!(a.abs() < 1e-15 && b.abs() < 1e-15);
        assert_relative_eq!(l.point(), Vector3::new(1.0, 2.0, 0.0), epsilon = 1e-14);
    }

    #[test]
    fn flipped_is_the_same_line() {
        let l = Line::from_points(&Vector3::new(1.0, 0.0, 0.0), &Vector3::new(1.0, 1.0, 1.0));
        let f = l.flipped();
        assert!(l.same_line(&f, 1e-12, 1e-12));
        assert_relative_eq!(l.angle_to(&f), 0.0, epsilon = 1e-15);
        assert_relative_eq!(l.distance_to(&f), 0.0, epsilon = 1e-15);
    }

    #[test]
    fn skew_distance_and_common_normal() {
        let a = Line::from_point_dir(&Vector3::zeros(), &Vector3::x());
        let b = Line::from_point_dir(&Vector3::new(0.0, 0.0, 5.0), &Vector3::y());
        assert_relative_eq!(a.distance_to(&b), 5.0, epsilon = 1e-14);
        assert_relative_eq!(
            a.angle_to(&b),
            core::f64::consts::FRAC_PI_2,
            epsilon = 1e-14
        );
        let (p, q) = a.common_normal(&b);
        assert_relative_eq!(p, Vector3::zeros(), epsilon = 1e-14);
        assert_relative_eq!(q, Vector3::new(0.0, 0.0, 5.0), epsilon = 1e-14);
    }

    #[test]
    fn parallel_distance() {
        let a = Line::from_point_dir(&Vector3::zeros(), &Vector3::z());
        let b = Line::from_point_dir(&Vector3::new(3.0, 4.0, 7.0), &-Vector3::z());
        assert_relative_eq!(a.distance_to(&b), 5.0, epsilon = 1e-14);
    }

    #[test]
    fn degenerate_inputs_are_refused() {
        assert!(Line::try_from_point_dir(&Vector3::zeros(), &Vector3::zeros()).is_none());
        assert!(Line::try_from_points(&Vector3::x(), &Vector3::x()).is_none());
        assert!(
            Line::try_from_plucker(&Vector3::new(f64::NAN, 0.0, 1.0), &Vector3::zeros()).is_none()
        );
    }
}
