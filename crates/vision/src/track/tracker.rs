//! The tracker: initialisation from the first labelled frame, the per-frame loop, and pose
//! estimation of the matched markers.

use nalgebra::Point2;

use super::assign;
use super::descriptor::{describe, Descriptor};
use super::state::Track;
use super::{
    descriptor_radius, label_by_layout, Finger, FingerLabels, FrameObservation, MarkerObservation,
    Quality, TrackOptions,
};
use crate::error::{Error, Result};
use crate::marker::{check_size, detect_quads, Quad};
use crate::pnp::solve_square_px;
use crate::{Camera, GrayImage};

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
