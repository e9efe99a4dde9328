//! Matching candidates to tracks: the regions of interest searched around the predictions,
//! and the gated minimum-cost assignment (position, outline, corner descriptors) with a
//! second, wider-gated stage for tracks left unmatched.

use nalgebra::{Point2, Vector2};

use super::assign;
use super::descriptor::{describe, Descriptor};
use super::state::Track;
use super::tracker::{Match, Tracker};
use super::{
    descriptor_radius, DESCRIPTOR_WEIGHT, GATE_MIN_PX, REDETECT_MAX_SIDES, REDETECT_SIDES,
    SHAPE_GATE_SIDES, SHAPE_WEIGHT,
};
use crate::marker::contour::{detect_in_region, Region};
use crate::marker::Quad;
use crate::GrayImage;

impl Tracker {
    /// Candidates in the regions of interest around every track's predicted corners (the
    /// gate plus the threshold window on each side), duplicates from overlapping regions
    /// removed.
    pub(super) fn detect_near_tracks(&self, img: &GrayImage) -> Vec<Quad> {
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

    /// Matches candidates to tracks by a minimum-cost assignment over the gated pairs
    /// (position against the constant-velocity prediction, shape, corner distances,
    /// descriptor distances), so that two neighbouring markers cannot both claim one
    /// candidate or swap by a greedy choice. Tracks left unmatched (lost, or moved beyond
    /// their gate before they had a velocity) get a second chance: predicted by the mean
    /// displacement of this frame's matched markers (the hand moves as a whole), with the
    /// wider re-detection gate, against the candidates still free.
    pub(super) fn assign(&self, img: &GrayImage, quads: &[Quad]) -> Vec<Match> {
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
}
