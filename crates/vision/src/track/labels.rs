//! Finger labelling: from a labelling file ([`FingerLabels`]) or from the hand's layout in the
//! first frame ([`label_by_layout`]).

use std::path::Path;

use nalgebra::{Point2, Vector2};

use super::{Finger, LAYOUT_ORDER};
use crate::error::{Error, Result};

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

    /// Sets `finger`'s position, px.
    pub fn set(&mut self, finger: Finger, at: [f64; 2]) {
        let slot = match finger {
            Finger::Thumb => &mut self.thumb,
            Finger::Index => &mut self.index,
            Finger::Middle => &mut self.middle,
            Finger::Third => &mut self.third,
            Finger::Fourth => &mut self.fourth,
        };
        *slot = Some(at);
    }

    /// The given `(finger, position)` pairs.
    pub fn entries(&self) -> Vec<(Finger, Point2<f64>)> {
        [self.thumb, self.index, self.middle, self.third, self.fourth]
            .into_iter()
            .zip(LAYOUT_ORDER)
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
    let arc = layout_arc(centres)?;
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
        arc.to_vec()
    } else {
        arc.into_iter().rev().collect()
    };
    let mut out = [Finger::Thumb; 5];
    for (k, &i) in arc.iter().enumerate() {
        out[i] = LAYOUT_ORDER[k];
    }
    Ok(out)
}

/// The five marker centres in their order along the arc of the hand (from one end to the
/// other, either direction): sorted by angle about their centroid and cut at the largest
/// angular gap, which must be at least [`LAYOUT_MIN_GAP_RATIO`] times the next largest.
pub(super) fn layout_arc(centres: &[Point2<f64>; 5]) -> std::result::Result<[usize; 5], String> {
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
    Ok(std::array::from_fn(|k| order[(open + k + 1) % 5].0))
}
