//! Joints, chains and trees of revolute joints, the nominal anatomical hand, forward
//! kinematics, task generation and file formats.
//!
//! * A [`TreeModel`] is a common chain followed by parallel branches (thesis Fig. 4.2), each
//!   joint's axis a Plücker [`Line`](handsynth_dualquat::Line) in the reference
//!   configuration (all angles zero), each branch ending in a tool (the nail).
//! * Forward kinematics is the product of exponentials ([`fk_branch`], eqs. 4.27, 4.28); the
//!   D-H form ([`dh`], eqs. 2.1, 2.2) converts both ways and agrees to 1e-12.
//! * [`hand::nominal_hand`]: the 26-DoF hand of thesis Tables 2.2-2.6 (readings documented
//!   in [`hand`] and `docs/THESIS-MAP.md`).
//! * [`gen`]: synthetic tasks as the thesis's `gen_data` (App. D.3) and personalised subjects.
//! * [`outliers`]: gross pose errors (swapped fingers, flipped markers, random poses)
//!   injected into a task, for testing robust solvers.
//! * [`io`]: JSON (`handsynth.model/1`, `handsynth.task/1`), the thesis's text format
//!   (App. D.2), URDF. Bad input is refused with the file, line and what was expected.
//! * [`limits`]: file sizes, nesting depth and plausible ranges enforced on input
//!   (`docs/LIMITS.md`).
//! * Units: mm, rad. Joint order everywhere: common joints, then each branch's, proximal to
//!   distal.
//!
//! Not here: solving (that is `handsynth-synth`), images (`handsynth-vision`).

#![deny(missing_docs)]

mod anchors;
pub mod dh;
mod error;
mod fk;
pub mod gen;
pub mod hand;
pub mod io;
pub mod limits;
mod model;
mod numfmt;
pub mod outliers;
pub mod task;

pub use anchors::{anchors, normal_feet, ANCHOR_PARALLEL_ANGLE};
pub use dh::{branch_dh, DhChain, DhParams};
pub use error::Error;
pub use fk::{
    axes_at, chain_product, fk_all, fk_branch, joint_frames, reconfigured, relative_displacement,
    relative_poses,
};
pub use gen::{
    add_pose_noise, add_pose_noise_with_covariance, diagonal_pose_covariance, generate_angles,
    generate_task, random_subject, rng_for, set_pose_covariance, GenOptions, SubjectOptions,
};
pub use hand::{nominal_hand, Finger};
pub use model::{Branch, Joint, TreeModel};
pub use outliers::{
    inject_outliers, mirrored_pose, BranchChoice, InjectedOutlier, KindChoice, OutlierKind,
    OutlierOptions, OutlierReport, OUTLIERS_SCHEMA,
};
pub use task::{
    check_covariance, PoseCovariance, PoseFrame, Task, Truth, COVARIANCE_SYMMETRY_TOLERANCE,
    TASK_SCHEMA,
};
