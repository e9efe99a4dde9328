//! URDF export and import of tree models (ROS's robot description; robot hands such as the
//! Shadow or Allegro hand ship as URDF), through `urdf-rs`.
//!
//! # Export ([`model_to_urdf`])
//! * URDF is in SI units: lengths are written in **metres** (the model's mm / 1000), angles in
//!   radians.
//! * Links and joints are the bodies of [`geometry::model_bodies`], with ROS-safe names
//!   (`[A-Za-z0-9_]`, no `/`, which ROS tf discourages): link `base`, then one link per joint
//!   named like its joint, `common_<joint>` and `<branch>_<joint>` (the qualified names of
//!   [`TreeModel::qualified_joint_names`] with every other character, such as `-` and `/`,
//!   turned into `_`: `index/MCP-FE` is `index_MCP_FE`), and one link per branch,
//!   `<branch>_nail`, on a fixed joint of the same name at the nail pose.
//! * Every joint link's frame has the base's orientation in the reference configuration and
//!   its origin at its joint's axis point (the point nearest the previous joint's point, the
//!   first nearest the base origin); the joint's `<axis>` is the axis direction. Forward
//!   kinematics of the URDF equals the model's product of exponentials. Numbers are written in
//!   their shortest round-trip form, so readers get the same doubles.
//! * Limits are the joint limits. URDF requires `effort` and `velocity` on revolute joints:
//!   we write 1 (N·m, rad/s) as placeholders without physical meaning.
//! * Geometry (`<visual>` and `<collision>` alike): the capsules, palm box and nail marker
//!   boxes of [`geometry`]. URDF has no capsule, so each is a cylinder with a sphere at each
//!   end; materials `skin`, `palm`, `marker`. `<inertial>`: mass, centre and inertia tensor of
//!   that geometry at 1100 kg/m³ (the exact capsules; see [`geometry`]).
//!
//! # Import ([`model_from_urdf`])
//! Any URDF whose joints form a common chain followed by serial branches: from the root link
//! the chain is common while each link has one child joint; at the first link with several,
//! each child subtree is a branch and must not split again. `revolute` and `continuous` joints
//! become joints (continuous ones with limits `[−π, π]`); `fixed` joints are folded into the
//! transforms; the leaf link of each branch is its tool (named after it, a `_nail` or `/nail`
//! suffix removed; joint names lose a `common_`/`<branch>_` or `common/`/`<branch>/` prefix, so a
//! file written here reads back with `-` in joint names as `_`). A URDF that never splits is one branch with an empty common chain. Prismatic,
//! floating, planar and spherical joints, and `mimic` couplings, are refused: the model has no
//! place for them.

use std::collections::HashMap;
use std::path::Path;

use handsynth_dualquat::{DualQuat, Line};
use nalgebra::{Rotation3, UnitQuaternion, Vector3};

use super::geometry;
use crate::limits::MAX_XML_DEPTH;
use crate::{Branch, Error, Joint, TreeModel};

/// Metres per model unit (mm).
const M_PER_MM: f64 = 1e-3;

fn data_err(path: &Path, message: String) -> Error {
    Error::Data {
        context: path.display().to_string(),
        message,
    }
}

fn pose(xyz_mm: &Vector3<f64>, rot: &UnitQuaternion<f64>) -> urdf_rs::Pose {
    let (r, p, y) = rot.euler_angles();
    urdf_rs::Pose {
        xyz: urdf_rs::Vec3([
            xyz_mm.x * M_PER_MM,
            xyz_mm.y * M_PER_MM,
            xyz_mm.z * M_PER_MM,
        ]),
        rpy: urdf_rs::Vec3([r, p, y]),
    }
}

fn m3(v: &Vector3<f64>) -> urdf_rs::Vec3 {
    urdf_rs::Vec3([v.x * M_PER_MM, v.y * M_PER_MM, v.z * M_PER_MM])
}

/// The URDF shapes of one solid: a capsule as a cylinder and two spheres.
fn urdf_shapes(s: &geometry::Solid) -> Vec<(urdf_rs::Pose, urdf_rs::Geometry)> {
    use geometry::Shape;
    let at = |c: &Vector3<f64>| urdf_rs::Pose {
        xyz: m3(c),
        rpy: urdf_rs::Vec3([0.0; 3]),
    };
    let sphere = |r: f64| urdf_rs::Geometry::Sphere {
        radius: r * M_PER_MM,
    };
    match &s.shape {
        Shape::Sphere { center, radius } => vec![(at(center), sphere(*radius))],
        Shape::Capsule { from, to, radius } => {
            let d = to - from;
            // Cylinders are along their frame's z.
            let rot = UnitQuaternion::rotation_between(&Vector3::z(), &d).unwrap_or_else(|| {
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), core::f64::consts::PI)
            });
            vec![
                (
                    pose(&(0.5 * (from + to)), &rot),
                    urdf_rs::Geometry::Cylinder {
                        radius: radius * M_PER_MM,
                        length: d.norm() * M_PER_MM,
                    },
                ),
                (at(from), sphere(*radius)),
                (at(to), sphere(*radius)),
            ]
        }
        Shape::Box {
            center,
            rotation,
            half,
        } => vec![(
            pose(center, rotation),
            urdf_rs::Geometry::Box {
                size: urdf_rs::Vec3([
                    2.0 * half.x * M_PER_MM,
                    2.0 * half.y * M_PER_MM,
                    2.0 * half.z * M_PER_MM,
                ]),
            },
        )],
    }
}

fn material_name(p: geometry::Part) -> &'static str {
    match p {
        geometry::Part::Bone => "skin",
        geometry::Part::Palm => "palm",
        geometry::Part::Marker => "marker",
    }
}

fn link(b: &geometry::Body) -> urdf_rs::Link {
    let i = &b.inertial;
    let mut visual = Vec::new();
    let mut collision = Vec::new();
    for s in &b.solids {
        for (origin, geometry) in urdf_shapes(s) {
            visual.push(urdf_rs::Visual {
                name: None,
                origin: origin.clone(),
                geometry: geometry.clone(),
                material: Some(urdf_rs::Material {
                    name: material_name(s.part).into(),
                    color: None,
                    texture: None,
                }),
            });
            collision.push(urdf_rs::Collision {
                name: None,
                origin,
                geometry,
            });
        }
    }
    urdf_rs::Link {
        name: b.name.clone(),
        inertial: urdf_rs::Inertial {
            origin: urdf_rs::Pose {
                xyz: m3(&i.com),
                rpy: urdf_rs::Vec3([0.0; 3]),
            },
            mass: urdf_rs::Mass { value: i.mass },
            inertia: urdf_rs::Inertia {
                ixx: i.inertia[(0, 0)],
                ixy: i.inertia[(0, 1)],
                ixz: i.inertia[(0, 2)],
                iyy: i.inertia[(1, 1)],
                iyz: i.inertia[(1, 2)],
                izz: i.inertia[(2, 2)],
            },
        },
        visual,
        collision,
    }
}

fn joint(
    name: String,
    kind: urdf_rs::JointType,
    parent: &str,
    child: &str,
    origin: urdf_rs::Pose,
    axis: Vector3<f64>,
    limits: (f64, f64),
) -> urdf_rs::Joint {
    urdf_rs::Joint {
        name,
        joint_type: kind,
        origin,
        parent: urdf_rs::LinkName {
            link: parent.to_string(),
        },
        child: urdf_rs::LinkName {
            link: child.to_string(),
        },
        axis: urdf_rs::Axis {
            xyz: urdf_rs::Vec3([axis.x, axis.y, axis.z]),
        },
        limit: urdf_rs::JointLimit {
            lower: limits.0,
            upper: limits.1,
            effort: 1.0,
            velocity: 1.0,
            ..Default::default()
        },
        calibration: None,
        dynamics: None,
        mimic: None,
        safety_controller: None,
    }
}

fn color(name: &str, rgba: [f64; 4]) -> urdf_rs::Material {
    urdf_rs::Material {
        name: name.into(),
        color: Some(urdf_rs::Color {
            rgba: urdf_rs::Vec4(rgba),
        }),
        texture: None,
    }
}

/// The model as a URDF document with the default geometry (see the module docs).
pub fn model_to_urdf(model: &TreeModel) -> Result<String, Error> {
    model_to_urdf_with(model, &geometry::GeometryOptions::default())
}

/// The model as a URDF document with the given geometry options (see the module docs).
pub fn model_to_urdf_with(
    model: &TreeModel,
    opts: &geometry::GeometryOptions,
) -> Result<String, Error> {
    let bodies = geometry::model_bodies(model, opts)?;
    let links = bodies.iter().map(link).collect();
    let joints = bodies
        .iter()
        .filter_map(|b| {
            let parent = &bodies[b.parent?];
            let rel = b.pose_in_parent(&bodies);
            let origin = pose(&rel.translation(), &rel.rotation());
            Some(match &b.hinge {
                Some(h) => joint(
                    b.name.clone(),
                    urdf_rs::JointType::Revolute,
                    &parent.name,
                    &b.name,
                    origin,
                    h.axis,
                    (h.lower, h.upper),
                ),
                None => joint(
                    b.name.clone(),
                    urdf_rs::JointType::Fixed,
                    &parent.name,
                    &b.name,
                    origin,
                    Vector3::x(),
                    (0.0, 0.0),
                ),
            })
        })
        .collect();
    let robot = urdf_rs::Robot {
        name: model.name.clone(),
        version: None,
        links,
        joints,
        materials: vec![
            color("skin", [0.87, 0.69, 0.58, 1.0]),
            color("palm", [0.80, 0.60, 0.50, 1.0]),
            color("marker", [1.0, 1.0, 1.0, 1.0]),
        ],
    };
    urdf_rs::write_to_string(&robot).map_err(|e| Error::InvalidModel(format!("URDF writer: {e}")))
}

/// A model from URDF text (see the module docs). `path` names the source in errors.
///
/// Elements nested deeper than [`MAX_XML_DEPTH`] are refused by a streaming pre-scan
/// ([`check_xml_depth`]) before the text reaches `urdf-rs`, whose XML parsers recurse once
/// per element and would overflow the stack (an abort) on `<a><a><a>…`.
pub fn model_from_urdf(text: &str, path: &Path) -> Result<TreeModel, Error> {
    check_xml_depth(text, path)?;
    let robot = urdf_rs::read_from_string(text).map_err(|e| Error::Parse {
        path: path.to_path_buf(),
        line: 0,
        expected: "a URDF robot description".into(),
        found: e.to_string(),
    })?;
    let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
    let mut is_child: HashMap<&str, &str> = HashMap::new();
    for j in &robot.joints {
        if let Some(other) = is_child.insert(&j.child.link, &j.name) {
            return Err(data_err(
                path,
                format!(
                    "link `{}` is the child of two joints (`{other}`, `{}`): not a tree",
                    j.child.link, j.name
                ),
            ));
        }
        children.entry(&j.parent.link).or_default().push(j);
    }
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|n| !is_child.contains_key(n))
        .collect();
    let [root] = roots[..] else {
        return Err(data_err(
            path,
            format!(
                "expected exactly one root link, found {}: {}",
                roots.len(),
                roots.join(", ")
            ),
        ));
    };

    // Walks one step along `j`: the child's frame, and the joint if it moves.
    let step = |frame: &DualQuat, j: &urdf_rs::Joint| -> Result<(DualQuat, Option<Joint>), Error> {
        let xyz = Vector3::from(j.origin.xyz.0) / M_PER_MM;
        let [r, p, y] = j.origin.rpy.0;
        if !xyz.iter().chain(&[r, p, y]).all(|c| c.is_finite()) {
            return Err(data_err(
                path,
                format!("joint `{}`: origin is not finite", j.name),
            ));
        }
        let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_euler_angles(r, p, y));
        let f = *frame * DualQuat::from_rotation_translation(&rot, &xyz);
        if j.mimic.is_some() {
            return Err(data_err(
                path,
                format!(
                    "joint `{}` mimics another joint; coupled joints are not supported",
                    j.name
                ),
            ));
        }
        let (lo, hi) = match j.joint_type {
            urdf_rs::JointType::Fixed => return Ok((f, None)),
            urdf_rs::JointType::Revolute => (j.limit.lower, j.limit.upper),
            urdf_rs::JointType::Continuous => (-core::f64::consts::PI, core::f64::consts::PI),
            ref other => {
                return Err(data_err(
                    path,
                    format!(
                        "joint `{}` is {other:?}; only revolute, continuous and fixed joints are supported",
                        j.name
                    ),
                ))
            }
        };
        let a = Vector3::from(j.axis.xyz.0);
        let dir = f.transform_vector(&a);
        let axis = Line::try_from_point_dir(&f.translation(), &dir).ok_or_else(|| {
            data_err(
                path,
                format!("joint `{}`: axis {a:?} is zero or not finite", j.name),
            )
        })?;
        Ok((f, Some(Joint::new(j.name.clone(), axis, lo, hi))))
    };

    // The common chain.
    let mut common = Vec::new();
    let mut frame = DualQuat::identity();
    let mut at = root;
    loop {
        let kids = children.get(at).map_or(&[][..], Vec::as_slice);
        if kids.len() != 1 {
            break;
        }
        let (f, j) = step(&frame, kids[0])?;
        frame = f;
        common.extend(j);
        at = &kids[0].child.link;
    }
    let split = children.get(at).map_or(&[][..], Vec::as_slice);
    let mut branches = Vec::new();
    if split.is_empty() {
        // A serial chain: one branch.
        branches.push(Branch {
            name: branch_name(at),
            joints: std::mem::take(&mut common),
            tool: frame,
        });
    }
    for first in split {
        let (mut f, j) = step(&frame, first)?;
        let mut js: Vec<Joint> = j.into_iter().collect();
        let mut at = first.child.link.as_str();
        loop {
            let kids = children.get(at).map_or(&[][..], Vec::as_slice);
            match kids {
                [] => break,
                [k] => {
                    let (nf, j) = step(&f, k)?;
                    f = nf;
                    js.extend(j);
                    at = &k.child.link;
                }
                _ => {
                    return Err(data_err(
                        path,
                        format!(
                            "link `{at}` splits a branch again; only a common chain followed by serial branches is supported"
                        ),
                    ))
                }
            }
        }
        branches.push(Branch {
            name: branch_name(at),
            joints: js,
            tool: f,
        });
    }
    // Names: strip the chain prefix our export writes.
    // Both the current `common_FE` and the older `common/FE` forms.
    for j in &mut common {
        if let Some(s) = j
            .name
            .strip_prefix("common_")
            .or_else(|| j.name.strip_prefix("common/"))
        {
            j.name = s.to_string();
        }
    }
    for b in &mut branches {
        let (pre, old) = (format!("{}_", b.name), format!("{}/", b.name));
        for j in &mut b.joints {
            if let Some(s) = j
                .name
                .strip_prefix(&pre)
                .or_else(|| j.name.strip_prefix(&old))
            {
                j.name = s.to_string();
            }
        }
    }
    let m = TreeModel {
        name: robot.name.clone(),
        common,
        branches,
    };
    m.validate().map_err(|e| data_err(path, e.to_string()))?;
    Ok(m)
}

/// 1-based line of byte offset `at` in `text`.
fn line_at(text: &str, at: u64) -> usize {
    let at = usize::try_from(at).unwrap_or(usize::MAX).min(text.len());
    1 + text.as_bytes()[..at]
        .iter()
        .filter(|&&c| c == b'\n')
        .count()
}

/// Refuses XML whose elements nest deeper than [`MAX_XML_DEPTH`], or that is not well formed,
/// with the line where it happens. A streaming pass of `quick-xml` (no recursion, no tree
/// built), so it is cheap and safe on any input.
pub fn check_xml_depth(text: &str, path: &Path) -> Result<(), Error> {
    use quick_xml::events::Event;
    let mut r = quick_xml::Reader::from_str(text);
    let mut depth = 0usize;
    loop {
        match r.read_event() {
            Ok(Event::Start(_)) => {
                depth += 1;
                if depth > MAX_XML_DEPTH {
                    return Err(Error::Limit {
                        context: format!(
                            "{}:{}",
                            path.display(),
                            line_at(text, r.buffer_position())
                        ),
                        what: "the nesting depth of XML elements".into(),
                        value: format!("more than {MAX_XML_DEPTH}"),
                        limit: format!("{MAX_XML_DEPTH} levels"),
                    });
                }
            }
            Ok(Event::End(_)) => depth = depth.saturating_sub(1),
            Ok(Event::Eof) => return Ok(()),
            Ok(_) => {}
            Err(e) => {
                return Err(Error::Parse {
                    path: path.to_path_buf(),
                    line: line_at(text, r.error_position()),
                    expected: "well-formed XML (a URDF robot description)".into(),
                    found: e.to_string(),
                })
            }
        }
    }
}

fn branch_name(leaf: &str) -> String {
    leaf.strip_suffix("_nail")
        .or_else(|| leaf.strip_suffix("/nail"))
        .unwrap_or(leaf)
        .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{fk_all, nominal_hand, random_subject, rng_for, SubjectOptions};
    use handsynth_dualquat::pose_distance;
    use rand::Rng;

    #[test]
    fn hand_round_trips_through_urdf() {
        let h = nominal_hand();
        let text = model_to_urdf(&h).expect("write");
        assert_eq!(text.matches("type=\"revolute\"").count(), 26);
        assert_eq!(text.matches("_nail\"").count(), 5 * 3); // link, joint, child
        assert!(!text.contains("value=\"0\""), "no zero masses");
        assert!(
            !text.contains("common/") && !text.contains("index/"),
            "ROS-safe names"
        );
        let robot = urdf_rs::read_from_string(&text).expect("parses");
        assert_eq!(robot.joints.len(), 31);
        for n in robot
            .links
            .iter()
            .map(|l| &l.name)
            .chain(robot.joints.iter().map(|j| &j.name))
        {
            assert!(
                n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'),
                "{n}"
            );
        }
        let nails: Vec<&urdf_rs::Link> = robot
            .links
            .iter()
            .filter(|l| l.name.ends_with("_nail"))
            .collect();
        assert_eq!(nails.len(), 5);
        // Each nail carries its marker square (8 mm x 8 mm x 1 mm, in metres), visual and
        // collision; every link has geometry and a mass from it.
        for l in &nails {
            assert!(matches!(
                l.visual[0].geometry,
                urdf_rs::Geometry::Box { ref size } if (size[0] - 0.008).abs() < 1e-15
                    && (size[2] - 0.001).abs() < 1e-15
            ));
            assert_eq!(l.collision.len(), 1);
        }
        for l in &robot.links {
            assert!(
                !l.visual.is_empty() && l.visual.len() == l.collision.len(),
                "{}",
                l.name
            );
            assert!(l.inertial.mass.value > 1e-6, "{}", l.name);
        }
        let cylinders = text.matches("<cylinder").count();
        assert!(cylinders >= 2 * 14, "capsules as cylinders: {cylinders}");
        let back = model_from_urdf(&text, Path::new("hand.urdf")).expect("read");
        assert_eq!(back.dof(), 26);
        let safe: Vec<String> = h
            .qualified_joint_names()
            .iter()
            .map(|n| n.replace('-', "_"))
            .collect();
        assert_eq!(back.qualified_joint_names(), safe);
        assert_eq!(
            back.branches.iter().map(|b| &b.name).collect::<Vec<_>>(),
            h.branches.iter().map(|b| &b.name).collect::<Vec<_>>()
        );
        assert_eq!(back.limits(), h.limits());
        for (a, b) in h.joints().zip(back.joints()) {
            assert!(a.axis.angle_to(&b.axis) < 1e-12 && a.axis.distance_to(&b.axis) < 1e-9);
            assert!(a.axis.direction().dot(b.axis.direction()) > 0.0);
        }
        let mut rng = rng_for(4, 0);
        for _ in 0..100 {
            let q: Vec<f64> = (0..26).map(|_| rng.random_range(-3.0..3.0)).collect();
            for (x, y) in fk_all(&h, &q).iter().zip(fk_all(&back, &q)) {
                let (ang, d) = pose_distance(x, &y);
                assert!(ang < 1e-12 && d < 1e-9, "{ang} {d}");
            }
        }
    }

    #[test]
    fn subject_round_trips_through_urdf() {
        let s = random_subject(
            &nominal_hand(),
            &SubjectOptions::default(),
            &mut rng_for(8, 1),
        )
        .expect("subject");
        let back = model_from_urdf(&model_to_urdf(&s).expect("w"), Path::new("s.urdf")).expect("r");
        for (a, b) in s.joints().zip(back.joints()) {
            assert!(a.axis.angle_to(&b.axis) < 1e-12 && a.axis.distance_to(&b.axis) < 1e-9);
        }
    }

    #[test]
    fn older_slash_names_still_read() {
        // The form written before names were made ROS safe.
        let old = r#"<robot name="h">
          <link name="base"/><link name="common/FE"/><link name="index/MCP-FE"/>
          <link name="middle/MCP-FE"/><link name="index/nail"/><link name="middle/nail"/>
          <joint name="common/FE" type="revolute"><parent link="base"/><child link="common/FE"/>
            <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
          <joint name="index/MCP-FE" type="revolute"><parent link="common/FE"/><child link="index/MCP-FE"/>
            <origin xyz="0 0.07 0"/><axis xyz="0 0 1"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint>
          <joint name="middle/MCP-FE" type="revolute"><parent link="common/FE"/><child link="middle/MCP-FE"/>
            <origin xyz="0 0.07 0.01"/><axis xyz="0 0 1"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint>
          <joint name="index/nail" type="fixed"><parent link="index/MCP-FE"/><child link="index/nail"/>
            <origin xyz="0 0.05 0"/></joint>
          <joint name="middle/nail" type="fixed"><parent link="middle/MCP-FE"/><child link="middle/nail"/>
            <origin xyz="0 0.05 0"/></joint>
        </robot>"#;
        let m = model_from_urdf(old, Path::new("old.urdf")).expect("old names");
        assert_eq!(
            m.qualified_joint_names(),
            ["common/FE", "index/MCP-FE", "middle/MCP-FE"]
        );
    }

    #[test]
    fn deep_xml_is_refused_before_urdf_rs_sees_it() {
        // The issue's reproduction: 20,000 nested elements (a stack overflow in urdf-rs).
        let deep = format!(
            "<robot name=\"r\"><link name=\"b\"/>{}",
            "<a>".repeat(20_000)
        );
        let e = model_from_urdf(&deep, Path::new("d.urdf"))
            .expect_err("deep")
            .to_string();
        assert!(
            e.contains("d.urdf:1") && e.contains("nesting depth of XML") && e.contains("64"),
            "{e}"
        );
        // Exactly at the limit passes the pre-scan (the robot element is level 1).
        let n = MAX_XML_DEPTH - 1;
        let ok = format!(
            "<robot name=\"r\">{}{}</robot>",
            "<a>".repeat(n),
            "</a>".repeat(n)
        );
        check_xml_depth(&ok, Path::new("ok.urdf")).expect("at the limit");
        // Malformed XML is refused by the same pass, located.
        let e = check_xml_depth("<robot>\n<link></joint></robot>", Path::new("m.urdf"))
            .expect_err("mismatched")
            .to_string();
        assert!(
            e.contains("m.urdf:2") && e.contains("well-formed XML"),
            "{e}"
        );
    }

    #[test]
    fn serial_chain_and_bad_urdfs() {
        let serial = r#"<robot name="arm">
          <link name="a"/><link name="b"/><link name="tip"/>
          <joint name="j1" type="revolute"><parent link="a"/><child link="b"/>
            <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
          <joint name="j2" type="continuous"><parent link="b"/><child link="tip"/>
            <origin xyz="0.2 0 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/></joint>
        </robot>"#;
        let m = model_from_urdf(serial, Path::new("arm.urdf")).expect("serial");
        assert!(m.common.is_empty());
        assert_eq!(m.branches.len(), 1);
        assert_eq!(m.branches[0].name, "tip");
        assert_eq!(m.dof(), 2);
        // j2's axis: child z turned by +90° about x is -y, through (200, 0, 100) mm.
        let a = &m.branches[0].joints[1].axis;
        assert!((a.direction() - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-12);
        assert!(a.distance_to_point(&Vector3::new(200.0, 0.0, 100.0)) < 1e-9);

        let prismatic = serial.replace("continuous", "prismatic");
        let e = model_from_urdf(&prismatic, Path::new("arm.urdf"))
            .expect_err("prismatic")
            .to_string();
        assert!(e.contains("arm.urdf") && e.contains("Prismatic"), "{e}");
        let e = model_from_urdf("<robot name=\"x\"><link", Path::new("bad.urdf"))
            .expect_err("truncated")
            .to_string();
        assert!(e.contains("bad.urdf") && e.contains("URDF"), "{e}");
        let zero_axis =
            serial.replace("<axis xyz=\"0 0 1\"/><limit", "<axis xyz=\"0 0 0\"/><limit");
        let e = model_from_urdf(&zero_axis, Path::new("arm.urdf"))
            .expect_err("zero")
            .to_string();
        assert!(e.contains("`j1`: axis"), "{e}");
    }
}
