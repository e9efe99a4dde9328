//! Synthetic tasks: joint angles as the thesis's `gen_data` draws them (thesis App. D.3) and
//! personalised subjects drawn around a nominal model.
//!
//! Everything is deterministic for a seed: callers pass a seeded generator
//! ([`rand_chacha::ChaCha8Rng`] in the CLI, see [`rng_for`]).

use core::f64::consts::PI;

use handsynth_dualquat::{DualQuat, Line};
use nalgebra::{Matrix6, UnitQuaternion, Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::{check_covariance, fk_all, Error, PoseCovariance, Task, TreeModel, Truth};

/// The thesis's default number of poses (`gen_data -p`).
pub const DEFAULT_POSES: usize = 501;

/// How joint angles are drawn (the options of the thesis's `gen_data`, App. D.3.1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GenOptions {
    /// Number of poses (`--poses`), at least 1.
    pub poses: usize,
    /// The first pose has every angle zero (`--zero`).
    pub zero: bool,
    /// Ignore the joint limits and use the full range `[−π, π]` (`--nolimits`).
    pub nolimits: bool,
    /// A smooth sweep of every joint at once from its lower to its upper limit instead of
    /// random angles (`--smooth`).
    pub smooth: bool,
}

impl Default for GenOptions {
    fn default() -> Self {
        Self {
            poses: DEFAULT_POSES,
            zero: false,
            nolimits: false,
            smooth: false,
        }
    }
}

/// A generator for `seed` and one of several independent `stream`s (so that, say, the subject
/// and the angles of one task do not share random numbers).
pub fn rng_for(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

/// Joint angles `angles[pose][joint]` (global joint order) for `model`: uniform inside each
/// joint's range (or `[−π, π]`), or a linear sweep from the lower to the upper limit, with
/// the first pose optionally all zero.
pub fn generate_angles<R: Rng>(model: &TreeModel, opts: &GenOptions, rng: &mut R) -> Vec<Vec<f64>> {
    let (lo, hi) = if opts.nolimits {
        (vec![-PI; model.dof()], vec![PI; model.dof()])
    } else {
        model.limits()
    };
    let n = opts.poses;
    (0..n)
        .map(|f| {
            if f == 0 && opts.zero {
                vec![0.0; model.dof()]
            } else if opts.smooth {
                let t = if n > 1 {
                    f as f64 / (n - 1) as f64
                } else {
                    0.0
                };
                lo.iter().zip(&hi).map(|(l, h)| l + (h - l) * t).collect()
            } else {
                lo.iter()
                    .zip(&hi)
                    .map(|(&l, &h)| if h > l { rng.random_range(l..=h) } else { l })
                    .collect()
            }
        })
        .collect()
}

/// A synthetic task: the angles of [`generate_angles`] and the nail poses `model` reaches
/// with them, with `model` and the angles stored as the truth.
pub fn generate_task<R: Rng>(model: &TreeModel, opts: &GenOptions, rng: &mut R) -> Task {
    let angles = generate_angles(model, opts, rng);
    let mut poses: Vec<Vec<DualQuat>> = vec![Vec::with_capacity(angles.len()); model.n_branches()];
    for q in &angles {
        for (b, p) in poses.iter_mut().zip(fk_all(model, q)) {
            b.push(p);
        }
    }
    let mut task = Task::from_poses(
        model.branches.iter().map(|b| b.name.clone()).collect(),
        poses,
    );
    task.truth = Some(Truth {
        model: model.clone(),
        angles,
    });
    task
}

/// Adds measurement noise to every nail pose of `task`: each pose is moved in its own frame
/// by a rotation vector with independent `N(0, sigma_rad²)` components and a translation with
/// independent `N(0, sigma_mm²)` components (the noise model of the synthesis crate's
/// predicted standard deviations, with `ℓ = sigma_mm / sigma_rad`). The truth is kept.
///
/// The error is the one [`Task::covariances`] describes: `measured = true * D` with
/// `D = (R(w), v)` ("rotate by `R(w)`, then translate by `v`", both in the nail frame), so its
/// covariance is [`diagonal_pose_covariance`]`(sigma_mm, sigma_rad)`. The covariances are not
/// written here; [`set_pose_covariance`] does that.
pub fn add_pose_noise<R: Rng>(
    task: &mut Task,
    sigma_mm: f64,
    sigma_rad: f64,
    rng: &mut R,
) -> Result<(), Error> {
    use rand_distr::{Distribution, Normal};
    let normal = |s: f64, what: &str| {
        // (`Normal` itself accepts a negative standard deviation.)
        Normal::new(0.0, s)
            .ok()
            .filter(|_| s >= 0.0)
            .ok_or_else(|| Error::Data {
                context: "pose noise".into(),
                message: format!(
                    "the {what} standard deviation must be finite and non-negative, got {s}"
                ),
            })
    };
    let (nt, nr) = (
        normal(sigma_mm, "translation")?,
        normal(sigma_rad, "rotation")?,
    );
    for p in task.poses.iter_mut().flatten().flatten() {
        let w = Vector3::from_fn(|_, _| nr.sample(rng));
        let t = Vector3::from_fn(|_, _| nt.sample(rng));
        *p = *p * DualQuat::from_rotation_translation(&UnitQuaternion::from_scaled_axis(w), &t);
    }
    Ok(())
}

/// The covariance of [`add_pose_noise`]'s pose error: `sigma_rad²` on the rotation vector
/// `(wx, wy, wz)`, `sigma_mm²` on the translation `(vx, vy, vz)`, no correlations (order and
/// units of [`PoseCovariance`]).
pub fn diagonal_pose_covariance(sigma_mm: f64, sigma_rad: f64) -> PoseCovariance {
    let mut c = [[0.0; 6]; 6];
    for (i, row) in c.iter_mut().enumerate() {
        row[i] = if i < 3 {
            sigma_rad * sigma_rad
        } else {
            sigma_mm * sigma_mm
        };
    }
    c
}

/// Gives every observed pose of `task` the covariance `c` (unobserved poses none), replacing
/// any covariances it had, so that a solver can whiten the poses by the noise they carry.
/// Refuses a `c` that [`check_covariance`] refuses.
pub fn set_pose_covariance(task: &mut Task, c: &PoseCovariance) -> Result<(), Error> {
    check_covariance(c).map_err(|message| Error::Data {
        context: "pose covariance".into(),
        message,
    })?;
    task.covariances = task
        .poses
        .iter()
        .map(|b| b.iter().map(|p| p.map(|_| *c)).collect())
        .collect();
    Ok(())
}

/// Adds noise with the (possibly anisotropic, correlated) covariance `c` to every observed
/// pose of `task` and records `c` as each one's covariance ([`set_pose_covariance`]).
///
/// For each pose the error `d = L z` is drawn, `L` the Cholesky factor of `c` and `z` six
/// independent standard normals, and applied as [`Task::covariances`] defines it:
/// `measured = true * D`, `D = (R(w), v)` with `d = (w, v)`. For a diagonal `c` this draws the
/// same errors as [`add_pose_noise`] with the square roots of its diagonal (to rounding). The
/// truth is kept.
pub fn add_pose_noise_with_covariance<R: Rng>(
    task: &mut Task,
    c: &PoseCovariance,
    rng: &mut R,
) -> Result<(), Error> {
    use rand_distr::StandardNormal;
    set_pose_covariance(task, c)?;
    let m = Matrix6::from_fn(|i, j| c[i][j]);
    let l = ((m + m.transpose()) * 0.5)
        .cholesky()
        .ok_or_else(|| Error::Data {
            context: "pose covariance".into(),
            message: "covariance is not positive definite (no Cholesky factorisation)".into(),
        })?
        .l();
    for p in task.poses.iter_mut().flatten().flatten() {
        let z = Vector6::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal));
        let d = l * z;
        let w = Vector3::new(d[0], d[1], d[2]);
        let v = Vector3::new(d[3], d[4], d[5]);
        *p = *p * DualQuat::from_rotation_translation(&UnitQuaternion::from_scaled_axis(w), &v);
    }
    Ok(())
}

/// How a subject differs from the nominal model ([`random_subject`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SubjectOptions {
    /// Each segment length is scaled by a factor drawn uniformly from `[scale_min, scale_max]`.
    pub scale_min: f64,
    /// See `scale_min`.
    pub scale_max: f64,
    /// Each axis is tilted by an angle drawn uniformly from `[0, tilt_deg]` degrees in a
    /// uniformly random direction, about its joint point.
    pub tilt_deg: f64,
    /// Each axis is moved off its position by a distance drawn uniformly from `[0, offset_mm]`
    /// mm, perpendicular to it, in a uniformly random direction.
    pub offset_mm: f64,
}

impl Default for SubjectOptions {
    /// Lengths ±15 %, tilts up to 5°, offsets up to 2 mm: enough that no flexion axes stay
    /// exactly parallel and no wrist axes exactly concurrent (which nail poses could not
    /// identify).
    fn default() -> Self {
        Self {
            scale_min: 0.85,
            scale_max: 1.15,
            tilt_deg: 5.0,
            offset_mm: 2.0,
        }
    }
}

impl SubjectOptions {
    /// Refuses negative, non-finite or empty ranges.
    pub fn validate(&self) -> Result<(), Error> {
        let err = |m: String| Error::Data {
            context: "subject options".into(),
            message: m,
        };
        if !(self.scale_min.is_finite() && self.scale_max.is_finite())
            || self.scale_min <= 0.0
            || self.scale_min > self.scale_max
        {
            return Err(err(format!(
                "scale range [{}, {}] must be positive with min <= max",
                self.scale_min, self.scale_max
            )));
        }
        if !self.tilt_deg.is_finite() || !(0.0..=90.0).contains(&self.tilt_deg) {
            return Err(err(format!(
                "tilt {} deg must be in [0, 90]",
                self.tilt_deg
            )));
        }
        if !self.offset_mm.is_finite() || self.offset_mm < 0.0 {
            return Err(err(format!(
                "offset {} mm must be finite and >= 0",
                self.offset_mm
            )));
        }
        Ok(())
    }
}

/// A personalised subject around `nominal`, in three steps:
///
/// 1. **Lengths**: each chain's joint points (the point of each axis nearest the previous
///    joint's point; the first nearest the base origin; a branch continues from the last
///    common joint's point) are rebuilt with every vector between successive points scaled
///    by its own factor, and each axis moved with its point. The tool keeps its offset from
///    the last joint point, scaled by one more factor. Zero-length segments (intersecting
///    axes) stay zero.
/// 2. **Tilts**: each axis turns about its joint point by a random angle up to `tilt_deg`.
/// 3. **Offsets**: each axis moves perpendicular to itself by up to `offset_mm`.
///
/// Joint names, limits and tool orientations are kept.
pub fn random_subject<R: Rng>(
    nominal: &TreeModel,
    opts: &SubjectOptions,
    rng: &mut R,
) -> Result<TreeModel, Error> {
    opts.validate()?;
    nominal.validate()?;
    let mut m = nominal.clone();
    m.name = format!("subject drawn around {}", nominal.name);
    let scale = |rng: &mut R| {
        if opts.scale_max > opts.scale_min {
            rng.random_range(opts.scale_min..=opts.scale_max)
        } else {
            opts.scale_min
        }
    };
    // 1. Lengths. (old point, new point) of the chain's last joint.
    let origin = (Vector3::zeros(), Vector3::zeros());
    let common_end = rescale_chain(&mut m.common, origin, rng, &scale);
    for b in &mut m.branches {
        let end = rescale_chain(&mut b.joints, common_end, rng, &scale);
        let t = b.tool.translation();
        let s = scale(rng);
        let new_t = end.1 + (t - end.0) * s;
        b.tool = DualQuat::from_translation(&(new_t - t)) * b.tool;
    }
    // 2, 3. Tilts and offsets.
    let tilt = opts.tilt_deg.to_radians();
    for j in m.joints_mut() {
        let p = j.axis.closest_point(&Vector3::zeros());
        let s = *j.axis.direction();
        let (e1, e2) = perpendicular_basis(&s);
        let phi = rng.random_range(0.0..2.0 * PI);
        let ang = if tilt > 0.0 {
            rng.random_range(0.0..=tilt)
        } else {
            0.0
        };
        let about = e1 * phi.cos() + e2 * phi.sin();
        let r = UnitQuaternion::from_scaled_axis(about * ang);
        let s_new = r * s;
        let (f1, f2) = perpendicular_basis(&s_new);
        let psi = rng.random_range(0.0..2.0 * PI);
        let dist = if opts.offset_mm > 0.0 {
            rng.random_range(0.0..=opts.offset_mm)
        } else {
            0.0
        };
        let p_new = p + (f1 * psi.cos() + f2 * psi.sin()) * dist;
        j.axis = Line::from_point_dir(&p_new, &s_new);
    }
    m.validate()?;
    Ok(m)
}

/// Scales the segments of one chain; `start` is the (old, new) point the chain hangs from.
/// Returns the (old, new) point of its last joint.
fn rescale_chain<R: Rng>(
    joints: &mut [crate::Joint],
    start: (Vector3<f64>, Vector3<f64>),
    rng: &mut R,
    scale: &impl Fn(&mut R) -> f64,
) -> (Vector3<f64>, Vector3<f64>) {
    let (mut old_prev, mut new_prev) = start;
    for j in joints {
        let p = j.axis.closest_point(&old_prev);
        let new_p = new_prev + (p - old_prev) * scale(rng);
        j.axis = Line::from_point_dir(&new_p, j.axis.direction());
        old_prev = p;
        new_prev = new_p;
    }
    (old_prev, new_prev)
}

/// Two unit vectors completing unit `s` to an orthonormal basis.
fn perpendicular_basis(s: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if s.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = s.cross(&helper).normalize();
    (e1, s.cross(&e1))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{fk_branch, nominal_hand};

    #[test]
    fn angles_respect_limits_and_options() {
        let h = nominal_hand();
        let (lo, hi) = h.limits();
        let mut rng = rng_for(3, 0);
        let opts = GenOptions {
            poses: 200,
            zero: true,
            ..Default::default()
        };
        let a = generate_angles(&h, &opts, &mut rng);
        assert_eq!(a.len(), 200);
        assert!(a[0].iter().all(|&x| x == 0.0));
        for q in &a[1..] {
            for (i, &x) in q.iter().enumerate() {
                assert!(lo[i] <= x && x <= hi[i]);
            }
        }
        // Random poses differ from each other and are not all at a limit.
        assert_ne!(a[1], a[2]);
        let full = generate_angles(
            &h,
            &GenOptions {
                poses: 2000,
                nolimits: true,
                ..Default::default()
            },
            &mut rng,
        );
        let max = full.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(max > 3.0 && max <= PI, "{max}");
    }

    #[test]
    fn smooth_sweeps_lower_to_upper() {
        let h = nominal_hand();
        let (lo, hi) = h.limits();
        let a = generate_angles(
            &h,
            &GenOptions {
                poses: 11,
                smooth: true,
                ..Default::default()
            },
            &mut rng_for(0, 0),
        );
        assert_eq!(a[0], lo);
        for (x, y) in a[10].iter().zip(&hi) {
            assert!((x - y).abs() < 1e-12);
        }
        for i in 0..h.dof() {
            assert!(a.windows(2).all(|w| w[1][i] >= w[0][i]));
        }
    }

    #[test]
    fn deterministic_for_a_seed() {
        let h = nominal_hand();
        let o = GenOptions::default();
        let a = generate_task(&h, &o, &mut rng_for(42, 0));
        let b = generate_task(&h, &o, &mut rng_for(42, 0));
        let c = generate_task(&h, &o, &mut rng_for(43, 0));
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_eq!(a.n_frames(), DEFAULT_POSES);
        a.validate("test").expect("valid");
        // Poses are the truth model's FK.
        let t = a.truth.as_ref().expect("truth");
        let q = &t.angles[17];
        assert_eq!(a.poses[3][17], Some(fk_branch(&h, 3, q)));
    }

    #[test]
    fn subject_is_generic_and_bounded() {
        let h = nominal_hand();
        let o = SubjectOptions::default();
        let s = random_subject(&h, &o, &mut rng_for(5, 1)).expect("subject");
        assert_eq!(s.dof(), 26);
        for (a, b) in h.joints().zip(s.joints()) {
            let ang = a.axis.angle_to(&b.axis);
            assert!(ang <= 5.0f64.to_radians() + 1e-12, "{ang}");
            assert_eq!((a.lower, a.upper), (b.lower, b.upper));
        }
        // No longer exactly concurrent wrist axes or parallel flexion axes.
        let w = &s.common;
        assert!(w[0].axis.distance_to(&w[1].axis) > 1e-6);
        let idx = &s.branches[0].joints;
        assert!(idx[1].axis.angle_to(&idx[2].axis) > 1e-6);
        // Lengths within the scale range (+ offsets): index phalanx MCP-FE -> PIP.
        let nominal_len = h.branches[0].joints[1]
            .axis
            .distance_to(&h.branches[0].joints[2].axis);
        let len = (s.branches[0].joints[1]
            .axis
            .closest_point(&Vector3::zeros())
            - s.branches[0].joints[2]
                .axis
                .closest_point(&Vector3::zeros()))
        .norm();
        assert!(len > 0.5 * nominal_len && len < 1.5 * nominal_len);
        // Zero tilts, offsets and unit scale give the nominal hand back.
        let none = SubjectOptions {
            scale_min: 1.0,
            scale_max: 1.0,
            tilt_deg: 0.0,
            offset_mm: 0.0,
        };
        let same = random_subject(&h, &none, &mut rng_for(5, 1)).expect("subject");
        for (a, b) in h.joints().zip(same.joints()) {
            assert!(a.axis.same_line(&b.axis, 1e-12, 1e-9));
        }
        for (a, b) in h.branches.iter().zip(&same.branches) {
            let (ang, d) = handsynth_dualquat::pose_distance(&a.tool, &b.tool);
            assert!(ang < 1e-12 && d < 1e-9);
        }
    }

    #[test]
    fn scale_stretches_the_hand() {
        let h = nominal_hand();
        let big = SubjectOptions {
            scale_min: 1.1,
            scale_max: 1.1,
            tilt_deg: 0.0,
            offset_mm: 0.0,
        };
        let s = random_subject(&h, &big, &mut rng_for(1, 1)).expect("subject");
        for (a, b) in h.branches.iter().zip(&s.branches) {
            let (na, nb) = (a.tool.translation().norm(), b.tool.translation().norm());
            assert!((nb / na - 1.1).abs() < 1e-9, "{} {na} {nb}", a.name);
        }
    }

    #[test]
    fn bad_subject_options_are_refused() {
        let h = nominal_hand();
        for o in [
            SubjectOptions {
                scale_min: 1.2,
                scale_max: 1.1,
                ..Default::default()
            },
            SubjectOptions {
                tilt_deg: f64::NAN,
                ..Default::default()
            },
            SubjectOptions {
                offset_mm: -1.0,
                ..Default::default()
            },
        ] {
            assert!(random_subject(&h, &o, &mut rng_for(0, 0)).is_err());
        }
    }

    #[test]
    fn random_subjects_dh_matches_poe() {
        for seed in 0..3 {
            let s = random_subject(
                &nominal_hand(),
                &SubjectOptions::default(),
                &mut rng_for(seed, 1),
            )
            .expect("subject");
            crate::dh::tests::check_dh_matches_poe(&s, 10_000, seed + 100);
        }
    }
}
