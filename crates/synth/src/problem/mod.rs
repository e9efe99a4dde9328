//! The design equations (thesis eqs. 4.29, 5.6) as a least-squares problem: unknowns, the
//! residual, and its analytic Jacobian.
//!
//! # Unknowns
//! * Every free joint axis as a line in the data's frame at the configuration of the first
//!   frame, stored as a unit direction `s` and an anchor point `p` on the line (near the
//!   joint). A step moves it on the 4-dimensional manifold of lines ([`Axis::retract`]):
//!   the direction is rotated by `ω = δ₀ u + δ₁ v` about `p`, then `p` moves by `δ₂ u + δ₃ v`,
//!   with `u, v` an orthonormal basis of the plane normal to `s`. The Plücker coordinates
//!   `(s, p × s)` satisfy the constraints (4.8) to machine precision after every step.
//! * The angles `Δθ_j` of every joint in frames `j = 2..m`, relative to frame 1.
//!
//! # Residual
//! For branch `k` and frame `j` the model predicts the relative displacement
//! `Q = ∏_{i ∈ chain k} e^{Δθ_ji/2 S_i}` (eq. 4.28), to be compared with the measured
//! `P_1j = T_j T_1⁻¹` (eq. 4.29). We compare the *nail poses* that they imply:
//! `E = T_j⁻¹ Q T_1` is the error displacement of the nail expressed in the measured nail's
//! own frame (identity when the equation holds; `E = T_1⁻¹ (P_1j⁻¹ Q) T_1`, a conjugate of the
//! thesis's `P_1j⁻¹ Q`). With the sign `σ` of the double cover chosen so that `σ E` has a
//! non-negative scalar part (the representative nearest the model), the residual is the
//! 6-vector
//!
//! `r = [ 2 ℓ σ vec(E.real) ; 2 vec(E.dual E.real*) ]`,
//!
//! the rotation error (≈ rotation vector, rad) scaled by a characteristic length `ℓ` (mm) and
//! the nail's position error (mm) in the nail frame. Unlike the raw 8 components of
//! `Q − P_1j`, it does not depend on where the data's origin lies (a camera 0.5 m away would
//! otherwise weigh rotation errors by the lever arm), and its six components are
//! independent (no unit-norm directions). `ℓ` defaults to 50 mm; with pose noise it should
//! be `σ_t / σ_rot`.
//!
//! # Jacobian
//! With prefix `A_i = ∏_{l<i} e_l` and suffix `B_i = ∏_{l>i} e_l` of the chain,
//! `∂Q/∂Δθ_i = A_i (½ S_i e_i) B_i` and, as `e_i = cos(θ/2) + sin(θ/2) S_i` is linear in
//! `S_i`, `∂Q/∂δ = A_i (sin(θ_i/2) ∂S_i/∂δ) B_i`; then `∂E = T_j⁻¹ ∂Q T_1`.

use handsynth_dualquat::nalgebra::{DMatrix, Matrix6};
use handsynth_dualquat::{DualQuat, Line};
use handsynth_kinematics::{Task, TreeModel};

use crate::Error;

mod axis;
mod prior_rows;
mod residual;

pub use axis::Axis;

/// The unknowns: axes (global joint order) and relative angles of frames 2..m.
#[derive(Clone, Debug, PartialEq)]
pub struct State {
    /// One axis per joint, at the first frame's configuration.
    pub axes: Vec<Axis>,
    /// `angles[j - 2][i]`: joint `i`'s angle in frame `j` relative to frame 1.
    pub angles: Vec<Vec<f64>>,
    /// The absolute angles of frame 1 as seen by the joint-range penalty
    /// ([`Problem::set_relative_limits`]), one per joint; empty when that penalty is off
    /// (the solver fills it in).
    pub offsets: Vec<f64>,
}

impl State {
    /// The Plücker lines of the axes.
    pub fn lines(&self) -> Vec<Line> {
        self.axes.iter().map(Axis::line).collect()
    }
}

/// Joint-range bounds on the angles as stored: `(lower, upper, weight, frame-1 excess per
/// joint)` ([`Problem::limit_bounds`]).
pub(crate) type Bounds = (Vec<f64>, Vec<f64>, f64, Vec<f64>);

/// The prior: a pull of every free axis toward a reference axis.
///
/// Plain ([`Prior::new`]): per free axis the rows `w (ℓ Δs, Δp)`, `Δs` the difference of the
/// unit directions (sense-aligned), `Δp` that of the anchor points across the reference
/// direction, `ℓ` the problem's mm per rad, `w = √(weight (m − 1))`. Gaussian
/// ([`Prior::gaussian`]): the rows `R Δ` over all axes together, `Δ` the tangent coordinates
/// of the axes relative to the reference ones.
#[derive(Clone, Debug)]
pub struct Prior {
    /// Reference axes (global joint order).
    pub axes: Vec<Axis>,
    /// Weight, relative to one frame's worth of data per axis (plain prior only; a weight
    /// of 0 turns either kind off).
    pub weight: f64,
    /// The Gaussian prior's square-root information `R` (4 rows and columns per joint,
    /// global joint order), or `None` for the plain pull.
    pub root: Option<std::sync::Arc<DMatrix<f64>>>,
}

impl Prior {
    /// The plain pull toward `axes` with `weight`.
    pub fn new(axes: Vec<Axis>, weight: f64) -> Self {
        Prior {
            axes,
            weight,
            root: None,
        }
    }
}

/// One residual block's value and derivatives.
pub(crate) struct Block {
    pub r: [f64; 6],
    /// Per chain joint: `∂r/∂Δθ_i`.
    pub jt: Vec<[f64; 6]>,
    /// Per chain joint: `∂r/∂δ_a`, a = 0..4.
    pub jl: Vec<[[f64; 6]; 4]>,
}

/// A synthesis problem: which joints each branch's chain uses, which axes are free, and the
/// measured nail poses.
#[derive(Clone, Debug)]
pub struct Problem {
    /// The model restricted to the task's branches (names, limits, topology).
    pub model: TreeModel,
    /// Per branch: global joint indices of its chain, proximal to distal.
    pub chains: Vec<Vec<usize>>,
    /// Frames `m`.
    pub n_frames: usize,
    /// Per joint: is its axis unknown (false: held at its initial value).
    pub free: Vec<bool>,
    /// Per joint: index of its 4-column block among the free axes.
    pub(crate) axis_col: Vec<Option<usize>>,
    /// `ℓ`, mm per rad.
    pub rot_scale: f64,
    /// Per branch: nail pose in frame 1.
    pub(crate) t1: Vec<DualQuat>,
    /// Per branch and frame 2..m: inverse nail pose, `None` when not observed.
    pub(crate) tj_inv: Vec<Vec<Option<DualQuat>>>,
    /// Per branch: is the branch used in the residual.
    pub(crate) active: Vec<bool>,
    /// Optional pull of every angle toward a target: `(target per joint, weight)`.
    pub(crate) angle_prior: Option<(Vec<f64>, f64)>,
    /// Drop the roll component (rotation about the nail normal, the third residual): the
    /// residual then only asks the nail normals to agree, whatever the marker's in-plane
    /// rotation. Used by the initialisation.
    pub(crate) ignore_roll: bool,
    /// Optional joint-range penalty: `(lower, upper, weight)`, applied to the angles as
    /// stored (absolute in the initialisation's inverse kinematics).
    pub(crate) limits: Option<(Vec<f64>, Vec<f64>, f64)>,
    /// The limits bound absolute angles `c + Δθ` whose frame-1 values `c` are unknown
    /// ([`Problem::set_relative_limits`]).
    pub(crate) limits_relative: bool,
    /// Per branch and frame 2..m: the matrix every residual block (and its derivatives) is
    /// multiplied by: the whitening by the pose's covariance times the square root of its
    /// robust weight ([`crate::robust`]). Empty, or `None` for a block: the identity.
    pub(crate) weights: Vec<Vec<Option<Matrix6<f64>>>>,
}

impl Problem {
    /// The problem of fitting `model`'s topology (restricted to the task's branches, in the
    /// task's order) to `task`'s poses. Frame 1 is the reference: every branch must be
    /// observed there.
    pub fn new(model: &TreeModel, task: &Task, rot_scale: f64) -> Result<Self, Error> {
        task.validate("task")?;
        let names: Vec<&str> = task.branches.iter().map(String::as_str).collect();
        let model = model.select_branches(&names)?;
        let m = task.n_frames();
        if m < 2 {
            return Err(Error::Task(format!(
                "{m} frame(s): relative displacements need at least 2"
            )));
        }
        if !(rot_scale > 0.0 && rot_scale.is_finite()) {
            return Err(Error::InvalidOptions(format!(
                "rotation scale must be positive, got {rot_scale}"
            )));
        }
        let mut t1 = Vec::new();
        let mut tj_inv = Vec::new();
        for (k, poses) in task.poses.iter().enumerate() {
            let first = poses[0].ok_or_else(|| {
                Error::Task(format!(
                    "branch `{}` is not observed in frame 1, the reference frame",
                    task.branches[k]
                ))
            })?;
            t1.push(first.normalize());
            tj_inv.push(
                poses[1..]
                    .iter()
                    .map(|p| p.map(|p| p.normalize().inverse_unit()))
                    .collect(),
            );
        }
        let r = model.dof();
        let chains = (0..model.n_branches())
            .map(|k| model.chain_indices(k))
            .collect();
        let mut p = Self {
            model,
            chains,
            n_frames: m,
            free: vec![true; r],
            axis_col: Vec::new(),
            rot_scale,
            t1,
            tj_inv,
            active: vec![true; task.branches.len()],
            angle_prior: None,
            ignore_roll: false,
            limits: None,
            limits_relative: false,
            weights: Vec::new(),
        };
        p.set_free(vec![true; r]);
        Ok(p)
    }

    /// Inverse kinematics of every frame as a problem of this form: the model's axes all held
    /// fixed, `tools[k]` the nail pose at the reference configuration, and every frame
    /// `1..m` (not only `2..m`) a "relative" frame whose angles are the absolute ones.
    pub(crate) fn for_ik(
        model: &TreeModel,
        task: &Task,
        tools: &[DualQuat],
        rot_scale: f64,
    ) -> Result<Self, Error> {
        let r = model.dof();
        let m = task.n_frames();
        let mut p = Self {
            model: model.clone(),
            chains: (0..model.n_branches())
                .map(|k| model.chain_indices(k))
                .collect(),
            n_frames: m + 1,
            free: vec![false; r],
            axis_col: Vec::new(),
            rot_scale,
            t1: tools.to_vec(),
            tj_inv: task
                .poses
                .iter()
                .map(|b| {
                    b.iter()
                        .map(|p| p.map(|p| p.normalize().inverse_unit()))
                        .collect()
                })
                .collect(),
            active: vec![true; model.n_branches()],
            angle_prior: None,
            ignore_roll: false,
            limits: None,
            limits_relative: false,
            weights: Vec::new(),
        };
        p.set_free(vec![false; r]);
        Ok(p)
    }

    /// Sets (or clears) a pull of every frame's angles toward `target` with `weight`
    /// (mm² per rad²).
    pub fn set_angle_prior(&mut self, prior: Option<(Vec<f64>, f64)>) {
        self.angle_prior = prior;
    }

    /// Sets (or clears) a joint-range penalty on the angles as stored: per joint, angles
    /// below `lower` or above `upper` cost `weight · excess²` (mm² per rad²).
    pub fn set_limits(&mut self, limits: Option<(Vec<f64>, Vec<f64>, f64)>) {
        self.limits = limits;
        self.limits_relative = false;
    }

    /// Sets (or clears) a joint-range penalty on the *absolute* angles `c_i + Δθ_ji` of
    /// every frame (frame 1 included, where `Δθ = 0`), where the frame-1 angles `c_i` are
    /// not known: for each joint, `c_i` is the value that minimises the penalty for the
    /// current relative angles (the middle of the feasible interval when the angles' spread
    /// fits the range). The penalty is therefore zero for any set of relative angles that a
    /// hand moving within its ranges can produce, and it grows when a frame's angle would
    /// need the joint beyond its range: it rules out the mirrored ("elbow-flipped")
    /// configurations of nearly planar finger chains without knowing the first frame's
    /// angles.
    pub fn set_relative_limits(&mut self, limits: Option<(Vec<f64>, Vec<f64>, f64)>) {
        self.limits = limits;
        self.limits_relative = true;
    }

    /// Number of joint-range offsets among the unknowns (one per joint with relative
    /// limits, else 0).
    pub fn n_offsets(&self) -> usize {
        if self.limits.is_some() && self.limits_relative {
            self.n_joints()
        } else {
            0
        }
    }

    /// Number of unknowns shared by all frames: 4 per free axis, then the offsets.
    pub fn n_global(&self) -> usize {
        4 * self.n_free() + self.n_offsets()
    }

    /// The frame-1 angles that minimise the relative joint-range penalty for the relative
    /// angles of `st` (per joint: the middle of the feasible interval when the angles'
    /// spread fits the range, else the balance point of the violations).
    pub fn optimal_offsets(&self, st: &State) -> Vec<f64> {
        let Some((lo, hi, _)) = self.limits.as_ref() else {
            return Vec::new();
        };
        let r = lo.len();
        (0..r)
            .map(|i| {
                let xs = st.angles.iter().map(|a| a[i]).chain(std::iter::once(0.0));
                let (mn, mx) = xs
                    .clone()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                        (a.min(x), b.max(x))
                    });
                if mx - mn <= hi[i] - lo[i] {
                    return 0.5 * ((lo[i] - mn) + (hi[i] - mx));
                }
                // g'(c) = 2 Σ [(c + x − hi)⁺ − (lo − c − x)⁺] is non-decreasing: bisect.
                let (mut a, mut b) = (lo[i] - mx, hi[i] - mn);
                for _ in 0..100 {
                    let c = 0.5 * (a + b);
                    let d: f64 = xs
                        .clone()
                        .map(|x| (c + x - hi[i]).max(0.0) - (lo[i] - c - x).max(0.0))
                        .sum();
                    if d > 0.0 {
                        b = c;
                    } else {
                        a = c;
                    }
                }
                0.5 * (a + b)
            })
            .collect()
    }

    /// The bounds on the angles *as stored* at `st`: the limits themselves, or for relative
    /// limits the limits shifted by the frame-1 angles (`st.offsets`, or the optimal ones
    /// when `st` has none); also, per joint, frame 1's own excess (relative limits only).
    /// Joints of inactive branches get no bounds.
    pub(crate) fn limit_bounds(&self, st: &State) -> Option<Bounds> {
        let (lo, hi, w) = self.limits.as_ref()?;
        if !self.limits_relative {
            return Some((lo.clone(), hi.clone(), *w, Vec::new()));
        }
        let r = lo.len();
        let mut used = vec![false; r];
        for (k, ch) in self.chains.iter().enumerate() {
            if self.active[k] {
                for &i in ch {
                    used[i] = true;
                }
            }
        }
        let c = if st.offsets.len() == r {
            st.offsets.clone()
        } else {
            self.optimal_offsets(st)
        };
        let mut l2 = vec![f64::NEG_INFINITY; r];
        let mut h2 = vec![f64::INFINITY; r];
        let mut first = vec![0.0; r];
        for i in (0..r).filter(|&i| used[i]) {
            l2[i] = lo[i] - c[i];
            h2[i] = hi[i] - c[i];
            first[i] = c[i] - c[i].clamp(lo[i], hi[i]);
        }
        Some((l2, h2, *w, first))
    }

    /// Chooses which axes are unknown.
    ///
    /// # Panics
    /// When `free.len()` is not the number of joints.
    pub fn set_free(&mut self, free: Vec<bool>) {
        assert_eq!(free.len(), self.model.dof());
        let mut c = 0;
        self.axis_col = free
            .iter()
            .map(|&f| {
                f.then(|| {
                    c += 1;
                    c - 1
                })
            })
            .collect();
        self.free = free;
    }

    /// Chooses which branches enter the residual (staged solving, thesis §5.2.1).
    ///
    /// # Panics
    /// When `active.len()` is not the number of branches.
    pub fn set_active(&mut self, active: Vec<bool>) {
        assert_eq!(active.len(), self.chains.len());
        self.active = active;
    }

    /// Branches in the residual.
    pub fn active(&self) -> &[bool] {
        &self.active
    }

    /// Number of joints `r`.
    pub fn n_joints(&self) -> usize {
        self.model.dof()
    }

    /// Number of free axes.
    pub fn n_free(&self) -> usize {
        self.free.iter().filter(|&&f| f).count()
    }

    /// Number of branches.
    pub fn n_branches(&self) -> usize {
        self.chains.len()
    }

    /// The number of residual rows per relative frame: 6 per branch.
    pub fn rows_per_frame(&self) -> usize {
        6 * self.n_branches()
    }

    /// Is branch `k` observed in relative frame `f` (frame `f + 2`)?
    pub fn observed(&self, k: usize, f: usize) -> bool {
        self.active[k] && self.tj_inv[k][f].is_some()
    }

    /// The nail pose of branch `k` in frame 1.
    pub fn first_pose(&self, k: usize) -> DualQuat {
        self.t1[k]
    }

    /// The measured relative displacement `P_1j` of branch `k`, frame `f + 2`.
    pub fn measured_relative(&self, k: usize, f: usize) -> Option<DualQuat> {
        self.tj_inv[k][f].map(|ti| ti.inverse_unit() * self.t1[k].inverse_unit())
    }

    /// Sets the matrix each residual block is multiplied by, `weights[branch][f]` for relative
    /// frame `f` (frame `f + 2`); empty: none.
    ///
    /// # Panics
    /// When `weights` is not empty and not of the data's shape.
    pub fn set_weights(&mut self, weights: Vec<Vec<Option<Matrix6<f64>>>>) {
        if !weights.is_empty() {
            assert_eq!(weights.len(), self.n_branches());
            assert!(weights.iter().all(|b| b.len() == self.n_frames - 1));
        }
        self.weights = weights;
    }

    /// Leaves out the observations `(branch, relative frame)` of `dropped`: they no longer
    /// enter the residual (outliers).
    pub fn drop_observations(&mut self, dropped: &[(usize, usize)]) {
        for &(k, f) in dropped {
            if let Some(x) = self.tj_inv.get_mut(k).and_then(|b| b.get_mut(f)) {
                *x = None;
            }
        }
    }

    /// Sum of squared residuals of the data (no prior), and the number of observed blocks.
    pub fn data_cost(&self, st: &State) -> (f64, usize) {
        let mut c = 0.0;
        let mut n = 0;
        for f in 0..self.n_frames - 1 {
            for k in 0..self.n_branches() {
                if let Some(b) = self.block(st, f, k, false) {
                    c += b.r.iter().map(|x| x * x).sum::<f64>();
                    n += 1;
                }
            }
        }
        (c, n)
    }

    /// Per relative frame: RMS of the nail position error (mm) and rotation error (rad) over
    /// the observed branches.
    pub fn frame_residuals(&self, st: &State) -> Vec<(f64, f64)> {
        (0..self.n_frames - 1)
            .map(|f| self.rms_of((0..self.n_branches()).map(|k| (f, k)), st))
            .collect()
    }

    /// RMS nail position (mm) and rotation (rad) error of every branch over the frames
    /// where it is observed (`(0, 0)` for an inactive branch): which finger does not fit.
    pub fn branch_rms(&self, st: &State) -> Vec<(f64, f64)> {
        (0..self.n_branches())
            .map(|k| self.rms_of((0..self.n_frames - 1).map(|f| (f, k)), st))
            .collect()
    }

    /// RMS position and rotation error over the observed blocks `(frame, branch)` of `blocks`.
    fn rms_of(&self, blocks: impl Iterator<Item = (usize, usize)>, st: &State) -> (f64, f64) {
        let (mut t, mut a, mut n) = (0.0, 0.0, 0usize);
        for (f, k) in blocks {
            if let Some(b) = self.unweighted_block_at(&st.axes, &st.angles[f], f, k, false, false) {
                t += b.r[3] * b.r[3] + b.r[4] * b.r[4] + b.r[5] * b.r[5];
                a += (b.r[0] * b.r[0] + b.r[1] * b.r[1] + b.r[2] * b.r[2])
                    / (self.rot_scale * self.rot_scale);
                n += 1;
            }
        }
        let n = n.max(1) as f64;
        ((t / n).sqrt(), (a / n).sqrt())
    }

    /// Total cost `½ Σ r²` including the prior.
    pub fn cost(&self, st: &State, prior: Option<&Prior>) -> f64 {
        let mut c = self.data_cost(st).0;
        if let Some((t, w)) = &self.angle_prior {
            for a in &st.angles {
                c += w * a.iter().zip(t).map(|(x, y)| (x - y) * (x - y)).sum::<f64>();
            }
        }
        if let Some((lo, hi, w, first)) = &self.limit_bounds(st) {
            c += w * first.iter().map(|e| e * e).sum::<f64>();
            for a in &st.angles {
                for i in 0..a.len() {
                    let e = a[i] - a[i].clamp(lo[i], hi[i]);
                    c += w * e * e;
                }
            }
        }
        if let Some((res, _)) = self.gaussian_rows(st, prior) {
            c += res.iter().map(|x| x * x).sum::<f64>();
        } else if let Some(p) = prior.filter(|p| p.weight > 0.0) {
            for i in 0..self.n_joints() {
                if self.free[i] {
                    c += self
                        .prior_block(st, p, i)
                        .0
                        .iter()
                        .map(|x| x * x)
                        .sum::<f64>();
                }
            }
        }
        0.5 * c
    }

    /// The state moved by a step: `dl` 4 per free axis, `dt[f][i]` per frame and joint.
    pub fn retract(&self, st: &State, dl: &[f64], dt: &[Vec<f64>]) -> State {
        let axes = st
            .axes
            .iter()
            .enumerate()
            .map(|(i, a)| match self.axis_col[i] {
                Some(c) => a.retract(&dl[4 * c..4 * c + 4]),
                None => *a,
            })
            .collect();
        let angles = st
            .angles
            .iter()
            .zip(dt)
            .map(|(a, d)| a.iter().zip(d).map(|(x, y)| x + y).collect())
            .collect();
        let nf = 4 * self.n_free();
        let offsets = if self.n_offsets() > 0 && st.offsets.len() == self.n_joints() {
            st.offsets
                .iter()
                .zip(&dl[nf..nf + self.n_joints()])
                .map(|(c, d)| c + d)
                .collect()
        } else {
            st.offsets.clone()
        };
        State {
            axes,
            angles,
            offsets,
        }
    }
}
