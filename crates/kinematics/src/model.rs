//! Tree-topology models of revolute joints: a common chain followed by parallel branches
//! (thesis §4.3, Fig. 4.2).

use handsynth_dualquat::{DualQuat, Line};
use serde::{Deserialize, Serialize};

use crate::limits::{MAX_ANGLE_RAD, MAX_TRANSLATION_MM};
use crate::numfmt::fmt_num;
use crate::Error;

/// One revolute joint: its axis as a Plücker line in the model's reference configuration
/// (all joint angles zero) and its angle range.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Joint {
    /// Name, unique within its chain (e.g. `"MCP-FE"`).
    pub name: String,
    /// Axis in the reference configuration, in the model's base frame (mm).
    pub axis: Line,
    /// Lower angle limit, rad.
    pub lower: f64,
    /// Upper angle limit, rad.
    pub upper: f64,
}

impl Joint {
    /// A joint with the given limits.
    pub fn new(name: impl Into<String>, axis: Line, lower: f64, upper: f64) -> Self {
        Self {
            name: name.into(),
            axis,
            lower,
            upper,
        }
    }

    /// The middle of the range.
    pub fn mid_range(&self) -> f64 {
        0.5 * (self.lower + self.upper)
    }
}

/// A serial chain hanging off the end of the common chain, ending in a tool (the nail).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Branch {
    /// Name (for the hand: `index`, `middle`, `third`, `fourth`, `thumb`).
    pub name: String,
    /// Joints, proximal to distal.
    pub joints: Vec<Joint>,
    /// `base_from_tool` in the reference configuration: the nail's pose (mm).
    pub tool: DualQuat,
}

/// A tree of revolute joints: a common chain shared by every branch, then one serial chain
/// per branch. A plain serial chain is a tree with an empty common chain and one branch.
///
/// Joint order, everywhere in the project (angle vectors, files): the common joints, then
/// each branch's joints in branch order, each proximal to distal (thesis `v = {4,4,5,5,5}`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TreeModel {
    /// A human-readable name.
    pub name: String,
    /// The common chain (for the hand: wrist FE, AA, PS).
    pub common: Vec<Joint>,
    /// The branches (for the hand: index, middle, third, fourth, thumb).
    pub branches: Vec<Branch>,
}

impl TreeModel {
    /// Checks names, counts and numbers: at least one branch, unique non-empty branch names,
    /// joint names unique within their chain (the common chain, each branch), finite axes satisfying
    /// the Plücker constraints within [`MAX_TRANSLATION_MM`] of the origin, finite limits with
    /// `lower <= upper` and magnitudes within [`MAX_ANGLE_RAD`], unit tool poses within
    /// [`MAX_TRANSLATION_MM`] of the origin.
    pub fn validate(&self) -> Result<(), Error> {
        if self.branches.is_empty() {
            return Err(Error::InvalidModel(
                "a model needs at least one branch".into(),
            ));
        }
        for (i, b) in self.branches.iter().enumerate() {
            if b.name.is_empty() {
                return Err(Error::InvalidModel(format!("branch {i} has an empty name")));
            }
            if let Some(first) = self.branches[..i].iter().position(|o| o.name == b.name) {
                return Err(Error::InvalidModel(format!(
                    "branch name `{}` appears twice (branches {first} and {i}); branch names must be unique",
                    b.name
                )));
            }
            if !b.tool.is_finite() || !b.tool.is_unit(1e-6) {
                return Err(Error::InvalidModel(format!(
                    "branch `{}`: tool pose is not a finite unit dual quaternion",
                    b.name
                )));
            }
            let t = crate::limits::norm(&b.tool.translation());
            if t > MAX_TRANSLATION_MM {
                return Err(Error::Limit {
                    context: format!("invalid model: branch `{}`", b.name),
                    what: "the tool pose's distance from the origin".into(),
                    value: format!("{} mm", fmt_num(t)),
                    limit: format!("{MAX_TRANSLATION_MM} mm"),
                });
            }
        }
        let chains = std::iter::once(("the common chain".to_string(), &self.common)).chain(
            self.branches
                .iter()
                .map(|b| (format!("branch `{}`", b.name), &b.joints)),
        );
        for (chain, joints) in chains {
            for (i, j) in joints.iter().enumerate() {
                if joints[..i].iter().any(|o| o.name == j.name) {
                    return Err(Error::InvalidModel(format!(
                        "joint name `{}` appears twice in {chain}; joint names must be unique within a chain",
                        j.name
                    )));
                }
            }
        }
        for (chain, j) in self.joints_with_chain() {
            let (n, o) = j.axis.constraint_residual();
            if !j.axis.is_finite() || n.abs() > 1e-6 || o.abs() > 1e-6 {
                return Err(Error::InvalidModel(format!(
                    "{chain} joint `{}`: axis violates the Plücker constraints (|s|-1 = {n:.2e}, s.s0 = {o:.2e})",
                    j.name
                )));
            }
            let d = crate::limits::norm(j.axis.moment());
            if d > MAX_TRANSLATION_MM {
                return Err(Error::Limit {
                    context: format!("invalid model: {chain} joint `{}`", j.name),
                    what: "the axis's distance from the origin (|moment|)".into(),
                    value: format!("{} mm", fmt_num(d)),
                    limit: format!("{MAX_TRANSLATION_MM} mm"),
                });
            }
            if j.lower > j.upper || !j.lower.is_finite() || !j.upper.is_finite() {
                return Err(Error::InvalidModel(format!(
                    "{chain} joint `{}`: limits [{}, {}] are not an interval",
                    j.name,
                    fmt_num(j.lower),
                    fmt_num(j.upper)
                )));
            }
            let big = j.lower.abs().max(j.upper.abs());
            if big > MAX_ANGLE_RAD {
                return Err(Error::Limit {
                    context: format!(
                        "invalid model: {chain} joint `{}` (limits [{}, {}])",
                        j.name,
                        fmt_num(j.lower),
                        fmt_num(j.upper)
                    ),
                    what: "the larger limit's magnitude".into(),
                    value: format!("{} rad", fmt_num(big)),
                    limit: format!("{MAX_ANGLE_RAD:.6} rad (4π)"),
                });
            }
        }
        Ok(())
    }

    fn joints_with_chain(&self) -> impl Iterator<Item = (&str, &Joint)> {
        self.common.iter().map(|j| ("common", j)).chain(
            self.branches
                .iter()
                .flat_map(|b| b.joints.iter().map(move |j| (b.name.as_str(), j))),
        )
    }

    /// Number of joints (degrees of freedom) in the whole tree, `r`.
    pub fn dof(&self) -> usize {
        self.common.len() + self.branches.iter().map(|b| b.joints.len()).sum::<usize>()
    }

    /// Number of branches, `b`.
    pub fn n_branches(&self) -> usize {
        self.branches.len()
    }

    /// Joints per branch, the thesis's `v` (without the common chain).
    pub fn joints_per_branch(&self) -> Vec<usize> {
        self.branches.iter().map(|b| b.joints.len()).collect()
    }

    /// The index in the global joint order of branch `k`'s first joint.
    pub fn branch_offset(&self, k: usize) -> usize {
        self.common.len()
            + self.branches[..k]
                .iter()
                .map(|b| b.joints.len())
                .sum::<usize>()
    }

    /// The global joint indices of branch `k`'s chain: the common joints, then its own.
    pub fn chain_indices(&self, k: usize) -> Vec<usize> {
        let off = self.branch_offset(k);
        (0..self.common.len())
            .chain(off..off + self.branches[k].joints.len())
            .collect()
    }

    /// All joints in the global order.
    pub fn joints(&self) -> impl Iterator<Item = &Joint> {
        self.common
            .iter()
            .chain(self.branches.iter().flat_map(|b| b.joints.iter()))
    }

    /// Mutable access to all joints in the global order.
    pub fn joints_mut(&mut self) -> impl Iterator<Item = &mut Joint> {
        self.common
            .iter_mut()
            .chain(self.branches.iter_mut().flat_map(|b| b.joints.iter_mut()))
    }

    /// The joint axes in the global order.
    pub fn axes(&self) -> Vec<Line> {
        self.joints().map(|j| j.axis).collect()
    }

    /// Joint names in the global order, qualified by chain (`common/FE`, `index/PIP-FE`).
    pub fn qualified_joint_names(&self) -> Vec<String> {
        self.common
            .iter()
            .map(|j| format!("common/{}", j.name))
            .chain(self.branches.iter().flat_map(|b| {
                b.joints
                    .iter()
                    .map(move |j| format!("{}/{}", b.name, j.name))
            }))
            .collect()
    }

    /// Position of a branch by name.
    pub fn branch_index(&self, name: &str) -> Option<usize> {
        self.branches.iter().position(|b| b.name == name)
    }

    /// The sub-model with only the named branches (in the given order), the common chain
    /// kept. Unknown names are an error listing the known ones.
    pub fn select_branches(&self, names: &[&str]) -> Result<TreeModel, Error> {
        let mut branches = Vec::with_capacity(names.len());
        for n in names {
            let k = self.branch_index(n).ok_or_else(|| Error::UnknownBranch {
                name: (*n).to_string(),
                known: self.branches.iter().map(|b| b.name.clone()).collect(),
            })?;
            branches.push(self.branches[k].clone());
        }
        Ok(TreeModel {
            name: self.name.clone(),
            common: self.common.clone(),
            branches,
        })
    }

    /// Replaces every axis, in the global order. `None` if the count differs.
    pub fn with_axes(&self, axes: &[Line]) -> Option<TreeModel> {
        if axes.len() != self.dof() {
            return None;
        }
        let mut m = self.clone();
        for (j, a) in m.joints_mut().zip(axes) {
            j.axis = *a;
        }
        Some(m)
    }

    /// The model scaled by `s` about its base origin: every axis moved to `s` times its
    /// position (directions kept) and every tool's translation scaled (rotations kept); the
    /// joint ranges are unchanged. A uniformly larger or smaller hand.
    pub fn scaled(&self, s: f64) -> TreeModel {
        let mut m = self.clone();
        for j in m.joints_mut() {
            j.axis = Line::from_point_dir(&(j.axis.point() * s), j.axis.direction());
        }
        for b in &mut m.branches {
            b.tool = DualQuat::from_rotation_translation(
                &b.tool.rotation(),
                &(b.tool.translation() * s),
            );
        }
        m
    }

    /// Lower and upper limits in the global order.
    pub fn limits(&self) -> (Vec<f64>, Vec<f64>) {
        (
            self.joints().map(|j| j.lower).collect(),
            self.joints().map(|j| j.upper).collect(),
        )
    }
}

#[cfg(test)]
mod tests {
    use crate::{fk_all, nominal_hand};

    #[test]
    fn a_scaled_model_moves_like_the_model_at_scale() {
        let h = nominal_hand();
        let s = h.scaled(1.1);
        s.validate().expect("a valid model");
        let q: Vec<f64> = h
            .joints()
            .enumerate()
            .map(|(i, j)| j.lower + (j.upper - j.lower) * ((i as f64 * 0.37) % 1.0))
            .collect();
        for (a, b) in fk_all(&h, &q).iter().zip(fk_all(&s, &q)) {
            assert!((a.translation() * 1.1 - b.translation()).norm() < 1e-9);
            assert!(a.rotation().angle_to(&b.rotation()) < 1e-12);
        }
        assert_eq!(s.limits(), h.limits());
    }
}
