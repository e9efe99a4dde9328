//! Tracking markers through a sequence (thesis §3.5.4): identities kept by constant-velocity
//! prediction of each corner and a minimum-cost assignment ([`assign`], Hungarian method)
//! over gated pairs, with DAISY-style descriptors at the corners ([`descriptor`]) in the
//! matching cost; only regions of interest around the predictions are searched while every
//! marker is tracked, the whole frame when one is lost (re-detection with a growing gate);
//! fingers labelled from the first frame's layout ([`label_by_layout`]) or a labelling file
//! ([`FingerLabels`]); the two planar pose minima are followed as two branches through the
//! frames and the one with the lower accumulated reprojection error is reported
//! ([`BRANCH_DECAY`], [`BRANCH_MERGE_RAD`]). The identity guard ([`guard`]) puts a track in
//! doubt where it may hold another finger's marker (a marker lost next to another, a match
//! far from its prediction) and reports its observations as [`Quality::IdentityDoubtful`]
//! until the hand's layout settles it ([`Tracker::repairs`] lists the identities it changed).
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
//! no marker twice) if it lies within two of its sides ([`LABEL_REACH_SIDES`]); a
//! finger without one starts as lost at its position (found again later nearby, or in doubt
//! until the layout settles it, see [`guard`]). Only the named fingers are tracked.
//! Tracking starts at the first frame with at least as many markers as names and one of them
//! near its position.

pub mod assign;
pub mod descriptor;
pub mod guard;
mod labels;
mod matching;
mod state;
mod task;
mod tracker;

use handsynth_dualquat::DualQuat;
use nalgebra::Point2;

use crate::marker::DetectorOptions;
use crate::pnp::PoseMethod;

/// What [`Tracker::repairs`] returns; the guard's thresholds are in [`guard`], with the
/// rules they belong to.
pub use guard::Repair;
pub use labels::{label_by_layout, FingerLabels, LAYOUT_MIN_END_RATIO, LAYOUT_MIN_GAP_RATIO};
pub use task::{pooled_corner_sigma, task_from_frames, MIN_CORNER_SIGMA_PX};
pub use tracker::{Tracker, LABEL_REACH_SIDES};

/// The five fingers: the kinematic model's own type (its `ALL` is the task's branch order,
/// index to thumb), so a tracked finger is the model's branch without a name table between.
pub use handsynth_kinematics::hand::Finger;

/// The nails' order across the back of a hand in an image, from the thumb to the little
/// finger: the order [`label_by_layout`] assigns along the arc of the five markers.
pub const LAYOUT_ORDER: [Finger; 5] = [
    Finger::Thumb,
    Finger::Index,
    Finger::Middle,
    Finger::Third,
    Finger::Fourth,
];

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
    /// The marker may be another finger's: the track lost its own marker next to another
    /// track's, or the hand's layout contradicts it, and the layout has not settled it yet
    /// (see [`guard`]).
    IdentityDoubtful,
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

impl MarkerObservation {
    /// The centre of its corners, px.
    pub fn centre_px(&self) -> Point2<f64> {
        crate::marker::corner_centre(&self.corners_px)
    }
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
    /// Put identities in doubt and settle them by the hand's layout ([`guard`]); off, every
    /// match is trusted (the tracker without its guard, for comparison).
    pub guard_identities: bool,
}

impl Default for TrackOptions {
    fn default() -> Self {
        Self {
            detector: DetectorOptions::default(),
            method: PoseMethod::Ippe,
            max_reprojection_px: 1.0,
            use_descriptors: true,
            guard_identities: true,
        }
    }
}

#[cfg(test)]
mod tests;
