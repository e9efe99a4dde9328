//! Tracking markers through a sequence (thesis §3.5.4): identities kept by constant-velocity
//! prediction of each corner and a minimum-cost assignment ([`assign`], Hungarian method)
//! over gated pairs, with DAISY-style descriptors at the corners ([`descriptor`]) in the
//! matching cost; only regions of interest around the predictions are searched while every
//! marker is tracked, the whole frame when one is lost (re-detection with a growing gate);
//! fingers labelled from the first frame's layout ([`label_by_layout`]) or a labelling file
//! ([`FingerLabels`]); the two planar pose minima are followed as two branches through the
//! frames and the one with the lower accumulated reprojection error is reported
//! ([`BRANCH_DECAY`], [`BRANCH_MERGE_RAD`]).
//!
//! # Labelling file
//!
//! JSON, the approximate pixel position `[u, v]` of each finger's nail in the first frame
//! that shows them all, any subset of the five names (at least one), no other keys:
//!
//! ```json
//! {"thumb": [310, 620], "index": [420, 300], "middle": [610, 250],
//!  "third": [790, 290], "fourth": [930, 410]}
//! ```
//!
//! Each named finger takes the detected marker nearest its position (a joint assignment:
//! no marker twice); only the named fingers are tracked. Tracking starts at the first frame
//! with at least as many markers as names.

pub mod assign;
pub mod descriptor;

use std::path::Path;

use handsynth_dualquat::DualQuat;
use nalgebra::{Matrix3, Point2, Vector2};

use crate::error::{Error, Result};
use crate::marker::contour::{detect_in_region, Region};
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
    /// Low reprojection error, one clear pose minimum (or one chosen by the sequence's
    /// evidence).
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
    /// True when the sequence's evidence (see the tracker's branch choice, [`BRANCH_DECAY`])
    /// chose the minimum with the higher error in this frame.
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
    /// Candidates the detector found in the area searched (the regions of interest around
    /// the tracks, or the whole frame), matched or not.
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
/// Largest RMS difference of a candidate's outline from the predicted outline, both centred
/// (in-plane turn, scale change, foreshortening), in marker sides: about 25° of in-plane
/// turn between frames.
pub const SHAPE_GATE_SIDES: f64 = 0.35;
/// Weight of that outline difference (in sides) in the matching cost.
pub const SHAPE_WEIGHT: f64 = 1.0;
/// Per-frame decay of each planar pose branch's summed squared reprojection error
/// (the tracker's choice between the two minima): evidence of about the last 20 frames.
pub const BRANCH_DECAY: f64 = 0.95;
/// Below this angle between the two planar minima they count as one (the marker faces the
/// camera) and the branch evidence restarts, rad.
pub const BRANCH_MERGE_RAD: f64 = 0.15;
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

/// Smallest ratio of the angular gap at the open end of the fingers' arc to the next largest
/// gap for [`label_by_layout`] to accept a layout.
pub const LAYOUT_MIN_GAP_RATIO: f64 = 1.2;
/// Smallest ratio of the thumb's spacing to its neighbour over the fourth finger's spacing to
/// its neighbour (the thumb sits apart from the other four) for [`label_by_layout`].
pub const LAYOUT_MIN_END_RATIO: f64 = 1.25;

/// Labels five marker centres from a hand's layout, for any in-image rotation and either
/// hand: the nails lie on an open arc around their centroid, so sorted by angle about the
/// centroid they run thumb, index, middle, third, fourth (or back); the open end is the
/// largest angular gap; of its two ends the thumb is the one farther from its neighbour
/// along the arc. Returns index `i`'s finger, or why the layout is undecidable (no clear
/// open end, or the two ends equally spaced): then a labelling file is needed.
pub fn label_by_layout(centres: &[Point2<f64>; 5]) -> std::result::Result<[Finger; 5], String> {
    let m = centres.iter().map(|p| p.coords).sum::<Vector2<f64>>() / 5.0;
    let mut order: Vec<(usize, f64)> = centres
        .iter()
        .enumerate()
        .map(|(i, p)| (i, (p.y - m.y).atan2(p.x - m.x)))
        .collect();
    if order.iter().any(|(_, a)| !a.is_finite()) {
        return Err("marker centres are not finite".into());
    }
    order.sort_by(|a, b| a.1.total_cmp(&b.1));
    // gap[k]: angle from order[k] to order[k + 1] (cyclically).
    let gaps: Vec<f64> = (0..5)
        .map(|k| {
            let g = order[(k + 1) % 5].1 - order[k].1;
            if k == 4 {
                g + std::f64::consts::TAU
            } else {
                g
            }
        })
        .collect();
    let mut sorted = gaps.clone();
    sorted.sort_by(|a, b| b.total_cmp(a));
    if sorted[0] < LAYOUT_MIN_GAP_RATIO * sorted[1] {
        return Err(format!(
            "no clear gap between thumb and fourth finger around the markers' centroid \
             (largest angular gaps {:.0} and {:.0} deg)",
            sorted[0].to_degrees(),
            sorted[1].to_degrees()
        ));
    }
    let open = (0..5).find(|&k| gaps[k] == sorted[0]).unwrap_or(0);
    // The arc, from the marker after the open gap round to the one before it.
    let arc: Vec<usize> = (1..=5).map(|k| order[(open + k) % 5].0).collect();
    let d = |a: usize, b: usize| (centres[a] - centres[b]).norm();
    let (start_gap, end_gap) = (d(arc[0], arc[1]), d(arc[4], arc[3]));
    let ratio = start_gap.max(end_gap) / start_gap.min(end_gap).max(1e-12);
    if ratio < LAYOUT_MIN_END_RATIO {
        return Err(format!(
            "cannot tell the thumb from the fourth finger: the two ends of the row are spaced \
             {start_gap:.0} and {end_gap:.0} px from their neighbours"
        ));
    }
    let arc: Vec<usize> = if start_gap >= end_gap {
        arc
    } else {
        arc.into_iter().rev().collect()
    };
    let mut out = [Finger::Thumb; 5];
    for (k, &i) in arc.iter().enumerate() {
        out[i] = Finger::ALL[k];
    }
    Ok(out)
}

struct Track {
    finger: Finger,
    corners: [Point2<f64>; 4],
    /// The corners one frame before `corners` (for constant-velocity prediction), when the
    /// marker was seen in both frames.
    previous_corners: Option<[Point2<f64>; 4]>,
    rotation: Option<Matrix3<f64>>,
    /// The two planar pose branches followed through the frames: each minimum's last
    /// rotation and its decayed sum of squared reprojection errors (px²).
    branches: Option<[(Matrix3<f64>, f64); 2]>,
    side: f64,
    lost: usize,
    descriptors: Option<Vec<Descriptor>>,
}

impl Track {
    /// Each corner advanced by its own last displacement (constant velocity: follows image
    /// translation, in-plane turns and scale changes); the last corners when the marker was
    /// lost.
    fn predicted(&self) -> [Point2<f64>; 4] {
        match (self.lost, self.previous_corners) {
            (0, Some(p)) => std::array::from_fn(|i| self.corners[i] + (self.corners[i] - p[i])),
            _ => self.corners,
        }
    }
    fn centre(c: &[Point2<f64>; 4]) -> Point2<f64> {
        Point2::from(c.iter().map(|p| p.coords).sum::<Vector2<f64>>() / 4.0)
    }
    /// Chooses between the two planar pose minima (thesis §3.5.5) by evidence accumulated
    /// over the sequence: each frame's two minima continue the two branches whose normals
    /// they are nearest, each branch sums its squared reprojection errors (decayed by
    /// [`BRANCH_DECAY`] per frame), and the branch with the lower sum gives the pose. One
    /// frame's lower error does not decide alone (under noise it is the wrong minimum in a
    /// sizeable fraction of frames), nor does the first frame's choice persist (following
    /// the minimum nearest the previous pose would hold a wrong start for ever). Returns the
    /// candidate and whether it is not the frame's lower-error one.
    fn choose_minimum(
        &mut self,
        est: &crate::pnp::PoseEstimate,
    ) -> (crate::pnp::PoseCandidate, bool) {
        let Some(alt) = est.alternative else {
            self.branches = None;
            return (est.best, false);
        };
        let cands = [est.best, alt];
        let e2 = |c: &crate::pnp::PoseCandidate| c.reprojection_px * c.reprojection_px;
        let fresh = [
            (cands[0].rotation, e2(&cands[0])),
            (cands[1].rotation, e2(&cands[1])),
        ];
        // Where the two minima (nearly) coincide — the marker passing through facing the
        // camera — continuity cannot tell which continues which: start the evidence afresh.
        let merged = est.alternative_angle() < BRANCH_MERGE_RAD;
        let branches = match self.branches.filter(|_| !merged) {
            None => [
                (cands[0].rotation, e2(&cands[0])),
                (cands[1].rotation, e2(&cands[1])),
            ],
            Some(b) => {
                // The minima differ by a reflection of the normal about the line of sight;
                // pair by the normals (the in-plane angle is as noisy in both).
                let angle = |a: &Matrix3<f64>, c: &Matrix3<f64>| {
                    a.column(2).dot(&c.column(2)).clamp(-1.0, 1.0).acos()
                };
                let straight =
                    angle(&b[0].0, &cands[0].rotation) + angle(&b[1].0, &cands[1].rotation);
                let crossed =
                    angle(&b[0].0, &cands[1].rotation) + angle(&b[1].0, &cands[0].rotation);
                let (c0, c1) = if straight <= crossed { (0, 1) } else { (1, 0) };
                if (straight - crossed).abs() < 0.5 * est.alternative_angle() {
                    fresh
                } else {
                    [
                        (cands[c0].rotation, BRANCH_DECAY * b[0].1 + e2(&cands[c0])),
                        (cands[c1].rotation, BRANCH_DECAY * b[1].1 + e2(&cands[c1])),
                    ]
                }
            }
        };
        self.branches = Some(branches);
        let k = usize::from(branches[1].1 < branches[0].1);
        // The candidate on the chosen branch.
        let chosen = if cands[0].rotation == branches[k].0 {
            cands[0]
        } else {
            cands[1]
        };
        (chosen, chosen.rotation != est.best.rotation)
    }

    fn gate(&self) -> f64 {
        if self.lost == 0 {
            (GATE_SIDES * self.side).max(GATE_MIN_PX)
        } else {
            ((REDETECT_SIDES * (1 + self.lost) as f64).min(REDETECT_MAX_SIDES) * self.side)
                .max(GATE_MIN_PX)
        }
    }
}

/// A track's match in one frame: track index, the quad in tracked corner order, whether it
/// was a re-detection, and the quad's corner descriptors in that order (when computed).
type Match = (usize, Quad, bool, Option<Vec<Descriptor>>);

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

    /// Candidates in the regions of interest around every track's predicted corners (the
    /// gate plus the threshold window on each side), duplicates from overlapping regions
    /// removed.
    fn detect_near_tracks(&self, img: &GrayImage) -> Vec<Quad> {
        let (w, h) = (img.width(), img.height());
        let half = self
            .opts
            .detector
            .adaptive_half_window_px
            .unwrap_or_else(|| (w.min(h) / 40).clamp(5, 40)) as f64;
        let mut out: Vec<Quad> = Vec::new();
        for t in &self.tracks {
            let pred = t.predicted();
            let margin = t.gate() + 2.0 * half + 4.0;
            let (lo, hi) = pred.iter().fold(
                (
                    Vector2::repeat(f64::INFINITY),
                    Vector2::repeat(f64::NEG_INFINITY),
                ),
                |(lo, hi), p| (lo.inf(&p.coords), hi.sup(&p.coords)),
            );
            let clampi = |v: f64, n: usize| (v.max(0.0) as usize).min(n);
            let region = Region {
                x0: clampi(lo.x - margin, w),
                y0: clampi(lo.y - margin, h),
                x1: clampi(hi.x + margin + 1.0, w),
                y1: clampi(hi.y + margin + 1.0, h),
            };
            for q in detect_in_region(img, Some(&self.camera), &self.opts.detector, region) {
                let dup = out
                    .iter()
                    .any(|o| (o.centre() - q.centre()).norm() < 0.25 * o.mean_side());
                if !dup {
                    out.push(q);
                }
            }
        }
        out
    }

    /// Processes the next frame. Until the fingers are labelled (a frame with at least five
    /// markers, or as many as the labelling file names), frames yield no observations.
    ///
    /// Once tracking, only regions of interest around the predicted markers are searched;
    /// the whole frame is searched when a marker was lost or is not found in its region.
    pub fn process(&mut self, img: &GrayImage) -> Result<FrameObservation> {
        check_size(img, &self.camera)?;
        let index = self.frame;
        self.frame += 1;
        if self.tracks.is_empty() {
            let quads = detect_quads(img, Some(&self.camera), &self.opts.detector);
            let candidates = quads.len();
            self.initialise(img, &quads, index)?;
            if self.tracks.is_empty() {
                return Ok(FrameObservation {
                    index,
                    markers: Vec::new(),
                    candidates,
                });
            }
            let assigned: Vec<Match> = self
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
                        t.descriptors.clone(),
                    )
                })
                .collect();
            return Ok(self.observe(index, assigned, candidates));
        }
        let mut matched = None;
        if self.tracks.iter().all(|t| t.lost == 0) {
            let quads = self.detect_near_tracks(img);
            let a = self.assign(img, &quads);
            if a.len() == self.tracks.len() {
                matched = Some((a, quads.len()));
            }
        }
        let (assigned, candidates) = match matched {
            Some(m) => m,
            None => {
                let quads = detect_quads(img, Some(&self.camera), &self.opts.detector);
                (self.assign(img, &quads), quads.len())
            }
        };
        for (ti, t) in self.tracks.iter_mut().enumerate() {
            if !assigned.iter().any(|a| a.0 == ti) {
                t.lost += 1;
                t.previous_corners = None;
            }
        }
        Ok(self.observe(index, assigned, candidates))
    }

    fn initialise(&mut self, img: &GrayImage, quads: &[Quad], index: usize) -> Result<()> {
        let pick: Vec<(Finger, Quad)> = if let Some(labels) = &self.labels {
            let entries = labels.entries();
            if quads.len() < entries.len() {
                return Ok(());
            }
            // Each named finger gets the nearest candidate, jointly (no candidate twice).
            let got = assign::assign(entries.len(), quads.len(), |r, c| {
                Some((quads[c].centre() - entries[r].1).norm())
            });
            entries
                .iter()
                .zip(got)
                .filter_map(|((f, _), c)| c.map(|c| (*f, quads[c])))
                .collect()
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
            let labels = label_by_layout(&centres).map_err(|reason| Error::Layout {
                frame: index,
                reason,
            })?;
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
                previous_corners: None,
                rotation: None,
                branches: None,
                side: q.mean_side(),
                lost: 0,
                descriptors: self.descriptors(img, &q.corners_px, q.mean_side()),
            })
            .collect();
        tracks.sort_by_key(|t| t.finger);
        self.tracks = tracks;
        Ok(())
    }

    /// Matches candidates to tracks by a minimum-cost assignment over the gated pairs
    /// (position against the constant-velocity prediction, shape, corner distances,
    /// descriptor distances), so that two neighbouring markers cannot both claim one
    /// candidate or swap by a greedy choice. Tracks left unmatched (lost, or moved beyond
    /// their gate before they had a velocity) get a second chance: predicted by the mean
    /// displacement of this frame's matched markers (the hand moves as a whole), with the
    /// wider re-detection gate, against the candidates still free.
    fn assign(&self, img: &GrayImage, quads: &[Quad]) -> Vec<Match> {
        let nq = quads.len();
        let mut qdesc: Vec<Option<Vec<Descriptor>>> = vec![None; nq];
        let all: Vec<(usize, [Point2<f64>; 4], f64)> = self
            .tracks
            .iter()
            .enumerate()
            .map(|(ti, t)| (ti, t.predicted(), t.gate()))
            .collect();
        let mut out = self.assign_stage(img, quads, &all, &vec![false; nq], &mut qdesc);
        let unmatched: Vec<usize> = (0..self.tracks.len())
            .filter(|ti| !out.iter().any(|m| m.0 == *ti))
            .collect();
        if unmatched.is_empty() || out.is_empty() {
            return out;
        }
        let disp = out
            .iter()
            .map(|m| Track::centre(&m.1.corners_px) - Track::centre(&self.tracks[m.0].corners))
            .sum::<Vector2<f64>>()
            / out.len() as f64;
        let second: Vec<(usize, [Point2<f64>; 4], f64)> = unmatched
            .iter()
            .map(|&ti| {
                let t = &self.tracks[ti];
                let gate = ((REDETECT_SIDES * (2 + t.lost) as f64).min(REDETECT_MAX_SIDES)
                    * t.side)
                    .max(GATE_MIN_PX);
                (ti, t.corners.map(|c| c + disp), gate)
            })
            .collect();
        let mut used = vec![false; nq];
        for m in &out {
            if let Some(qi) = quads.iter().position(|q| {
                q.corners_px
                    .iter()
                    .any(|c| (c - m.1.corners_px[0]).norm() < 1e-9)
            }) {
                used[qi] = true;
            }
        }
        out.extend(self.assign_stage(img, quads, &second, &used, &mut qdesc));
        out.sort_by_key(|m| m.0);
        out
    }

    /// One minimum-cost assignment of `tracks` (index, predicted corners, gate) to the
    /// candidates not `used`.
    fn assign_stage(
        &self,
        img: &GrayImage,
        quads: &[Quad],
        tracks: &[(usize, [Point2<f64>; 4], f64)],
        used: &[bool],
        qdesc: &mut [Option<Vec<Descriptor>>],
    ) -> Vec<Match> {
        let nq = quads.len();
        let mut cost: Vec<Option<(f64, usize)>> = vec![None; tracks.len() * nq];
        for (r, (ti, pred, gate)) in tracks.iter().enumerate() {
            let t = &self.tracks[*ti];
            let pc = Track::centre(pred);
            let side = t.side.max(1e-9);
            for (qi, q) in quads.iter().enumerate() {
                if used[qi] {
                    continue;
                }
                let qc = q.centre();
                let d = (qc - pc).norm();
                if d > *gate {
                    continue;
                }
                let size_ratio = q.mean_side() / side;
                if !(0.5..=2.0).contains(&size_ratio) {
                    continue;
                }
                // Corner order: the cyclic shift whose outline, centred, best matches the
                // predicted outline, centred (translation-free: in-plane turn, scale and
                // foreshortening only).
                let (shift, shape2) = (0..4)
                    .map(|k| {
                        let r = q.rotated(k);
                        let c: f64 = (0..4)
                            .map(|i| ((r.corners_px[i] - qc) - (pred[i] - pc)).norm_squared())
                            .sum();
                        (k, c)
                    })
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap_or((0, 0.0));
                let shape = (shape2 / 4.0).sqrt() / side;
                if shape > SHAPE_GATE_SIDES {
                    continue;
                }
                let mut c = d / gate + SHAPE_WEIGHT * shape;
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
                    c += DESCRIPTOR_WEIGHT * f64::from(dd);
                }
                cost[r * nq + qi] = Some((c, shift));
            }
        }
        let got = assign::assign(tracks.len(), nq, |r, c| cost[r * nq + c].map(|x| x.0));
        let mut out = Vec::new();
        for (r, qi) in got.into_iter().enumerate() {
            let Some(qi) = qi else { continue };
            let ti = tracks[r].0;
            let shift = cost[r * nq + qi].map_or(0, |x| x.1);
            let desc = qdesc[qi]
                .as_ref()
                .map(|d| (0..4).map(|i| d[(i + shift) % 4].clone()).collect());
            out.push((ti, quads[qi].rotated(shift), self.tracks[ti].lost > 0, desc));
        }
        out
    }

    fn observe(
        &mut self,
        index: usize,
        assigned: Vec<Match>,
        candidates: usize,
    ) -> FrameObservation {
        let mut markers = Vec::new();
        for (ti, q, redetected, desc) in assigned {
            let Ok(est) =
                solve_square_px(&self.camera, &q.corners_px, self.side_mm, self.opts.method)
            else {
                self.tracks[ti].lost += 1;
                self.tracks[ti].previous_corners = None;
                continue;
            };
            let t = &mut self.tracks[ti];
            let (cand, by_prior) = t.choose_minimum(&est);
            let quality = if cand.reprojection_px > self.opts.max_reprojection_px {
                Quality::HighError
            } else if est.is_ambiguous() && t.rotation.is_none() {
                Quality::Ambiguous
            } else {
                Quality::Good
            };
            t.previous_corners = (t.lost == 0 && t.rotation.is_some()).then_some(t.corners);
            t.corners = q.corners_px;
            t.side = q.mean_side();
            t.lost = 0;
            t.rotation = Some(cand.rotation);
            // Descriptors refreshed from this frame (computed during matching).
            if desc.is_some() {
                t.descriptors = desc;
            }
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
