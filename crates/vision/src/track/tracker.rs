//! The tracker: initialisation from the first labelled frame, the per-frame loop, and pose
//! estimation of the matched markers.

use nalgebra::Point2;

use super::assign;
use super::descriptor::{describe, Descriptor};
use super::guard::{Guard, Repair};
use super::state::Track;
use super::{
    descriptor_radius, label_by_layout, Finger, FingerLabels, FrameObservation, MarkerObservation,
    Quality, TrackOptions,
};
use crate::error::{Error, Result};
use crate::marker::{check_size, detect_quads, Quad};
use crate::pnp::solve_square_px;
use crate::{Camera, GrayImage};

/// A labelling file's finger takes a candidate only this close to its position, in the
/// candidate's sides; without one it starts as lost at its position.
pub const LABEL_REACH_SIDES: f64 = 2.0;

/// A track's match in one frame: track index, the quad in tracked corner order, whether it
/// was a re-detection, and the quad's corner descriptors in that order (when computed).
pub(super) type Match = (usize, Quad, bool, Option<Vec<Descriptor>>);

/// The tracker: feed frames in order with [`Tracker::process`].
pub struct Tracker {
    pub(super) camera: Camera,
    pub(super) side_mm: f64,
    pub(super) opts: TrackOptions,
    pub(super) labels: Option<FingerLabels>,
    pub(super) tracks: Vec<Track>,
    pub(super) frame: usize,
    pub(super) guard: Guard,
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
            guard: Guard::default(),
        })
    }

    /// Labels fingers from `labels` instead of the layout.
    pub fn with_labels(mut self, labels: FingerLabels) -> Self {
        self.labels = Some(labels);
        self
    }

    /// The identity repairs the hand's layout made so far (see [`super::guard`]).
    pub fn repairs(&self) -> &[Repair] {
        &self.guard.repairs
    }

    /// True once the fingers have been labelled.
    pub fn is_initialised(&self) -> bool {
        !self.tracks.is_empty()
    }

    pub(super) fn descriptors(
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
                .filter(|(_, t)| t.lost == 0)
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
        if self.opts.guard_identities {
            self.guard.doubt_matches(&mut self.tracks, &assigned);
        }
        for (ti, t) in self.tracks.iter_mut().enumerate() {
            if !assigned.iter().any(|a| a.0 == ti) {
                t.lost += 1;
                t.previous_corners = None;
            }
        }
        Ok(self.observe(index, assigned, candidates))
    }

    fn initialise(&mut self, img: &GrayImage, quads: &[Quad], index: usize) -> Result<()> {
        let pick: Vec<(Finger, Quad, bool)> = if let Some(labels) = &self.labels {
            let entries = labels.entries();
            if quads.len() < entries.len() {
                return Ok(());
            }
            // Each named finger gets the nearest candidate, jointly (no candidate twice; the
            // costs scaled below the cost of leaving a finger out, so every one is matched).
            let got = assign::assign(entries.len(), quads.len(), |r, c| {
                Some((quads[c].centre() - entries[r].1).norm() * 1e-6)
            });
            let picked: Vec<(Finger, Point2<f64>, Option<Quad>)> = entries
                .iter()
                .zip(got)
                .map(|((f, p), c)| {
                    let near = c
                        .map(|c| quads[c])
                        .filter(|q| (q.centre() - p).norm() <= LABEL_REACH_SIDES * q.mean_side());
                    (*f, *p, near)
                })
                .collect();
            let mut sides: Vec<f64> = picked
                .iter()
                .filter_map(|x| x.2.map(|q| q.mean_side()))
                .collect();
            if sides.is_empty() {
                return Ok(());
            }
            sides.sort_by(f64::total_cmp);
            let side = sides[sides.len() / 2];
            // A finger with no candidate near its position: tracked from there as lost (found
            // again within the re-detection gate; farther than a side, in doubt).
            picked
                .into_iter()
                .map(|(f, p, q)| match q {
                    Some(q) => (f, q, true),
                    None => {
                        let h = 0.5 * side;
                        let corners = [(-h, -h), (h, -h), (h, h), (-h, h)]
                            .map(|(dx, dy)| Point2::new(p.x + dx, p.y + dy));
                        (
                            f,
                            Quad {
                                corners_px: corners,
                                contrast: 0.0,
                            },
                            false,
                        )
                    }
                })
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
            labels
                .into_iter()
                .zip(q)
                .map(|(f, q)| (f, q, true))
                .collect()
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
            .map(|(finger, q, found)| Track {
                finger,
                corners: q.corners_px,
                previous_corners: None,
                rotation: None,
                branches: None,
                side: q.mean_side(),
                lost: usize::from(!found),
                descriptors: found
                    .then(|| self.descriptors(img, &q.corners_px, q.mean_side()))
                    .flatten(),
            })
            .collect();
        tracks.sort_by_key(|t| t.finger);
        self.tracks = tracks;
        Ok(())
    }

    fn observe(
        &mut self,
        index: usize,
        assigned: Vec<Match>,
        candidates: usize,
    ) -> FrameObservation {
        let mut centres = vec![None; self.tracks.len()];
        for m in &assigned {
            centres[m.0] = Some(m.1.centre());
        }
        let mut assigned = assigned;
        if self.opts.guard_identities {
            for ti in self.guard.check_layout(index, &mut self.tracks, &centres) {
                // The track's corner order and pose history may be another marker's: turn its
                // corners to continue its finger's last trusted direction, start afresh.
                let t = &mut self.tracks[ti];
                t.previous_corners = None;
                t.rotation = None;
                t.branches = None;
                if let Some(m) = assigned.iter_mut().find(|m| m.0 == ti) {
                    let k = self.guard.corner_shift(t.finger, &m.1.corners_px);
                    m.1 = m.1.rotated(k);
                    if let Some(d) = &mut m.3 {
                        d.rotate_left(k);
                    }
                }
            }
        }
        let mut markers = Vec::new();
        for (ti, q, redetected, desc) in assigned {
            let Ok(est) =
                solve_square_px(&self.camera, &q.corners_px, self.side_mm, self.opts.method)
            else {
                self.tracks[ti].lost += 1;
                self.tracks[ti].previous_corners = None;
                continue;
            };
            let doubtful = self.guard.is_doubtful(ti);
            let t = &mut self.tracks[ti];
            let (cand, by_prior) = t.choose_minimum(&est);
            let quality = if doubtful {
                Quality::IdentityDoubtful
            } else if cand.reprojection_px > self.opts.max_reprojection_px {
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
        if self.opts.guard_identities {
            let mut corners = vec![None; self.tracks.len()];
            for (ti, t) in self.tracks.iter().enumerate() {
                if t.lost == 0 && markers.iter().any(|m| m.finger == t.finger) {
                    corners[ti] = Some(t.corners);
                }
            }
            self.guard.remember_directions(&self.tracks, &corners);
        }
        markers.sort_by_key(|m| m.finger);
        FrameObservation {
            index,
            markers,
            candidates,
        }
    }
}
