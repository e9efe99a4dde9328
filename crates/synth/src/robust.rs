//! Robust estimation for real data: each pose residual whitened by its covariance, a robust
//! loss by iteratively reweighted least squares, and the outlier test.
//!
//! # Whitening
//! The residual of branch `k` in frame `j` compares frame `j` with the reference frame 1:
//! to first order it is `r ≈ S (d₁ − d_j)` with `d` the pose errors of the two measurements
//! (rotation vector, translation, in the nail frame: the task's covariance convention) and
//! `S = diag(ℓ, ℓ, ℓ, 1, 1, 1)`. The reference pose's error `d₁` is the same in every frame
//! of the branch: the fit absorbs most of it (it moves the branch's axes as a whole;
//! measured on the whole hand at 40 frames, the residual was 0.48 of what `Σ₁ + Σ_j` would
//! give), and the standard deviations carry it as shared noise
//! ([`crate::quality::identifiability_with`]). So each block is weighed by its own
//! frame's covariance, `Σ_r = S Σ_j S`: it is multiplied by `W = c₀ L⁻¹` (`Σ_r = L Lᵀ`),
//! `c₀` the median over the blocks of `det(Σ_r)^{1/12}`, so that whitened residuals keep
//! the scale of mm (the prior schedule, `accept_rms` and the plateau stops stay
//! calibrated) and `c₀` is the pose noise the covariances stand for. A task without
//! covariances is weighed as before: rotation by `ℓ`, every pose alike, the noise level
//! estimated.
//!
//! # The covariances' check
//! With covariances, the residual's own estimate of the noise (`Σ r² / ν` with the
//! degrees of freedom of the standard deviations, the shared first pose included) is
//! compared with `c₀²`: a chi-square test on `ν` degrees of freedom ([`ChiSquare`]).
//!
//! # Degrees of freedom
//! A finger's angles in a frame are determined by that finger's one pose: of its six
//! residual components only `ν = 6 − h` are checkable, `h` the block's leverage (about the
//! number of the finger's joints; computed per frame from the angle Jacobian, plus the
//! block's share of the axes'). A residual driven down by the fit is compared with a
//! chi-square law of `ν` degrees of freedom, never of 6: the noise level and the outlier
//! test are not fooled by over-fitting.
//!
//! # Robust loss
//! Each block's squared whitened norm `e` is scored against the current noise level `s`
//! (the larger of the covariances' `c₀` and a median-based estimate, so that early runs far
//! from the answer do not call every pose an outlier): Huber, Cauchy or Tukey on
//! `z = e / s²` with the loss's scale `a` (in standard deviations), the weights of the next
//! LM run `ρ'(z)` (Ceres's `HuberLoss`, `CauchyLoss`, `TukeyLoss` conventions).
//!
//! # Outliers
//! At the end, a block whose standardised `e / c²` exceeds the `1 − level` quantile of
//! `χ²_ν` is an outlier: it is listed and left out of the final least-squares fit.
//!
//! # Limits
//! The test can only see what the fit leaves in the residual, and a hand leaves little: in
//! every frame a finger's own joints and the shared wrist (7 joints for the index) reach
//! almost any nearby nail pose, so a single wrong pose is absorbed by that frame's angles
//! (its block's leverage is 5.7-5.95 of 6 for the whole hand at 40 frames). Measured on
//! the whole hand at 40 frames (0.1 mm, 0.002 rad noise with its covariances): the index's
//! nail replaced in 4 frames by a pose 10-30 mm and 0.2-0.5 rad off, or even 60-150 mm and
//! 0.5-2 rad off, left 0.02-0.14 mm at the least-squares fit, and the reweighting from that
//! fit cannot single them out; at 100 frames a neighbour's nail in 10 frames left 0.01-0.18
//! mm. So the loss is off by default (`Loss::None`) and wrong identities must be caught
//! where they are visible, by the tracker (image cues, each track's continuity); the chi-
//! square check of the covariances runs either way.

use handsynth_dualquat::nalgebra::{DMatrix, Matrix6, Vector6};
use handsynth_kinematics::{PoseCovariance, Task};
use serde::{Deserialize, Serialize};

use crate::problem::{Problem, State};
use crate::Error;

/// The robust loss on a pose's whitened residual.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Loss {
    /// No robust loss and no outlier test: least squares with every pose kept; the
    /// covariances' chi-square check is still made and reported (the default: see
    /// "Limits").
    None,
    /// Quadratic within `a` standard deviations, linear beyond.
    Huber,
    /// `a² log(1 + z / a²)`: every residual keeps some weight, large ones little.
    Cauchy,
    /// Tukey's biweight: no weight at all beyond `a` standard deviations.
    Tukey,
}

impl Loss {
    /// `ρ'(z)` at `z` = squared residual in units of the noise level, scale `a`.
    pub fn weight(self, z: f64, a: f64) -> f64 {
        let a2 = a * a;
        match self {
            Loss::None => 1.0,
            Loss::Huber => {
                if z <= a2 {
                    1.0
                } else {
                    a / z.sqrt()
                }
            }
            Loss::Cauchy => 1.0 / (1.0 + z / a2),
            Loss::Tukey => {
                if z >= a2 {
                    0.0
                } else {
                    let t = 1.0 - z / a2;
                    t * t
                }
            }
        }
    }

    /// The loss's name as the options write it.
    pub fn name(self) -> &'static str {
        match self {
            Loss::None => "none",
            Loss::Huber => "huber",
            Loss::Cauchy => "cauchy",
            Loss::Tukey => "tukey",
        }
    }
}

/// Options of the robust estimation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobustOptions {
    /// The loss.
    #[serde(default = "default_loss")]
    pub loss: Loss,
    /// The loss's scale `a`, in standard deviations of a pose residual.
    #[serde(default = "default_scale")]
    pub scale: f64,
    /// False-alarm probability of the per-pose outlier test: a clean pose is listed with
    /// this probability.
    #[serde(default = "default_level")]
    pub outlier_level: f64,
    /// Reweightings of the final run (each one LM run with the weights held).
    #[serde(default = "default_iterations")]
    pub iterations: usize,
}

fn default_loss() -> Loss {
    Loss::None
}
fn default_scale() -> f64 {
    3.0
}
fn default_level() -> f64 {
    1e-3
}
fn default_iterations() -> usize {
    6
}

impl Default for RobustOptions {
    fn default() -> Self {
        Self {
            loss: default_loss(),
            scale: default_scale(),
            outlier_level: default_level(),
            iterations: default_iterations(),
        }
    }
}

impl RobustOptions {
    /// Checks the numbers; the messages name the options.
    pub fn validate(&self) -> Result<(), Error> {
        if !(self.scale.is_finite() && self.scale > 0.0) {
            return Err(Error::InvalidOptions(format!(
                "the robust loss's scale must be positive, got {} (robust_scale)",
                self.scale
            )));
        }
        if !(self.outlier_level > 0.0 && self.outlier_level < 0.5) {
            return Err(Error::InvalidOptions(format!(
                "the outlier test's level must be in (0, 0.5), got {} (outlier_level)",
                self.outlier_level
            )));
        }
        Ok(())
    }
}

/// The whitening of a task's blocks by their covariances.
#[derive(Clone, Debug, Default)]
pub struct Whitening {
    /// Per branch and relative frame: `W = c₀ L⁻¹`; empty when the task has no covariances.
    pub matrices: Vec<Vec<Option<Matrix6<f64>>>>,
    /// The pose noise the covariances stand for, mm per component (`c₀`); `None` without
    /// covariances.
    pub noise: Option<f64>,
}

impl Whitening {
    /// The noise of one pose the covariances stand for (`c₀`), mm: the pose noise of
    /// [`crate::quality::identifiability_with`], whose model adds the shared first pose's
    /// own.
    pub fn pose_noise(&self) -> Option<f64> {
        self.noise
    }
}

/// A block's inverse Cholesky factor and its size `det(Σ_r)^{1/12}`.
type Factor = (Matrix6<f64>, f64);

/// The whitening of `task`'s blocks (in its branch order) for the residual scale `ℓ` =
/// `rot_scale`: from the task's covariances, where the first frame's and the frame's own are
/// both given; elsewhere the median block's.
pub fn whitening(task: &Task, rot_scale: f64) -> Whitening {
    if task.covariances.is_empty() {
        return Whitening::default();
    }
    let s = Matrix6::from_diagonal(&Vector6::new(
        rot_scale, rot_scale, rot_scale, 1.0, 1.0, 1.0,
    ));
    let m = |c: &PoseCovariance| Matrix6::from_fn(|i, j| 0.5 * (c[i][j] + c[j][i]));
    let nf = task.n_frames().saturating_sub(1);
    let mut factors: Vec<Vec<Option<Factor>>> = Vec::new();
    let mut sizes = Vec::new();
    for cov in &task.covariances {
        let row: Vec<_> = (0..nf)
            .map(|f| {
                let b = cov.get(f + 1).copied().flatten()?;
                let sigma = s * m(&b) * s;
                let l = sigma.cholesky()?.l();
                let size = sigma.determinant().max(0.0).powf(1.0 / 12.0);
                let inv = l.try_inverse()?;
                sizes.push(size);
                Some((inv, size))
            })
            .collect();
        factors.push(row);
    }
    if sizes.is_empty() {
        return Whitening::default();
    }
    let c0 = median(&mut sizes.clone());
    // A block without its covariance gets the median block's size, isotropic.
    let fallback = Matrix6::from_diagonal_element(1.0);
    let matrices = factors
        .into_iter()
        .map(|row| {
            row.into_iter()
                .map(|x| Some(x.map_or(fallback, |(inv, _)| inv * c0)))
                .collect()
        })
        .collect();
    Whitening {
        matrices,
        noise: Some(c0),
    }
}

/// One observed block's fit statistics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BlockStat {
    /// Branch.
    pub branch: usize,
    /// Relative frame (frame `f + 2`).
    pub frame: usize,
    /// Squared norm of the whitened residual (mm², as [`Whitening`] scales it).
    pub e: f64,
    /// Checkable degrees of freedom `6 − h` (at least a small positive number).
    pub dof: f64,
    /// Nail position error, mm, and rotation error, rad (unweighted).
    pub position_mm: f64,
    /// See `position_mm`.
    pub rotation_rad: f64,
}

/// The statistics of every observed block of `problem` at `st` under the whitening `w`
/// (the problem's own weights are ignored: leverages are those of the whitened problem).
pub fn block_stats(problem: &Problem, st: &State, w: &Whitening) -> Vec<BlockStat> {
    let nb = problem.n_branches();
    let r = problem.n_joints();
    let nf = problem.n_frames - 1;
    let ell = problem.rot_scale;
    let mut out = Vec::new();
    let mut rows = 0usize;
    for f in 0..nf {
        let mut blocks = Vec::new();
        for k in 0..nb {
            let Some(b) = problem.unweighted_block_at(&st.axes, &st.angles[f], f, k, true, false)
            else {
                continue;
            };
            let wm = w
                .matrices
                .get(k)
                .and_then(|x| x.get(f))
                .copied()
                .flatten()
                .unwrap_or_else(Matrix6::identity);
            let rv = wm * Vector6::from_column_slice(&b.r);
            let jt: Vec<Vector6<f64>> =
                b.jt.iter()
                    .map(|c| wm * Vector6::from_column_slice(c))
                    .collect();
            let pos = (b.r[3] * b.r[3] + b.r[4] * b.r[4] + b.r[5] * b.r[5]).sqrt();
            let rot = (b.r[0] * b.r[0] + b.r[1] * b.r[1] + b.r[2] * b.r[2]).sqrt() / ell;
            blocks.push((k, rv, jt, pos, rot));
        }
        rows += 6 * blocks.len();
        // The frame's angle information `A = Σ J_bᵀ J_b`, then `h_b = tr(J_b A⁺ J_bᵀ)`.
        let mut a = DMatrix::<f64>::zeros(r, r);
        for (k, _, jt, _, _) in &blocks {
            let ch = &problem.chains[*k];
            for (c1, &i1) in ch.iter().enumerate() {
                for (c2, &i2) in ch.iter().enumerate() {
                    a[(i1, i2)] += jt[c1].dot(&jt[c2]);
                }
            }
        }
        let ainv = pseudo_inverse(&a);
        for (k, rv, jt, pos, rot) in blocks {
            let ch = &problem.chains[k];
            let mut h = 0.0;
            for (c1, &i1) in ch.iter().enumerate() {
                for (c2, &i2) in ch.iter().enumerate() {
                    h += ainv[(i1, i2)] * jt[c1].dot(&jt[c2]);
                }
            }
            out.push(BlockStat {
                branch: k,
                frame: f,
                e: rv.norm_squared(),
                dof: 6.0 - h,
                position_mm: pos,
                rotation_rad: rot,
            });
        }
    }
    // Each block's share of the axes' (and offsets') parameters.
    let global = problem.n_global() as f64;
    let share = if rows > 0 {
        6.0 * global / rows as f64
    } else {
        0.0
    };
    for s in &mut out {
        s.dof = (s.dof - share).max(MIN_DOF);
    }
    out
}

/// A block with fewer checkable degrees of freedom than this is not tested.
const MIN_DOF: f64 = 0.05;

/// The pseudo-inverse of a symmetric positive semi-definite matrix (eigenvalues below
/// `1e-10` of the largest count as zero).
fn pseudo_inverse(a: &DMatrix<f64>) -> DMatrix<f64> {
    let n = a.nrows();
    let eig = a.clone().symmetric_eigen();
    let max = eig.eigenvalues.iter().fold(0.0f64, |m, &x| m.max(x));
    let mut out = DMatrix::zeros(n, n);
    for (i, &l) in eig.eigenvalues.iter().enumerate() {
        if l > 1e-10 * max && l > 0.0 {
            let v = eig.eigenvectors.column(i);
            out += (v * v.transpose()) / l;
        }
    }
    out
}

/// The `p` quantile of the chi-square law with `nu` degrees of freedom (Wilson-Hilferty;
/// within a few per cent at `nu ≥ 1` in the tails used here).
///
/// Written here rather than taken from a statistics crate (statrs): the tests need three
/// closed forms (this, [`normal_quantile`] and the normal distribution function) at
/// fractional degrees of freedom (`6 − leverage`) and a few per cent of accuracy, which does
/// not warrant a dependency and its special-function machinery.
pub fn chi2_quantile(nu: f64, p: f64) -> f64 {
    let z = normal_quantile(p);
    let c = 2.0 / (9.0 * nu);
    nu * (1.0 - c + z * c.sqrt()).max(0.0).powi(3)
}

/// The standard normal quantile (Acklam's rational approximation, relative error < 1.2e-9).
pub fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.383_577_518_672_69e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let p = p.clamp(1e-300, 1.0 - 1e-16);
    let lo = 0.02425;
    if p < lo {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if p <= 1.0 - lo {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -normal_quantile(1.0 - p)
    }
}

/// The median of `x` (0 for none); reorders `x`.
fn median(x: &mut [f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    x.sort_by(f64::total_cmp);
    let n = x.len();
    if n % 2 == 1 {
        x[n / 2]
    } else {
        0.5 * (x[n / 2 - 1] + x[n / 2])
    }
}

/// A median-based estimate of the pose noise (mm, in the whitening's scale) from block
/// statistics: each block's `e` over the median of its `χ²_ν`, their median, square-rooted.
/// Half the blocks may be outliers.
pub fn robust_noise(stats: &[BlockStat]) -> f64 {
    let mut u: Vec<f64> = stats
        .iter()
        .map(|s| s.e / chi2_quantile(s.dof, 0.5).max(1e-12))
        .collect();
    median(&mut u).sqrt()
}

/// The degrees-of-freedom estimate of the pose noise from the blocks `stats` (the inliers):
/// `√(Σ e / Σ ν)`.
pub fn dof_noise(stats: &[BlockStat]) -> Option<f64> {
    let dof: f64 = stats.iter().map(|s| s.dof).sum();
    (dof > 0.0).then(|| (stats.iter().map(|s| s.e).sum::<f64>() / dof).sqrt())
}

/// The problem weights for the next LM run: the whitening times `√ρ'(e / s²)` per block.
pub fn robust_weights(
    problem: &Problem,
    stats: &[BlockStat],
    w: &Whitening,
    noise: f64,
    opts: &RobustOptions,
) -> Vec<Vec<Option<Matrix6<f64>>>> {
    let nb = problem.n_branches();
    let nf = problem.n_frames - 1;
    let mut out = vec![vec![None; nf]; nb];
    let s2 = (noise * noise).max(1e-300);
    for st in stats {
        let base = w
            .matrices
            .get(st.branch)
            .and_then(|x| x.get(st.frame))
            .copied()
            .flatten()
            .unwrap_or_else(Matrix6::identity);
        let rho = opts.loss.weight(st.e / s2, opts.scale);
        out[st.branch][st.frame] = Some(base * rho.sqrt());
    }
    out
}

/// The blocks whose standardised residual `e / noise²` exceeds the `1 − level` quantile of
/// their `χ²_ν`, with that statistic.
pub fn outliers(stats: &[BlockStat], noise: f64, level: f64) -> Vec<(BlockStat, f64)> {
    let s2 = (noise * noise).max(1e-300);
    stats
        .iter()
        .filter(|s| s.dof > MIN_DOF)
        .map(|s| (*s, s.e / s2))
        .filter(|(s, t)| *t > chi2_quantile(s.dof, 1.0 - level))
        .collect()
}

/// The chi-square test of given covariances: `Σ e / c₀²` over the inliers against its
/// `Σ ν` degrees of freedom.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ChiSquare {
    /// The statistic.
    pub statistic: f64,
    /// Its degrees of freedom.
    pub dof: f64,
    /// `√(statistic / dof)`: by how much the covariances understate (> 1) or overstate
    /// (< 1) the residual.
    pub scale: f64,
    /// Two-sided p-value (normal approximation of the chi-square law).
    pub p_value: f64,
}

/// [`ChiSquare`] of the blocks `stats` against the noise level `c0`.
pub fn chi_square(stats: &[BlockStat], c0: f64) -> Option<ChiSquare> {
    let dof: f64 = stats.iter().map(|s| s.dof).sum();
    if dof <= 0.0 || c0 <= 0.0 {
        return None;
    }
    let t = stats.iter().map(|s| s.e).sum::<f64>() / (c0 * c0);
    Some(wilson_hilferty(t, dof))
}

/// [`ChiSquare`] of the residual's noise estimate in `ident` (its `estimated_variance` on
/// `residual_dof` degrees of freedom) against the noise level `c0`; `None` where there are
/// no degrees of freedom.
pub fn chi_square_of(ident: &crate::quality::Identifiability, c0: f64) -> Option<ChiSquare> {
    let dof = ident.residual_dof;
    if dof <= 0.5 || c0 <= 0.0 || ident.estimated_variance <= 0.0 {
        return None;
    }
    let t = ident.estimated_variance * dof / (c0 * c0);
    Some(wilson_hilferty(t, dof))
}

fn wilson_hilferty(t: f64, dof: f64) -> ChiSquare {
    // (t/ν)^{1/3} is normal with mean 1 − 2/(9ν), variance 2/(9ν).
    let c = 2.0 / (9.0 * dof);
    let z = ((t / dof).cbrt() - (1.0 - c)) / c.sqrt();
    let p = 2.0 * (1.0 - normal_cdf(z.abs()));
    ChiSquare {
        statistic: t,
        dof,
        scale: (t / dof).sqrt(),
        p_value: p.clamp(0.0, 1.0),
    }
}

/// The standard normal distribution function (Abramowitz-Stegun 7.1.26 on erf).
fn normal_cdf(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.327_591_1 * x.abs() / std::f64::consts::SQRT_2);
    let y = 1.0
        - (((((1.061_405_429 * t - 1.453_152_027) * t) + 1.421_413_741) * t - 0.284_496_736) * t
            + 0.254_829_592)
            * t
            * (-(x * x) / 2.0).exp();
    let erf = if x >= 0.0 { y } else { -y };
    0.5 * (1.0 + erf)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chi_square_quantiles_match_the_tables() {
        // Tabulated: χ²_1(0.999) = 10.83, χ²_2(0.999) = 13.82, χ²_6(0.999) = 22.46,
        // χ²_6(0.5) = 5.35.
        for (nu, p, want, tol) in [
            (1.0, 0.999, 10.83, 0.05),
            (2.0, 0.999, 13.82, 0.03),
            (6.0, 0.999, 22.46, 0.01),
            (6.0, 0.5, 5.35, 0.01),
        ] {
            let q = chi2_quantile(nu, p);
            assert!(
                (q / want - 1.0).abs() < tol,
                "χ²_{nu}({p}) = {q}, want {want}"
            );
        }
        assert!((normal_quantile(0.975) - 1.959964).abs() < 1e-5);
        assert!((normal_cdf(1.959964) - 0.975).abs() < 1e-6);
    }

    #[test]
    fn losses_weigh_large_residuals_down() {
        for loss in [Loss::Huber, Loss::Cauchy, Loss::Tukey] {
            assert!((loss.weight(0.0, 3.0) - 1.0).abs() < 1e-12);
            assert!(loss.weight(400.0, 3.0) < 0.2, "{loss:?}");
        }
        assert_eq!(Loss::Tukey.weight(9.0, 3.0), 0.0);
        assert_eq!(Loss::Huber.weight(8.9, 3.0), 1.0);
    }
}
