//! MJCF export for MuJoCo ([`model_to_mjcf`]).
//!
//! * The tree of [`geometry::model_bodies`]: a static `base` body (welded to the world), one
//!   body per joint with a `hinge` joint through the body origin along the fitted axis
//!   direction, and one static body per nail at the nail pose, holding the nail's `site` (its
//!   frame is exactly the nail frame of the kinematics) and its marker box. Body frames have
//!   the base's orientation in the reference configuration, so a fitted axis anywhere in space
//!   is reproduced exactly: MuJoCo's forward kinematics equals the model's product of
//!   exponentials at every configuration, joint angles in the model's order and sense
//!   (`qpos0` is the reference configuration).
//! * Units: metres (the model's mm / 1000), radians (`<compiler angle="radian">`), kg.
//! * Joint ranges are the model's limits (`limited="true"`). Names are the URDF writer's
//!   ROS-safe names: bodies and joints `common_FE`, `index_MCP_FE`, nail bodies and sites
//!   `index_nail`.
//! * Geometry: capsules (bones), a box (palm) and a thin box (marker) per
//!   [`geometry`], coloured by material `skin`, `palm`, `marker`; explicit `<inertial>`
//!   elements from that geometry at its stated density (`inertiafromgeom="false"`, the same
//!   figures as the URDF's).
//! * Contacts: hand geoms have `contype="1" conaffinity="0"`: they collide with the world's
//!   default geoms (`conaffinity="1"`) but not with each other (neighbouring fingers overlap
//!   in the reference pose). Sites are in group 3 (hidden by MuJoCo's default visual options).
//! * Numbers are written in Rust's shortest round-trip form, so MuJoCo reads the same doubles.

use std::fmt::Write as _;

use nalgebra::Vector3;

use super::geometry::{self, Body, GeometryOptions, Part, Shape};
use crate::{Error, TreeModel};

/// Metres per mm.
const M: f64 = 1e-3;

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn v3(v: &Vector3<f64>, scale: f64) -> String {
    format!("{} {} {}", v.x * scale, v.y * scale, v.z * scale)
}

fn material(p: Part) -> &'static str {
    match p {
        Part::Bone => "skin",
        Part::Palm => "palm",
        Part::Marker => "marker",
    }
}

fn write_body(out: &mut String, bodies: &[Body], i: usize, depth: usize) {
    let b = &bodies[i];
    let pad = "  ".repeat(depth);
    let rel = b.pose_in_parent(bodies);
    let q = rel.rotation();
    let _ = write!(
        out,
        "{pad}<body name=\"{}\" pos=\"{}\"",
        b.name,
        v3(&rel.translation(), M)
    );
    if q.angle() != 0.0 {
        let _ = write!(out, " quat=\"{} {} {} {}\"", q.w, q.i, q.j, q.k);
    }
    out.push_str(">\n");
    let inr = &b.inertial;
    let m = &inr.inertia;
    let _ = writeln!(
        out,
        "{pad}  <inertial pos=\"{}\" mass=\"{}\" fullinertia=\"{} {} {} {} {} {}\"/>",
        v3(&inr.com, M),
        inr.mass,
        m[(0, 0)],
        m[(1, 1)],
        m[(2, 2)],
        m[(0, 1)],
        m[(0, 2)],
        m[(1, 2)]
    );
    if let Some(h) = &b.hinge {
        let _ = writeln!(
            out,
            "{pad}  <joint name=\"{}\" type=\"hinge\" pos=\"0 0 0\" axis=\"{}\" limited=\"true\" range=\"{} {}\"/>",
            b.name,
            v3(&h.axis, 1.0),
            h.lower,
            h.upper
        );
    }
    for s in &b.solids {
        let mat = material(s.part);
        match &s.shape {
            Shape::Capsule { from, to, radius } => {
                let _ = writeln!(
                    out,
                    "{pad}  <geom type=\"capsule\" fromto=\"{} {}\" size=\"{}\" material=\"{mat}\"/>",
                    v3(from, M),
                    v3(to, M),
                    radius * M
                );
            }
            Shape::Sphere { center, radius } => {
                let _ = writeln!(
                    out,
                    "{pad}  <geom type=\"sphere\" pos=\"{}\" size=\"{}\" material=\"{mat}\"/>",
                    v3(center, M),
                    radius * M
                );
            }
            Shape::Box {
                center,
                rotation,
                half,
            } => {
                let _ = writeln!(
                    out,
                    "{pad}  <geom type=\"box\" pos=\"{}\" quat=\"{} {} {} {}\" size=\"{}\" material=\"{mat}\"/>",
                    v3(center, M),
                    rotation.w,
                    rotation.i,
                    rotation.j,
                    rotation.k,
                    v3(half, M)
                );
            }
        }
    }
    if b.nail_of.is_some() {
        let _ = writeln!(
            out,
            "{pad}  <site name=\"{}\" pos=\"0 0 0\" quat=\"1 0 0 0\" type=\"box\" size=\"0.004 0.004 0.0005\" group=\"3\"/>",
            b.name
        );
    }
    for (k, c) in bodies.iter().enumerate() {
        if c.parent == Some(i) {
            write_body(out, bodies, k, depth + 1);
        }
    }
    let _ = writeln!(out, "{pad}</body>");
}

/// The model as an MJCF document with the default geometry (see the module docs).
pub fn model_to_mjcf(model: &TreeModel) -> Result<String, Error> {
    model_to_mjcf_with(model, &GeometryOptions::default())
}

/// The model as an MJCF document with the given geometry options.
pub fn model_to_mjcf_with(model: &TreeModel, opts: &GeometryOptions) -> Result<String, Error> {
    let bodies = geometry::model_bodies(model, opts)?;
    let mut s = String::new();
    let _ = writeln!(s, "<mujoco model=\"{}\">", xml_escape(&model.name));
    let _ = writeln!(
        s,
        "  <!-- written by handsynth: metres, radians, kg; density {} kg/m^3; \
         sites <branch>_nail are the nail frames -->",
        opts.density_kg_m3
    );
    s.push_str(
        "  <compiler angle=\"radian\" inertiafromgeom=\"false\" autolimits=\"true\"/>\n  \
         <default>\n    <geom contype=\"1\" conaffinity=\"0\" condim=\"3\"/>\n  </default>\n  \
         <asset>\n    <material name=\"skin\" rgba=\"0.87 0.69 0.58 1\"/>\n    \
         <material name=\"palm\" rgba=\"0.80 0.60 0.50 1\"/>\n    \
         <material name=\"marker\" rgba=\"1 1 1 1\"/>\n  </asset>\n  <worldbody>\n",
    );
    write_body(&mut s, &bodies, 0, 2);
    s.push_str("  </worldbody>\n</mujoco>\n");
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nominal_hand;

    #[test]
    fn hand_mjcf_has_every_joint_site_and_geom() {
        let h = nominal_hand();
        let x = model_to_mjcf(&h).expect("mjcf");
        assert_eq!(x.matches("type=\"hinge\"").count(), 26);
        assert_eq!(x.matches("<site ").count(), 5);
        assert_eq!(x.matches("<body ").count(), 1 + 26 + 5);
        assert_eq!(x.matches("</body>").count(), 1 + 26 + 5);
        assert!(x.contains("<site name=\"thumb_nail\""));
        assert!(x.contains("type=\"capsule\"") && x.contains("material=\"palm\""));
        assert_eq!(x.matches("material=\"marker\"/>").count(), 5);
        assert!(x.contains("angle=\"radian\""));
        // Every material, body, joint and site name is ROS safe (the model name is `model=`).
        for part in x.split(" name=\"").skip(1) {
            let n = &part[..part.find('"').expect("closing quote")];
            assert!(
                n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'),
                "{n}"
            );
        }
        // The limits are the model's, to the last digit.
        let j = &h.branches[0].joints[1];
        assert!(x.contains(&format!("range=\"{} {}\"", j.lower, j.upper)));
        let named = xml_escape("a<b & \"c\"");
        assert_eq!(named, "a&lt;b &amp; &quot;c&quot;");
    }
}
