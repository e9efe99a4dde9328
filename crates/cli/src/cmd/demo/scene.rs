//! The synthetic scene: where the camera looks at the hand, and the hand's motion.

use super::*;

pub(super) fn camera_placement(model: &TreeModel, q: &[f64], camera: &Camera) -> DualQuat {
    // Look at the hand from the dorsal side, turned toward the thumb so that its nail (which
    // faces sideways at rest) is seen too: the viewing direction halves the angle between the
    // mean dorsal nail normal and the thumb nail normal.
    let poses = fk_all(model, q);
    let n = |p: &DualQuat| p.transform_vector(&Vector3::z());
    let thumb = model.branch_index("thumb");
    let mut dorsal = Vector3::zeros();
    let mut centre = Vector3::zeros();
    for (k, p) in poses.iter().enumerate() {
        centre += p.translation();
        if Some(k) != thumb {
            dorsal += n(p);
        }
    }
    centre /= poses.len().max(1) as f64;
    let dorsal = dorsal.try_normalize(1e-9).unwrap_or_else(Vector3::z);
    let normal = match thumb {
        Some(t) => (dorsal + n(&poses[t]))
            .try_normalize(1e-9)
            .unwrap_or(dorsal),
        None => dorsal,
    };
    let extent = poses
        .iter()
        .map(|p| (p.translation() - centre).norm())
        .fold(10.0, f64::max);
    // The nails span about 55 % of the shorter image side.
    let span_px = 0.275 * f64::from(camera.width.min(camera.height));
    let dist = camera.fx.min(camera.fy) * (extent + 15.0) / span_px;
    let rot = UnitQuaternion::rotation_between(&(-normal), &Vector3::z()).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    });
    let eye = centre + normal * dist;
    DualQuat::from_rotation_translation(&rot, &(-(rot * eye)))
}

/// A smooth path through key configurations (linear in the angles, eased at the keys).
pub(super) fn motion(model: &TreeModel, a: &Args) -> Vec<Vec<f64>> {
    let n_keys = (a.frames / 20).max(2) + 1;
    let keys = generate_angles(
        model,
        &GenOptions {
            poses: n_keys,
            zero: false,
            nolimits: false,
            smooth: false,
        },
        &mut rng_for(a.seed, 0),
    );
    let mid: Vec<f64> = model.joints().map(|j| j.mid_range()).collect();
    let keys: Vec<Vec<f64>> = keys
        .iter()
        .map(|q| {
            q.iter()
                .zip(&mid)
                .map(|(x, m)| m + a.range * (x - m))
                .collect()
        })
        .collect();
    let segs = n_keys - 1;
    (0..a.frames)
        .map(|f| {
            let s = if a.frames > 1 {
                f as f64 * segs as f64 / (a.frames - 1) as f64
            } else {
                0.0
            };
            let k = (s.floor() as usize).min(segs - 1);
            let t = s - k as f64;
            let t = t * t * (3.0 - 2.0 * t);
            keys[k]
                .iter()
                .zip(&keys[k + 1])
                .map(|(x, y)| x + t * (y - x))
                .collect()
        })
        .collect()
}
