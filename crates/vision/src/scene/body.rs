//! The hand's flesh as occluders: capsules (cylinders with hemispherical ends) along every
//! phalanx and metacarpal, a few across the palm and one for the forearm, each attached to
//! the body of the tree that carries it, so that it moves with the joint angles. The
//! capsules lie just below the nail planes, so a nail marker lies on its own fingertip and
//! is hidden only by other parts of the hand.

use handsynth_dualquat::{exp_revolute, DualQuat};
use handsynth_kinematics::TreeModel;
use nalgebra::Vector3;

/// Which rigid body of the tree a capsule moves with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Body {
    /// The forearm: fixed to the model's base frame (before the wrist joints).
    Forearm,
    /// The hand after the common (wrist) joints.
    Hand,
    /// Branch `k` after its joint `i` (0-based within the branch).
    Joint(usize, usize),
}

/// A capsule in the frame it is given in: the segment `a`–`b` swept by a sphere of radius
/// `r`, mm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Capsule {
    /// One end of the axis segment.
    pub a: Vector3<f64>,
    /// The other end.
    pub b: Vector3<f64>,
    /// Radius, mm.
    pub r: f64,
}

/// Radii of the capsules, mm, from the fingertip inwards.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FleshRadii {
    /// The distal phalanx (carries the nail).
    pub distal: f64,
    /// The middle phalanx (the thumb's proximal phalanx).
    pub middle: f64,
    /// The proximal phalanx.
    pub proximal: f64,
    /// Metacarpals and the palm.
    pub palm: f64,
}

impl Default for FleshRadii {
    fn default() -> Self {
        Self {
            distal: 6.5,
            middle: 7.5,
            proximal: 8.5,
            palm: 10.0,
        }
    }
}

/// Gap between a nail marker's plane and the top of its distal capsule, mm (no depth
/// fighting between the marker and its own finger).
const NAIL_GAP_MM: f64 = 0.3;
/// How far the fingertip's flesh reaches beyond the nail frame's origin, mm.
const TIP_EXTENSION_MM: f64 = 2.0;

/// The capsules of a hand in its reference configuration, each on its body.
#[derive(Clone, Debug)]
pub struct HandBody {
    parts: Vec<(Body, Capsule)>,
}

impl HandBody {
    /// The flesh of `model` (a hand in the nominal hand's base frame: `y` along the forearm
    /// towards the fingers, `x` dorsal): per branch the joint points in the reference
    /// configuration (each axis's point nearest the next axis, or nearest the previous
    /// point where they are parallel), joined by capsules of `radii`, and the palm and
    /// forearm.
    pub fn new(model: &TreeModel, radii: &FleshRadii) -> Self {
        let mut parts = Vec::new();
        let mut mcps = Vec::new();
        for (k, b) in model.branches.iter().enumerate() {
            let nail_z = b.tool.transform_vector(&Vector3::z());
            let nail_x = b.tool.transform_vector(&Vector3::x());
            let drop = -nail_z * (radii.distal + NAIL_GAP_MM);
            let mut pts: Vec<(usize, Vector3<f64>)> = Vec::new();
            let mut prev = Vector3::zeros();
            for (i, j) in b.joints.iter().enumerate() {
                let p = match b.joints.get(i + 1) {
                    Some(next) if j.axis.direction().cross(next.axis.direction()).norm() > 1e-3 => {
                        closest_to_line(&j.axis, &next.axis)
                    }
                    _ => j.axis.closest_point(&prev),
                };
                if pts.last().is_none_or(|(_, q)| (p - q).norm() > 1.0) {
                    pts.push((i, p));
                } else if let Some(last) = pts.last_mut() {
                    last.0 = i;
                }
                prev = p;
            }
            let tip = b.tool.translation() + nail_x * TIP_EXTENSION_MM;
            let last_joint = b.joints.len().saturating_sub(1);
            pts.push((last_joint, tip));
            // Radii from the tip inwards.
            let n_seg = pts.len().saturating_sub(1);
            for s in 0..n_seg {
                let from_tip = n_seg - 1 - s;
                let r = match from_tip {
                    0 => radii.distal,
                    1 => radii.middle,
                    2 if n_seg > 3 || b.name != "thumb" => radii.proximal,
                    _ => radii.palm,
                };
                let (i, a) = pts[s];
                let bpt = pts[s + 1].1;
                parts.push((
                    Body::Joint(k, i),
                    Capsule {
                        a: a + drop,
                        b: bpt + drop,
                        r,
                    },
                ));
            }
            if let Some(&(_, first)) = pts.first() {
                // From the carpus to the branch's first joint: metacarpal or carpal.
                let start = Vector3::new(first.x * 0.5, 15.0, first.z * 0.6);
                parts.push((
                    Body::Hand,
                    Capsule {
                        a: start + drop,
                        b: first + drop,
                        r: radii.palm,
                    },
                ));
                if b.name != "thumb" {
                    // The knuckle: the first joint point past the carpus (the MCP).
                    let mcp = pts
                        .iter()
                        .map(|p| p.1)
                        .find(|p| p.y > 50.0)
                        .unwrap_or(first);
                    mcps.push(mcp + drop);
                }
            }
        }
        let dorsal = Vector3::x() * -(radii.distal + NAIL_GAP_MM + 1.0);
        // Across the knuckles and across the palm, and the wrist.
        if let (Some(a), Some(b)) = (
            mcps.iter().min_by(|p, q| p.z.total_cmp(&q.z)),
            mcps.iter().max_by(|p, q| p.z.total_cmp(&q.z)),
        ) {
            parts.push((
                Body::Hand,
                Capsule {
                    a: *a - Vector3::y() * 4.0,
                    b: *b - Vector3::y() * 4.0,
                    r: radii.palm,
                },
            ));
            let mid_a = Vector3::new(0.0, 0.55 * a.y, a.z * 0.9) + dorsal;
            let mid_b = Vector3::new(0.0, 0.55 * b.y, b.z * 0.9) + dorsal;
            parts.push((
                Body::Hand,
                Capsule {
                    a: mid_a,
                    b: mid_b,
                    r: 1.3 * radii.palm,
                },
            ));
        }
        parts.push((
            Body::Hand,
            Capsule {
                a: Vector3::new(0.0, 5.0, -8.0) + dorsal,
                b: Vector3::new(0.0, 5.0, 12.0) + dorsal,
                r: 1.6 * radii.palm,
            },
        ));
        parts.push((
            Body::Forearm,
            Capsule {
                a: Vector3::new(0.0, -160.0, 2.0) + dorsal * 1.5,
                b: Vector3::new(0.0, -15.0, 2.0) + dorsal * 1.5,
                r: 2.3 * radii.palm,
            },
        ));
        Self { parts }
    }

    /// Number of capsules.
    pub fn len(&self) -> usize {
        self.parts.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.parts.is_empty()
    }

    /// The capsules at joint angles `q`, seen from `camera_from_base`.
    pub fn posed(&self, model: &TreeModel, q: &[f64], camera_from_base: &DualQuat) -> Vec<Capsule> {
        let mut hand = *camera_from_base;
        for (j, &t) in model.common.iter().zip(q) {
            hand = hand * exp_revolute(&j.axis, t);
        }
        let chains: Vec<Vec<DualQuat>> = model
            .branches
            .iter()
            .enumerate()
            .map(|(k, b)| {
                let off = model.branch_offset(k);
                let mut acc = hand;
                b.joints
                    .iter()
                    .enumerate()
                    .map(|(i, j)| {
                        acc = acc * exp_revolute(&j.axis, q[off + i]);
                        acc
                    })
                    .collect()
            })
            .collect();
        self.parts
            .iter()
            .map(|(body, c)| {
                let g = match body {
                    Body::Forearm => *camera_from_base,
                    Body::Hand => hand,
                    Body::Joint(k, i) => chains[*k][*i],
                };
                Capsule {
                    a: g.transform_point(&c.a),
                    b: g.transform_point(&c.b),
                    r: c.r,
                }
            })
            .collect()
    }
}

/// The point of line `a` nearest line `b` (not parallel).
fn closest_to_line(a: &handsynth_dualquat::Line, b: &handsynth_dualquat::Line) -> Vector3<f64> {
    let (p, u) = (a.point(), *a.direction());
    let (q, v) = (b.point(), *b.direction());
    let w = p - q;
    let (uu, uv, vv) = (u.dot(&u), u.dot(&v), v.dot(&v));
    let (uw, vw) = (u.dot(&w), v.dot(&w));
    let den = uu * vv - uv * uv;
    let s = (uv * vw - vv * uw) / den;
    p + u * s
}

#[cfg(test)]
mod tests {
    use super::*;
    use handsynth_kinematics::{fk_all, nominal_hand};

    #[test]
    fn nails_sit_on_their_fingertips_and_move_with_them() {
        let m = nominal_hand();
        let body = HandBody::new(&m, &FleshRadii::default());
        assert!(body.len() > 15);
        let mut q = vec![0.0; m.dof()];
        for (i, x) in q.iter_mut().enumerate() {
            *x = 0.3 * (m.limits().0[i] + m.limits().1[i]);
        }
        let caps = body.posed(&m, &q, &DualQuat::identity());
        let nails = fk_all(&m, &q);
        for (k, n) in nails.iter().enumerate() {
            // Some capsule's surface is just below the nail: at its centre, the distance
            // from the axis segment is the distal radius plus the gap.
            let c = n.translation();
            let below = c - n.transform_vector(&Vector3::z()) * 1.0;
            let d = caps
                .iter()
                .map(|cap| seg_dist(&c, cap) - cap.r)
                .fold(f64::INFINITY, f64::min);
            assert!(
                d > 0.0 && d < 0.5,
                "finger {k}: nail {d} mm above the flesh"
            );
            assert!(caps.iter().any(|cap| seg_dist(&below, cap) < cap.r));
        }
    }

    fn seg_dist(p: &Vector3<f64>, c: &Capsule) -> f64 {
        let ba = c.b - c.a;
        let h = ((p - c.a).dot(&ba) / ba.norm_squared()).clamp(0.0, 1.0);
        (p - c.a - ba * h).norm()
    }
}
