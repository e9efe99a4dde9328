//! Dressing a tree model in bodies: one per joint, one per nail and the base, with their
//! bones, palm and markers, and ROS-safe unique names.

use handsynth_dualquat::DualQuat;
use nalgebra::{UnitQuaternion, Vector3};

use super::{inertial_of, Body, GeometryOptions, Hinge, Part, Shape, Solid, ZERO_LENGTH_MM};
use crate::{Error, TreeModel};

/// A name made ROS safe: every character outside `[A-Za-z0-9_]` becomes `_`.
pub fn ros_safe(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() {
        "_".into()
    } else {
        s
    }
}

/// Unique names: a name already taken gets `_2`, `_3`, ... appended.
pub(super) fn unique(name: String, taken: &mut Vec<String>) -> String {
    let mut n = name.clone();
    let mut k = 2;
    while taken.contains(&n) {
        n = format!("{name}_{k}");
        k += 1;
    }
    taken.push(n.clone());
    n
}

fn check_options(o: &GeometryOptions) -> Result<(), Error> {
    let pos = [
        ("density_kg_m3", o.density_kg_m3),
        ("radius_fraction", o.radius_fraction),
        ("radius_min", o.radius_min),
        ("radius_max", o.radius_max),
        ("marker_side", o.marker_side),
        ("marker_thickness", o.marker_thickness),
    ];
    for (what, v) in pos {
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::InvalidModel(format!(
                "geometry option {what} = {v}: must be a positive number"
            )));
        }
    }
    if !(o.palm_margin.is_finite() && o.palm_margin >= 0.0) || o.radius_min > o.radius_max {
        return Err(Error::InvalidModel(format!(
            "geometry options: palm_margin {} must be >= 0 and radius_min {} <= radius_max {}",
            o.palm_margin, o.radius_min, o.radius_max
        )));
    }
    Ok(())
}

fn radius_for(len: f64, o: &GeometryOptions) -> f64 {
    (o.radius_fraction * len).clamp(o.radius_min, o.radius_max)
}

/// The dressed model: bodies in parent-before-child order (base, common chain, then each
/// branch's joints followed by its nail), solids and inertias as the module docs describe.
pub fn model_bodies(model: &TreeModel, opts: &GeometryOptions) -> Result<Vec<Body>, Error> {
    model.validate()?;
    check_options(opts)?;
    let mut taken = Vec::new();
    let id = UnitQuaternion::identity();
    let at = |p: &Vector3<f64>| DualQuat::from_rotation_translation(&id, p);

    // Body origins of each chain (mm, base frame).
    let mut common_pts = Vec::new();
    let mut prev = Vector3::zeros();
    for j in &model.common {
        let p = j.axis.closest_point(&prev);
        common_pts.push(p);
        prev = p;
    }
    let common_end = prev;
    let branch_pts: Vec<Vec<Vector3<f64>>> = model
        .branches
        .iter()
        .map(|b| {
            let mut prev = common_end;
            b.joints
                .iter()
                .map(|j| {
                    let p = j.axis.closest_point(&prev);
                    prev = p;
                    p
                })
                .collect()
        })
        .collect();
    let split = model.branches.len() > 1;

    // The bone segment (from, to) of each joint body, in the base frame; `None` for the palm
    // body. Chains: common then branches in order.
    // A branch's last bone: to a knee, then parallel to the nail's x (distal) axis to the
    // tip one radius below the nail, so the marker lies flat on the fingertip's back.
    let nail_end = |k: usize, from: &Vector3<f64>| -> (Vector3<f64>, Solid, f64) {
        let tool = &model.branches[k].tool;
        let nail = tool.translation();
        let r = radius_for((nail - from).norm(), opts);
        let tip = nail - tool.transform_vector(&Vector3::z()) * r;
        let flat = (0.5 * opts.marker_side + 1.0).min(0.5 * (tip - from).norm());
        let knee = tip - tool.transform_vector(&Vector3::x()) * flat;
        let solid = Solid {
            shape: Shape::Capsule {
                from: knee,
                to: tip,
                radius: r,
            },
            part: Part::Bone,
        };
        (knee, solid, r)
    };
    // The fingertip capsule of the body that ends each branch.
    let mut tips: Vec<(bool, usize, Solid)> = Vec::new();
    // Segment ends and the radius of a non-degenerate segment (None for the palm).
    type Seg = Option<(Vector3<f64>, Vector3<f64>, Option<f64>)>;
    let seg = |from: Vector3<f64>, to: Vector3<f64>, r: Option<f64>| -> Seg {
        let len = (to - from).norm();
        if len < ZERO_LENGTH_MM {
            Some((from, from, None))
        } else {
            Some((from, to, Some(r.unwrap_or_else(|| radius_for(len, opts)))))
        }
    };
    let mut common_segs: Vec<Seg> = Vec::new();
    for (i, p) in common_pts.iter().enumerate() {
        let next = if i + 1 < common_pts.len() {
            Some(common_pts[i + 1])
        } else if !split {
            branch_pts[0].first().copied()
        } else {
            None
        };
        common_segs.push(match next {
            Some(n) => seg(*p, n, None),
            None if split => None,
            // A common chain followed by one branch without joints: to its nail.
            None => {
                let (e, tip, r) = nail_end(0, p);
                tips.push((true, i, tip));
                seg(*p, e, Some(r))
            }
        });
    }
    let mut branch_segs: Vec<Vec<Seg>> = Vec::new();
    for (k, pts) in branch_pts.iter().enumerate() {
        let mut v = Vec::new();
        for (i, p) in pts.iter().enumerate() {
            v.push(if i + 1 < pts.len() {
                seg(*p, pts[i + 1], None)
            } else {
                let (e, tip, r) = nail_end(k, p);
                tips.push((false, k, tip));
                seg(*p, e, Some(r))
            });
        }
        branch_segs.push(v);
    }
    // Spheres (zero-length segments) take the radius of the next real segment of their chain.
    let fill = |segs: &[Seg], tail: f64| -> Vec<Option<Solid>> {
        let mut out = vec![None; segs.len()];
        let mut next_r = tail;
        for (i, s) in segs.iter().enumerate().rev() {
            match s {
                None => next_r = opts.radius_max,
                Some((a, b, Some(r))) => {
                    next_r = *r;
                    out[i] = Some(Solid {
                        shape: Shape::Capsule {
                            from: *a,
                            to: *b,
                            radius: *r,
                        },
                        part: Part::Bone,
                    });
                }
                Some((a, _, None)) => {
                    out[i] = Some(Solid {
                        shape: Shape::Sphere {
                            center: *a,
                            radius: next_r,
                        },
                        part: Part::Bone,
                    })
                }
            }
        }
        out
    };
    let branch_head_r = |k: usize| -> f64 {
        branch_segs[k]
            .iter()
            .flatten()
            .find_map(|s| s.2)
            .unwrap_or(opts.radius_max)
    };
    let common_tail = if split || model.branches[0].joints.is_empty() {
        opts.radius_max
    } else {
        branch_head_r(0)
    };
    let common_solids = fill(&common_segs, common_tail);
    let branch_solids: Vec<Vec<Option<Solid>>> = branch_segs
        .iter()
        .map(|s| fill(s, opts.radius_max))
        .collect();

    let palm = || -> Solid {
        let mut lo = common_end;
        let mut hi = common_end;
        for (b, pts) in model.branches.iter().zip(&branch_pts) {
            let p = pts.first().copied().unwrap_or_else(|| b.tool.translation());
            lo = lo.inf(&p);
            hi = hi.sup(&p);
        }
        let m = Vector3::repeat(opts.palm_margin);
        let (lo, hi) = (lo - m, hi + m);
        Solid {
            shape: Shape::Box {
                center: 0.5 * (lo + hi),
                rotation: id,
                half: (0.5 * (hi - lo)).sup(&Vector3::repeat(0.5 * opts.marker_thickness)),
            },
            part: Part::Palm,
        }
    };

    // Assemble, solids moved into body frames (joint bodies have the base's orientation).
    let in_body = |s: Solid, origin: &Vector3<f64>| -> Solid {
        let shape = match s.shape {
            Shape::Capsule { from, to, radius } => Shape::Capsule {
                from: from - origin,
                to: to - origin,
                radius,
            },
            Shape::Sphere { center, radius } => Shape::Sphere {
                center: center - origin,
                radius,
            },
            Shape::Box {
                center,
                rotation,
                half,
            } => Shape::Box {
                center: center - origin,
                rotation,
                half,
            },
        };
        Solid {
            shape,
            part: s.part,
        }
    };
    let mut bodies = Vec::new();
    let mut base_solids = vec![Solid {
        shape: Shape::Sphere {
            center: Vector3::zeros(),
            radius: opts.radius_max,
        },
        part: Part::Bone,
    }];
    if split && model.common.is_empty() {
        base_solids.push(palm());
    }
    bodies.push(make_body(
        unique("base".into(), &mut taken),
        None,
        DualQuat::identity(),
        None,
        None,
        base_solids,
        opts,
    ));
    let mut parent = 0;
    let mut index = 0;
    for ((j, p), s) in model.common.iter().zip(&common_pts).zip(common_solids) {
        let mut solids: Vec<Solid> = s.into_iter().map(|s| in_body(s, p)).collect();
        if let Some((_, _, t)) = tips.iter().find(|t| t.0 && t.1 == index) {
            solids.push(in_body(t.clone(), p));
        }
        if split && index + 1 == model.common.len() {
            solids.push(in_body(palm(), p));
        }
        bodies.push(make_body(
            unique(ros_safe(&format!("common_{}", j.name)), &mut taken),
            Some(parent),
            at(p),
            Some(Hinge {
                index,
                axis: *j.axis.direction(),
                lower: j.lower,
                upper: j.upper,
            }),
            None,
            solids,
            opts,
        ));
        parent = bodies.len() - 1;
        index += 1;
    }
    let common_body = parent;
    for (k, b) in model.branches.iter().enumerate() {
        let mut parent = common_body;
        let n = b.joints.len();
        for (i, ((j, p), s)) in b
            .joints
            .iter()
            .zip(&branch_pts[k])
            .zip(&branch_solids[k])
            .enumerate()
        {
            let mut solids: Vec<Solid> = s.iter().cloned().map(|s| in_body(s, p)).collect();
            if i + 1 == n {
                if let Some((_, _, t)) = tips.iter().find(|t| !t.0 && t.1 == k) {
                    solids.push(in_body(t.clone(), p));
                }
            }
            bodies.push(make_body(
                unique(ros_safe(&format!("{}_{}", b.name, j.name)), &mut taken),
                Some(parent),
                at(p),
                Some(Hinge {
                    index,
                    axis: *j.axis.direction(),
                    lower: j.lower,
                    upper: j.upper,
                }),
                None,
                solids,
                opts,
            ));
            parent = bodies.len() - 1;
            index += 1;
        }
        let half = Vector3::new(
            0.5 * opts.marker_side,
            0.5 * opts.marker_side,
            0.5 * opts.marker_thickness,
        );
        bodies.push(make_body(
            unique(ros_safe(&format!("{}_nail", b.name)), &mut taken),
            Some(parent),
            b.tool,
            None,
            Some(k),
            vec![Solid {
                shape: Shape::Box {
                    center: Vector3::zeros(),
                    rotation: id,
                    half,
                },
                part: Part::Marker,
            }],
            opts,
        ));
    }
    Ok(bodies)
}

fn make_body(
    name: String,
    parent: Option<usize>,
    pose: DualQuat,
    hinge: Option<Hinge>,
    nail_of: Option<usize>,
    solids: Vec<Solid>,
    opts: &GeometryOptions,
) -> Body {
    let inertial = inertial_of(&solids, opts.density_kg_m3);
    Body {
        name,
        parent,
        pose,
        hinge,
        nail_of,
        solids,
        inertial,
    }
}
