//! Tracking markers through a sequence (thesis §3.5.4): identities kept by motion prediction
//! and nearest-neighbour assignment, with DAISY-style descriptors at the corners
//! ([`descriptor`]) in the matching cost; a lost marker is re-detected by a wider search;
//! fingers labelled from the first frame's layout or a labelling file; the previous pose
//! chooses between the two planar pose minima.

pub mod descriptor;

use std::path::Path;

use handsynth_dualquat::DualQuat;
use nalgebra::{Matrix3, Point2, Vector2};

use crate::error::{Error, Result};
use crate::marker::{check_size, detect_quads, DetectorOptions, Quad};
use crate::pnp::{solve_square_px, PoseMethod};
use crate::{Camera, GrayImage};
use descriptor::{describe, Descriptor};

/// The five fingers, in the thesis's order (thumb, index, middle, third, fourth).
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum Finger {
    /// Thumb.
    Thumb,
    /// Index finger.
    Index,
    /// Middle finger.
    Middle,
    /// Third (ring) finger.
    Third,
    /// Fourth (little) finger.
    Fourth,
}

impl Finger {
    /// All five, in order.
    pub const ALL: [Finger; 5] = [
        Finger::Thumb,
        Finger::Index,
        Finger::Middle,
        Finger::Third,
        Finger::Fourth,
    ];
}

/// How trustworthy an observation is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Quality {
    /// Low reprojection error, one clear pose minimum (or one chosen by the prior).
    Good,
    /// Both pose minima explain the corners and no prior was available.
    Ambiguous,
    /// Reprojection error above [`TrackOptions::max_reprojection_px`].
    HighError,
}

/// A marker seen in one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MarkerObservation {
    /// Which finger's nail.
    pub finger: Finger,
    /// Corners, px, in the tracked order (corner 0 stays corner 0 across frames).
    pub corners_px: [Point2<f64>; 4],
    /// The chosen pose.
    pub camera_from_marker: DualQuat,
    /// RMS reprojection error of the chosen pose, px.
    pub reprojection_px: f64,
    /// [`crate::pnp::PoseEstimate::ambiguity`].
    pub ambiguity: f64,
    /// True when the previous frame's pose overruled the lower-error minimum.
    pub chosen_by_prior: bool,
    /// Quality flag.
    pub quality: Quality,
    /// True when this frame re-detected a marker lost before.
    pub redetected: bool,
}

/// One frame's result.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameObservation {
    /// 0-based frame index.
    pub index: usize,
    /// Markers found, in finger order; missing fingers are absent.
    pub markers: Vec<MarkerObservation>,
    /// Candidates the detector found (including unmatched ones).
    pub candidates: usize,
}

impl FrameObservation {
    /// The observation of `finger`, if seen.
    pub fn finger(&self, finger: Finger) -> Option<&MarkerObservation> {
        self.markers.iter().find(|m| m.finger == finger)
    }
}

/// Gate of the frame-to-frame match, in marker sides.
pub const GATE_SIDES: f64 = 1.0;
/// Smallest gate, px.
pub const GATE_MIN_PX: f64 = 12.0;
/// Gate of the re-detection search for a lost marker, in marker sides (grows with each
/// frame lost, up to [`REDETECT_MAX_SIDES`]).
pub const REDETECT_SIDES: f64 = 2.0;
/// Largest re-detection gate, in marker sides.
pub const REDETECT_MAX_SIDES: f64 = 8.0;
/// Weight of the descriptor distance against the gated position distance.
pub const DESCRIPTOR_WEIGHT: f64 = 0.5;
/// Descriptor ring radius as a fraction of the marker side.
pub const DESCRIPTOR_RADIUS_SIDES: f64 = 0.25;
/// Largest descriptor ring radius, px (bounds the cost of each descriptor).
pub const DESCRIPTOR_RADIUS_MAX_PX: f64 = 12.0;

fn descriptor_radius(side: f64) -> f64 {
    (DESCRIPTOR_RADIUS_SIDES * side).min(DESCRIPTOR_RADIUS_MAX_PX)
}

/// Tracker options.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackOptions {
    /// Detector.
    pub detector: DetectorOptions,
    /// P4P solver.
    pub method: PoseMethod,
    /// Observations with a larger RMS reprojection error are flagged [`Quality::HighError`].
    pub max_reprojection_px: f64,
    /// Compute descriptors and use them in matching.
    pub use_descriptors: bool,
}

impl Default for TrackOptions {
    fn default() -> Self {
        Self {
            detector: DetectorOptions::default(),
            method: PoseMethod::Ippe,
            max_reprojection_px: 1.0,
            use_descriptors: true,
        }
    }
}

/// Fingers' approximate positions (px) in the first frame, read from a labelling file:
/// `{"thumb": [u, v], "index": [u, v], ...}` (any subset of the five, at least one).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FingerLabels {
    /// Thumb position.
    #[serde(default)]
    pub thumb: Option<[f64; 2]>,
    /// Index position.
    #[serde(default)]
    pub index: Option<[f64; 2]>,
    /// Middle position.
    #[serde(default)]
    pub middle: Option<[f64; 2]>,
    /// Third position.
    #[serde(default)]
    pub third: Option<[f64; 2]>,
    /// Fourth position.
    #[serde(default)]
    pub fourth: Option<[f64; 2]>,
}

impl FingerLabels {
    /// Reads a labelling file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let l: Self = serde_json::from_str(&text).map_err(|e| Error::Labels {
            path: path.to_path_buf(),
            message: format!("line {}: {e}", e.line()),
        })?;
        if l.entries().is_empty() {
            return Err(Error::Labels {
                path: path.to_path_buf(),
                message: "no finger positions given".into(),
            });
        }
        Ok(l)
    }

    /// The given `(finger, position)` pairs.
    pub fn entries(&self) -> Vec<(Finger, Point2<f64>)> {
        [self.thumb, self.index, self.middle, self.third, self.fourth]
            .into_iter()
            .zip(Finger::ALL)
            .filter_map(|(p, f)| p.map(|p| (f, Point2::new(p[0], p[1]))))
            .collect()
    }
}

/// Labels five marker centres from a hand's layout: the thumb is the marker off the line
/// through the other four (the one whose removal leaves the straightest row); the others
/// are ordered along that row from the end nearest the thumb (index) to the far end
/// (fourth). Works for either hand and any image orientation.
pub fn label_by_layout(centres: &[Point2<f64>; 5]) -> [Finger; 5] {
    let line_residual = |pts: &[Point2<f64>]| {
        let m = pts.iter().map(|p| p.coords).sum::<Vector2<f64>>() / pts.len() as f64;
        let mut c = nalgebra::Matrix2::<f64>::zeros();
        for p in pts {
            let d = p.coords - m;
            c += d * d.transpose();
        }
        let e = c.symmetric_eigen();
        let (lo, hi) = if e.eigenvalues[0] < e.eigenvalues[1] {
            (0, 1)
        } else {
            (1, 0)
        };
        (
            e.eigenvalues[lo] / e.eigenvalues[hi].max(1e-12),
            m,
            e.eigenvectors.column(hi).into_owned(),
        )
    };
    let thumb = (0..5)
        .min_by(|&a, &b| {
            let ra: Vec<_> = (0..5).filter(|&i| i != a).map(|i| centres[i]).collect();
            let rb: Vec<_> = (0..5).filter(|&i| i != b).map(|i| centres[i]).collect();
            line_residual(&ra).0.total_cmp(&line_residual(&rb).0)
        })
        .unwrap_or(0);
    let rest: Vec<usize> = (0..5).filter(|&i| i != thumb).collect();
    let pts: Vec<_> = rest.iter().map(|&i| centres[i]).collect();
    let (_, m, dir) = line_residual(&pts);
    let mut proj: Vec<(usize, f64)> = rest
        .iter()
        .map(|&i| (i, (centres[i].coords - m).dot(&dir)))
        .collect();
    proj.sort_by(|a, b| a.1.total_cmp(&b.1));
    // Orient the row so that it starts at the end nearest the thumb.
    let first = centres[proj[0].0];
    let last = centres[proj[3].0];
    if (first - centres[thumb]).norm() > (last - centres[thumb]).norm() {
        proj.reverse();
    }
    let mut out = [Finger::Thumb; 5];
    out[thumb] = Finger::Thumb;
    for (k, (i, _)) in proj.iter().enumerate() {
        out[*i] = Finger::ALL[k + 1];
    }
    out
}

struct Track {
    finger: Finger,
    corners: [Point2<f64>; 4],
    velocity: Vector2<f64>,
    rotation: Option<Matrix3<f64>>,
    /// The rotation one frame before `rotation` (for constant-angular-velocity prediction).
    previous_rotation: Option<Matrix3<f64>>,
    side: f64,
    lost: usize,
    descriptors: Option<Vec<Descriptor>>,
}

impl Track {
    fn predicted(&self) -> [Point2<f64>; 4] {
        let v = if self.lost == 0 {
            self.velocity
        } else {
            Vector2::zeros()
        };
        self.corners.map(|c| c + v)
    }
    fn centre(c: &[Point2<f64>; 4]) -> Point2<f64> {
        Point2::from(c.iter().map(|p| p.coords).sum::<Vector2<f64>>() / 4.0)
    }
}

/// The tracker: feed frames in order with [`Tracker::process`].
pub struct Tracker {
    camera: Camera,
    side_mm: f64,
    opts: TrackOptions,
    labels: Option<FingerLabels>,
    tracks: Vec<Track>,
    frame: usize,
}

impl Tracker {
    /// A tracker for markers of side `side_mm` seen by `camera`.
    pub fn new(camera: Camera, side_mm: f64, opts: TrackOptions) -> Result<Self> {
        if !(side_mm > 0.0 && side_mm.is_finite()) {
            return Err(Error::InvalidParameter {
                name: "marker_size_mm",
                value: side_mm,
                reason: "must be finite and positive",
            });
        }
        Ok(Self {
            camera,
            side_mm,
            opts,
            labels: None,
            tracks: Vec::new(),
            frame: 0,
        })
    }

    /// Labels fingers from `labels` instead of the layout.
    pub fn with_labels(mut self, labels: FingerLabels) -> Self {
        self.labels = Some(labels);
        self
    }

    /// True once the fingers have been labelled.
    pub fn is_initialised(&self) -> bool {
        !self.tracks.is_empty()
    }

    fn descriptors(
        &self,
        img: &GrayImage,
        q: &[Point2<f64>; 4],
        side: f64,
    ) -> Option<Vec<Descriptor>> {
        self.opts.use_descriptors.then(|| {
            q.iter()
                .map(|c| describe(img, *c, descriptor_radius(side)))
                .collect()
        })
    }

    /// Processes the next frame. Until the fingers are labelled (a frame with at least five
    /// markers, or as many as the labelling file names), frames yield no observations.
    pub fn process(&mut self, img: &GrayImage) -> Result<FrameObservation> {
        check_size(img, &self.camera)?;
        let index = self.frame;
        self.frame += 1;
        let quads = detect_quads(img, Some(&self.camera), &self.opts.detector);
        let candidates = quads.len();
        if self.tracks.is_empty() {
            self.initialise(img, &quads, index)?;
            if self.tracks.is_empty() {
                return Ok(FrameObservation {
                    index,
                    markers: Vec::new(),
                    candidates,
                });
            }
            let assigned: Vec<(usize, Quad, bool)> = self
                .tracks
                .iter()
                .enumerate()
                .map(|(i, t)| {
                    (
                        i,
                        Quad {
                            corners_px: t.corners,
                            contrast: 0.0,
                        },
                        false,
                    )
                })
                .collect();
            return Ok(self.observe(img, index, assigned, candidates));
        }
        let assigned = self.assign(img, &quads);
        Ok(self.observe(img, index, assigned, candidates))
    }

    fn initialise(&mut self, img: &GrayImage, quads: &[Quad], index: usize) -> Result<()> {
        let pick: Vec<(Finger, Quad)> = if let Some(labels) = &self.labels {
            let entries = labels.entries();
            if quads.len() < entries.len() {
                return Ok(());
            }
            let mut used = vec![false; quads.len()];
            let mut out = Vec::new();
            for (f, p) in entries {
                let best = (0..quads.len()).filter(|&i| !used[i]).min_by(|&a, &b| {
                    (quads[a].centre() - p)
                        .norm()
                        .total_cmp(&(quads[b].centre() - p).norm())
                });
                if let Some(b) = best {
                    used[b] = true;
                    out.push((f, quads[b]));
                }
            }
            out
        } else {
            if quads.len() < 5 {
                return Ok(());
            }
            // More than five candidates: the five of highest contrast.
            let mut q = quads.to_vec();
            q.sort_by(|a, b| b.contrast.total_cmp(&a.contrast));
            q.truncate(5);
            let centres = [
                q[0].centre(),
                q[1].centre(),
                q[2].centre(),
                q[3].centre(),
                q[4].centre(),
            ];
            let labels = label_by_layout(&centres);
            labels.into_iter().zip(q).collect()
        };
        if pick.is_empty() {
            return Err(Error::Labelling {
                frame: index,
                found: quads.len(),
                needed: 5,
            });
        }
        let mut tracks: Vec<Track> = pick
            .into_iter()
            .map(|(finger, q)| Track {
                finger,
                corners: q.corners_px,
                velocity: Vector2::zeros(),
                rotation: None,
                previous_rotation: None,
                side: q.mean_side(),
                lost: 0,
                descriptors: self.descriptors(img, &q.corners_px, q.mean_side()),
            })
            .collect();
        tracks.sort_by_key(|t| t.finger);
        self.tracks = tracks;
        Ok(())
    }

    /// Matches candidates to tracks; returns `(track, quad in tracked corner order, redetected)`.
    fn assign(&mut self, img: &GrayImage, quads: &[Quad]) -> Vec<(usize, Quad, bool)> {
        let mut pairs: Vec<(f64, usize, usize, usize)> = Vec::new();
        // Descriptors of each candidate's corners, computed once, on first use.
        let mut qdesc: Vec<Option<Vec<Descriptor>>> = vec![None; quads.len()];
        for (ti, t) in self.tracks.iter().enumerate() {
            let pred = t.predicted();
            let pc = Track::centre(&pred);
            let gate = if t.lost == 0 {
                (GATE_SIDES * t.side).max(GATE_MIN_PX)
            } else {
                ((REDETECT_SIDES * (1 + t.lost) as f64).min(REDETECT_MAX_SIDES) * t.side)
                    .max(GATE_MIN_PX)
            };
            for (qi, q) in quads.iter().enumerate() {
                let d = (q.centre() - pc).norm();
                if d > gate {
                    continue;
                }
                let size_ratio = q.mean_side() / t.side.max(1e-9);
                if !(0.5..=2.0).contains(&size_ratio) {
                    continue;
                }
                // Corner order: the cyclic shift nearest the prediction.
                let (shift, corner_cost) = (0..4)
                    .map(|k| {
                        let r = q.rotated(k);
                        let c: f64 = (0..4)
                            .map(|i| (r.corners_px[i] - pred[i]).norm_squared())
                            .sum();
                        (k, c)
                    })
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap_or((0, 0.0));
                let mut cost = d / gate + 0.25 * (corner_cost / 4.0).sqrt() / t.side.max(1e-9);
                if let (Some(td), true) = (&t.descriptors, self.opts.use_descriptors) {
                    let qd = qdesc[qi].get_or_insert_with(|| {
                        q.corners_px
                            .iter()
                            .map(|c| describe(img, *c, descriptor_radius(q.mean_side())))
                            .collect()
                    });
                    let dd: f32 = (0..4)
                        .map(|i| td[i].distance(&qd[(i + shift) % 4]))
                        .sum::<f32>()
                        / 4.0;
                    cost += DESCRIPTOR_WEIGHT * f64::from(dd);
                }
                pairs.push((cost, ti, qi, shift));
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut t_used = vec![false; self.tracks.len()];
        let mut q_used = vec![false; quads.len()];
        let mut out = Vec::new();
        for (_, ti, qi, shift) in pairs {
            if t_used[ti] || q_used[qi] {
                continue;
            }
            t_used[ti] = true;
            q_used[qi] = true;
            out.push((ti, quads[qi].rotated(shift), self.tracks[ti].lost > 0));
        }
        for (ti, t) in self.tracks.iter_mut().enumerate() {
            if !t_used[ti] {
                t.lost += 1;
            }
        }
        out.sort_by_key(|a| a.0);
        out
    }

    fn observe(
        &mut self,
        img: &GrayImage,
        index: usize,
        assigned: Vec<(usize, Quad, bool)>,
        candidates: usize,
    ) -> FrameObservation {
        let mut markers = Vec::new();
        for (ti, q, redetected) in assigned {
            let Ok(est) =
                solve_square_px(&self.camera, &q.corners_px, self.side_mm, self.opts.method)
            else {
                self.tracks[ti].lost += 1;
                continue;
            };
            let t = &mut self.tracks[ti];
            // Prior: the last rotation, advanced by the last inter-frame rotation when the
            // marker was seen in both previous frames (constant angular velocity).
            let prior = match (t.rotation, t.previous_rotation, t.lost) {
                (Some(r1), Some(r0), 0) => {
                    crate::pnp::nearest_rotation(&(r1 * r0.transpose() * r1))
                }
                (r, _, _) => r,
            };
            let (cand, by_prior) = match &prior {
                Some(prior) => est.choose_with_prior(prior),
                None => (est.best, false),
            };
            let quality = if cand.reprojection_px > self.opts.max_reprojection_px {
                Quality::HighError
            } else if est.is_ambiguous() && t.rotation.is_none() {
                Quality::Ambiguous
            } else {
                Quality::Good
            };
            let old_c = Track::centre(&t.corners);
            let new_c = Track::centre(&q.corners_px);
            t.velocity = if t.lost == 0 && t.rotation.is_some() {
                new_c - old_c
            } else {
                Vector2::zeros()
            };
            t.corners = q.corners_px;
            t.side = q.mean_side();
            t.previous_rotation = if t.lost == 0 { t.rotation } else { None };
            t.lost = 0;
            t.rotation = Some(cand.rotation);
            markers.push(MarkerObservation {
                finger: t.finger,
                corners_px: q.corners_px,
                camera_from_marker: cand.camera_from_marker(),
                reprojection_px: cand.reprojection_px,
                ambiguity: est.ambiguity(),
                chosen_by_prior: by_prior,
                quality,
                redetected,
            });
        }
        // Descriptors refreshed from this frame for matched tracks.
        if self.opts.use_descriptors {
            for m in &markers {
                if let Some(t) = self.tracks.iter_mut().find(|t| t.finger == m.finger) {
                    let side = t.side;
                    t.descriptors = Some(
                        m.corners_px
                            .iter()
                            .map(|c| describe(img, *c, descriptor_radius(side)))
                            .collect(),
                    );
                }
            }
        }
        markers.sort_by_key(|m| m.finger);
        FrameObservation {
            index,
            markers,
            candidates,
        }
    }
}

#[cfg(test)]
mod tests;
