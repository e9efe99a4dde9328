//! A Gaussian prior on the axes from a model of how subjects vary, for the maximum a
//! posteriori fit of noisy data and its posterior standard deviations
//! ([`crate::quality::posterior`]).
//!
//! # The variability model
//! A subject is the initial model with, in its zero configuration: every link (the vector
//! from a joint's anchor point to the next joint's, [`handsynth_kinematics::anchors`]) scaled by
//! `1 + ε`, `ε ~ (0, length²)` independent per link, so that each anchor moves by the sum of
//! its proximal links' changes; every axis tilted about a random direction normal to it by
//! `(0, tilt²)` per tangent component; every axis offset normal to itself by `(0, offset²)`
//! per component. (The generic subjects, link lengths `U[0.85, 1.15]`, tilts up to
//! 5° and offsets up to 2 mm in random directions, have `length = 0.3/√12`, `tilt = 5°/√6`,
//! `offset = 2 mm/√6`: [`Variability::default`].) The covariance of the zero-configuration
//! tangent coordinates follows in closed form; it is moved to the first frame's
//! configuration (where the solver's axes live) by the Jacobian of the forward kinematics of
//! the axes, by central differences, and used to first order.
//!
//! The prior is only as good as this model: on real hands, give the spread of the
//! population the subject comes from.

use handsynth_dualquat::nalgebra::{DMatrix, Vector3};
use handsynth_dualquat::DualQuat;
use handsynth_kinematics::{anchors, axes_at, TreeModel};

use serde::{Deserialize, Serialize};

use crate::problem::{Axis, Prior};
use crate::Error;

/// Standard deviations of the variability model (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Variability {
    /// Relative change of every link's length.
    pub length: f64,
    /// Tilt of every axis, rad per tangent component.
    pub tilt: f64,
    /// Offset of every axis normal to itself, mm per component.
    pub offset: f64,
    /// The first frame's joint angles, rad per joint: the reference configuration is
    /// estimated (by inverse kinematics on the initial model), not known, and its error
    /// moves the axes as much as the shape does.
    pub angle: f64,
    /// The base transform between model and data (estimated likewise): rad per rotation
    /// component and mm per translation component.
    pub base_rotation: f64,
    /// See [`Variability::base_rotation`].
    pub base_translation: f64,
}

impl Variability {
    /// From 3 values (`length`, `tilt` rad, `offset` mm; the rest default) or 6 (then
    /// `angle` rad, `base_rotation` rad, `base_translation` mm), checked.
    pub fn from_values(v: &[f64]) -> Result<Self, Error> {
        let mut out = Variability::default();
        match *v {
            [length, tilt, offset] => (out.length, out.tilt, out.offset) = (length, tilt, offset),
            [length, tilt, offset, angle, base_rotation, base_translation] => {
                out = Variability {
                    length,
                    tilt,
                    offset,
                    angle,
                    base_rotation,
                    base_translation,
                }
            }
            _ => {
                return Err(Error::InvalidOptions(format!(
                    "variability prior: {} values given, expected 3 (length, tilt, offset) or 6 (…, frame-1 angle, base rotation, base translation)",
                    v.len()
                )))
            }
        }
        out.validate()?;
        Ok(out)
    }

    /// Checks that every standard deviation is finite and non-negative.
    pub fn validate(&self) -> Result<(), Error> {
        let all = [
            self.length,
            self.tilt,
            self.offset,
            self.angle,
            self.base_rotation,
            self.base_translation,
        ];
        if all.iter().any(|s| !s.is_finite() || *s < 0.0) {
            return Err(Error::InvalidOptions(format!(
                "variability prior: standard deviations must be finite and non-negative, got {self:?}"
            )));
        }
        Ok(())
    }
}

impl Default for Variability {
    /// The generic subjects: lengths `U[0.85, 1.15]`, tilts up to 5°, offsets up to
    /// 2 mm.
    fn default() -> Self {
        Variability {
            length: 0.3 / 12f64.sqrt(),
            tilt: 5f64.to_radians() / 6f64.sqrt(),
            offset: 2.0 / 6f64.sqrt(),
            angle: 0.2,
            base_rotation: 0.1,
            base_translation: 10.0,
        }
    }
}

/// A line as its unit direction and a point on it.
type DirPoint = (Vector3<f64>, Vector3<f64>);

/// The axes of `model` at absolute angles `q1` moved by `base` (the solver's reference:
/// the first frame's configuration) and the covariance of their tangent coordinates (4 per
/// joint, global joint order) under the variability model `var`.
pub fn variability_covariance(
    model: &TreeModel,
    base: &DualQuat,
    q1: &[f64],
    var: &Variability,
) -> Result<(Vec<Axis>, DMatrix<f64>), Error> {
    let r = model.dof();
    if q1.len() != r {
        return Err(Error::InvalidOptions(format!(
            "variability prior: {} frame-1 angles for {r} joints",
            q1.len()
        )));
    }
    var.validate()?;
    let q0 = vec![0.0; r];
    let anc = anchors(model, &q0);
    let axes0: Vec<Axis> = model
        .axes()
        .iter()
        .zip(&anc)
        .map(|(l, p)| Axis::from_line(l, p))
        .collect();
    // Ancestors (the joint itself included, the chain's first joint excluded: its anchor
    // does not move) and link vectors, from the chains.
    let mut link = vec![Vector3::zeros(); r];
    let mut ancestors: Vec<Vec<usize>> = vec![Vec::new(); r];
    for k in 0..model.n_branches() {
        let chain = model.chain_indices(k);
        for c in 1..chain.len() {
            let j = chain[c];
            link[j] = anc[j] - anc[chain[c - 1]];
            ancestors[j] = chain[1..=c].to_vec();
        }
    }
    let mut cov0 = DMatrix::<f64>::zeros(4 * r, 4 * r);
    let s2 = var.length * var.length;
    for i in 0..r {
        let (ui, vi) = axes0[i].tangent();
        for a in 0..2 {
            cov0[(4 * i + a, 4 * i + a)] += var.tilt * var.tilt;
            cov0[(4 * i + 2 + a, 4 * i + 2 + a)] += var.offset * var.offset;
        }
        for j in 0..r {
            let (uj, vj) = axes0[j].tangent();
            let mut c = handsynth_dualquat::nalgebra::Matrix3::<f64>::zeros();
            for x in ancestors[i].iter().filter(|x| ancestors[j].contains(x)) {
                c += link[*x] * link[*x].transpose() * s2;
            }
            for (a, ea) in [ui, vi].iter().enumerate() {
                for (b, eb) in [uj, vj].iter().enumerate() {
                    cov0[(4 * i + 2 + a, 4 * j + 2 + b)] += ea.dot(&(c * eb));
                }
            }
        }
    }
    // The first frame's axes and the Jacobian of their tangent coordinates by the zero
    // configuration's, by central differences of the kinematics.
    let lines_at = |m: &TreeModel, base: &DualQuat, q: &[f64]| -> Vec<DirPoint> {
        axes_at(m, q)
            .iter()
            .map(|l| {
                let l = base.transform_line(l);
                (*l.direction(), l.point())
            })
            .collect()
    };
    let at_frame1 = |axes: &[Axis]| -> Result<Vec<DirPoint>, Error> {
        let lines: Vec<_> = axes.iter().map(Axis::line).collect();
        let m = model.with_axes(&lines).ok_or_else(|| {
            Error::InvalidOptions("variability prior: the model does not take its own axes".into())
        })?;
        Ok(lines_at(&m, base, q1))
    };
    let near = anchors(model, q1);
    let centre: Vec<Axis> = axes_at(model, q1)
        .iter()
        .zip(&near)
        .map(|(l, p)| Axis::from_line(&base.transform_line(l), &base.transform_point(p)))
        .collect();
    let coords = |lines: &[DirPoint]| -> Vec<f64> {
        lines
            .iter()
            .zip(&centre)
            .flat_map(|((d, p), c)| {
                // The anchor: the point of the line nearest the reference anchor.
                let foot = p + d * d.dot(&(c.point - p));
                c.tangent_delta(d, &foot)
            })
            .collect()
    };
    let mut jac = DMatrix::<f64>::zeros(4 * r, 4 * r);
    let h = [1e-6, 1e-6, 1e-4, 1e-4];
    for j in 0..r {
        for a in 0..4 {
            let mut d = [0.0; 4];
            let mut plus = axes0.clone();
            d[a] = h[a];
            plus[j] = axes0[j].retract(&d);
            let mut minus = axes0.clone();
            d[a] = -h[a];
            minus[j] = axes0[j].retract(&d);
            let cp = coords(&at_frame1(&plus)?);
            let cm = coords(&at_frame1(&minus)?);
            for row in 0..4 * r {
                jac[(row, 4 * j + a)] = (cp[row] - cm[row]) / (2.0 * h[a]);
            }
        }
    }
    let mut cov = &jac * cov0 * jac.transpose();
    // The reference configuration's share: frame-1 angles and base, by central differences.
    let mut add = |plus: Vec<f64>, minus: Vec<f64>, h: f64, sd: f64| {
        let g: Vec<f64> = plus
            .iter()
            .zip(&minus)
            .map(|(p, m)| (p - m) / (2.0 * h))
            .collect();
        for a in 0..4 * r {
            for b in 0..4 * r {
                cov[(a, b)] += g[a] * g[b] * sd * sd;
            }
        }
    };
    let hq = 1e-6;
    for i in 0..r {
        let mut qp = q1.to_vec();
        qp[i] += hq;
        let mut qm = q1.to_vec();
        qm[i] -= hq;
        add(
            coords(&lines_at(model, base, &qp)),
            coords(&lines_at(model, base, &qm)),
            hq,
            var.angle,
        );
    }
    for c in 0..6 {
        let (h, sd) = if c < 3 {
            (1e-6, var.base_rotation)
        } else {
            (1e-4, var.base_translation)
        };
        let moved = |sign: f64| {
            let mut w = Vector3::zeros();
            let mut t = Vector3::zeros();
            if c < 3 {
                w[c] = sign * h;
            } else {
                t[c - 3] = sign * h;
            }
            let b = DualQuat::from_rotation_translation(
                &handsynth_dualquat::nalgebra::UnitQuaternion::from_scaled_axis(w),
                &t,
            ) * *base;
            coords(&lines_at(model, &b, q1))
        };
        add(moved(1.0), moved(-1.0), h, sd);
    }
    Ok((centre, 0.5 * (&cov + cov.transpose())))
}

impl Prior {
    /// A Gaussian prior: the subject's axes differ from `axes` by tangent coordinates
    /// ([`Axis::tangent`]: direction u, v in rad, position u, v in mm, 4 per joint in global
    /// joint order) of covariance `cov`. With pose noise `pose_noise_mm` per translation
    /// component (and `pose_noise_mm / ℓ` per rotation component: the noise model of
    /// [`crate::quality`]) the least-squares minimum with this prior is the maximum a
    /// posteriori estimate and [`crate::quality::posterior`] its covariance. Its rows are
    /// `σ_t L⁻¹ Δ`, `cov = L Lᵀ`, in the units of the data's. A tiny multiple of the identity
    /// is added where `cov` is singular (a variability of zero: that coordinate is held).
    pub fn gaussian(
        axes: Vec<Axis>,
        cov: &DMatrix<f64>,
        pose_noise_mm: f64,
    ) -> Result<Prior, Error> {
        let n = 4 * axes.len();
        if cov.nrows() != n || cov.ncols() != n {
            return Err(Error::InvalidOptions(format!(
                "Gaussian prior: covariance is {}×{}, expected {n}×{n} (4 per axis)",
                cov.nrows(),
                cov.ncols()
            )));
        }
        if !(pose_noise_mm.is_finite() && pose_noise_mm > 0.0) {
            return Err(Error::InvalidOptions(format!(
                "Gaussian prior: pose noise must be positive, got {pose_noise_mm}"
            )));
        }
        let scale = (0..n).map(|i| cov[(i, i)]).fold(0.0, f64::max).max(1e-300);
        let mut c = cov.clone();
        for i in 0..n {
            c[(i, i)] += 1e-12 * scale;
        }
        let chol = c.cholesky().ok_or_else(|| {
            Error::InvalidOptions("Gaussian prior: covariance is not positive semi-definite".into())
        })?;
        let linv = chol
            .l()
            .solve_lower_triangular(&DMatrix::identity(n, n))
            .ok_or_else(|| Error::Numerical("Gaussian prior: singular factor".into()))?;
        Ok(Prior {
            axes,
            weight: 1.0,
            root: Some(std::sync::Arc::new(linv * pose_noise_mm)),
        })
    }

    /// The same prior for pose noise `factor` times this one's: a Gaussian prior's rows
    /// scaled by `factor` (without factorising its covariance again); a plain pull is
    /// returned as it is.
    pub fn scaled(&self, factor: f64) -> Prior {
        Prior {
            root: self
                .root
                .as_ref()
                .map(|r| std::sync::Arc::new(r.as_ref() * factor)),
            ..self.clone()
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::problem::Problem;
    use crate::test_support::random_task;
    use handsynth_kinematics::{add_pose_noise, nominal_hand};
    use rand::{Rng, SeedableRng};

    #[test]
    fn gaussian_prior_rows_match_central_differences_and_the_variability_covariance_is_psd() {
        let h = nominal_hand();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let (q, task) = random_task(&h, 4, &mut rng);
        let p = Problem::new(&h, &task, 50.0).unwrap();
        let (centre, cov) =
            variability_covariance(&h, &DualQuat::identity(), &q[0], &Variability::default())
                .unwrap();
        let n = cov.nrows();
        assert_eq!(n, 4 * h.dof());
        let eig = cov.clone().symmetric_eigen();
        let max = eig.eigenvalues.max();
        assert!(eig.eigenvalues.min() > -1e-9 * max, "covariance not PSD");
        let prior = Prior::gaussian(centre.clone(), &cov, 0.2).unwrap();
        let root = prior.root.clone().unwrap();
        // A state away from the centre.
        let mut st = crate::init::state_from_model(&h, &DualQuat::identity(), &q);
        for a in &mut st.axes {
            let d: Vec<f64> = (0..4)
                .map(|c| rng.random_range(-1.0..1.0) * if c < 2 { 0.05 } else { 3.0 })
                .collect();
            *a = a.retract(&d);
        }
        let (res, jac) = p.gaussian_prior_rows(&st, &prior, &root);
        let nl = p.n_global();
        let step = 1e-6;
        let mut worst = 0.0f64;
        for c in 0..4 * p.n_free() {
            let mut dl = vec![0.0; nl];
            dl[c] = step;
            let zeros = vec![vec![0.0; p.n_joints()]; p.n_frames - 1];
            let rp = p
                .gaussian_prior_rows(&p.retract(&st, &dl, &zeros), &prior, &root)
                .0;
            dl[c] = -step;
            let rm = p
                .gaussian_prior_rows(&p.retract(&st, &dl, &zeros), &prior, &root)
                .0;
            for q in 0..res.len() {
                let fd = (rp[q] - rm[q]) / (2.0 * step);
                worst = worst.max((fd - jac[q][c]).abs() / (1.0 + jac[q][c].abs()));
            }
        }
        assert!(worst < 1e-5, "prior Jacobian mismatch {worst:e}");
        // The cost includes the rows.
        let with = p.cost(&st, Some(&prior)) - p.cost(&st, None);
        let rows: f64 = 0.5 * res.iter().map(|x| x * x).sum::<f64>();
        assert!((with - rows).abs() <= 1e-9 * rows.max(1.0));
    }

    /// The posterior standard deviations ([`crate::quality::posterior`], by the Schur
    /// complement) equal the dense sandwich `σ² (A⁻¹ + A⁻¹ Jᵀ U Uᵀ J A⁻¹)`, `A = JᵀJ + J_pᵀJ_p`
    /// with the prior's rows `J_p`, and the prior bounds them where the data do not.
    #[test]
    fn posterior_std_devs_equal_the_dense_sandwich() {
        let h = nominal_hand();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let anc = anchors(&h, &vec![0.0; h.dof()]);
        let lines: Vec<_> = h
            .axes()
            .iter()
            .zip(&anc)
            .map(|(l, p)| {
                let d: Vec<f64> = (0..4)
                    .map(|c| rng.random_range(-1.0..1.0) * if c < 2 { 0.05 } else { 1.5 })
                    .collect();
                Axis::from_line(l, p).retract(&d).line()
            })
            .collect();
        let subj = h.with_axes(&lines).unwrap();
        let (q, mut task) = random_task(&subj, 30, &mut rng);
        add_pose_noise(&mut task, 0.15, 0.003, &mut rng).unwrap();
        let p = Problem::new(&h, &task, 50.0).unwrap();
        let init = crate::init::initialise(&h, &task, 50.0).unwrap();
        let (centre, cov) = variability_covariance(
            &p.model,
            &init.base,
            &init.angles[0],
            &Variability::default(),
        )
        .unwrap();
        let sigma = 0.2;
        let prior = Prior::gaussian(centre, &cov, sigma).unwrap();
        let truth = crate::init::state_from_model(&subj, &DualQuat::identity(), &q);
        let opts = crate::LmOptions {
            max_iterations: 100,
            ..crate::LmOptions::default()
        };
        let (st, _) = crate::levenberg_marquardt(&p, truth, Some(&prior), &opts, &mut |_| {
            crate::Control::Continue
        })
        .unwrap();
        let post = crate::quality::posterior(&p, &st, 1e-10, sigma, &prior);
        let data_only = crate::quality::identifiability_with(&p, &st, 1e-10, Some(sigma));
        // Dense: data rows, then the prior's rows (axis columns only).
        let j = p.jacobian_dense(&st);
        let (rows, n) = (j.nrows(), j.ncols());
        let nl = 4 * p.n_free();
        let (_, jp) = p.gaussian_prior_rows(&st, &prior, prior.root.as_ref().unwrap());
        let mut a =
            DMatrix::<f64>::from_fn(n, n, |r, c| (0..rows).map(|i| j[(i, r)] * j[(i, c)]).sum());
        for row in &jp {
            for r in 0..nl {
                for c in 0..nl {
                    a[(r, c)] += row[r] * row[c];
                }
            }
        }
        let ainv = a.try_inverse().unwrap();
        let nb = p.n_branches();
        // Jᵀ U: per branch and component, the sum of that component's rows.
        let jtu = DMatrix::<f64>::from_fn(n, 6 * nb, |r, col| {
            let (k, c) = (col / 6, col % 6);
            (0..rows)
                .filter(|row| (row / 6) % nb == k && row % 6 == c)
                .map(|row| j[(row, r)])
                .sum()
        });
        let gm = &ainv * jtu;
        for (ax, s) in post.std_devs.iter().enumerate() {
            let var = |i: usize| {
                let first: f64 = (0..6 * nb).map(|c| gm[(i, c)] * gm[(i, c)]).sum();
                sigma * sigma * (ainv[(i, i)] + first)
            };
            let dir = (var(4 * ax) + var(4 * ax + 1)).sqrt();
            let pos = (var(4 * ax + 2) + var(4 * ax + 3)).sqrt();
            let (sd, sp) = (s.direction.unwrap(), s.position.unwrap());
            assert!((sd - dir).abs() <= 1e-4 * dir, "{}: {sd} vs {dir}", s.joint);
            assert!((sp - pos).abs() <= 1e-4 * pos, "{}: {sp} vs {pos}", s.joint);
        }
        // The data alone leave the weakest axes far outside the linear regime at this noise;
        // the prior bounds them.
        let worst = |id: &crate::quality::Identifiability| {
            id.std_devs
                .iter()
                .filter_map(|s| s.position)
                .fold(0.0, f64::max)
        };
        assert!(
            worst(&post) < 50.0,
            "posterior position σ up to {}",
            worst(&post)
        );
        assert!(worst(&data_only) > 2.0 * worst(&post));
    }
}
