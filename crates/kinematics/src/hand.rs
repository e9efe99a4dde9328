//! The nominal anatomical hand (thesis §2.3, Tables 2.2-2.6): 3 wrist joints shared by five
//! fingers of 4, 4, 5, 5 and 5 joints, 26 DoF, with the joint ranges of Table 2.3.
//!
//! # How the tables are read
//! Read literally as textbook D-H (joint angle added to θ, the joint turning about the
//! incoming z), Tables 2.4-2.6 give a hand that cannot be right: the wrist FE and AA axes
//! coincide, the PIP axis is perpendicular to MCP-FE, and the first joint of the third,
//! fourth and thumb chains lies on the PS axis. We therefore build the axes directly from the
//! tables' *numbers*, keeping every length and offset, and write down each choice
//! (also in `docs/THESIS-MAP.md`):
//!
//! * Base frame: origin at the wrist centre; `y` along the forearm towards the fingers (the PS
//!   axis), `x` dorsal (out of the back of the hand), `z = x × y` towards the fourth finger.
//! * Wrist (Table 2.4, read with each twist α applied before its joint, the only reading that
//!   gives three distinct axes): FE about `+z`, AA about `+x`, PS about `+y`, all through the
//!   origin: three mutually perpendicular, concurrent axes.
//! * Fingers (Table 2.5): the CMC-FE row's `d` (71, 71, 65, 63 mm) is the distance from the
//!   wrist centre to the MCP joint along `y`; the MCP-AA row's `d` (−11, 0, 8, 19 mm) is the
//!   finger's offset across the palm along `z`; the MCP-FE, PIP-FE, DIP-FE and TCP rows' `a`
//!   are the lengths MCP→PIP, PIP→DIP, DIP→nail (the DIP row's `a = 0` plus the TCP row's).
//!   MCP-AA (about `+x`) and MCP-FE (about `+z`) intersect at the MCP point; MCP-FE, PIP-FE
//!   and DIP-FE are parallel, as the twists α = ±π/2, 0, 0 of the MCP and PIP rows require.
//! * CMC-FE of the third and fourth fingers (Table 2.5 row 1): read literally its axis would be
//!   the PS axis. It is placed parallel to MCP-FE at the carpometacarpal joint: the proximal
//!   plus distal carpal lengths of Table 2.2 from the wrist centre (15 + 12 = 27 mm for the
//!   third, 15 + 8 = 23 mm for the fourth; these make the row's `d` = carpals + metacarpal:
//!   15 + 12 + 38 = 65, 15 + 8 + 40 = 63), at the finger's offset across the palm.
//! * Thumb (Table 2.6), from its rows in textbook order after the wrist: the CMC-AA row
//!   (θ = −0.4636, d = 13, α = π/2, a = 15) locates the carpometacarpal point; CMC-AA runs
//!   through it parallel to the forearm (read literally it would lie on the PS axis) and
//!   CMC-FE crosses it at right angles in the direction the CMC-FE row's θ = π/3 and
//!   α = 110° give. **Table 2.6's CMC-FE `a = −0.2236 mm` leaves the thumb without a
//!   metacarpal** (its MCP would sit 0.22 mm from the CMC, four axes nearly through one
//!   point, which no data could tell apart); we use Table 2.2's thumb metacarpal, 25 mm,
//!   instead. The MCP pair then intersects; of the two MCP directions the one parallel to
//!   IP-FE is MCP-FE (the textbook reading puts the column labelled MCP-AA there). The IP row
//!   and the TCP row's `a` give the proximal (25 mm) and distal (20 mm) phalanges.
//! * Nails: a frame at the nail point with `x` distal along the last phalanx and `z` out of
//!   the nail (dorsal for the fingers, `x × (IP-FE axis)` for the thumb), where the marker is.
//! * Ranges (Table 2.3 gives one span per joint): flexion joints of the fingers and thumb
//!   (CMC-FE, MCP-FE, PIP-FE, DIP-FE, IP-FE) go from 0 (straight) to the span; abduction
//!   joints and the three wrist joints are symmetric, ±span/2. Positive flexion bends
//!   towards the palm.

use core::f64::consts::PI;

use handsynth_dualquat::{DualQuat, Line};
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::{Branch, Joint, TreeModel};

/// The five fingers, in the project's branch order (the thesis's `v = {4, 4, 5, 5, 5}`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Finger {
    /// Index finger, 4 joints.
    Index,
    /// Middle finger, 4 joints.
    Middle,
    /// Third (ring) finger, 5 joints.
    Third,
    /// Fourth (little) finger, 5 joints.
    Fourth,
    /// Thumb, 5 joints.
    Thumb,
}

impl Finger {
    /// All fingers in branch order.
    pub const ALL: [Finger; 5] = [
        Finger::Index,
        Finger::Middle,
        Finger::Third,
        Finger::Fourth,
        Finger::Thumb,
    ];

    /// The branch name: `index`, `middle`, `third`, `fourth`, `thumb`.
    pub fn name(self) -> &'static str {
        match self {
            Finger::Index => "index",
            Finger::Middle => "middle",
            Finger::Third => "third",
            Finger::Fourth => "fourth",
            Finger::Thumb => "thumb",
        }
    }

    /// Parses a branch name (case-insensitive; `ring` and `little`/`pinky` accepted too).
    pub fn from_name(s: &str) -> Option<Finger> {
        match s.to_ascii_lowercase().as_str() {
            "index" => Some(Finger::Index),
            "middle" => Some(Finger::Middle),
            "third" | "ring" => Some(Finger::Third),
            "fourth" | "little" | "pinky" => Some(Finger::Fourth),
            "thumb" => Some(Finger::Thumb),
            _ => None,
        }
    }

    /// The thesis's forward-kinematics file name (App. D.2.3), e.g. `indexFK.txt`.
    pub fn fk_file_name(self) -> &'static str {
        match self {
            Finger::Index => "indexFK.txt",
            Finger::Middle => "middleFK.txt",
            Finger::Third => "thirdFK.txt",
            Finger::Fourth => "fourthFK.txt",
            Finger::Thumb => "thumbFK.txt",
        }
    }
}

fn deg(x: f64) -> f64 {
    x * PI / 180.0
}

/// Table 2.3 spans (deg), per finger in the order index, middle, third, fourth.
const SPAN_CMC_FE: [f64; 4] = [0.0, 0.0, 20.0, 20.0];
const SPAN_MCP_AA: [f64; 4] = [20.0, 20.0, 20.0, 20.0];
const SPAN_MCP_FE: [f64; 4] = [70.0, 80.0, 90.0, 95.0];
const SPAN_PIP_FE: [f64; 4] = [100.0, 100.0, 100.0, 100.0];
const SPAN_DIP_FE: [f64; 4] = [90.0, 90.0, 90.0, 90.0];
/// Table 2.3 wrist spans (deg): RU-FE, RU-AA, RU-PS.
const SPAN_WRIST: [f64; 3] = [100.0, 80.0, 160.0];
/// Table 2.3 thumb spans (deg): CMC-AA, CMC-FE, MCP-AA, MCP-FE, IP-FE.
const SPAN_THUMB: [f64; 5] = [20.0, 20.0, 20.0, 90.0, 95.0];

/// Table 2.5 CMC-FE row `d`: wrist centre to MCP, mm.
const D_CMC: [f64; 4] = [71.0, 71.0, 65.0, 63.0];
/// Table 2.5 MCP-AA row `d`: offset across the palm, mm.
const D_MCP_AA: [f64; 4] = [-11.0, 0.0, 8.0, 19.0];
/// Table 2.5 MCP-FE row `a`: proximal phalanx, mm.
const A_MCP_FE: [f64; 4] = [30.0, 35.0, 33.0, 24.0];
/// Table 2.5 PIP-FE row `a`: middle phalanx, mm.
const A_PIP_FE: [f64; 4] = [20.0, 26.0, 25.0, 20.0];
/// Table 2.5 DIP-FE row `a` plus TCP row `a`: DIP to nail, mm.
const A_DIP_TCP: [f64; 4] = [18.0, 18.0, 16.0, 15.0];
/// Table 2.2: proximal carpal, mm (all fingers).
const PROXIMAL_CARPAL: f64 = 15.0;
/// Table 2.2: distal carpal per finger, mm, as the CMC-FE `d` column implies
/// (`d` = proximal carpal + distal carpal + metacarpal).
const DISTAL_CARPAL: [f64; 4] = [13.0, 13.0, 12.0, 8.0];
/// Table 2.2: thumb metacarpal, mm (used instead of Table 2.6's CMC-FE a = −0.2236 mm).
const THUMB_METACARPAL: f64 = 25.0;

/// Table 2.6 rows `(θ, d, α, a)`: CMC-AA, CMC-FE, MCP-AA, MCP-FE, IP-FE, TCP (CMC-FE `a`
/// replaced by [`THUMB_METACARPAL`], see the module docs).
fn thumb_rows() -> [(f64, f64, f64, f64); 6] {
    [
        (-0.4636, 13.0, PI / 2.0, 15.0),
        (PI / 3.0, 5.0, deg(110.0), THUMB_METACARPAL),
        (0.0, 0.0, PI / 2.0, 0.0),
        (0.0, 0.0, -PI / 2.0, 25.0),
        (0.0, 0.0, PI / 2.0, 0.0),
        (0.0, 0.0, 0.0, 20.0),
    ]
}

fn sym(span_deg: f64) -> (f64, f64) {
    (-deg(span_deg) / 2.0, deg(span_deg) / 2.0)
}

fn flex(span_deg: f64) -> (f64, f64) {
    (0.0, deg(span_deg))
}

fn joint(name: &str, p: Vector3<f64>, d: Vector3<f64>, (lo, hi): (f64, f64)) -> Joint {
    Joint::new(name, Line::from_point_dir(&p, &d), lo, hi)
}

/// A frame at `origin` with x along `distal` and z along the component of `up` normal to it.
fn nail_frame(origin: Vector3<f64>, distal: Vector3<f64>, up: Vector3<f64>) -> DualQuat {
    let x = distal.normalize();
    let z = (up - x * x.dot(&up)).normalize();
    let y = z.cross(&x);
    let r = Rotation3::from_basis_unchecked(&[x, y, z]);
    DualQuat::from_rotation_translation(&UnitQuaternion::from_rotation_matrix(&r), &origin)
}

/// The wrist: FE, AA, PS (Table 2.4 read as in the module docs).
fn wrist() -> Vec<Joint> {
    let o = Vector3::zeros();
    vec![
        joint("FE", o, Vector3::z(), sym(SPAN_WRIST[0])),
        joint("AA", o, Vector3::x(), sym(SPAN_WRIST[1])),
        joint("PS", o, Vector3::y(), sym(SPAN_WRIST[2])),
    ]
}

fn long_finger(i: usize, name: &str) -> Branch {
    let (y, z, x) = (Vector3::y(), Vector3::z(), Vector3::x());
    let lateral = z * D_MCP_AA[i];
    let mcp = y * D_CMC[i] + lateral;
    let pip = mcp + y * A_MCP_FE[i];
    let dip = pip + y * A_PIP_FE[i];
    let nail = dip + y * A_DIP_TCP[i];
    let mut joints = Vec::new();
    if SPAN_CMC_FE[i] > 0.0 {
        let cmc = y * (PROXIMAL_CARPAL + DISTAL_CARPAL[i]) + lateral;
        joints.push(joint("CMC-FE", cmc, z, flex(SPAN_CMC_FE[i])));
    }
    joints.push(joint("MCP-AA", mcp, x, sym(SPAN_MCP_AA[i])));
    joints.push(joint("MCP-FE", mcp, z, flex(SPAN_MCP_FE[i])));
    joints.push(joint("PIP-FE", pip, z, flex(SPAN_PIP_FE[i])));
    joints.push(joint("DIP-FE", dip, z, flex(SPAN_DIP_FE[i])));
    Branch {
        name: name.to_string(),
        joints,
        tool: nail_frame(nail, y, x),
    }
}

fn thumb() -> Branch {
    // The thumb's rows in textbook D-H order, starting from the wrist's last frame (z along
    // the forearm, x palmar, as Table 2.4 read with twists first leaves it):
    // frame_{i} = frame_{i-1} Z(θ, d) X(α, a).
    let start = DualQuat::from_rotation_translation(
        &UnitQuaternion::from_rotation_matrix(&Rotation3::from_basis_unchecked(&[
            -Vector3::x(),
            Vector3::z(),
            Vector3::y(),
        ])),
        &Vector3::zeros(),
    );
    let rows = thumb_rows();
    let mut frames = vec![start];
    for &(t, d, a_, a) in &rows {
        let f = *frames.last().expect("non-empty") * DualQuat::dh(t, d, a_, a);
        frames.push(f);
    }
    let z_of = |f: &DualQuat| f.transform_vector(&Vector3::z());
    let org = |f: &DualQuat| f.translation();
    // Textbook reading: joint i turns about the z axis of frame i-1.
    let cmc = org(&frames[1]);
    let cmc_fe_dir = z_of(&frames[1]);
    let mcp = org(&frames[3]);
    let (mcp_a, mcp_b) = (z_of(&frames[2]), z_of(&frames[3]));
    let ip = org(&frames[5]);
    let ip_dir = z_of(&frames[4]);
    let nail = org(&frames[6]);
    // Of the two MCP directions, MCP-FE is the one parallel to IP-FE.
    let (mcp_fe, mcp_aa) = if mcp_a.cross(&ip_dir).norm() < mcp_b.cross(&ip_dir).norm() {
        (mcp_a, mcp_b)
    } else {
        (mcp_b, mcp_a)
    };
    let distal = (nail - ip).normalize();
    let joints = vec![
        joint("CMC-AA", cmc, Vector3::y(), sym(SPAN_THUMB[0])),
        joint("CMC-FE", cmc, cmc_fe_dir, flex(SPAN_THUMB[1])),
        joint("MCP-AA", mcp, mcp_aa, sym(SPAN_THUMB[2])),
        joint("MCP-FE", mcp, mcp_fe, flex(SPAN_THUMB[3])),
        joint("IP-FE", ip, ip_dir, flex(SPAN_THUMB[4])),
    ];
    let up = distal.cross(&ip_dir);
    Branch {
        name: "thumb".to_string(),
        joints,
        tool: nail_frame(nail, distal, up),
    }
}

/// The nominal 26-DoF hand: wrist FE, AA, PS, then index (4), middle (4), third (5),
/// fourth (5) and thumb (5), read from Tables 2.2-2.6 as the module docs describe.
pub fn nominal_hand() -> TreeModel {
    let mut branches: Vec<Branch> = Finger::ALL[..4]
        .iter()
        .enumerate()
        .map(|(i, f)| long_finger(i, f.name()))
        .collect();
    branches.push(thumb());
    TreeModel {
        name: "nominal hand (thesis Tables 2.2-2.6)".to_string(),
        common: wrist(),
        branches,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn j<'a>(m: &'a TreeModel, b: &str, n: &str) -> &'a Joint {
        let k = m.branch_index(b).expect("branch");
        m.branches[k]
            .joints
            .iter()
            .find(|j| j.name == n)
            .expect("joint")
    }

    #[test]
    fn topology_is_26_dof() {
        let h = nominal_hand();
        h.validate().expect("valid");
        assert_eq!(h.common.len(), 3);
        assert_eq!(h.joints_per_branch(), vec![4, 4, 5, 5, 5]);
        assert_eq!(h.dof(), 26);
    }

    #[test]
    fn wrist_axes_perpendicular_and_concurrent() {
        let h = nominal_hand();
        let w = &h.common;
        for a in 0..3 {
            for b in (a + 1)..3 {
                assert_relative_eq!(w[a].axis.angle_to(&w[b].axis), PI / 2.0, epsilon = 1e-12);
                assert_relative_eq!(w[a].axis.distance_to(&w[b].axis), 0.0, epsilon = 1e-12);
            }
        }
    }

    #[test]
    fn finger_geometry_is_plausible() {
        let h = nominal_hand();
        for (i, f) in ["index", "middle", "third", "fourth"].iter().enumerate() {
            let (aa, fe) = (j(&h, f, "MCP-AA"), j(&h, f, "MCP-FE"));
            let (pip, dip) = (j(&h, f, "PIP-FE"), j(&h, f, "DIP-FE"));
            // MCP-AA and MCP-FE intersect at right angles.
            assert_relative_eq!(aa.axis.distance_to(&fe.axis), 0.0, epsilon = 1e-12);
            assert_relative_eq!(aa.axis.angle_to(&fe.axis), PI / 2.0, epsilon = 1e-12);
            // MCP-FE, PIP, DIP parallel, spaced by the phalanx lengths of the a column.
            assert_relative_eq!(fe.axis.angle_to(&pip.axis), 0.0, epsilon = 1e-12);
            assert_relative_eq!(pip.axis.angle_to(&dip.axis), 0.0, epsilon = 1e-12);
            assert_relative_eq!(fe.axis.distance_to(&pip.axis), A_MCP_FE[i], epsilon = 1e-9);
            assert_relative_eq!(pip.axis.distance_to(&dip.axis), A_PIP_FE[i], epsilon = 1e-9);
            // The nail lies a(TCP) beyond DIP, distally.
            let k = h.branch_index(f).expect("branch");
            let nail = h.branches[k].tool.translation();
            assert_relative_eq!(
                dip.axis.distance_to_point(&nail),
                A_DIP_TCP[i],
                epsilon = 1e-9
            );
            assert!(nail.y > dip.axis.point().y);
            // Spaced across the palm by the MCP-AA row's d.
            let mcp = fe.axis.closest_point(&aa.axis.point());
            assert_relative_eq!(mcp.z, D_MCP_AA[i], epsilon = 1e-9);
            assert_relative_eq!(mcp.y, D_CMC[i], epsilon = 1e-9);
        }
        // Third and fourth have CMC-FE parallel to MCP-FE but not on it.
        for f in ["third", "fourth"] {
            let (cmc, fe) = (j(&h, f, "CMC-FE"), j(&h, f, "MCP-FE"));
            assert_relative_eq!(cmc.axis.angle_to(&fe.axis), 0.0, epsilon = 1e-12);
            assert!(cmc.axis.distance_to(&fe.axis) > 30.0);
        }
    }

    #[test]
    fn thumb_is_plausible() {
        let h = nominal_hand();
        let t = |n| j(&h, "thumb", n);
        assert!(t("CMC-AA").axis.distance_to(&t("CMC-FE").axis) < 1e-9);
        assert!(t("MCP-AA").axis.distance_to(&t("MCP-FE").axis) < 1e-9);
        assert!(t("MCP-FE").axis.angle_to(&t("IP-FE").axis) < 1e-9);
        assert_relative_eq!(
            t("MCP-FE").axis.distance_to(&t("IP-FE").axis),
            25.0,
            epsilon = 1e-6
        );
        // No thumb axis lies on a wrist axis.
        for w in &h.common {
            for n in ["CMC-AA", "CMC-FE", "MCP-AA", "MCP-FE", "IP-FE"] {
                assert!(
                    !w.axis.same_line(&t(n).axis, 1e-3, 1e-3),
                    "{n} on wrist {}",
                    w.name
                );
            }
        }
        // Thumb on the index side (negative z), palmar (negative x), shorter than the index.
        let nail = h.branches[4].tool.translation();
        let index_nail = h.branches[0].tool.translation();
        assert!(
            nail.z < 0.0 && nail.y < index_nail.y && nail.y > 40.0,
            "{nail:?}"
        );
    }
}
