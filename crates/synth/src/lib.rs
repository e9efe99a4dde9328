//! Dimensional kinematic synthesis (thesis chapters 4-5): fit the joint axes of a tree of
//! revolute joints to measured nail poses.
//!
//! * [`dims`]: system dimensions, minimal frames, Bézout bound (thesis §5.2, Table 5.2).
//! * [`Problem`]: the design equations (thesis eqs. 4.29, 5.6) as a least-squares problem,
//!   its residual and analytic Jacobian (conventions in the [`problem`] module docs).
//! * [`levenberg_marquardt`]: structured LM (Schur complement over the per-frame angles),
//!   a dense path, and a finite-difference/dense-QR path reproducing the thesis's MINPACK.
//! * [`initialise`]: base transform, marker mountings and angles by inverse kinematics.
//! * [`solve`]: the default strategy (initialisation, relaxed prior, restarts) and the
//!   quality report (errors against a truth, predicted standard deviations, undetermined
//!   parameters).
//!
//! * [`prior`]: a Gaussian prior on the axes from a model of how subjects vary, for the
//!   maximum a posteriori fit of noisy data ([`SolveOptions::posterior`]) and its posterior
//!   standard deviations ([`quality::posterior`]).
//! * [`noise`]: the noise experiments of thesis App. A (start from the truth perturbed).
//! * [`ga`]: the hybrid genetic algorithm (thesis §5.3.2-5.4, App. B), resumable and
//!   deterministic whatever the thread count.
//!
//! Units: mm and radians. Joint order: the model's global order (common, then branches).
//! No printing: progress goes to the caller's observer.

#![deny(missing_docs)]
// NaN-rejecting checks (`!(x > 0.0)`) are deliberate, and the numerical kernels index
// several arrays in step.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

pub mod dims;
mod error;
pub mod ga;
pub mod init;
mod lm;
pub mod noise;
pub mod prior;
pub mod problem;
pub mod quality;
pub mod robust;
mod solve;

pub use error::Error;
pub use init::{initialise, Initial};
pub use lm::{
    levenberg_marquardt, Control, Iteration, JacobianMode, LinearSolver, LmOptions, LmSummary,
    Termination,
};
pub use problem::{Axis, Prior, Problem, State};
pub use solve::{
    check_frames, finite_number, fitted_model, is_square, solve, Estimate, Fit, Holdout,
    HoldoutScore, OptionKey, Outlier, PoseFrameChoice, PosteriorFit, Progress, RobustReport,
    Solution, SolveOptions, Stage, OPTION_KEYS,
};

/// Shared by the unit tests.
#[cfg(test)]
pub(crate) mod test_support {
    use handsynth_kinematics::{fk_all, Task, TreeModel};
    use rand::Rng;

    /// `m` configurations of `model`, uniform in its joint ranges, and the task of the nail
    /// poses they reach.
    pub(crate) fn random_task(
        model: &TreeModel,
        m: usize,
        rng: &mut impl Rng,
    ) -> (Vec<Vec<f64>>, Task) {
        let q: Vec<Vec<f64>> = (0..m)
            .map(|_| {
                model
                    .joints()
                    .map(|j| rng.random_range(j.lower..=j.upper))
                    .collect()
            })
            .collect();
        let per: Vec<Vec<_>> = q.iter().map(|x| fk_all(model, x)).collect();
        let poses = (0..model.n_branches())
            .map(|k| per.iter().map(|f| f[k]).collect())
            .collect();
        let names = model.branches.iter().map(|b| b.name.clone()).collect();
        (q, Task::from_poses(names, poses))
    }
}
