//! One marker's track: its identity, the constant-velocity prediction of its corners, its
//! matching gate, and the choice between the two planar pose minima followed as branches.

use nalgebra::{Matrix3, Point2};

use super::descriptor::Descriptor;
use super::{
    Finger, BRANCH_DECAY, BRANCH_MERGE_RAD, GATE_MIN_PX, GATE_SIDES, REDETECT_MAX_SIDES,
    REDETECT_SIDES,
};

pub(super) struct Track {
    pub(super) finger: Finger,
    pub(super) corners: [Point2<f64>; 4],
    /// The corners one frame before `corners` (for constant-velocity prediction), when the
    /// marker was seen in both frames.
    pub(super) previous_corners: Option<[Point2<f64>; 4]>,
    pub(super) rotation: Option<Matrix3<f64>>,
    /// The two planar pose branches followed through the frames: each minimum's last
    /// rotation and its decayed sum of squared reprojection errors (px²).
    pub(super) branches: Option<[(Matrix3<f64>, f64); 2]>,
    pub(super) side: f64,
    pub(super) lost: usize,
    pub(super) descriptors: Option<Vec<Descriptor>>,
}

impl Track {
    /// Each corner advanced by its own last displacement (constant velocity: follows image
    /// translation, in-plane turns and scale changes); the last corners when the marker was
    /// lost.
    pub(super) fn predicted(&self) -> [Point2<f64>; 4] {
        match (self.lost, self.previous_corners) {
            (0, Some(p)) => std::array::from_fn(|i| self.corners[i] + (self.corners[i] - p[i])),
            _ => self.corners,
        }
    }
    pub(super) fn centre(c: &[Point2<f64>; 4]) -> Point2<f64> {
        crate::marker::corner_centre(c)
    }
    /// Chooses between the two planar pose minima (thesis §3.5.5) by evidence accumulated
    /// over the sequence: each frame's two minima continue the two branches whose normals
    /// they are nearest, each branch sums its squared reprojection errors (decayed by
    /// [`BRANCH_DECAY`] per frame), and the branch with the lower sum gives the pose. One
    /// frame's lower error does not decide alone (under noise it is the wrong minimum in a
    /// sizeable fraction of frames), nor does the first frame's choice persist (following
    /// the minimum nearest the previous pose would hold a wrong start for ever). Returns the
    /// candidate and whether it is not the frame's lower-error one.
    pub(super) fn choose_minimum(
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

    pub(super) fn gate(&self) -> f64 {
        if self.lost == 0 {
            (GATE_SIDES * self.side).max(GATE_MIN_PX)
        } else {
            ((REDETECT_SIDES * (1 + self.lost) as f64).min(REDETECT_MAX_SIDES) * self.side)
                .max(GATE_MIN_PX)
        }
    }
}
