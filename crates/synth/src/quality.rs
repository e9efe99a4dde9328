//! Quality of a solution: errors against a ground truth, identifiability of the axis
//! parameters, and their predicted standard deviations.
//!
//! # Identifiability
//! At the solution the reduced (Schur) matrix `S = U − Σ_j W_j V_j⁻¹ W_jᵀ` is the
//! Gauss-Newton information of the axis parameters with the angles eliminated. It is scaled
//! to unit diagonal and eigen-decomposed (faer); eigenvalues below `rank_tolerance` times the
//! largest span the directions the data does not determine (the nominal hand's parallel
//! flexion axes can slide in their common plane, its concurrent wrist axes can turn about
//! their common point). A parameter (direction or position of one axis, each two tangent
//! components) whose unit vector has at least half its length in that null space is
//! reported as undetermined: its value is the gauge chosen by the solver (the prior or the
//! minimum-norm step), not a measurement.
//!
//! # Predicted standard deviations
//! The noise model is independent pose noise on every measured nail pose, the same in each
//! of its six components once the rotation is scaled by `ℓ` (`σ_t = ℓ σ_rot`). The residual
//! of frame `j` compares the model with `T_j` *and* the first frame's `T_1`: to first order at
//! a fit, an error `ξ_j` of `T_j` moves block `j` by `−ξ_j`, and an error `ξ_1` of branch
//! `k`'s first pose moves *every* block of that branch by `ξ_1`. So the residual noise has
//! covariance `σ² (I + U Uᵀ)`, with `U` the 6 columns per branch that are 1 in one component
//! of each of the branch's blocks, not `σ² I`: the shared part is not seen in the residuals
//! where the axes absorb it, yet it moves the axes. The covariance of the axis parameters
//! (angles eliminated) is then the sandwich
//!
//! `Cov = σ² (S⁺ + Σ_c g_c g_cᵀ)`, `g_c = S⁺ (b_l − Σ_j W_j V_j⁻¹ b_θj)`, `b = Jᵀ u_c`,
//!
//! with `S⁺` the pseudo-inverse on the determined subspace. `σ²` is the given pose noise
//! (`σ_t²`, [`identifiability_with`]), or estimated from the residual: `E[Σ r²] = σ² tr((I −
//! H)(I + U Uᵀ))`, so `σ̂² = Σ r² / (rows − rank(J) + tr(UᵀU) − tr(UᵀHU))`. Where the
//! system is square (as many residuals as unknowns: thesis Table 5.2's minimal `m`) the data
//! are fitted exactly and `σ²` cannot be estimated: give it.
//!
//! # With a prior: the posterior
//! At realistic pose noise (0.2 mm / 0.2°) nail poses leave this hand's weakest axes (nearly
//! parallel flexion axes, a nearly concurrent wrist) with predicted σ of ~1 rad and ~500 mm
//! even at m = 50: far outside the linear regime the formula above assumes, where the actual
//! errors saturate and no longer follow it. [`posterior`] is the report at the maximum a
//! posteriori fit under a Gaussian prior ([`crate::prior`]: how subjects vary around the
//! initial model, its covariance moved to the first frame's configuration), with `S`
//! replaced by `S + P`: the prior bounds what the data leave, the prediction stays in the
//! linear regime, and it is consistent with the actual errors when the subject comes from
//! the prior's population (BENCHMARKS.md, "Synthesis: pose noise"). What the data alone
//! determine (`undetermined`, `rank`, `condition`) is still reported from `S`.

use faer::{Mat, Side};
use handsynth_dualquat::nalgebra::Vector3;
use handsynth_dualquat::nalgebra::{DMatrix, DVector};
use handsynth_dualquat::Line;
use serde::{Deserialize, Serialize};

use crate::problem::{Prior, Problem, State};

/// Error of one fitted axis against the truth.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AxisError {
    /// Qualified joint name.
    pub joint: String,
    /// Angle between the directions, rad (modulo the line's sense).
    pub direction: f64,
    /// Distance of the fitted axis's anchor point (near the joint) from the true axis, mm.
    pub position: f64,
}

/// Errors of every axis against `truth` (same joint order and frame), measured at the
/// fitted anchor points.
pub fn axis_errors(
    names: &[String],
    fitted: &[Line],
    near: &[Vector3<f64>],
    truth: &[Line],
) -> Vec<AxisError> {
    fitted
        .iter()
        .zip(truth)
        .zip(near)
        .enumerate()
        .map(|(i, ((f, t), p))| AxisError {
            joint: names.get(i).cloned().unwrap_or_default(),
            direction: f.angle_to(t),
            position: f.position_error_near(t, p),
        })
        .collect()
}

/// Which kind of axis parameter.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ParamKind {
    /// The axis direction (2 tangent components).
    Direction,
    /// The axis position normal to its direction (2 tangent components).
    Position,
}

/// An axis parameter the data does not determine.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Undetermined {
    /// Qualified joint name.
    pub joint: String,
    /// Direction or position.
    pub kind: ParamKind,
    /// Share of the parameter's unit vector in the null space, in `[0, 1]`.
    pub null_share: f64,
}

/// Per-axis predicted standard deviations.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AxisStd {
    /// Qualified joint name.
    pub joint: String,
    /// Direction, rad (root sum of the two tangent variances); `None` when undetermined.
    pub direction: Option<f64>,
    /// Position, mm (root sum of the two tangent variances); `None` when undetermined.
    pub position: Option<f64>,
}

/// The identifiability report.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Identifiability {
    /// Number of axis parameters (4 per free axis).
    pub parameters: usize,
    /// Numerical rank of the reduced system.
    pub rank: usize,
    /// Condition number of the scaled reduced system on its determined subspace.
    pub condition: f64,
    /// Smallest scaled eigenvalue relative to the largest.
    pub min_relative_eigenvalue: f64,
    /// The undetermined parameters.
    pub undetermined: Vec<Undetermined>,
    /// Residual variance `σ²` used for the standard deviations (the given pose noise
    /// squared, or the estimate; 0 where it cannot be estimated: a square system).
    pub residual_variance: f64,
    /// Whether `residual_variance` was given (the pose noise) rather than estimated.
    pub noise_given: bool,
    /// The residual's estimate of `σ²` (`Σ r² / ν`, whether or not a noise was given; 0
    /// where it cannot be estimated): what a given noise is checked against.
    #[serde(default)]
    pub estimated_variance: f64,
    /// Its degrees of freedom `ν = tr((I − H)(I + U Uᵀ))` (the shared first pose's noise
    /// included); 0 where there are none.
    #[serde(default)]
    pub residual_dof: f64,
    /// Per free axis.
    pub std_devs: Vec<AxisStd>,
}

/// Eigenvalues of the reduced (Schur) information matrix at `st` (no prior), scaled to unit
/// diagonal, relative to the largest, ascending: how well the data determine each
/// combination of axis parameters.
pub fn reduced_spectrum(problem: &Problem, st: &State) -> Vec<f64> {
    let n = problem.normal(st, None);
    let s = problem.reduced_matrix(&n);
    let Some(inv) = ScaledInverse::new(&s, 0.0) else {
        return Vec::new();
    };
    let mut ev: Vec<f64> = inv.ev.iter().map(|e| e / inv.max).collect();
    ev.sort_by(f64::total_cmp);
    ev
}

/// The identifiability report at `st` (no prior; see the module docs), the pose noise
/// estimated from the residual.
pub fn identifiability(problem: &Problem, st: &State, rank_tolerance: f64) -> Identifiability {
    identifiability_with(problem, st, rank_tolerance, None)
}

/// [`identifiability`] with the pose noise `pose_noise_mm` (the standard deviation of each
/// translation component of every measured nail pose, mm; the rotation's is taken as
/// `pose_noise_mm / ℓ`) given instead of estimated: needed where the system is square.
pub fn identifiability_with(
    problem: &Problem,
    st: &State,
    rank_tolerance: f64,
    pose_noise_mm: Option<f64>,
) -> Identifiability {
    report(problem, st, rank_tolerance, pose_noise_mm, None)
}

/// The posterior report at `st`, the maximum a posteriori estimate under the Gaussian
/// `prior` ([`Prior::gaussian`], made for the same `pose_noise_mm`): what the data do and do
/// not determine as in [`identifiability`] (from the data alone), and standard deviations
/// from the posterior information `M = S + P` (`P` the prior's information on the axes):
///
/// `Cov = σ² (M⁻¹ + Σ_c g_c g_cᵀ)`, `g_c = M⁻¹ (b_l − Σ_j W_j V_j⁻¹ b_θj)`,
///
/// the sandwich `M⁻¹ (Jᵀ C J + σ² P) M⁻¹` when the subject's axes differ from the prior's by
/// its covariance `σ² P⁻¹`. Where the data determine an axis well this is the plain
/// prediction; where they do not, it tends to the prior's spread instead of growing far
/// beyond the linear regime. Parameters the data alone leave undetermined keep `None`.
pub fn posterior(
    problem: &Problem,
    st: &State,
    rank_tolerance: f64,
    pose_noise_mm: f64,
    prior: &Prior,
) -> Identifiability {
    report(
        problem,
        st,
        rank_tolerance,
        Some(pose_noise_mm),
        Some(prior),
    )
}

/// An inverse of a symmetric positive semi-definite matrix `A` on its determined subspace,
/// from the eigen-decomposition of `D⁻¹ A D⁻¹`, `D² = diag(A)`.
struct ScaledInverse {
    d: Vec<f64>,
    u: Mat<f64>,
    ev: Vec<f64>,
    /// Indices of the eigenvalues at least `rank_tolerance` times the largest.
    det: Vec<usize>,
    /// Indices of the others.
    null: Vec<usize>,
    max: f64,
}

impl ScaledInverse {
    fn new(s: &DMatrix<f64>, rank_tolerance: f64) -> Option<Self> {
        let nl = s.nrows();
        let d: Vec<f64> = (0..nl).map(|i| s[(i, i)].max(1e-300).sqrt()).collect();
        let a = Mat::<f64>::from_fn(nl, nl, |i, j| s[(i, j)] / (d[i] * d[j]));
        let eig = a.self_adjoint_eigen(Side::Lower).ok()?;
        let ev: Vec<f64> = (0..nl).map(|i| eig.S()[i]).collect();
        let max = ev
            .iter()
            .copied()
            .fold(0.0, f64::max)
            .max(f64::MIN_POSITIVE);
        let (det, null) = (0..nl).partition(|&i| ev[i] >= rank_tolerance * max);
        Some(ScaledInverse {
            d,
            u: eig.U().to_owned(),
            ev,
            det,
            null,
            max,
        })
    }

    /// `A⁺ rhs` and `rhsᵀ A⁺ rhs`.
    fn apply(&self, rhs: &DVector<f64>) -> (Vec<f64>, f64) {
        let nl = self.d.len();
        let y: Vec<f64> = (0..nl).map(|p| rhs[p] / self.d[p]).collect();
        let mut g = vec![0.0; nl];
        let mut norm = 0.0;
        for &e in &self.det {
            let c: f64 = (0..nl).map(|p| self.u[(p, e)] * y[p]).sum::<f64>() / self.ev[e];
            norm += c * c * self.ev[e];
            for (p, gp) in g.iter_mut().enumerate() {
                *gp += self.u[(p, e)] * c / self.d[p];
            }
        }
        (g, norm)
    }

    /// Diagonal entry `p` of `A⁺`.
    fn diag(&self, p: usize) -> f64 {
        self.det
            .iter()
            .map(|&e| self.u[(p, e)] * self.u[(p, e)] / self.ev[e])
            .sum::<f64>()
            / (self.d[p] * self.d[p])
    }

    /// Length of unit vector `p`'s part in the null space.
    fn null_share(&self, p: usize) -> f64 {
        self.null
            .iter()
            .map(|&c| self.u[(p, c)] * self.u[(p, c)])
            .sum::<f64>()
            .sqrt()
    }
}

fn report(
    problem: &Problem,
    st: &State,
    rank_tolerance: f64,
    pose_noise_mm: Option<f64>,
    prior: Option<&Prior>,
) -> Identifiability {
    let names = problem.model.qualified_joint_names();
    let n = problem.normal(st, None);
    let s = problem.reduced_matrix(&n);
    let nl = s.nrows();
    let free: Vec<usize> = (0..problem.n_joints())
        .filter(|&i| problem.free[i])
        .collect();
    let (cost, blocks) = problem.data_cost(st);
    let rows = 6 * blocks;
    let angle_unknowns = problem.n_joints() * (problem.n_frames - 1);
    let given = pose_noise_mm.map(|s| s * s);
    let simple_estimate = || {
        let unknowns = nl + angle_unknowns;
        if rows > unknowns {
            cost / (rows - unknowns) as f64
        } else {
            0.0
        }
    };
    if nl == 0 {
        let residual_variance = given.unwrap_or_else(simple_estimate);
        return Identifiability {
            parameters: 0,
            rank: 0,
            condition: 1.0,
            min_relative_eigenvalue: 1.0,
            undetermined: Vec::new(),
            residual_variance,
            noise_given: given.is_some(),
            estimated_variance: simple_estimate(),
            residual_dof: rows.saturating_sub(nl + angle_unknowns) as f64,
            std_devs: Vec::new(),
        };
    }
    let Some(data) = ScaledInverse::new(&s, rank_tolerance) else {
        let residual_variance = given.unwrap_or_else(simple_estimate);
        return Identifiability {
            parameters: nl,
            rank: 0,
            condition: f64::INFINITY,
            min_relative_eigenvalue: 0.0,
            undetermined: Vec::new(),
            residual_variance,
            noise_given: given.is_some(),
            estimated_variance: simple_estimate(),
            residual_dof: rows.saturating_sub(nl + angle_unknowns) as f64,
            std_devs: Vec::new(),
        };
    };
    // The posterior information adds the prior's blocks to the axes' diagonal.
    let post = prior.and_then(|p| {
        ScaledInverse::new(&problem.reduced_matrix(&problem.normal(st, Some(p))), 1e-15)
    });
    let inv = post.as_ref().unwrap_or(&data);
    let shared: Vec<(Vec<f64>, f64)> = problem
        .shared_first_pose_terms(st, &n)
        .iter()
        .map(|(rhs, q)| {
            let (g, norm) = inv.apply(rhs);
            (g, norm + q)
        })
        .collect();
    // tr((I − H)(I + U Uᵀ)) = rows − rank(J) + tr(UᵀU) − tr(UᵀHU).
    let hat_u: f64 = shared.iter().map(|(_, h)| h).sum();
    let dof = (rows as f64 - (data.det.len() + angle_unknowns) as f64) + (rows as f64 - hat_u);
    // Estimated only where there are more residuals than unknowns: a square system fits
    // the noise exactly (up to its rank deficiency, which says nothing of the noise).
    let over = rows > nl + angle_unknowns;
    let estimated_variance = if over && dof > 0.5 { cost / dof } else { 0.0 };
    let residual_variance = given.unwrap_or(estimated_variance);
    let mut undetermined = Vec::new();
    let mut std_devs = Vec::new();
    for (c, &i) in free.iter().enumerate() {
        let mut und = [false; 2];
        for (kind_i, kind) in [ParamKind::Direction, ParamKind::Position]
            .into_iter()
            .enumerate()
        {
            let sh = data
                .null_share(4 * c + 2 * kind_i)
                .max(data.null_share(4 * c + 2 * kind_i + 1));
            if sh >= 0.5 {
                und[kind_i] = true;
                undetermined.push(Undetermined {
                    joint: names[i].clone(),
                    kind,
                    null_share: sh.min(1.0),
                });
            }
        }
        // Covariance diagonal: σ² (D⁻¹ U Λ⁺ Uᵀ D⁻¹ + Σ_c g_c g_cᵀ).
        let var = |p: usize| -> f64 {
            let first_pose: f64 = shared.iter().map(|(g, _)| g[p] * g[p]).sum();
            (inv.diag(p) + first_pose) * residual_variance
        };
        let dir = (var(4 * c) + var(4 * c + 1)).sqrt();
        let pos = (var(4 * c + 2) + var(4 * c + 3)).sqrt();
        std_devs.push(AxisStd {
            joint: names[i].clone(),
            direction: (!und[0]).then_some(dir),
            position: (!und[1]).then_some(pos),
        });
    }
    let min_det = data
        .det
        .iter()
        .map(|&i| data.ev[i])
        .fold(f64::INFINITY, f64::min);
    Identifiability {
        parameters: nl,
        rank: data.det.len(),
        condition: data.max / min_det,
        min_relative_eigenvalue: data.ev.iter().copied().fold(f64::INFINITY, f64::min) / data.max,
        undetermined,
        residual_variance,
        noise_given: given.is_some(),
        estimated_variance,
        residual_dof: if over { dof.max(0.0) } else { 0.0 },
        std_devs,
    }
}
