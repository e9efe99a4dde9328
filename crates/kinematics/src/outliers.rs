//! Gross errors injected into a task's nail poses, to test how a solver copes with them.
//!
//! Three kinds, each a failure a real tracker makes:
//!
//! * [`OutlierKind::Swap`]: the marker was mistaken for a neighbouring finger's, so the pose
//!   is that finger's pose in the same frame.
//! * [`OutlierKind::Flip`]: the other planar minimum of the square marker's pose
//!   ([`mirrored_pose`]): the pose a P4P solver returns when it picks the wrong one of the two
//!   poses that explain the corners almost equally well.
//! * [`OutlierKind::Random`]: anything at all: a uniformly random rotation and a position
//!   uniform in the bounding box of the task's nail positions.
//!
//! [`inject_outliers`] replaces a fraction of the poses of some branches and returns what it
//! did as an [`OutlierReport`] (the `handsynth.outliers/1` sidecar of `handsynth gen-data`).
//! Frame 1 (index 0) is left alone unless asked, since solvers take it as the reference
//! configuration. The covariances and the truth are left as they are: the outliers are
//! errors the data does not admit to.

use handsynth_dualquat::{pose_distance, DualQuat};
use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::{Error, Finger, Task};

/// The schema tag of an [`OutlierReport`].
pub const OUTLIERS_SCHEMA: &str = "handsynth.outliers/1";

/// Distance (mm) of the camera that [`OutlierKind::Flip`] mirrors about, from the centroid of
/// the task's nail positions ([`flip_camera`]): a typical working distance of a camera that
/// sees the whole hand.
pub const FLIP_CAMERA_DISTANCE_MM: f64 = 400.0;

/// What replaced an injected pose.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OutlierKind {
    /// A neighbouring finger's pose in the same frame.
    Swap,
    /// The mirrored planar-pose minimum seen from [`flip_camera`] ([`mirrored_pose`]).
    Flip,
    /// A uniformly random rotation at a uniformly random position in the nails' bounding box.
    Random,
}

impl OutlierKind {
    /// All kinds, in the order [`KindChoice::Mixed`] draws from.
    pub const ALL: [OutlierKind; 3] = [OutlierKind::Swap, OutlierKind::Flip, OutlierKind::Random];

    /// The name used in files and on the command line: `swap`, `flip`, `random`.
    pub fn name(self) -> &'static str {
        match self {
            OutlierKind::Swap => "swap",
            OutlierKind::Flip => "flip",
            OutlierKind::Random => "random",
        }
    }
}

/// Which kind each injected outlier is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KindChoice {
    /// Every outlier of this kind.
    Only(OutlierKind),
    /// Each outlier's kind drawn uniformly from [`OutlierKind::ALL`].
    Mixed,
}

/// Which branches receive outliers.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum BranchChoice {
    /// This many distinct branches, drawn uniformly.
    Random(usize),
    /// These branches, by name.
    Named(Vec<String>),
}

/// How [`inject_outliers`] corrupts a task.
#[derive(Clone, Debug, PartialEq)]
pub struct OutlierOptions {
    /// Fraction in `[0, 1]` of each affected branch's observed poses that are replaced
    /// (rounded to the nearest count, at most the poses that may be replaced).
    pub fraction: f64,
    /// The affected branches.
    pub branches: BranchChoice,
    /// The kind of each outlier.
    pub kind: KindChoice,
    /// Whether frame 1 (index 0) may be replaced too.
    pub first_frame: bool,
}

/// One injected outlier.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct InjectedOutlier {
    /// The branch whose pose was replaced.
    pub branch: String,
    /// The frame, 0-based.
    pub frame_index: usize,
    /// What replaced it.
    pub kind: OutlierKind,
    /// For a swap, the branch whose pose it now carries.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source_branch: Option<String>,
    /// Rotation angle between the replaced pose and the outlier, degrees (how gross it is).
    pub rotation_deg: f64,
    /// Distance between the replaced pose's position and the outlier's, mm.
    pub translation_mm: f64,
}

/// What [`inject_outliers`] did: the `handsynth.outliers/1` sidecar.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OutlierReport {
    /// Always [`OUTLIERS_SCHEMA`].
    pub schema: String,
    /// The camera position (mm, the poses' frame) the flips were mirrored about.
    pub camera_mm: [f64; 3],
    /// The injected outliers, by branch (in the task's order), then frame.
    pub outliers: Vec<InjectedOutlier>,
}

impl OutlierReport {
    /// The report as pretty-printed JSON, with a final newline.
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).expect("an outlier report serialises");
        s.push('\n');
        s
    }
}

/// The camera [`OutlierKind::Flip`] mirrors about: [`FLIP_CAMERA_DISTANCE_MM`] from the
/// centroid of all observed nail positions of `task`, along the mean of their nail normals
/// (`z` axes; so it sees the backs of most nails: for the nominal hand, dorsal), or along the
/// base frame's `+x` where the normals cancel out. `None` when no pose is observed.
pub fn flip_camera(task: &Task) -> Option<Vector3<f64>> {
    let poses: Vec<&DualQuat> = task.poses.iter().flatten().flatten().collect();
    if poses.is_empty() {
        return None;
    }
    let centroid = poses.iter().map(|p| p.translation()).sum::<Vector3<f64>>() / poses.len() as f64;
    let normal = poses
        .iter()
        .map(|p| p.transform_vector(&Vector3::z()))
        .sum::<Vector3<f64>>()
        .try_normalize(1e-6)
        .unwrap_or_else(Vector3::x);
    Some(centroid + normal * FLIP_CAMERA_DISTANCE_MM)
}

/// The other planar-pose minimum of a square marker at `pose` (its normal the pose's `z` axis)
/// seen from a camera at `camera`.
///
/// A P4P solver for a square finds two rotations that agree to first order in the image (the
/// IPPE construction): in a frame whose `z` is the line of sight `s` through the marker
/// centre, they differ by the sign of the `z` components of the marker's in-plane axes. Hence
/// `R' = (I − 2 s sᵀ)(I − 2 n nᵀ) R`: the in-plane axes are reflected through the plane
/// perpendicular to `s` (an orthographic image along `s` is unchanged) and the normal `n` is
/// mirrored about the line of sight to `2 (s·n) s − n`. It is a rotation about the axis through
/// the marker centre perpendicular to `n` and `s`, by twice the angle between `n` and the line
/// of sight; the position stays. Applying it twice gives `pose` back. Defined for markers
/// facing away from the camera too (which a real camera would not see); a marker seen exactly
/// face-on, or a camera at its centre, gives `pose` itself.
pub fn mirrored_pose(pose: &DualQuat, camera: &Vector3<f64>) -> DualQuat {
    let c = pose.translation();
    let Some(s) = (c - camera).try_normalize(1e-12) else {
        return *pose;
    };
    let r = pose.rotation().to_rotation_matrix().into_inner();
    let n = r.column(2).into_owned();
    let reflect = |u: &Vector3<f64>| Matrix3::identity() - u * u.transpose() * 2.0;
    let mirrored = reflect(&s) * reflect(&n) * r;
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(mirrored));
    DualQuat::from_rotation_translation(&UnitQuaternion::new_normalize(*q.quaternion()), &c)
}

/// The branches a marker of branch `b` could be mistaken for: for fingers, the nearest finger
/// on either side across the hand (thumb, index, middle, third, fourth) among the task's
/// branches; for other branch names, the branches before and after it in the task.
pub fn neighbours(task: &Task, b: usize) -> Vec<usize> {
    let order = [
        Finger::Thumb,
        Finger::Index,
        Finger::Middle,
        Finger::Third,
        Finger::Fourth,
    ];
    let fingers: Option<Vec<Finger>> = task.branches.iter().map(|n| Finger::from_name(n)).collect();
    match fingers {
        Some(f) => {
            let pos = |k: usize| order.iter().position(|o| *o == f[k]).unwrap_or(0);
            let mine = pos(b);
            let below = (0..f.len())
                .filter(|&k| pos(k) < mine)
                .max_by_key(|&k| pos(k));
            let above = (0..f.len())
                .filter(|&k| pos(k) > mine)
                .min_by_key(|&k| pos(k));
            below.into_iter().chain(above).collect()
        }
        None => [b.checked_sub(1), Some(b + 1)]
            .into_iter()
            .flatten()
            .filter(|&k| k < task.branches.len() && k != b)
            .collect(),
    }
}

/// A uniformly distributed rotation (a normalised 4-D standard normal quaternion).
fn random_rotation<R: Rng>(rng: &mut R) -> UnitQuaternion<f64> {
    use rand_distr::StandardNormal;
    loop {
        let mut g = || rng.sample::<f64, _>(StandardNormal);
        let q = Quaternion::new(g(), g(), g(), g());
        if q.norm() > 1e-6 {
            return UnitQuaternion::new_normalize(q);
        }
    }
}

/// The indices of the branches `choice` names or draws, ascending.
fn chosen_branches<R: Rng>(
    task: &Task,
    choice: &BranchChoice,
    rng: &mut R,
) -> Result<Vec<usize>, Error> {
    let n = task.branches.len();
    let mut out = match choice {
        BranchChoice::Random(k) => {
            if *k == 0 || *k > n {
                return Err(data(format!(
                    "{k} branches asked for, the task has {n} ({})",
                    task.branches.join(", ")
                )));
            }
            rand::seq::index::sample(rng, n, *k).into_vec()
        }
        BranchChoice::Named(names) => {
            if names.is_empty() {
                return Err(data("no branches named".into()));
            }
            let mut v = Vec::new();
            for name in names {
                let k = task
                    .branches
                    .iter()
                    .position(|b| b == name)
                    .ok_or_else(|| Error::UnknownBranch {
                        name: name.clone(),
                        known: task.branches.clone(),
                    })?;
                if v.contains(&k) {
                    return Err(data(format!("branch `{name}` is named twice")));
                }
                v.push(k);
            }
            v
        }
    };
    out.sort_unstable();
    Ok(out)
}

fn data(message: String) -> Error {
    Error::Data {
        context: "outliers".into(),
        message,
    }
}

/// Replaces a fraction of the poses of some branches of `task` by outliers (module docs) and
/// reports which.
///
/// For each affected branch, `round(fraction × its observed poses)` frames (at most the
/// observed frames other than frame 1, or all observed ones with `first_frame`) are drawn
/// without replacement, and each one's pose is replaced by an outlier of the chosen kind,
/// computed from the poses as they were before any replacement (so a swap never copies
/// another outlier). The covariances and the truth are kept. Everything drawn comes from
/// `rng`, so a seeded generator gives the same outliers every time, and a task drawn the same
/// way gets them at the same places.
///
/// Refuses a fraction outside `[0, 1]`, an unknown or repeated branch, more branches than the
/// task has, and swaps where the task has no other branch to swap with.
pub fn inject_outliers<R: Rng>(
    task: &mut Task,
    opts: &OutlierOptions,
    rng: &mut R,
) -> Result<OutlierReport, Error> {
    if !(opts.fraction.is_finite() && (0.0..=1.0).contains(&opts.fraction)) {
        return Err(data(format!(
            "the fraction {} must be in [0, 1]",
            opts.fraction
        )));
    }
    let camera = flip_camera(task).ok_or_else(|| data("the task has no observed pose".into()))?;
    let affected = chosen_branches(task, &opts.branches, rng)?;
    if opts.kind != KindChoice::Only(OutlierKind::Flip)
        && opts.kind != KindChoice::Only(OutlierKind::Random)
    {
        if let Some(&b) = affected.iter().find(|&&b| neighbours(task, b).is_empty()) {
            return Err(data(format!(
                "branch `{}` has no neighbouring branch to swap with (the task has {})",
                task.branches[b],
                task.branches.join(", ")
            )));
        }
    }
    let clean = task.poses.clone();
    let positions: Vec<Vector3<f64>> = clean
        .iter()
        .flatten()
        .flatten()
        .map(|p| p.translation())
        .collect();
    let lo = positions
        .iter()
        .fold(Vector3::repeat(f64::INFINITY), |a, p| a.inf(p));
    let hi = positions
        .iter()
        .fold(Vector3::repeat(f64::NEG_INFINITY), |a, p| a.sup(p));
    let mut outliers = Vec::new();
    for b in affected {
        let observed = clean[b].iter().filter(|p| p.is_some()).count();
        let eligible: Vec<usize> = (0..clean[b].len())
            .filter(|&f| clean[b][f].is_some() && (opts.first_frame || f > 0))
            .collect();
        let count = ((opts.fraction * observed as f64).round() as usize).min(eligible.len());
        let mut frames: Vec<usize> = rand::seq::index::sample(rng, eligible.len(), count)
            .into_iter()
            .map(|i| eligible[i])
            .collect();
        frames.sort_unstable();
        for f in frames {
            let Some(old) = clean[b][f] else { continue };
            let kind = match opts.kind {
                KindChoice::Only(k) => k,
                KindChoice::Mixed => OutlierKind::ALL[rng.random_range(0..OutlierKind::ALL.len())],
            };
            let mut source_branch = None;
            let new = match kind {
                OutlierKind::Swap => {
                    let near: Vec<usize> = neighbours(task, b)
                        .into_iter()
                        .filter(|&k| clean[k][f].is_some())
                        .collect();
                    if near.is_empty() {
                        return Err(data(format!(
                            "branch `{}`, frame {f}: no neighbouring branch is observed to swap with",
                            task.branches[b]
                        )));
                    }
                    let k = near[rng.random_range(0..near.len())];
                    source_branch = Some(task.branches[k].clone());
                    clean[k][f].unwrap_or(old)
                }
                OutlierKind::Flip => mirrored_pose(&old, &camera),
                OutlierKind::Random => {
                    let rot = random_rotation(rng);
                    let t = Vector3::from_fn(|i, _| {
                        if hi[i] > lo[i] {
                            rng.random_range(lo[i]..=hi[i])
                        } else {
                            lo[i]
                        }
                    });
                    DualQuat::from_rotation_translation(&rot, &t)
                }
            };
            let (angle, dist) = pose_distance(&old, &new);
            task.poses[b][f] = Some(new);
            outliers.push(InjectedOutlier {
                branch: task.branches[b].clone(),
                frame_index: f,
                kind,
                source_branch,
                rotation_deg: angle.to_degrees(),
                translation_mm: dist,
            });
        }
    }
    Ok(OutlierReport {
        schema: OUTLIERS_SCHEMA.to_string(),
        camera_mm: [camera.x, camera.y, camera.z],
        outliers,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{generate_task, nominal_hand, rng_for, GenOptions};

    fn task(seed: u64) -> Task {
        let opts = GenOptions {
            poses: 40,
            ..Default::default()
        };
        generate_task(&nominal_hand(), &opts, &mut rng_for(seed, 0))
    }

    fn opts(fraction: f64, branches: BranchChoice, kind: KindChoice) -> OutlierOptions {
        OutlierOptions {
            fraction,
            branches,
            kind,
            first_frame: false,
        }
    }

    /// Orthographic image of a marker's in-plane axes along the line of sight `s`.
    fn image_of_axes(p: &DualQuat, s: &Vector3<f64>) -> [Vector3<f64>; 2] {
        [Vector3::x(), Vector3::y()].map(|a| {
            let u = p.transform_vector(&a);
            u - s * s.dot(&u)
        })
    }

    #[test]
    fn mirrored_pose_is_the_other_planar_minimum() {
        let camera = Vector3::new(400.0, 30.0, -20.0);
        let t = task(1);
        for p in t.poses.iter().flatten().flatten().take(60) {
            let m = mirrored_pose(p, &camera);
            let c = p.translation();
            let s = (c - camera).normalize();
            let (n, n2) = (
                p.transform_vector(&Vector3::z()),
                m.transform_vector(&Vector3::z()),
            );
            // Position kept; normal mirrored about the line of sight.
            assert!((m.translation() - c).norm() < 1e-9);
            assert!((n2 - (s * (2.0 * s.dot(&n)) - n)).norm() < 1e-9);
            // Same orthographic image of the marker, rotated by twice the normal's angle to
            // the line of sight.
            for (a, b) in image_of_axes(p, &s).iter().zip(&image_of_axes(&m, &s)) {
                assert!((a - b).norm() < 1e-9);
            }
            let to_line = s.dot(&n).abs().min(1.0).acos();
            let (angle, _) = pose_distance(p, &m);
            assert!((angle - 2.0 * to_line).abs() < 1e-7, "{angle} {to_line}");
            // An involution.
            let back = mirrored_pose(&m, &camera);
            let (a, d) = pose_distance(p, &back);
            assert!(a < 1e-7 && d < 1e-9);
        }
    }

    #[test]
    fn mirrored_pose_agrees_to_first_order_in_a_pinhole_image() {
        // A 10 mm marker 400 mm away, tilted 40° from the line of sight: the corners of the
        // two poses project to within a small fraction of the marker's image size.
        let camera = Vector3::zeros();
        let tilt = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 40f64.to_radians());
        let face = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), core::f64::consts::PI);
        let p = DualQuat::from_rotation_translation(&(face * tilt), &Vector3::new(0.0, 0.0, 400.0));
        let m = mirrored_pose(&p, &camera);
        let project = |q: &DualQuat, x: f64, y: f64| {
            let w = q.transform_point(&Vector3::new(x, y, 0.0));
            (w.x / w.z, w.y / w.z)
        };
        let (mut worst, size) = (0.0f64, 10.0 / 400.0);
        for (x, y) in [(-5.0, 5.0), (5.0, 5.0), (5.0, -5.0), (-5.0, -5.0)] {
            let (a, b) = (project(&p, x, y), project(&m, x, y));
            worst = worst.max((a.0 - b.0).hypot(a.1 - b.1));
        }
        assert!(worst < 0.02 * size, "{worst} vs image size {size}");
        let (angle, _) = pose_distance(&p, &m);
        assert!(
            (angle.to_degrees() - 80.0).abs() < 1e-6,
            "{}",
            angle.to_degrees()
        );
    }

    #[test]
    fn neighbours_follow_the_hand() {
        let t = task(0);
        let name = |v: Vec<usize>| -> Vec<String> {
            v.into_iter().map(|k| t.branches[k].clone()).collect()
        };
        let idx = |n: &str| t.branches.iter().position(|b| b == n).expect("branch");
        assert_eq!(name(neighbours(&t, idx("index"))), ["thumb", "middle"]);
        assert_eq!(name(neighbours(&t, idx("thumb"))), ["index"]);
        assert_eq!(name(neighbours(&t, idx("fourth"))), ["third"]);
        let mut other = t.clone();
        other.branches = vec!["a".into(), "b".into(), "c".into(), "d".into(), "e".into()];
        assert_eq!(neighbours(&other, 0), [1]);
        assert_eq!(neighbours(&other, 2), [1, 3]);
    }

    #[test]
    fn injection_counts_places_and_kinds() {
        let clean = task(2);
        for kind in [
            KindChoice::Only(OutlierKind::Swap),
            KindChoice::Only(OutlierKind::Flip),
            KindChoice::Only(OutlierKind::Random),
            KindChoice::Mixed,
        ] {
            let mut t = clean.clone();
            let o = opts(0.2, BranchChoice::Random(2), kind);
            let rep = inject_outliers(&mut t, &o, &mut rng_for(2, 3)).expect("inject");
            assert_eq!(rep.schema, OUTLIERS_SCHEMA);
            assert_eq!(rep.outliers.len(), 16, "8 of 40 in each of 2 branches");
            let branches: std::collections::BTreeSet<&str> =
                rep.outliers.iter().map(|o| o.branch.as_str()).collect();
            assert_eq!(branches.len(), 2);
            for (b, name) in t.branches.iter().enumerate() {
                for f in 0..t.n_frames() {
                    let listed = rep
                        .outliers
                        .iter()
                        .find(|o| &o.branch == name && o.frame_index == f);
                    assert_eq!(
                        listed.is_some(),
                        t.poses[b][f] != clean.poses[b][f],
                        "{name} {f}"
                    );
                    let Some(o) = listed else { continue };
                    assert_ne!(f, 0, "frame 1 is left alone");
                    if let KindChoice::Only(k) = kind {
                        assert_eq!(o.kind, k);
                    }
                    let new = t.poses[b][f].expect("observed");
                    match o.kind {
                        OutlierKind::Swap => {
                            let src = o.source_branch.as_deref().expect("source");
                            let k = t.branches.iter().position(|n| n == src).expect("known");
                            assert!(neighbours(&clean, b).contains(&k));
                            assert_eq!(Some(new), clean.poses[k][f]);
                        }
                        OutlierKind::Flip => {
                            let cam = Vector3::from(rep.camera_mm);
                            assert_eq!(new, mirrored_pose(&clean.poses[b][f].expect("o"), &cam));
                        }
                        OutlierKind::Random => assert!(new.is_unit(1e-9)),
                    }
                    assert!(o.rotation_deg > 0.0 || o.translation_mm > 0.0);
                }
            }
            assert_eq!(t.truth, clean.truth);
            t.validate("injected").expect("still a valid task");
            // Deterministic for the generator.
            let mut again = clean.clone();
            let rep2 = inject_outliers(&mut again, &o, &mut rng_for(2, 3)).expect("inject");
            assert_eq!((rep2, again), (rep, t));
        }
    }

    #[test]
    fn random_outliers_lie_in_the_bounding_box_and_turn_anywhere() {
        let clean = task(3);
        let mut t = clean.clone();
        let o = OutlierOptions {
            fraction: 1.0,
            branches: BranchChoice::Named(vec!["middle".into()]),
            kind: KindChoice::Only(OutlierKind::Random),
            first_frame: true,
        };
        let rep = inject_outliers(&mut t, &o, &mut rng_for(3, 3)).expect("inject");
        assert_eq!(rep.outliers.len(), 40, "every frame, the first too");
        assert_eq!(rep.outliers[0].frame_index, 0);
        let all: Vec<Vector3<f64>> = clean
            .poses
            .iter()
            .flatten()
            .flatten()
            .map(|p| p.translation())
            .collect();
        let lo = all
            .iter()
            .fold(Vector3::repeat(f64::INFINITY), |a, p| a.inf(p));
        let hi = all
            .iter()
            .fold(Vector3::repeat(f64::NEG_INFINITY), |a, p| a.sup(p));
        let mut big = 0;
        for p in t.poses[1].iter().flatten() {
            let x = p.translation();
            assert!((0..3).all(|i| lo[i] <= x[i] && x[i] <= hi[i]));
        }
        for o in &rep.outliers {
            big += usize::from(o.rotation_deg > 60.0);
        }
        assert!(
            big > 20,
            "a uniform rotation is mostly far from any given one: {big}"
        );
    }

    #[test]
    fn bad_options_are_refused() {
        let t = task(4);
        let refuse = |o: OutlierOptions| {
            inject_outliers(&mut t.clone(), &o, &mut rng_for(0, 3))
                .expect_err("refused")
                .to_string()
        };
        let swap = KindChoice::Only(OutlierKind::Swap);
        assert!(refuse(opts(1.5, BranchChoice::Random(1), swap)).contains("[0, 1]"));
        assert!(refuse(opts(f64::NAN, BranchChoice::Random(1), swap)).contains("[0, 1]"));
        assert!(refuse(opts(0.1, BranchChoice::Random(6), swap)).contains("6 branches"));
        let m = refuse(opts(0.1, BranchChoice::Named(vec!["toe".into()]), swap));
        assert!(m.contains("toe") && m.contains("index"), "{m}");
        let twice = BranchChoice::Named(vec!["index".into(), "index".into()]);
        assert!(refuse(opts(0.1, twice, swap)).contains("twice"));
        let mut one = t.clone();
        one.branches.truncate(1);
        one.poses.truncate(1);
        let m = inject_outliers(
            &mut one,
            &opts(0.1, BranchChoice::Random(1), swap),
            &mut rng_for(0, 3),
        )
        .expect_err("refused")
        .to_string();
        assert!(m.contains("no neighbouring branch"), "{m}");
        // Flips need no neighbour.
        let flip = KindChoice::Only(OutlierKind::Flip);
        assert!(inject_outliers(
            &mut one,
            &opts(0.1, BranchChoice::Random(1), flip),
            &mut rng_for(0, 3)
        )
        .is_ok());
    }

    #[test]
    fn the_report_round_trips_through_json() {
        let mut t = task(5);
        let o = opts(0.1, BranchChoice::Random(1), KindChoice::Mixed);
        let rep = inject_outliers(&mut t, &o, &mut rng_for(5, 3)).expect("inject");
        let text = rep.to_json();
        assert!(text.contains("\"schema\": \"handsynth.outliers/1\""));
        let back: OutlierReport = serde_json::from_str(&text).expect("parse");
        assert_eq!(back, rep);
    }
}
