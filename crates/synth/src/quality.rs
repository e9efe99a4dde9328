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
//! minimum-norm step), not a measurement. The predicted covariance of the axis parameters is
//! `σ² S⁺`, with `σ² = 2 cost / (rows − unknowns)` and `S⁺` the pseudo-inverse on the
//! determined subspace.

use faer::{Mat, Side};
use handsynth_dualquat::nalgebra::Vector3;
use handsynth_dualquat::Line;
use serde::{Deserialize, Serialize};

use crate::problem::{Problem, State};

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
    /// Residual variance `σ²` used for the standard deviations.
    pub residual_variance: f64,
    /// Per free axis.
    pub std_devs: Vec<AxisStd>,
}

/// Eigenvalues of the reduced (Schur) information matrix at `st` (no prior), scaled to unit
/// diagonal, relative to the largest, ascending: how well the data determine each
/// combination of axis parameters.
pub fn reduced_spectrum(problem: &Problem, st: &State) -> Vec<f64> {
    let n = problem.normal(st, None);
    let s = problem.reduced_matrix(&n);
    let nl = s.nrows();
    let d: Vec<f64> = (0..nl).map(|i| s[(i, i)].max(1e-300).sqrt()).collect();
    let a = Mat::<f64>::from_fn(nl, nl, |i, j| s[(i, j)] / (d[i] * d[j]));
    let Ok(eig) = a.self_adjoint_eigen(Side::Lower) else {
        return Vec::new();
    };
    let mut ev: Vec<f64> = (0..nl).map(|i| eig.S()[i]).collect();
    ev.sort_by(f64::total_cmp);
    let max = ev.last().copied().unwrap_or(1.0).max(f64::MIN_POSITIVE);
    ev.iter().map(|e| e / max).collect()
}

/// The identifiability report at `st` (no prior; see the module docs).
pub fn identifiability(problem: &Problem, st: &State, rank_tolerance: f64) -> Identifiability {
    let names = problem.model.qualified_joint_names();
    let n = problem.normal(st, None);
    let s = problem.reduced_matrix(&n);
    let nl = s.nrows();
    let free: Vec<usize> = (0..problem.n_joints())
        .filter(|&i| problem.free[i])
        .collect();
    let (cost, blocks) = problem.data_cost(st);
    let rows = 6 * blocks;
    let unknowns = nl + problem.n_joints() * (problem.n_frames - 1);
    let residual_variance = if rows > unknowns {
        cost / (rows - unknowns) as f64
    } else {
        0.0
    };
    if nl == 0 {
        return Identifiability {
            parameters: 0,
            rank: 0,
            condition: 1.0,
            min_relative_eigenvalue: 1.0,
            undetermined: Vec::new(),
            residual_variance,
            std_devs: Vec::new(),
        };
    }
    let d: Vec<f64> = (0..nl).map(|i| s[(i, i)].max(1e-300).sqrt()).collect();
    let mut a = Mat::<f64>::zeros(nl, nl);
    for i in 0..nl {
        for j in 0..nl {
            a[(i, j)] = s[(i, j)] / (d[i] * d[j]);
        }
    }
    let Ok(eig) = a.self_adjoint_eigen(Side::Lower) else {
        return Identifiability {
            parameters: nl,
            rank: 0,
            condition: f64::INFINITY,
            min_relative_eigenvalue: 0.0,
            undetermined: Vec::new(),
            residual_variance,
            std_devs: Vec::new(),
        };
    };
    let ev: Vec<f64> = (0..nl).map(|i| eig.S()[i]).collect();
    let u = eig.U();
    let max = ev
        .iter()
        .copied()
        .fold(0.0, f64::max)
        .max(f64::MIN_POSITIVE);
    let null: Vec<usize> = (0..nl).filter(|&i| ev[i] < rank_tolerance * max).collect();
    let det: Vec<usize> = (0..nl).filter(|&i| ev[i] >= rank_tolerance * max).collect();
    let min_det = det.iter().map(|&i| ev[i]).fold(f64::INFINITY, f64::min);
    let share = |p: usize| -> f64 {
        null.iter()
            .map(|&c| u[(p, c)] * u[(p, c)])
            .sum::<f64>()
            .sqrt()
    };
    let mut undetermined = Vec::new();
    let mut std_devs = Vec::new();
    for (c, &i) in free.iter().enumerate() {
        let mut und = [false; 2];
        for (kind_i, kind) in [ParamKind::Direction, ParamKind::Position]
            .into_iter()
            .enumerate()
        {
            let sh = share(4 * c + 2 * kind_i).max(share(4 * c + 2 * kind_i + 1));
            if sh >= 0.5 {
                und[kind_i] = true;
                undetermined.push(Undetermined {
                    joint: names[i].clone(),
                    kind,
                    null_share: sh.min(1.0),
                });
            }
        }
        // Covariance diagonal: σ² D⁻¹ U Λ⁺ Uᵀ D⁻¹.
        let var = |p: usize| -> f64 {
            det.iter()
                .map(|&e| u[(p, e)] * u[(p, e)] / ev[e])
                .sum::<f64>()
                * residual_variance
                / (d[p] * d[p])
        };
        let dir = (var(4 * c) + var(4 * c + 1)).sqrt();
        let pos = (var(4 * c + 2) + var(4 * c + 3)).sqrt();
        std_devs.push(AxisStd {
            joint: names[i].clone(),
            direction: (!und[0]).then_some(dir),
            position: (!und[1]).then_some(pos),
        });
    }
    Identifiability {
        parameters: nl,
        rank: det.len(),
        condition: max / min_det,
        min_relative_eigenvalue: ev.iter().copied().fold(f64::INFINITY, f64::min) / max,
        undetermined,
        residual_variance,
        std_devs,
    }
}
