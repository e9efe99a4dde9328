//! Optical motion capture in: marker trajectories from C3D ([`c3d`]) or TRC ([`trc`]) files,
//! clusters of three or more markers fixed on each nail (or on a small rigid plate glued to
//! it), and each nail's pose per frame with the covariance of its error.
//!
//! # The method
//! * **Cluster geometry** ([`track_clusters`]): the markers' coordinates in the nail frame are
//!   estimated from every frame (generalised Procrustes): start from the first frame that
//!   shows all of the cluster's markers, then repeatedly fit each frame's pose to the current
//!   geometry and replace the geometry by the mean of the markers mapped back into the nail
//!   frame, until it moves by less than [`TrackOptions::tolerance_mm`].
//! * **The nail frame** is defined by the cluster, in its markers' order `M1, M2, M3, ...`:
//!   origin at the centroid of all its markers, `x` along `M1 → M2`, `z` normal to the plane
//!   of `M1, M2, M3` (along `(M2 − M1) × (M3 − M1)`, so `M1, M2, M3` run anticlockwise seen
//!   from `+z`), `y = z × x`. To make it the nail's own frame, glue the cluster so that
//!   `M1 → M2` runs along the nail (root to tip) and `M3` lies to the side that makes `z`
//!   point out of the nail; any constant offset between this frame and the nail is a fixed
//!   mount, as with the camera markers.
//! * **Poses**: each frame's `frame_from_nail` is the least-squares rigid fit (Kabsch,
//!   [`handsynth_dualquat::fit::rigid_fit`]) of the geometry to the markers seen in that
//!   frame. A frame with fewer than three of them seen, or with the seen ones collinear, has
//!   no pose (`None`): gaps are reported, never interpolated.
//! * **Covariance**: the marker noise variance `σ²` is pooled over the whole recording from the
//!   fits' residuals (`Σ RSS / dof`, `dof = Σ_f (3 k_f − 6) − (3 n − 6)` for `k_f` markers seen
//!   in frame `f` and `n` in the cluster), floored at the variance of the file's rounding
//!   (`resolution² / 12`); each pose's covariance is then `σ² (JᵀJ)⁻¹` from the fit's Jacobian
//!   ([`handsynth_dualquat::fit::rigid_fit_covariance`]), in the nail frame, for the error
//!   `measured = true · D`, `D = (R(w), v)`, order `(wx, wy, wz, vx, vy, vz)`, rad and mm.
//!   The geometry's own uncertainty (of the order `σ / √frames`) is not included.

pub mod c3d;
pub mod trc;

use std::path::Path;

use handsynth_dualquat::fit::{rigid_fit, rigid_fit_covariance};
use handsynth_dualquat::DualQuat;
use nalgebra::{Matrix3, Vector3};

use crate::{Error, Result};

pub use c3d::read_c3d;
pub use trc::read_trc;

/// Marker trajectories as read from a file, in mm.
#[derive(Clone, Debug, PartialEq)]
pub struct MarkerData {
    /// Marker names, in the file's order.
    pub labels: Vec<String>,
    /// `positions[frame][marker]` in the capture system's frame, mm; `None` where the marker is
    /// not seen.
    pub positions: Vec<Vec<Option<Vector3<f64>>>>,
    /// The file's frame numbers (TRC `Frame#`; C3D first frame + index).
    pub frame_numbers: Vec<i64>,
    /// Frames per second.
    pub rate_hz: f64,
    /// The quantum of the stored coordinates, mm (the spacing of float32 values at the largest
    /// coordinate, the integer scale, or the last written decimal); 0 when unknown.
    pub resolution_mm: f64,
}

impl MarkerData {
    /// The index of the marker named `name`; an error lists the names the file has.
    pub fn marker_index(&self, cluster: &str, name: &str) -> Result<usize> {
        let mut hits = self.labels.iter().enumerate().filter(|(_, l)| *l == name);
        match (hits.next(), hits.next()) {
            (Some((i, _)), None) => Ok(i),
            (Some(_), Some(_)) => Err(Error::Cluster {
                cluster: cluster.to_string(),
                message: format!("the file has more than one marker named `{name}`"),
            }),
            _ => Err(Error::Cluster {
                cluster: cluster.to_string(),
                message: format!(
                    "no marker named `{name}`; the file has: {}",
                    self.labels.join(", ")
                ),
            }),
        }
    }
}

/// mm per unit for a unit name of a C3D or TRC file (`mm`, `cm`, `m`; case-insensitive).
pub fn unit_scale(units: &str) -> Option<f64> {
    match units.trim().to_ascii_lowercase().as_str() {
        "mm" => Some(1.0),
        "cm" => Some(10.0),
        "m" => Some(1000.0),
        _ => None,
    }
}

/// Reads a marker file by its extension: `.c3d` ([`read_c3d`]) or `.trc` ([`read_trc`]).
pub fn read_markers(path: &Path) -> Result<MarkerData> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("c3d") => read_c3d(path),
        Some("trc") => read_trc(path),
        _ => Err(Error::Mocap {
            path: path.to_path_buf(),
            line: 0,
            message: "unknown marker file type: expected a .c3d or .trc file".into(),
        }),
    }
}

/// A named cluster of markers on one nail, `name=M1,M2,M3[,...]`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Cluster {
    /// The branch (finger) name the poses are given for.
    pub name: String,
    /// Its markers, in the order that defines the nail frame (see the module docs).
    pub markers: Vec<String>,
}

impl std::str::FromStr for Cluster {
    type Err = Error;

    /// Parses `name=M1,M2,M3[,...]`: a name, at least three distinct marker names.
    fn from_str(spec: &str) -> Result<Self> {
        let bad = |cluster: &str, message: String| Error::Cluster {
            cluster: cluster.to_string(),
            message,
        };
        let (name, list) = spec.split_once('=').ok_or_else(|| {
            bad(
                spec,
                "expected NAME=M1,M2,M3 (a finger name, `=`, three or more marker names)".into(),
            )
        })?;
        let name = name.trim();
        if name.is_empty() {
            return Err(bad(spec, "the finger name before `=` is empty".into()));
        }
        let markers: Vec<String> = list.split(',').map(|m| m.trim().to_string()).collect();
        if markers.iter().any(String::is_empty) {
            return Err(bad(name, format!("an empty marker name in `{list}`")));
        }
        if markers.len() < 3 {
            return Err(bad(
                name,
                format!(
                    "{} markers; a pose needs at least 3 (not on one line)",
                    markers.len()
                ),
            ));
        }
        for (i, m) in markers.iter().enumerate() {
            if markers[..i].contains(m) {
                return Err(bad(name, format!("marker `{m}` is listed twice")));
            }
        }
        Ok(Self {
            name: name.to_string(),
            markers,
        })
    }
}

/// Knobs of [`track_clusters`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackOptions {
    /// The geometry estimate stops when no marker moves by more than this (mm).
    pub tolerance_mm: f64,
    /// At most this many geometry updates.
    pub max_iterations: usize,
}

impl Default for TrackOptions {
    fn default() -> Self {
        Self {
            tolerance_mm: 1e-9,
            max_iterations: 200,
        }
    }
}

/// Why a frame has no pose.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Gap {
    /// Fewer than three of the cluster's markers are seen.
    TooFewMarkers,
    /// Three or more are seen, but on one line (the rotation about it is undetermined).
    Collinear,
}

/// One cluster's result: its geometry, and per frame its pose, covariance and fit residual.
#[derive(Clone, Debug, PartialEq)]
pub struct NailTrack {
    /// The cluster's name.
    pub name: String,
    /// Its marker names, in order.
    pub markers: Vec<String>,
    /// The markers' coordinates in the nail frame (mm), in `markers`' order.
    pub geometry: Vec<Vector3<f64>>,
    /// `frame_from_nail` per frame, `None` where there is none ([`NailTrack::gaps`] says why).
    pub poses: Vec<Option<DualQuat>>,
    /// Why each frame without a pose has none (`None` where there is a pose).
    pub gaps: Vec<Option<Gap>>,
    /// Per frame, the pose's error covariance (see the module docs); `None` without a pose
    /// or where the recording leaves no residual degrees of freedom to estimate `σ²` from.
    pub covariances: Vec<Option<[[f64; 6]; 6]>>,
    /// Per frame, the RMS distance of the seen markers from the fitted geometry (mm).
    pub rms_mm: Vec<Option<f64>>,
    /// Per frame, how many of the cluster's markers were seen.
    pub seen: Vec<usize>,
    /// The pooled marker noise σ (mm) used for the covariances (after the rounding floor);
    /// `None` when there were no residual degrees of freedom.
    pub sigma_mm: Option<f64>,
    /// The residual degrees of freedom `σ²` was pooled over.
    pub dof: usize,
    /// Geometry updates run.
    pub iterations: usize,
}

impl NailTrack {
    /// Frames with a pose.
    pub fn posed(&self) -> usize {
        self.poses.iter().filter(|p| p.is_some()).count()
    }

    /// Frames posed with some of the cluster's markers not seen.
    pub fn partial(&self) -> usize {
        self.poses
            .iter()
            .zip(&self.seen)
            .filter(|(p, k)| p.is_some() && **k < self.markers.len())
            .count()
    }

    /// The runs of consecutive frames without a pose, as inclusive index ranges.
    pub fn gap_runs(&self) -> Vec<(usize, usize)> {
        let mut runs: Vec<(usize, usize)> = Vec::new();
        for (f, p) in self.poses.iter().enumerate() {
            if p.is_some() {
                continue;
            }
            match runs.last_mut() {
                Some((_, end)) if *end + 1 == f => *end = f,
                _ => runs.push((f, f)),
            }
        }
        runs
    }
}

/// Checks the clusters against the file (every marker exists, none used twice) and tracks
/// each: geometry, poses, covariances (see the module docs).
pub fn track_clusters(
    data: &MarkerData,
    clusters: &[Cluster],
    opts: &TrackOptions,
) -> Result<Vec<NailTrack>> {
    let mut used: Vec<(usize, &str)> = Vec::new();
    let mut indices = Vec::with_capacity(clusters.len());
    for (c, cl) in clusters.iter().enumerate() {
        if clusters[..c].iter().any(|o| o.name == cl.name) {
            return Err(Error::Cluster {
                cluster: cl.name.clone(),
                message: "given twice".into(),
            });
        }
        let mut idx = Vec::with_capacity(cl.markers.len());
        for m in &cl.markers {
            let i = data.marker_index(&cl.name, m)?;
            if let Some((_, other)) = used.iter().find(|(j, _)| *j == i) {
                return Err(Error::Cluster {
                    cluster: cl.name.clone(),
                    message: format!("marker `{m}` is also in cluster `{other}`"),
                });
            }
            used.push((i, &cl.name));
            idx.push(i);
        }
        indices.push(idx);
    }
    clusters
        .iter()
        .zip(&indices)
        .map(|(cl, idx)| track_cluster(data, cl, idx, opts))
        .collect()
}

/// The seen markers of cluster `idx` in frame `f`: (position in the cluster, point).
fn seen(data: &MarkerData, idx: &[usize], f: usize) -> Vec<(usize, Vector3<f64>)> {
    idx.iter()
        .enumerate()
        .filter_map(|(k, &i)| data.positions[f].get(i).copied().flatten().map(|p| (k, p)))
        .collect()
}

/// The geometry expressed in the nail frame of the module docs: centroid origin, `x` along
/// `M1 → M2`, `z` along `(M2 − M1) × (M3 − M1)`.
fn canonical(cluster: &str, g: &[Vector3<f64>]) -> Result<Vec<Vector3<f64>>> {
    let c = g.iter().sum::<Vector3<f64>>() / g.len() as f64;
    let e1 = g[1] - g[0];
    let n = e1.cross(&(g[2] - g[0]));
    let spread = g.iter().map(|p| (p - c).norm()).fold(0.0, f64::max);
    if e1.norm() <= 1e-9 * spread || n.norm() <= 1e-9 * spread * spread {
        return Err(Error::Cluster {
            cluster: cluster.to_string(),
            message: "its first three markers are on one line, so they define no nail frame; \
                      list three that span a plane first"
                .into(),
        });
    }
    let x = e1.normalize();
    let z = n.normalize();
    let y = z.cross(&x);
    let r = Matrix3::from_columns(&[x, y, z]);
    Ok(g.iter().map(|p| r.transpose() * (p - c)).collect())
}

fn track_cluster(
    data: &MarkerData,
    cl: &Cluster,
    idx: &[usize],
    opts: &TrackOptions,
) -> Result<NailTrack> {
    let n = idx.len();
    let m = data.positions.len();
    let obs: Vec<Vec<(usize, Vector3<f64>)>> = (0..m).map(|f| seen(data, idx, f)).collect();
    let first = obs
        .iter()
        .position(|o| o.len() == n)
        .ok_or_else(|| Error::Cluster {
            cluster: cl.name.clone(),
            message: format!(
                "no frame shows all {n} of its markers ({}) at once; the cluster's shape needs one",
                cl.markers.join(", ")
            ),
        })?;
    let mut geometry = canonical(
        &cl.name,
        &obs[first].iter().map(|(_, p)| *p).collect::<Vec<_>>(),
    )?;
    // Fits every frame with at least three markers seen to `geometry`.
    let fit_all = |g: &[Vector3<f64>]| -> Vec<Option<(DualQuat, f64)>> {
        obs.iter()
            .map(|o| {
                if o.len() < 3 {
                    return None;
                }
                let a: Vec<_> = o.iter().map(|(k, _)| g[*k]).collect();
                let b: Vec<_> = o.iter().map(|(_, p)| *p).collect();
                rigid_fit(&a, &b).ok().map(|f| (f.pose, f.rss))
            })
            .collect()
    };
    let mut iterations = 0;
    let mut fits = fit_all(&geometry);
    while iterations < opts.max_iterations {
        iterations += 1;
        let mut sum = vec![Vector3::zeros(); n];
        let mut count = vec![0usize; n];
        for (o, fit) in obs.iter().zip(&fits) {
            let Some((pose, _)) = fit else { continue };
            let inv = pose.inverse_unit();
            for (k, p) in o {
                sum[*k] += inv.transform_point(p);
                count[*k] += 1;
            }
        }
        // Every marker was seen in `first`, whose fit exists (its points span a plane).
        let mean: Vec<_> = sum
            .iter()
            .zip(&count)
            .map(|(s, &c)| s / c.max(1) as f64)
            .collect();
        let next = canonical(&cl.name, &mean)?;
        let moved = next
            .iter()
            .zip(&geometry)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        geometry = next;
        fits = fit_all(&geometry);
        if moved < opts.tolerance_mm {
            break;
        }
    }
    // Pooled residual variance.
    let mut rss = 0.0;
    let mut dof_sum: usize = 0;
    for (o, fit) in obs.iter().zip(&fits) {
        if let Some((_, r)) = fit {
            rss += r;
            dof_sum += 3 * o.len() - 6;
        }
    }
    let dof = dof_sum.saturating_sub(3 * n - 6);
    let floor = data.resolution_mm * data.resolution_mm / 12.0;
    let sigma2 = (dof > 0).then(|| (rss / dof as f64).max(floor));
    let mut poses = Vec::with_capacity(m);
    let mut gaps = Vec::with_capacity(m);
    let mut covariances = Vec::with_capacity(m);
    let mut rms_mm = Vec::with_capacity(m);
    for (o, fit) in obs.iter().zip(&fits) {
        match fit {
            Some((pose, r)) => {
                poses.push(Some(*pose));
                gaps.push(None);
                rms_mm.push(Some((r / o.len() as f64).sqrt()));
                let a: Vec<_> = o.iter().map(|(k, _)| geometry[*k]).collect();
                covariances.push(
                    sigma2
                        .and_then(|s2| rigid_fit_covariance(&a, s2))
                        .map(|c| std::array::from_fn(|i| std::array::from_fn(|j| c[(i, j)]))),
                );
            }
            None => {
                poses.push(None);
                gaps.push(Some(if o.len() < 3 {
                    Gap::TooFewMarkers
                } else {
                    Gap::Collinear
                }));
                rms_mm.push(None);
                covariances.push(None);
            }
        }
    }
    Ok(NailTrack {
        name: cl.name.clone(),
        markers: cl.markers.clone(),
        geometry,
        poses,
        gaps,
        covariances,
        rms_mm,
        seen: obs.iter().map(Vec::len).collect(),
        sigma_mm: sigma2.map(f64::sqrt),
        dof,
        iterations,
    })
}

#[cfg(test)]
mod tests;
