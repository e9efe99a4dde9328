//! Frame selection for the solver (thesis §3.7): keep frames whose observations are
//! trustworthy ("as high quality and as noise free as possible") and that are as different
//! from each other as possible, by greedy farthest-point selection in pose space.

use handsynth_dualquat::pose_distance;

use crate::track::{Finger, FrameObservation, Quality};

/// Options of [`select_frames`].
#[derive(Clone, Debug, PartialEq)]
pub struct SelectOptions {
    /// Keep at most this many frames.
    pub max_frames: usize,
    /// Fingers that must be seen with [`Quality::Good`] in a kept frame.
    pub required: Vec<Finger>,
    /// Largest RMS reprojection error of a kept observation, px.
    pub max_reprojection_px: f64,
    /// Largest pose ambiguity of a kept observation (see `PoseEstimate::ambiguity`). The
    /// default, 1, filters nothing: a tracked observation's two planar pose minima are
    /// already resolved with the previous frame's pose (an unresolved one is flagged, not
    /// Good), and the ratio of the two minima's errors is near 1 on most frames of small or
    /// frontal markers, so a tighter bound discards nearly every frame. The ambiguity still
    /// orders the frames (the best-conditioned first).
    pub max_ambiguity: f64,
    /// Stop when the farthest remaining frame is nearer than this to the kept ones.
    pub min_distance: f64,
    /// Millimetres that weigh as much as one radian in the frame distance.
    pub mm_per_rad: f64,
}

impl Default for SelectOptions {
    fn default() -> Self {
        Self {
            max_frames: 100,
            required: Finger::ALL.to_vec(),
            max_reprojection_px: 1.0,
            max_ambiguity: 1.0,
            min_distance: 0.05,
            mm_per_rad: 10.0,
        }
    }
}

/// Distance between two frames: the mean over the fingers seen in both of
/// `angle + distance / mm_per_rad` between their nail poses; infinite when none is shared.
pub fn frame_distance(a: &FrameObservation, b: &FrameObservation, mm_per_rad: f64) -> f64 {
    let mut s = 0.0;
    let mut n = 0usize;
    for m in &a.markers {
        if let Some(o) = b.finger(m.finger) {
            let (ang, d) = pose_distance(&m.camera_from_marker, &o.camera_from_marker);
            s += ang + d / mm_per_rad;
            n += 1;
        }
    }
    if n == 0 {
        f64::INFINITY
    } else {
        s / n as f64
    }
}

fn usable(f: &FrameObservation, o: &SelectOptions) -> Option<f64> {
    let mut worst: f64 = 0.0;
    for finger in &o.required {
        let m = f.finger(*finger)?;
        if m.quality != Quality::Good
            || m.reprojection_px > o.max_reprojection_px
            || m.ambiguity > o.max_ambiguity
        {
            return None;
        }
        worst = worst.max(m.ambiguity + m.reprojection_px / o.max_reprojection_px.max(1e-9));
    }
    Some(worst)
}

/// Indices (into `frames`, ascending) of the kept frames: the best-conditioned usable frame
/// first, then repeatedly the usable frame farthest from all kept ones, until
/// `max_frames` or `min_distance`.
pub fn select_frames(frames: &[FrameObservation], o: &SelectOptions) -> Vec<usize> {
    let cand: Vec<(usize, f64)> = frames
        .iter()
        .enumerate()
        .filter_map(|(i, f)| usable(f, o).map(|s| (i, s)))
        .collect();
    let Some(&(first, _)) = cand.iter().min_by(|a, b| a.1.total_cmp(&b.1)) else {
        return Vec::new();
    };
    let mut kept = vec![first];
    let mut nearest: Vec<f64> = cand
        .iter()
        .map(|(i, _)| frame_distance(&frames[*i], &frames[first], o.mm_per_rad))
        .collect();
    while kept.len() < o.max_frames {
        let Some((k, d)) = nearest
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map(|(k, d)| (k, *d))
        else {
            break;
        };
        if d.is_nan() || d < o.min_distance {
            break;
        }
        let idx = cand[k].0;
        kept.push(idx);
        for (j, (i, _)) in cand.iter().enumerate() {
            nearest[j] = nearest[j].min(frame_distance(&frames[*i], &frames[idx], o.mm_per_rad));
        }
    }
    kept.sort_unstable();
    kept
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::track::MarkerObservation;
    use handsynth_dualquat::DualQuat;
    use nalgebra::{Point2, UnitQuaternion, Vector3};

    fn frame(index: usize, angle: f64, quality: Quality) -> FrameObservation {
        let markers = Finger::ALL
            .iter()
            .map(|&finger| MarkerObservation {
                finger,
                corners_px: [Point2::origin(); 4],
                camera_from_marker: DualQuat::from_rotation_translation(
                    &UnitQuaternion::from_axis_angle(&Vector3::y_axis(), angle),
                    &Vector3::new(0.0, 0.0, 200.0),
                ),
                reprojection_px: 0.1,
                ambiguity: 0.1,
                chosen_by_prior: false,
                quality,
                redetected: false,
            })
            .collect();
        FrameObservation {
            index,
            markers,
            candidates: 5,
        }
    }

    #[test]
    fn keeps_distinct_good_frames() {
        let mut frames: Vec<_> = (0..20)
            .map(|i| frame(i, 0.01 * i as f64, Quality::Good))
            .collect();
        frames.push(frame(20, 1.0, Quality::HighError));
        frames.push(frame(21, 0.6, Quality::Good));
        let o = SelectOptions {
            max_frames: 3,
            ..SelectOptions::default()
        };
        let kept = select_frames(&frames, &o);
        assert_eq!(kept.len(), 3);
        assert!(kept.contains(&21) && !kept.contains(&20), "{kept:?}");
        assert!(kept.contains(&0) || kept.contains(&19));
        // Near-duplicates stop the selection.
        let dup: Vec<_> = (0..5).map(|i| frame(i, 0.0, Quality::Good)).collect();
        assert_eq!(select_frames(&dup, &SelectOptions::default()).len(), 1);
    }
}
