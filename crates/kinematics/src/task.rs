//! Task data: the measured nail poses per branch and frame (thesis §4.11), optionally with
//! the model and angles that generated them.

use handsynth_dualquat::DualQuat;
use serde::{Deserialize, Serialize};

use crate::limits::{MAX_TRANSLATION_MM, MAX_TRUTH_ANGLE_RAD};
use crate::{Error, TreeModel};

/// The schema tag written into every task file.
pub const TASK_SCHEMA: &str = "handsynth.task/1";

/// Which frame the poses are expressed in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum PoseFrame {
    /// The model's base frame (synthetic data).
    #[default]
    Model,
    /// A camera's frame (tracked data): an unknown constant transform from the model's base.
    Camera,
}

/// The ground truth of a synthetic task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    /// The model that generated the poses (in the same frame as the poses).
    pub model: TreeModel,
    /// Joint angles per frame, `angles[frame][joint]`, global joint order, relative to
    /// `model`'s reference configuration.
    pub angles: Vec<Vec<f64>>,
}

/// A pose error covariance: 6 rows of 6 numbers, order `(wx, wy, wz, vx, vy, vz)` (rad, mm);
/// see [`Task::covariances`].
pub type PoseCovariance = [[f64; 6]; 6];

/// Relative tolerance of the symmetry check of a [`PoseCovariance`]: `|c_ij - c_ji|` may be at
/// most this times `sqrt(c_ii c_jj)` (values written as decimal text round-trip well within it).
pub const COVARIANCE_SYMMETRY_TOLERANCE: f64 = 1e-9;

/// Checks that `c` is finite, symmetric within [`COVARIANCE_SYMMETRY_TOLERANCE`] and positive
/// definite (its Cholesky factorisation exists); the error says which of these fails.
pub fn check_covariance(c: &PoseCovariance) -> Result<(), String> {
    for (i, row) in c.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            if !v.is_finite() {
                return Err(format!("covariance entry ({i}, {j}) is {v}, not finite"));
            }
        }
    }
    let m = nalgebra::Matrix6::from_fn(|i, j| c[i][j]);
    for i in 0..6 {
        if m[(i, i)] <= 0.0 {
            return Err(format!(
                "covariance diagonal entry ({i}, {i}) is {}, not positive",
                m[(i, i)]
            ));
        }
    }
    for i in 0..6 {
        for j in (i + 1)..6 {
            let scale = (m[(i, i)] * m[(j, j)]).sqrt();
            if (m[(i, j)] - m[(j, i)]).abs() > COVARIANCE_SYMMETRY_TOLERANCE * scale {
                return Err(format!(
                    "covariance is not symmetric: entry ({i}, {j}) is {} but ({j}, {i}) is {}",
                    m[(i, j)],
                    m[(j, i)]
                ));
            }
        }
    }
    if ((m + m.transpose()) * 0.5).cholesky().is_none() {
        return Err("covariance is not positive definite (no Cholesky factorisation)".into());
    }
    Ok(())
}

/// A task: for each branch and frame the pose of the nail (`frame_from_nail`), `None` where
/// it was not observed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Task {
    /// Always [`TASK_SCHEMA`].
    pub schema: String,
    /// Branch names, in the order of `poses` (a subset of the model's, in its order).
    pub branches: Vec<String>,
    /// The frame the poses are in.
    #[serde(default)]
    pub pose_frame: PoseFrame,
    /// Optional per-frame labels (image names).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub frame_names: Vec<String>,
    /// `poses[branch][frame]`.
    pub poses: Vec<Vec<Option<DualQuat>>>,
    /// Optional per-pose error covariances, `covariances[branch][frame]`, the same shape as
    /// `poses` when present (empty: none given; not written then, so older files read
    /// unchanged). Each entry is `None` or the 6x6 symmetric positive-definite covariance of
    /// the pose error `d = (wx, wy, wz, vx, vy, vz)` defined by `measured = true * D`,
    /// `D = (R(w), v)`: `w` a rotation vector in rad and `v` a translation in mm, both in the
    /// nail's own frame (so a change of the poses' base frame leaves it unchanged). Units
    /// rad², rad·mm, mm². An entry may be given only where the pose is observed.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub covariances: Vec<Vec<Option<PoseCovariance>>>,
    /// Ground truth, when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub truth: Option<Truth>,
}

impl Task {
    /// A task with every pose observed.
    pub fn from_poses(branches: Vec<String>, poses: Vec<Vec<DualQuat>>) -> Self {
        Self {
            schema: TASK_SCHEMA.to_string(),
            branches,
            pose_frame: PoseFrame::Model,
            frame_names: Vec::new(),
            poses: poses
                .into_iter()
                .map(|b| b.into_iter().map(Some).collect())
                .collect(),
            covariances: Vec::new(),
            truth: None,
        }
    }

    /// Number of frames `m`.
    pub fn n_frames(&self) -> usize {
        self.poses.first().map_or(0, Vec::len)
    }

    /// Checks the schema tag, that there is at least one branch and one frame, that branch
    /// names are unique, that every branch has the same number of frames, that every pose is
    /// a finite unit dual quaternion within [`MAX_TRANSLATION_MM`] of the origin, and the
    /// truth (a valid model, finite angles within [`MAX_TRUTH_ANGLE_RAD`]). `context` names the
    /// source in messages.
    pub fn validate(&self, context: &str) -> Result<(), Error> {
        let err = |message: String| Error::Data {
            context: context.to_string(),
            message,
        };
        if self.schema != TASK_SCHEMA {
            return Err(err(format!(
                "schema is `{}`, expected `{TASK_SCHEMA}`",
                self.schema
            )));
        }
        if self.branches.len() != self.poses.len() {
            return Err(err(format!(
                "{} branch names but poses for {} branches",
                self.branches.len(),
                self.poses.len()
            )));
        }
        if self.branches.is_empty() {
            return Err(err(
                "the task has no branches; a task needs at least one branch with poses".into(),
            ));
        }
        for (i, b) in self.branches.iter().enumerate() {
            if let Some(first) = self.branches[..i].iter().position(|o| o == b) {
                return Err(err(format!(
                    "branch name `{b}` appears twice (branches {first} and {i}); branch names must be unique"
                )));
            }
        }
        let m = self.n_frames();
        if m == 0 {
            return Err(err(
                "the task has no frames; a task needs at least one frame of poses".into(),
            ));
        }
        for (b, p) in self.branches.iter().zip(&self.poses) {
            if p.len() != m {
                return Err(err(format!(
                    "branch `{b}` has {} frames, the first branch has {m}",
                    p.len()
                )));
            }
            for (f, q) in p.iter().enumerate() {
                if let Some(q) = q {
                    if !q.is_finite() || !q.is_unit(1e-6) {
                        return Err(err(format!(
                            "branch `{b}`, frame {f}: pose is not a finite unit dual quaternion"
                        )));
                    }
                    let t = crate::limits::norm(&q.translation());
                    if t > MAX_TRANSLATION_MM {
                        return Err(Error::Limit {
                            context: format!("{context}: branch `{b}`, frame {f}"),
                            what: "the pose's translation |t|".into(),
                            value: format!("{} mm", crate::numfmt::fmt_num(t)),
                            limit: format!("{MAX_TRANSLATION_MM} mm"),
                        });
                    }
                }
            }
        }
        self.validate_covariances(context)?;
        if !self.frame_names.is_empty() && self.frame_names.len() != m {
            return Err(err(format!(
                "{} frame names for {m} frames",
                self.frame_names.len()
            )));
        }
        if let Some(t) = &self.truth {
            t.model
                .validate()
                .map_err(|e| err(format!("truth model: {e}")))?;
            if t.angles.len() != m {
                return Err(err(format!(
                    "truth has angles for {} frames, the task has {m}",
                    t.angles.len()
                )));
            }
            for (f, a) in t.angles.iter().enumerate() {
                if a.len() != t.model.dof() {
                    return Err(err(format!(
                        "truth frame {f}: {} angles for a model of {} joints",
                        a.len(),
                        t.model.dof()
                    )));
                }
                for (j, &x) in a.iter().enumerate() {
                    if !x.is_finite() || x.abs() > MAX_TRUTH_ANGLE_RAD {
                        return Err(Error::Limit {
                            context: format!("{context}: truth frame {f}, joint {j}"),
                            what: "the angle's magnitude".into(),
                            value: format!("{} rad", crate::numfmt::fmt_num(x)),
                            limit: format!("{MAX_TRUTH_ANGLE_RAD} rad (finite)"),
                        });
                    }
                }
            }
        }
        Ok(())
    }

    /// Checks [`Task::covariances`] when present: one list per branch, one entry per frame, an
    /// entry only where the pose is observed, each a valid [`PoseCovariance`].
    fn validate_covariances(&self, context: &str) -> Result<(), Error> {
        if self.covariances.is_empty() {
            return Ok(());
        }
        let err = |message: String| Error::Data {
            context: context.to_string(),
            message,
        };
        if self.covariances.len() != self.poses.len() {
            return Err(err(format!(
                "covariances for {} branches, poses for {}",
                self.covariances.len(),
                self.poses.len()
            )));
        }
        for ((b, p), c) in self.branches.iter().zip(&self.poses).zip(&self.covariances) {
            if c.len() != p.len() {
                return Err(err(format!(
                    "branch `{b}` has {} covariances for {} frames",
                    c.len(),
                    p.len()
                )));
            }
            for (f, (q, c)) in p.iter().zip(c).enumerate() {
                let Some(c) = c else { continue };
                if q.is_none() {
                    return Err(err(format!(
                        "branch `{b}`, frame {f}: a covariance is given but the pose is missing"
                    )));
                }
                check_covariance(c).map_err(|m| err(format!("branch `{b}`, frame {f}: {m}")))?;
            }
        }
        Ok(())
    }

    /// The covariance of branch `b`'s pose at frame `f`, when one is given.
    pub fn covariance(&self, b: usize, f: usize) -> Option<&PoseCovariance> {
        self.covariances.get(b)?.get(f)?.as_ref()
    }
}

#[cfg(test)]
mod covariance_tests {
    use super::*;
    use crate::io::{task_from_json, task_to_json};
    use std::path::Path;

    /// A symmetric positive-definite matrix with off-diagonal terms (rad², rad·mm, mm²).
    fn spd() -> PoseCovariance {
        let mut c = [[0.0; 6]; 6];
        for (i, row) in c.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = if i == j {
                    1e-4 * (i + 1) as f64
                } else {
                    1e-6 * ((i + j) as f64)
                };
            }
        }
        c
    }

    fn task() -> Task {
        let q = DualQuat::identity();
        let mut t = Task::from_poses(vec!["index".into(), "middle".into()], vec![vec![q; 3]; 2]);
        t.poses[1][2] = None;
        t.covariances = vec![
            vec![Some(spd()), None, Some(spd())],
            vec![None, Some(spd()), None],
        ];
        t
    }

    #[test]
    fn covariances_round_trip_through_json() {
        let t = task();
        t.validate("t").expect("valid");
        let text = task_to_json(&t);
        assert!(text.contains("\"covariances\""));
        let back = task_from_json(&text, Path::new("t.json")).expect("read");
        assert_eq!(back.covariances, t.covariances);
        assert_eq!(back.covariance(0, 2), Some(&spd()));
        assert_eq!(back.covariance(1, 0), None);
    }

    #[test]
    fn absent_covariances_are_not_written_and_old_files_read() {
        let mut t = task();
        t.covariances.clear();
        let text = task_to_json(&t);
        assert!(!text.contains("covariances"));
        let back = task_from_json(&text, Path::new("t.json")).expect("read");
        assert!(back.covariances.is_empty());
        assert_eq!(back.covariance(0, 0), None);
    }

    fn refused(t: &Task) -> String {
        t.validate("t.json")
            .expect_err("must be refused")
            .to_string()
    }

    #[test]
    fn bad_covariances_are_refused_with_branch_and_frame() {
        let mut t = task();
        t.covariances.pop();
        assert!(
            refused(&t).contains("covariances for 1 branches"),
            "{}",
            refused(&t)
        );

        let mut t = task();
        t.covariances[1].pop();
        assert!(refused(&t).contains("branch `middle` has 2 covariances for 3 frames"));

        let mut t = task();
        t.covariances[1][2] = Some(spd());
        let m = refused(&t);
        assert!(
            m.contains("branch `middle`, frame 2") && m.contains("pose is missing"),
            "{m}"
        );

        let mut t = task();
        t.covariances[0][2].as_mut().expect("present")[1][4] = f64::NAN;
        let m = refused(&t);
        assert!(
            m.contains("branch `index`, frame 2") && m.contains("not finite"),
            "{m}"
        );

        let mut t = task();
        t.covariances[0][0].as_mut().expect("present")[0][5] += 1e-5;
        let m = refused(&t);
        assert!(
            m.contains("branch `index`, frame 0") && m.contains("not symmetric"),
            "{m}"
        );

        // Symmetric with a positive diagonal, but indefinite: a correlation above 1.
        let mut t = task();
        {
            let c = t.covariances[1][1].as_mut().expect("present");
            c[0][3] = 1e-3;
            c[3][0] = 1e-3;
        }
        let m = refused(&t);
        assert!(
            m.contains("branch `middle`, frame 1") && m.contains("positive definite"),
            "{m}"
        );

        let mut t = task();
        t.covariances[0][0].as_mut().expect("present")[2][2] = 0.0;
        assert!(refused(&t).contains("not positive"));
    }

    #[test]
    fn symmetry_tolerance_admits_decimal_rounding() {
        let mut c = spd();
        c[0][1] *= 1.0 + 1e-14;
        assert!(check_covariance(&c).is_ok());
    }

    #[test]
    fn a_malformed_covariance_row_is_a_json_error() {
        let t = task();
        let text = task_to_json(&t).replacen("0.0001,", "", 1);
        assert!(task_from_json(&text, Path::new("t.json")).is_err());
    }
}
