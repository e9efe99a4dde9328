//! The pose-error simulation of thesis §3.6.1: a marker whose image at zero tilt is
//! 100x100 px, tilted by the same angle about the three axes in turn (Fig. 3.9), its corner
//! projections perturbed by Gaussian noise of growing sigma; per trial the translation error
//! of the centre and the rotation error of the normal (Figs. 3.10, 3.11).

use nalgebra::{Point2, Rotation3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::pnp::covariance::pose_error;
use crate::pnp::{solve_square, square_corners, PoseMethod};

/// Focal length of the simulated camera, px.
pub const SIM_FOCAL_PX: f64 = 1000.0;
/// Side of the simulated marker, mm.
pub const SIM_SIDE_MM: f64 = 10.0;
/// Depth at which the untilted marker is 100 px wide (thesis §3.6.1).
pub const SIM_DEPTH_MM: f64 = SIM_FOCAL_PX * SIM_SIDE_MM / 100.0;

/// Simulation grid.
#[derive(Clone, Debug, PartialEq)]
pub struct SimOptions {
    /// Tilt angles, degrees (the same about x, y and z).
    pub tilts_deg: Vec<f64>,
    /// Corner noise sigmas, px.
    pub sigmas_px: Vec<f64>,
    /// Trials per (tilt, sigma) cell.
    pub trials: usize,
    /// Solvers to run on the same noisy corners.
    pub methods: Vec<PoseMethod>,
    /// Seed.
    pub seed: u64,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self {
            tilts_deg: vec![0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0],
            sigmas_px: vec![0.0, 0.25, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0],
            trials: 500,
            methods: vec![
                PoseMethod::Ippe,
                PoseMethod::Rpp,
                PoseMethod::OrthogonalIteration,
            ],
            seed: 1,
        }
    }
}

/// One trial: the noisy corners and, per method, the errors.
#[derive(Clone, Debug, PartialEq)]
pub struct SimTrial {
    /// Tilt, degrees.
    pub tilt_deg: f64,
    /// Noise sigma, px.
    pub sigma_px: f64,
    /// Trial number in its cell.
    pub trial: usize,
    /// The noisy corners, px (principal point at (0, 0)).
    pub corners_px: [Point2<f64>; 4],
    /// `(method, rotation error of the normal in rad, translation error of the centre in mm)`;
    /// NaN errors where the solver failed.
    pub errors: Vec<(PoseMethod, f64, f64)>,
    /// Per method (the order of `errors`), the squared Mahalanobis distance `dᵀ Σ⁻¹ d` of the
    /// whole 6-DoF pose error `d` under the first-order covariance `Σ` at the estimated pose
    /// with the true noise sigma ([`crate::pnp::covariance`]); chi-square with 6 degrees of
    /// freedom (mean 6) when `Σ` is right. NaN without noise or where the solver failed.
    pub mahalanobis: Vec<f64>,
}

/// The true `camera_from_marker` of a cell: facing the camera, rotated by `tilt` about x,
/// then y, then z of the marker frame, centred on the optical axis at [`SIM_DEPTH_MM`].
pub fn sim_pose(tilt_deg: f64) -> (Rotation3<f64>, Vector3<f64>) {
    let t = tilt_deg.to_radians();
    let face = Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let r = face
        * Rotation3::from_axis_angle(&Vector3::z_axis(), t)
        * Rotation3::from_axis_angle(&Vector3::y_axis(), t)
        * Rotation3::from_axis_angle(&Vector3::x_axis(), t);
    (r, Vector3::new(0.0, 0.0, SIM_DEPTH_MM))
}

/// Runs the simulation; trials in grid order (tilt, then sigma, then trial). Deterministic
/// in `seed`: each cell has its own stream.
pub fn simulate(o: &SimOptions) -> Vec<SimTrial> {
    let model = square_corners(SIM_SIDE_MM);
    let mut out = Vec::with_capacity(o.tilts_deg.len() * o.sigmas_px.len() * o.trials);
    for (ti, &tilt) in o.tilts_deg.iter().enumerate() {
        let (r, t) = sim_pose(tilt);
        let clean = model.map(|p| {
            let x = r * p + t;
            Point2::new(SIM_FOCAL_PX * x.x / x.z, SIM_FOCAL_PX * x.y / x.z)
        });
        let normal = r * Vector3::z();
        for (si, &sigma) in o.sigmas_px.iter().enumerate() {
            let mut rng =
                ChaCha8Rng::seed_from_u64(o.seed ^ ((ti as u64) << 32) ^ ((si as u64) << 16));
            let nd = Normal::new(0.0, sigma.max(0.0)).ok();
            for trial in 0..o.trials {
                let corners = clean.map(|c| match &nd {
                    Some(n) if sigma > 0.0 => {
                        Point2::new(c.x + n.sample(&mut rng), c.y + n.sample(&mut rng))
                    }
                    _ => c,
                });
                let norm = corners.map(|c| Point2::new(c.x / SIM_FOCAL_PX, c.y / SIM_FOCAL_PX));
                let mut mahalanobis = Vec::with_capacity(o.methods.len());
                let errors = o
                    .methods
                    .iter()
                    .map(
                        |&m| match solve_square(&norm, SIM_SIDE_MM, SIM_FOCAL_PX, m) {
                            Ok(est) => {
                                let n = est.best.normal();
                                let ang = n.dot(&normal).clamp(-1.0, 1.0).acos();
                                mahalanobis.push(mahalanobis_sq((r.matrix(), &t), &est, sigma));
                                (m, ang, (est.best.translation - t).norm())
                            }
                            Err(_) => {
                                mahalanobis.push(f64::NAN);
                                (m, f64::NAN, f64::NAN)
                            }
                        },
                    )
                    .collect();
                out.push(SimTrial {
                    tilt_deg: tilt,
                    sigma_px: sigma,
                    trial,
                    corners_px: corners,
                    errors,
                    mahalanobis,
                });
            }
        }
    }
    out
}

/// `dᵀ Σ⁻¹ d` of the pose error of `measured` against `truth` under the first-order
/// covariance at `measured` with noise `sigma_px`; NaN where `Σ` does not exist.
fn mahalanobis_sq(
    truth: (&nalgebra::Matrix3<f64>, &Vector3<f64>),
    est: &crate::pnp::PoseEstimate,
    sigma_px: f64,
) -> f64 {
    let project = |p: &Vector3<f64>| {
        (p.z > 0.0).then(|| Point2::new(SIM_FOCAL_PX * p.x / p.z, SIM_FOCAL_PX * p.y / p.z))
    };
    let Some(cov) =
        crate::pnp::covariance::estimate_covariance(project, est, SIM_SIDE_MM, sigma_px)
    else {
        return f64::NAN;
    };
    let Some(inv) = cov.cholesky().map(|c| c.inverse()) else {
        return f64::NAN;
    };
    let d = pose_error(truth, (&est.best.rotation, &est.best.translation));
    (d.transpose() * inv * d)[0]
}

/// Per (tilt, sigma, method) cell: `(tilt, sigma, method, mean, median, count)` of the
/// squared Mahalanobis distances of [`SimTrial::mahalanobis`] (NaN trials excluded).
pub fn summarize_mahalanobis(trials: &[SimTrial]) -> Vec<(f64, f64, PoseMethod, f64, f64, usize)> {
    let mut cells: Vec<(f64, f64, PoseMethod, Vec<f64>)> = Vec::new();
    for t in trials {
        for ((m, _, _), d2) in t.errors.iter().zip(&t.mahalanobis) {
            if !d2.is_finite() {
                continue;
            }
            match cells
                .iter_mut()
                .find(|c| c.0 == t.tilt_deg && c.1 == t.sigma_px && c.2 == *m)
            {
                Some(c) => c.3.push(*d2),
                None => cells.push((t.tilt_deg, t.sigma_px, *m, vec![*d2])),
            }
        }
    }
    cells
        .into_iter()
        .map(|(tilt, sigma, m, mut v)| {
            v.sort_by(f64::total_cmp);
            let n = v.len();
            let mean = v.iter().sum::<f64>() / n as f64;
            let med = if n % 2 == 1 {
                v[n / 2]
            } else {
                0.5 * (v[n / 2 - 1] + v[n / 2])
            };
            (tilt, sigma, m, mean, med, n)
        })
        .collect()
}

/// Per-cell summary: `(tilt, sigma, method, median rotation error rad, median translation
/// error mm, mean rotation error, mean translation error)`, NaN trials excluded.
pub fn summarize(trials: &[SimTrial]) -> Vec<(f64, f64, PoseMethod, f64, f64, f64, f64)> {
    let mut cells: Vec<(f64, f64, PoseMethod)> = Vec::new();
    for t in trials {
        for (m, _, _) in &t.errors {
            if !cells.contains(&(t.tilt_deg, t.sigma_px, *m)) {
                cells.push((t.tilt_deg, t.sigma_px, *m));
            }
        }
    }
    cells
        .into_iter()
        .map(|(tilt, sigma, m)| {
            let mut rot: Vec<f64> = Vec::new();
            let mut tr: Vec<f64> = Vec::new();
            for t in trials
                .iter()
                .filter(|t| t.tilt_deg == tilt && t.sigma_px == sigma)
            {
                for (mm, a, d) in &t.errors {
                    if *mm == m && a.is_finite() {
                        rot.push(*a);
                        tr.push(*d);
                    }
                }
            }
            let med = |v: &mut Vec<f64>| {
                v.sort_by(f64::total_cmp);
                if v.is_empty() {
                    f64::NAN
                } else if v.len() % 2 == 1 {
                    v[v.len() / 2]
                } else {
                    0.5 * (v[v.len() / 2 - 1] + v[v.len() / 2])
                }
            };
            let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
            let (mr, mt) = (mean(&rot), mean(&tr));
            (tilt, sigma, m, med(&mut rot), med(&mut tr), mr, mt)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn untilted_marker_is_100_px_and_errors_grow_with_noise() {
        let (r, t) = sim_pose(0.0);
        let c = square_corners(SIM_SIDE_MM).map(|p| r * p + t);
        assert!(((c[1].x - c[0].x) / c[0].z * SIM_FOCAL_PX - 100.0).abs() < 1e-9);
        let o = SimOptions {
            tilts_deg: vec![30.0],
            sigmas_px: vec![0.0, 0.5, 2.0],
            trials: 200,
            ..SimOptions::default()
        };
        let s = summarize(&simulate(&o));
        let get = |sig: f64, m: PoseMethod| {
            s.iter()
                .find(|c| c.1 == sig && c.2 == m)
                .map(|c| (c.3, c.4))
                .unwrap_or((f64::NAN, f64::NAN))
        };
        for m in [PoseMethod::Ippe, PoseMethod::Rpp] {
            assert!(get(0.0, m).0 < 1e-6, "{m:?} noise-free");
            assert!(get(0.5, m).0 < get(2.0, m).0, "{m:?} rotation error grows");
            assert!(
                get(0.5, m).1 < get(2.0, m).1,
                "{m:?} translation error grows"
            );
        }
    }
}

#[cfg(test)]
mod mahalanobis_tests {
    use super::*;

    /// Where the pose's error is locally Gaussian (tilted markers, low noise), the squared
    /// Mahalanobis distances under the estimated covariance average 6 (chi-square, 6 degrees
    /// of freedom). Near-frontal markers and noise of 1 px or more on this 100 px marker are
    /// outside it (the error distribution is bimodal there).
    #[test]
    fn mahalanobis_distances_average_six_where_the_error_is_locally_gaussian() {
        let o = SimOptions {
            tilts_deg: vec![20.0, 40.0, 60.0],
            sigmas_px: vec![0.25, 0.5],
            trials: 2000,
            methods: vec![PoseMethod::Ippe],
            ..SimOptions::default()
        };
        let cells = summarize_mahalanobis(&simulate(&o));
        assert_eq!(cells.len(), 6);
        for (tilt, sigma, _, mean, _, n) in cells {
            assert!(
                n >= 1990,
                "tilt {tilt}, sigma {sigma}: {n} trials with a covariance"
            );
            assert!(
                (5.4..=6.6).contains(&mean),
                "tilt {tilt}, sigma {sigma}: mean {mean}"
            );
        }
    }
}
