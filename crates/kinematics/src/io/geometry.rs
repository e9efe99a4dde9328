//! Simple solid geometry for a tree model, and the inertias it implies: what the URDF
//! ([`super::urdf`]) and MJCF ([`super::mjcf`]) writers draw, collide and simulate.
//!
//! The kinematic model has axes and nail frames, no flesh. For viewing and simulation each
//! model is dressed in a few primitive solids, derived from the axes alone so that any model
//! (the nominal hand, a subject, a fitted model, an imported URDF) gets them:
//!
//! * **Bodies.** One body per joint, its frame at the joint's axis point (the point nearest the
//!   previous body's origin, the first nearest the base origin) with the base's orientation in
//!   the reference configuration, so the joint's hinge passes exactly through the body origin
//!   along the axis direction. One fixed body per branch at its nail frame, and the `base`.
//! * **Bones**: a capsule from each joint body's origin to the next joint's origin in its
//!   chain. A branch's last bone ends in the tip, the point `radius` below the nail origin
//!   (along the nail frame's −z), and runs parallel to the nail's x axis over its last
//!   `marker_side / 2 + 1` mm (two capsules meeting at a knee), so that the fingertip's back
//!   passes flat through the nail origin, where the marker is glued. A zero-length segment (joints on a common point, such as the
//!   wrist's three axes) is a sphere. The radius is `radius_fraction` of the segment's length,
//!   clamped to `[radius_min, radius_max]`; a sphere takes the radius of the next segment of
//!   its chain that has a length (`radius_max` when none does).
//! * **Palm**: a box on the body where the branches split (the last common joint, or the base
//!   when the common chain is empty): the axis-aligned bounds, in that body's frame, of its
//!   origin and each branch's first joint point, grown by `palm_margin` on every side.
//! * **Base**: a sphere of `radius_max` at the base origin (the wrist).
//! * **Marker**: on each nail a square box, `marker_side` × `marker_side` in the nail frame's
//!   x-y plane and `marker_thickness` along its z, centred on the nail origin (the marker of
//!   the vision pipeline, white square with a black square inside, 8 mm by default).
//!
//! URDF has no capsule: its writer draws each as a cylinder and two spheres, and states mass
//! and inertia of the exact capsule. MJCF draws capsules natively.
//!
//! **Inertias** come from these solids at a uniform density, 1100 kg/m³ by default (soft
//! tissue and bone of the hand together, about 1.0–1.1 g/cm³ for soft tissue and up to 1.9 for
//! cortical bone; the hand's mean is close to 1.1). A capsule's mass and inertia are those of
//! a cylinder with two hemispherical caps; the solids of a body are summed with the parallel
//! axis theorem (overlaps are counted twice: the figures are plausible masses for simulation,
//! not measurements). Masses are kg, inertias kg·m² about the centre of mass, in the body
//! frame; positions here are mm like the rest of the crate.

use handsynth_dualquat::DualQuat;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use crate::{Error, TreeModel};

/// Density of the default geometry, kg/m³ (1.1 g/cm³, see the module docs).
pub const DEFAULT_DENSITY_KG_M3: f64 = 1100.0;

/// Segments shorter than this (mm) are drawn as spheres.
const ZERO_LENGTH_MM: f64 = 1e-6;

/// The knobs of the dressing (lengths in mm).
#[derive(Clone, Debug, PartialEq)]
pub struct GeometryOptions {
    /// Uniform density, kg/m³.
    pub density_kg_m3: f64,
    /// A bone's radius as a fraction of its length, before clamping.
    pub radius_fraction: f64,
    /// Smallest bone radius, mm.
    pub radius_min: f64,
    /// Largest bone radius, mm (also the base's sphere).
    pub radius_max: f64,
    /// How far the palm box reaches beyond its joint points, mm.
    pub palm_margin: f64,
    /// Side of the marker square on each nail, mm.
    pub marker_side: f64,
    /// Thickness of the marker box, mm.
    pub marker_thickness: f64,
}

impl Default for GeometryOptions {
    fn default() -> Self {
        Self {
            density_kg_m3: DEFAULT_DENSITY_KG_M3,
            radius_fraction: 0.25,
            radius_min: 5.0,
            radius_max: 9.0,
            palm_margin: 8.0,
            marker_side: 8.0,
            marker_thickness: 1.0,
        }
    }
}

/// What a solid stands for (writers colour them by it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    /// A bone: phalanx, metacarpal, the wrist.
    Bone,
    /// The palm.
    Palm,
    /// A nail marker.
    Marker,
}

/// A primitive solid in its body's frame (mm).
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// The points within `radius` of the segment `from`–`to` (a cylinder with two
    /// hemispherical caps).
    Capsule {
        /// One end of the axis segment.
        from: Vector3<f64>,
        /// The other end.
        to: Vector3<f64>,
        /// Radius.
        radius: f64,
    },
    /// A ball.
    Sphere {
        /// Centre.
        center: Vector3<f64>,
        /// Radius.
        radius: f64,
    },
    /// A box, `rotation` taking box axes to body axes.
    Box {
        /// Centre.
        center: Vector3<f64>,
        /// Orientation.
        rotation: UnitQuaternion<f64>,
        /// Half the side lengths along the box's own axes.
        half: Vector3<f64>,
    },
}

/// A shape and what it is.
#[derive(Clone, Debug, PartialEq)]
pub struct Solid {
    /// The shape, in the body frame.
    pub shape: Shape,
    /// Bone, palm or marker.
    pub part: Part,
}

/// Mass properties of a body.
#[derive(Clone, Debug, PartialEq)]
pub struct Inertial {
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass in the body frame, mm.
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass, body axes, kg·m².
    pub inertia: Matrix3<f64>,
}

/// A body's hinge.
#[derive(Clone, Debug, PartialEq)]
pub struct Hinge {
    /// Index of the joint in the model's global joint order.
    pub index: usize,
    /// Axis direction in the body frame (unit); the axis passes through the body origin.
    pub axis: Vector3<f64>,
    /// Lower limit, rad.
    pub lower: f64,
    /// Upper limit, rad.
    pub upper: f64,
}

/// One rigid body of the dressed model.
#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    /// ROS-safe name (`[A-Za-z0-9_]`, unique): `base`, `<chain>_<joint>`, `<branch>_nail`.
    pub name: String,
    /// Index of the parent body (`None` for the base, always body 0).
    pub parent: Option<usize>,
    /// `base_from_body` in the reference configuration (mm).
    pub pose: DualQuat,
    /// The hinge joining it to its parent, or `None` when fixed (base, nails).
    pub hinge: Option<Hinge>,
    /// For a nail body, the index of its branch.
    pub nail_of: Option<usize>,
    /// Its solids.
    pub solids: Vec<Solid>,
    /// Mass properties of the solids.
    pub inertial: Inertial,
}

impl Body {
    /// `parent_from_body` in the reference configuration (the base's own pose for the base).
    pub fn pose_in_parent(&self, bodies: &[Body]) -> DualQuat {
        match self.parent {
            Some(p) => bodies[p].pose.inverse_unit() * self.pose,
            None => self.pose,
        }
    }
}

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
fn unique(name: String, taken: &mut Vec<String>) -> String {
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

/// Mass (kg), centre (mm) and inertia about that centre (kg·m², body axes) of one solid.
pub fn solid_inertial(shape: &Shape, density_kg_m3: f64) -> Inertial {
    use std::f64::consts::PI;
    let mm = 1e-3;
    match shape {
        Shape::Capsule { from, to, radius } => {
            let r = radius * mm;
            let d = to - from;
            let h = d.norm() * mm;
            let mc = density_kg_m3 * PI * r * r * h;
            let ms = density_kg_m3 * 4.0 / 3.0 * PI * r.powi(3);
            let izz = mc * r * r / 2.0 + ms * 2.0 * r * r / 5.0;
            let ixx = mc * (r * r / 4.0 + h * h / 12.0)
                + ms * (2.0 * r * r / 5.0 + h * h / 4.0 + 3.0 * h * r / 8.0);
            let u = if d.norm() > 0.0 {
                d.normalize()
            } else {
                Vector3::z()
            };
            let uu = u * u.transpose();
            Inertial {
                mass: mc + ms,
                com: 0.5 * (from + to),
                inertia: (Matrix3::identity() - uu) * ixx + uu * izz,
            }
        }
        Shape::Sphere { center, radius } => {
            let r = radius * mm;
            let m = density_kg_m3 * 4.0 / 3.0 * PI * r.powi(3);
            Inertial {
                mass: m,
                com: *center,
                inertia: Matrix3::identity() * (0.4 * m * r * r),
            }
        }
        Shape::Box {
            center,
            rotation,
            half,
        } => {
            let s = 2.0 * half * mm;
            let m = density_kg_m3 * s.x * s.y * s.z;
            let d = Matrix3::from_diagonal(&Vector3::new(
                m * (s.y * s.y + s.z * s.z) / 12.0,
                m * (s.x * s.x + s.z * s.z) / 12.0,
                m * (s.x * s.x + s.y * s.y) / 12.0,
            ));
            let r = rotation.to_rotation_matrix();
            Inertial {
                mass: m,
                com: *center,
                inertia: r.matrix() * d * r.matrix().transpose(),
            }
        }
    }
}

/// The solids' combined mass properties (parallel axis theorem).
pub fn inertial_of(solids: &[Solid], density_kg_m3: f64) -> Inertial {
    let parts: Vec<Inertial> = solids
        .iter()
        .map(|s| solid_inertial(&s.shape, density_kg_m3))
        .collect();
    let mass: f64 = parts.iter().map(|p| p.mass).sum();
    if mass <= 0.0 {
        return Inertial {
            mass: 0.0,
            com: Vector3::zeros(),
            inertia: Matrix3::zeros(),
        };
    }
    let com = parts.iter().map(|p| p.com * p.mass).sum::<Vector3<f64>>() / mass;
    let inertia = parts
        .iter()
        .map(|p| {
            let c = (p.com - com) * 1e-3;
            p.inertia + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * p.mass
        })
        .sum();
    Inertial { mass, com, inertia }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{fk_all, nominal_hand, random_subject, rng_for, SubjectOptions};
    use handsynth_dualquat::{exp_revolute, pose_distance, Line};
    use std::f64::consts::PI;

    /// FK through the bodies: each hinge turns its body about its origin.
    fn body_fk(bodies: &[Body], q: &[f64]) -> Vec<DualQuat> {
        let mut world: Vec<DualQuat> = Vec::new();
        for b in bodies {
            let mut f = match b.parent {
                Some(p) => world[p] * b.pose_in_parent(bodies),
                None => b.pose,
            };
            if let Some(h) = &b.hinge {
                let l = Line::from_point_dir(&Vector3::zeros(), &h.axis);
                f = f * exp_revolute(&l, q[h.index]);
            }
            world.push(f);
        }
        world
    }

    #[test]
    fn bodies_reproduce_the_product_of_exponentials() {
        let h = nominal_hand();
        let s = random_subject(&h, &SubjectOptions::default(), &mut rng_for(5, 1)).expect("s");
        for m in [h, s] {
            let bodies = model_bodies(&m, &GeometryOptions::default()).expect("bodies");
            assert_eq!(bodies.len(), 1 + m.dof() + m.n_branches());
            assert_eq!(bodies.iter().filter(|b| b.hinge.is_some()).count(), m.dof());
            let mut rng = rng_for(3, 0);
            for _ in 0..50 {
                use rand::Rng;
                let q: Vec<f64> = m
                    .joints()
                    .map(|j| rng.random_range(j.lower..=j.upper))
                    .collect();
                let w = body_fk(&bodies, &q);
                let nails: Vec<DualQuat> = bodies
                    .iter()
                    .zip(&w)
                    .filter(|(b, _)| b.nail_of.is_some())
                    .map(|(_, f)| *f)
                    .collect();
                for (a, b) in fk_all(&m, &q).iter().zip(&nails) {
                    let (ang, d) = pose_distance(a, b);
                    assert!(ang < 1e-12 && d < 1e-9, "{ang} {d}");
                }
            }
        }
    }

    #[test]
    fn names_are_ros_safe_and_unique() {
        let bodies = model_bodies(&nominal_hand(), &GeometryOptions::default()).expect("b");
        let names: Vec<&str> = bodies.iter().map(|b| b.name.as_str()).collect();
        assert_eq!(names[0], "base");
        assert!(names.contains(&"index_MCP_FE") && names.contains(&"thumb_nail"));
        for n in &names {
            assert!(
                n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'),
                "{n}"
            );
        }
        let mut sorted = names.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), names.len());
        assert_eq!(ros_safe("a/b-c d"), "a_b_c_d");
        let mut taken = vec!["x".to_string()];
        assert_eq!(unique("x".into(), &mut taken), "x_2");
    }

    #[test]
    fn hand_geometry_is_plausible() {
        let o = GeometryOptions::default();
        let bodies = model_bodies(&nominal_hand(), &o).expect("b");
        let mass: f64 = bodies.iter().map(|b| b.inertial.mass).sum();
        // A hand weighs about 0.4-0.6 kg; this narrow thesis hand is lighter but not grams.
        assert!((0.05..0.6).contains(&mass), "total mass {mass} kg");
        // The palm box sits on the last wrist joint (PS) and contains every finger's base.
        let ps = bodies.iter().find(|b| b.name == "common_PS").expect("PS");
        assert!(ps.solids.iter().any(|s| s.part == Part::Palm));
        // The index's distal phalanx: a capsule whose dorsal surface touches the nail origin.
        let k = bodies
            .iter()
            .position(|b| b.name == "index_DIP_FE")
            .expect("DIP");
        let b = &bodies[k];
        let Shape::Capsule { from, to, radius } = b.solids[1].shape else {
            panic!("fingertip capsule expected");
        };
        let nail = bodies[k + 1].pose.translation() - b.pose.translation();
        let axis = Line::from_point_dir(&from, &(to - from));
        assert!((axis.distance_to_point(&nail) - radius).abs() < 1e-9);
        assert!(
            (axis.direction() - bodies[k + 1].pose.transform_vector(&Vector3::x())).norm() < 1e-12
        );
        // Every moving body has mass and a positive definite inertia obeying the triangle
        // inequality of principal moments.
        for b in &bodies {
            assert!(b.inertial.mass > 1e-6, "{}", b.name);
            let e = b.inertial.inertia.symmetric_eigen().eigenvalues;
            assert!(e.min() > 0.0, "{}", b.name);
            let (a, bb, c) = (e[0], e[1], e[2]);
            assert!(a + bb >= c * (1.0 - 1e-12) && a + c >= bb && bb + c >= a);
        }
    }

    #[test]
    fn capsule_inertia_matches_its_limits() {
        // A zero-length capsule is a sphere; a long one tends to a thin rod mL²/12.
        let s = solid_inertial(
            &Shape::Capsule {
                from: Vector3::zeros(),
                to: Vector3::zeros(),
                radius: 10.0,
            },
            1000.0,
        );
        let m = 1000.0 * 4.0 / 3.0 * PI * 1e-6;
        assert!((s.mass - m).abs() < 1e-15);
        assert!((s.inertia[(0, 0)] - 0.4 * m * 1e-4).abs() < 1e-15);
        let rod = solid_inertial(
            &Shape::Capsule {
                from: Vector3::zeros(),
                to: Vector3::new(1000.0, 0.0, 0.0),
                radius: 0.1,
            },
            1000.0,
        );
        assert!((rod.inertia[(1, 1)] / (rod.mass / 12.0) - 1.0).abs() < 1e-3);
        assert!(rod.inertia[(0, 0)] < 1e-9 * rod.inertia[(1, 1)] * 1e3);
        // Two equal spheres 2 apart: each contributes m·1² about the middle.
        let two = inertial_of(
            &[
                Solid {
                    shape: Shape::Sphere {
                        center: Vector3::new(-1000.0, 0.0, 0.0),
                        radius: 1.0,
                    },
                    part: Part::Bone,
                },
                Solid {
                    shape: Shape::Sphere {
                        center: Vector3::new(1000.0, 0.0, 0.0),
                        radius: 1.0,
                    },
                    part: Part::Bone,
                },
            ],
            1000.0,
        );
        let m1 = 1000.0 * 4.0 / 3.0 * PI * 1e-9;
        assert!(two.com.norm() < 1e-12);
        assert!((two.inertia[(1, 1)] - 2.0 * (m1 + 0.4 * m1 * 1e-6)).abs() < 1e-18);
    }

    #[test]
    fn bad_options_are_refused() {
        let o = GeometryOptions {
            density_kg_m3: -1.0,
            ..Default::default()
        };
        let e = model_bodies(&nominal_hand(), &o)
            .expect_err("density")
            .to_string();
        assert!(e.contains("density_kg_m3"), "{e}");
    }
}
