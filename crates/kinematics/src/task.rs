//! Task data: the measured nail poses per branch and frame (thesis §4.11), optionally with
//! the model and angles that generated them.

use handsynth_dualquat::DualQuat;
use serde::{Deserialize, Serialize};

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
            truth: None,
        }
    }

    /// Number of frames `m`.
    pub fn n_frames(&self) -> usize {
        self.poses.first().map_or(0, Vec::len)
    }

    /// Checks the schema tag, that every branch has the same number of frames, and that every
    /// pose is a finite unit dual quaternion. `context` names the source in messages.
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
        let m = self.n_frames();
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
                }
            }
        }
        if !self.frame_names.is_empty() && self.frame_names.len() != m {
            return Err(err(format!(
                "{} frame names for {m} frames",
                self.frame_names.len()
            )));
        }
        if let Some(t) = &self.truth {
            t.model.validate()?;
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
            }
        }
        Ok(())
    }
}
