//! The identity guard: which tracks' identities are in doubt after a frame's assignment, and
//! the hand's layout that confirms or repairs them.
//!
//! A swap happens where a track loses its own marker (hidden behind a finger, turned away,
//! its quad broken up) while another marker is near its prediction: the assignment then
//! hands it the other marker, and nothing in the next frames tells the difference. So an
//! identity is put in doubt whenever a match could as well belong to a track left without
//! one ([`DOUBT_MARGIN_SIDES`], [`REDETECT_DOUBT_MARGIN_SIDES`]), and whenever a track is
//! matched farther from its prediction than [`MATCH_TRUST_SIDES`] ([`REDETECT_TRUST_SIDES`]
//! for a re-detection): the tracks whose markers may have
//! been exchanged form a *doubt group* (the matched track and the tracks left without a
//! marker), whose members' true fingers are a permutation of the fingers they claim. Their
//! observations are reported as [`Quality::IdentityDoubtful`] (flagged, left out of the task)
//! until the hand's layout settles the group, for [`LAYOUT_CONFIRM_FRAMES`] frames in a row:
//!
//! - *the full layout*: all five tracks seen, the nails' order along the arc of the hand
//!   ([`label_by_layout`]'s arc, read in the direction the trusted tracks give) labels every
//!   marker and agrees with every trusted track;
//! - *the anchors*: every member of the group seen with trusted tracks (anchors), three
//!   markers at least, and of the permutations of the group's fingers exactly one that the
//!   layout does not contradict, and supports: of two markers, the one whose finger is nearer
//!   a third marker's finger along the hand must be nearer it in the image (contradicted when
//!   it is farther, supported when it is nearer by at least [`ANCHOR_MARGIN_SIDES`]), over
//!   every triple with a group member in it. A neighbour swap between middle and third, say,
//!   is settled by the index or the fourth finger once the two markers are apart; a lone
//!   re-detection by two anchors it sits between as its finger should.
//!
//! The group's tracks then take the fingers found (a [`Repair`] where they differ) and are
//! trusted again. A layout that contradicts trusted tracks says nothing: the nails' order
//! around the arc is not always the fingers' (a finger tucked under its neighbour, the thumb
//! across the palm), and trusted labels from a labelling file outrank it. With fewer than
//! five fingers tracked a track matched far from its prediction may hold an untracked
//! finger's marker: its group is never settled.
//!
//! [`Quality::IdentityDoubtful`]: super::Quality::IdentityDoubtful

use nalgebra::Point2;

use super::labels::layout_arc;
use super::state::Track;
use super::tracker::Match;
use super::{label_by_layout, Finger, LAYOUT_ORDER};

/// A match (track `t`, candidate `q`) is put in doubt when a track `u` left without a
/// candidate predicted `q` nearly as well: `|q − pred_u| < |q − pred_t| +` this many of
/// `t`'s marker sides (and `q` within [`DOUBT_REACH_SIDES`] of `pred_u`).
pub const DOUBT_MARGIN_SIDES: f64 = 0.5;
/// How far from an unmatched track's prediction a candidate can still be its marker, in that
/// track's marker sides.
pub const DOUBT_REACH_SIDES: f64 = 3.0;
/// A match is trusted only this close to the track's prediction, in its marker sides:
/// farther (the wider second stage of the assignment), nothing but the layout can say it is
/// the same nail.
pub const MATCH_TRUST_SIDES: f64 = 1.0;
/// The same for a track found again after it was lost (its prediction is where it was last
/// seen, without a velocity): neighbouring nails lie about a side apart and move up to a
/// side or more per frame.
pub const REDETECT_TRUST_SIDES: f64 = 0.5;
/// [`DOUBT_MARGIN_SIDES`] for a track found again after it was lost.
pub const REDETECT_DOUBT_MARGIN_SIDES: f64 = 1.5;
/// An anchor supports one of two group members when it is nearer that one by at least this
/// many marker sides.
pub const ANCHOR_MARGIN_SIDES: f64 = 0.5;
/// Frames in a row in which a clear layout must agree before it settles doubtful identities
/// (or puts trusted ones in doubt).
pub const LAYOUT_CONFIRM_FRAMES: usize = 3;

/// A change of identity the layout made: from `frame` on, the track that was `from` is `to`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Repair {
    /// The frame (0-based).
    pub frame: usize,
    /// The finger the track claimed before.
    pub from: Finger,
    /// The finger the layout gave it.
    pub to: Finger,
}

/// The guard's state across frames.
#[derive(Clone, Debug, Default)]
pub(super) struct Guard {
    /// Each track's doubt group, by track index.
    group: Vec<Option<usize>>,
    /// Per group id: whether it can be settled (no untracked finger's marker involved).
    settleable: Vec<bool>,
    /// The last settlement found (track indices and their fingers) and in how many frames in
    /// a row it was found.
    streak: Option<(Vec<(usize, Finger)>, usize)>,
    /// Every repair so far.
    pub(super) repairs: Vec<Repair>,
    /// Per finger (in [`Finger::ALL`] order), the image direction (rad) of side 0-1 of its
    /// marker when its track was last trusted: a settled track's corners are turned to
    /// continue it, since the order they arrived in may be another marker's.
    last_direction: [Option<f64>; 5],
}

/// The image direction of side 0-1 of `c`, rad.
pub(super) fn side_direction(c: &[Point2<f64>; 4]) -> f64 {
    let d = c[1] - c[0];
    d.y.atan2(d.x)
}

fn finger_slot(f: Finger) -> usize {
    Finger::ALL.iter().position(|x| *x == f).unwrap_or(0)
}

impl Guard {
    /// Records the side directions of the trusted tracks' markers this frame.
    pub(super) fn remember_directions(
        &mut self,
        tracks: &[Track],
        corners: &[Option<[Point2<f64>; 4]>],
    ) {
        for (i, (t, c)) in tracks.iter().zip(corners).enumerate() {
            if let (false, Some(c)) = (self.is_doubtful(i), c) {
                self.last_direction[finger_slot(t.finger)] = Some(side_direction(c));
            }
        }
    }

    /// The quarter turn of the corners (0..4, as [`crate::marker::Quad::rotated`]) that
    /// brings `c` nearest the last trusted direction of `finger`'s marker (0 without one).
    pub(super) fn corner_shift(&self, finger: Finger, c: &[Point2<f64>; 4]) -> usize {
        let Some(want) = self.last_direction[finger_slot(finger)] else {
            return 0;
        };
        (0..4)
            .min_by(|&a, &b| {
                let off = |k: usize| {
                    let r: [Point2<f64>; 4] = std::array::from_fn(|i| c[(i + k) % 4]);
                    let d = side_direction(&r) - want;
                    d.sin().atan2(d.cos()).abs()
                };
                off(a).total_cmp(&off(b))
            })
            .unwrap_or(0)
    }

    /// Merges the groups of `members` into a new one (settleable if all were and `settleable`).
    fn merge(&mut self, members: &[usize], settleable: bool) {
        let old: Vec<usize> = members.iter().filter_map(|&i| self.group[i]).collect();
        let ok = settleable && old.iter().all(|&g| self.settleable[g]);
        let id = self.settleable.len();
        self.settleable.push(ok);
        for g in self.group.iter_mut() {
            if g.is_some_and(|g| old.contains(&g)) {
                *g = Some(id);
            }
        }
        for &i in members {
            self.group[i] = Some(id);
        }
    }

    /// Track `ti`'s identity is in doubt (it belongs to a doubt group): its observations
    /// are flagged until the layout settles the group.
    pub(super) fn is_doubtful(&self, ti: usize) -> bool {
        self.group.get(ti).is_some_and(Option::is_some)
    }

    /// Puts in doubt the matches of this frame that a track left without a candidate could
    /// claim as well (with that track), and the matches farther than [`MATCH_TRUST_SIDES`]
    /// ([`REDETECT_TRUST_SIDES`]) from their track's prediction (all of them with every
    /// track left without a candidate).
    pub(super) fn doubt_matches(&mut self, tracks: &mut [Track], assigned: &[Match]) {
        self.group.resize(tracks.len(), None);
        let unmatched: Vec<usize> = (0..tracks.len())
            .filter(|ti| !assigned.iter().any(|m| m.0 == *ti))
            .collect();
        // The matches far from their prediction, and every track left without a candidate:
        // any of these may hold another's marker, so all of them form one group.
        let mut far = unmatched.clone();
        for (ti, q, _, _) in assigned {
            let qc = q.centre();
            let own = (qc - Track::centre(&tracks[*ti].predicted())).norm();
            // A track lost before has no velocity and may have moved far: a wider margin.
            let (trust, margin) = if tracks[*ti].lost > 0 {
                (REDETECT_TRUST_SIDES, REDETECT_DOUBT_MARGIN_SIDES)
            } else {
                (MATCH_TRUST_SIDES, DOUBT_MARGIN_SIDES)
            };
            if own > trust * tracks[*ti].side {
                far.push(*ti);
            }
            for &u in &unmatched {
                let tu = &tracks[u];
                let other = (qc - Track::centre(&tu.predicted())).norm();
                if other <= DOUBT_REACH_SIDES * tu.side && other < own + margin * tracks[*ti].side {
                    self.merge(&[*ti, u], true);
                }
            }
        }
        if far.len() > unmatched.len() {
            self.merge(&far, tracks.len() == 5);
        }
    }

    /// Settles doubt groups by the layout of the markers matched this frame (`centres`, by
    /// track index, `None` where unmatched), as the module docs say.
    ///
    /// Returns the tracks settled this frame.
    pub(super) fn check_layout(
        &mut self,
        frame: usize,
        tracks: &mut [Track],
        centres: &[Option<Point2<f64>>],
    ) -> Vec<usize> {
        self.group.resize(tracks.len(), None);
        let found = self.settlement(tracks, centres);
        let Some(found) = found else {
            self.streak = None;
            return Vec::new();
        };
        let run = match &self.streak {
            Some((l, n)) if *l == found => n + 1,
            _ => 1,
        };
        self.streak = Some((found.clone(), run));
        if run < LAYOUT_CONFIRM_FRAMES {
            return Vec::new();
        }
        self.streak = None;
        let mut settled = Vec::new();
        for (ti, f) in found {
            let t = &mut tracks[ti];
            if self.group[ti].is_some() {
                if t.finger != f {
                    self.repairs.push(Repair {
                        frame,
                        from: t.finger,
                        to: f,
                    });
                    t.finger = f;
                }
                self.group[ti] = None;
                settled.push(ti);
            }
        }
        settled
    }

    /// This frame's settlement: the fingers of the tracks it settles, if any.
    fn settlement(
        &self,
        tracks: &[Track],
        centres: &[Option<Point2<f64>>],
    ) -> Option<Vec<(usize, Finger)>> {
        if let Some(c) = centres.iter().copied().collect::<Option<Vec<_>>>() {
            if tracks.len() == 5 && c.len() == 5 {
                let doubtful: Vec<bool> = (0..5).map(|i| self.is_doubtful(i)).collect();
                let centres = [c[0], c[1], c[2], c[3], c[4]];
                if let Some(labels) = layout_labels(&centres, tracks, &doubtful) {
                    let out: Vec<(usize, Finger)> = (0..5)
                        .filter(|&i| self.group[i].is_some_and(|g| self.settleable[g]))
                        .map(|i| (i, labels[i]))
                        .collect();
                    // Each group settled must keep its own fingers.
                    let keeps = |g: usize| {
                        let mut a: Vec<Finger> = (0..5)
                            .filter(|&i| self.group[i] == Some(g))
                            .map(|i| tracks[i].finger)
                            .collect();
                        let mut b: Vec<Finger> = (0..5)
                            .filter(|&i| self.group[i] == Some(g))
                            .map(|i| labels[i])
                            .collect();
                        a.sort();
                        b.sort();
                        a == b
                    };
                    if !out.is_empty() && self.group.iter().flatten().all(|&g| keeps(g)) {
                        return Some(out);
                    }
                }
            }
        }
        // The anchors: the first group (lowest id) they settle.
        let mut ids: Vec<usize> = self.group.iter().flatten().copied().collect();
        ids.sort_unstable();
        ids.dedup();
        for g in ids {
            if !self.settleable[g] {
                continue;
            }
            if let Some(s) = self.by_anchors(g, tracks, centres) {
                return Some(s);
            }
        }
        None
    }

    /// Group `g` settled by the anchors (module docs), if all its members are seen.
    fn by_anchors(
        &self,
        g: usize,
        tracks: &[Track],
        centres: &[Option<Point2<f64>>],
    ) -> Option<Vec<(usize, Finger)>> {
        let members: Vec<usize> = (0..tracks.len())
            .filter(|&i| self.group[i] == Some(g))
            .collect();
        if members.is_empty() || members.len() > 5 {
            return None;
        }
        let pos: Vec<Point2<f64>> = members
            .iter()
            .map(|&i| centres[i])
            .collect::<Option<Vec<_>>>()?;
        let anchors: Vec<(Finger, Point2<f64>)> = (0..tracks.len())
            .filter(|&i| self.group[i].is_none())
            .filter_map(|i| centres[i].map(|c| (tracks[i].finger, c)))
            .collect();
        if anchors.is_empty() || anchors.len() + members.len() < 3 {
            return None;
        }
        let side = members
            .iter()
            .map(|&i| tracks[i].side)
            .fold(f64::INFINITY, f64::min);
        let fingers: Vec<Finger> = members.iter().map(|&i| tracks[i].finger).collect();
        let rank = |f: Finger| LAYOUT_ORDER.iter().position(|x| *x == f).unwrap_or(0) as i64;
        let mut winner: Option<Vec<Finger>> = None;
        let mut admissible = 0;
        for perm in permutations(&fingers) {
            // Every marker seen with its finger: the members (this permutation) first.
            let all: Vec<(Finger, Point2<f64>)> = perm
                .iter()
                .copied()
                .zip(pos.iter().copied())
                .chain(anchors.iter().copied())
                .collect();
            let m = members.len();
            let (mut contradicted, mut supported) = (false, false);
            for (r, (fr, pr)) in all.iter().enumerate() {
                for (x, (fx, px)) in all.iter().enumerate() {
                    for (y, (fy, py)) in all.iter().enumerate() {
                        if r == x || r == y || x == y || (r >= m && x >= m && y >= m) {
                            continue;
                        }
                        let (rx, ry) =
                            ((rank(*fx) - rank(*fr)).abs(), (rank(*fy) - rank(*fr)).abs());
                        if rx >= ry {
                            continue;
                        }
                        let (dx, dy) = ((px - pr).norm(), (py - pr).norm());
                        if dx > dy {
                            contradicted = true;
                        } else if dx < dy - ANCHOR_MARGIN_SIDES * side {
                            supported = true;
                        }
                    }
                }
            }
            if !contradicted {
                admissible += 1;
                if supported {
                    winner = Some(perm);
                }
            }
        }
        if admissible != 1 {
            return None;
        }
        winner.map(|w| members.into_iter().zip(w).collect())
    }
}

/// Every ordering of `items` (at most 5: 120).
fn permutations(items: &[Finger]) -> Vec<Vec<Finger>> {
    if items.len() <= 1 {
        return vec![items.to_vec()];
    }
    let mut out = Vec::new();
    for k in 0..items.len() {
        let mut rest = items.to_vec();
        let first = rest.remove(k);
        for mut p in permutations(&rest) {
            p.insert(0, first);
            out.push(p);
        }
    }
    out
}

/// The layout's fingers of the five tracks' markers (`centres` by track index), or `None`
/// when it is not clear: the arc order ([`layout_arc`]) read in the one direction that
/// agrees with every trusted track; where both directions agree with them (no trusted
/// track off the middle of the arc), the direction [`label_by_layout`] picks by the thumb's
/// spacing, if clear.
fn layout_labels(
    centres: &[Point2<f64>; 5],
    tracks: &[Track],
    doubtful: &[bool],
) -> Option<Vec<Finger>> {
    let arc = layout_arc(centres).ok()?;
    let read = |reverse: bool| -> Vec<Finger> {
        let mut out = vec![Finger::Thumb; 5];
        for (k, &i) in arc.iter().enumerate() {
            out[i] = LAYOUT_ORDER[if reverse { 4 - k } else { k }];
        }
        out
    };
    let agrees = |l: &[Finger]| {
        tracks
            .iter()
            .zip(l)
            .zip(doubtful)
            .all(|((t, f), d)| *d || t.finger == *f)
    };
    let (fwd, rev) = (read(false), read(true));
    match (agrees(&fwd), agrees(&rev)) {
        (true, false) => Some(fwd),
        (false, true) => Some(rev),
        (true, true) => label_by_layout(centres).ok().map(|l| l.to_vec()),
        // Neither direction fits the trusted tracks: the arc's order is not the fingers'
        // here (a finger tucked, the thumb across), so it says nothing.
        (false, false) => None,
    }
}
