//! The pipeline's results: the per-axis rows, the hands' dimensions and drawings.

use super::*;

/// Everything the pipeline produced (also written to DIR/summary.json, which the e2e tests
/// in tests/ read).
pub struct Outcome {
    /// Per-axis rows.
    pub axes: Vec<AxisRow>,
    /// Frames rendered, tracked with all five fingers good, kept.
    pub frames: (usize, usize, usize),
    /// Wall time, s.
    pub seconds: f64,
    /// RMS nail residual of the fit (mm, rad).
    pub rms: (f64, f64),
    /// Median tracked pose error against the truth (deg, mm).
    pub median_pose_error: (f64, f64),
    /// The GA's result (with --ga): its per-axis errors (no predicted std devs) and summary.
    pub ga: Option<(Vec<AxisRow>, crate::cmd::solve_ga::GaResult)>,
    /// The nominal hand's per-axis errors, placed as the solver's initialisation placed it
    /// (the reference a fit should beat; no std devs).
    pub nominal_axes: Vec<AxisRow>,
    /// Link lengths of the nominal, true and fitted hands.
    pub dimensions: Dimensions,
}

/// Link lengths (mm) of the three hands, segment by segment (see [`link_lengths`]).
pub struct Dimensions {
    /// The nominal hand's.
    pub nominal: Vec<(String, f64)>,
    /// The subject's (truth).
    pub truth: Vec<(String, f64)>,
    /// The fitted model's.
    pub fitted: Vec<(String, f64)>,
}

impl Dimensions {
    /// `(segment, nominal, truth, fitted)` for every segment of the truth (NaN where a hand
    /// lacks it).
    pub fn rows(&self) -> Vec<(String, f64, f64, f64)> {
        let get = |v: &[(String, f64)], l: &str| {
            v.iter().find(|(x, _)| x == l).map_or(f64::NAN, |(_, d)| *d)
        };
        self.truth
            .iter()
            .map(|(l, t)| (l.clone(), get(&self.nominal, l), *t, get(&self.fitted, l)))
            .collect()
    }
}

/// Where an LM run starts in the convergence curve.
pub(super) struct RunMark {
    /// Index into the curve.
    pub(super) at: usize,
    pub(super) attempt: usize,
    pub(super) run: usize,
}

/// One axis's error and predicted standard deviation.
pub struct AxisRow {
    /// Qualified joint name.
    pub joint: String,
    /// Direction error, rad.
    pub direction: f64,
    /// Position error near the joint, mm.
    pub position: f64,
    /// Predicted direction standard deviation, rad (None: undetermined).
    pub direction_std: Option<f64>,
    /// Predicted position standard deviation, mm.
    pub position_std: Option<f64>,
}

impl Outcome {
    /// Largest direction error, rad.
    pub fn max_direction(&self) -> f64 {
        self.axes.iter().map(|a| a.direction).fold(0.0, f64::max)
    }
    /// Largest position error, mm.
    pub fn max_position(&self) -> f64 {
        self.axes.iter().map(|a| a.position).fold(0.0, f64::max)
    }
    /// The nominal hand's largest direction (rad) and position (mm) errors.
    pub fn nominal_max(&self) -> (f64, f64) {
        let a = &self.nominal_axes;
        (
            a.iter().map(|r| r.direction).fold(0.0, f64::max),
            a.iter().map(|r| r.position).fold(0.0, f64::max),
        )
    }
}

/// One hand drawn in the camera frame at the task's first frame: per branch the polyline
/// through its joints' points ([`chain_points`]) to the nail, and a 20 mm segment along each
/// joint axis at its point.
pub(super) struct HandDrawing {
    pub(super) label: &'static str,
    pub(super) rgb: (u8, u8, u8),
    pub(super) chains: Vec<Vec<Vector3<f64>>>,
    pub(super) axes: Vec<(Vector3<f64>, Vector3<f64>)>,
}

impl HandDrawing {
    pub(super) fn new(
        label: &'static str,
        model: &TreeModel,
        q: &[f64],
        base: &DualQuat,
        rgb: (u8, u8, u8),
    ) -> Self {
        let lines = axes_at(model, q);
        let mut chains = Vec::new();
        let mut axes = Vec::new();
        for (k, pts) in chain_points(model, q).into_iter().enumerate() {
            for (c, &i) in model.chain_indices(k).iter().enumerate() {
                // The common joints once (from the first branch).
                if k == 0 || c >= model.common.len() {
                    let d = base.transform_vector(lines[i].direction()) * 10.0;
                    let p = base.transform_point(&pts[c]);
                    axes.push((p - d, p + d));
                }
            }
            chains.push(pts.iter().map(|p| base.transform_point(p)).collect());
        }
        Self {
            label,
            rgb,
            chains,
            axes,
        }
    }
}

/// Per branch, the points of its chain's joints then its nail, at configuration `q`: from the
/// nail inwards, each joint's point is the foot of the perpendicular from the next point to
/// the joint's axis. Unlike the common normal of two consecutive axes (which runs off to
/// infinity as they become parallel, as flexion axes nearly are), this is well defined for
/// any axes, and the distances between consecutive points do not depend on `q` (a joint's
/// point stays put when the chain turns about its axis, and the next point turns with it).
pub(super) fn chain_points(model: &TreeModel, q: &[f64]) -> Vec<Vec<Vector3<f64>>> {
    let axes = axes_at(model, q);
    let nails = fk_all(model, q);
    (0..model.n_branches())
        .map(|k| {
            let chain = model.chain_indices(k);
            let mut pts = vec![nails[k].translation(); chain.len() + 1];
            for c in (0..chain.len()).rev() {
                pts[c] = axes[chain[c]].closest_point(&pts[c + 1]);
            }
            pts
        })
        .collect()
}

/// A model's link lengths, mm: for every branch, the distance between consecutive points of
/// [`chain_points`] (joint to joint, the last joint to the nail). The common chain's (the
/// wrist's) segments are listed once, from the first branch; each label is `FROM -> TO` with
/// qualified joint names.
pub fn link_lengths(model: &TreeModel, q: &[f64]) -> Vec<(String, f64)> {
    let names = model.qualified_joint_names();
    let mut out: Vec<(String, f64)> = Vec::new();
    for (k, pts) in chain_points(model, q).into_iter().enumerate() {
        let b = &model.branches[k];
        let chain = model.chain_indices(k);
        for (c, &i) in chain.iter().enumerate() {
            let to = match chain.get(c + 1) {
                Some(&j) => names[j].clone(),
                None => format!("{}/nail", b.name),
            };
            let label = format!("{} -> {}", names[i], to);
            if !out.iter().any(|(l, _)| *l == label) {
                out.push((label, (pts[c + 1] - pts[c]).norm()));
            }
        }
    }
    out
}
