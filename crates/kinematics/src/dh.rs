//! Denavit-Hartenberg serial chains (thesis §2.2, eqs. 2.1, 2.2) and their conversion to and
//! from joint axes (the product-of-exponentials form, eqs. 4.27, 4.28).
//!
//! # Convention (textbook, "classic" D-H)
//! Link `i` (1-based) is `Tᵢ = Z(θᵢ + qᵢ, dᵢ) X(αᵢ, aᵢ)` ([`DualQuat::dh`], thesis eq. 2.1):
//! joint `i` turns about the `z` axis of frame `i−1`, and the chain's pose is
//! `D(q) = G T₁(q₁) ⋯ Tₙ(qₙ) H` (eq. 2.2) with `G` the base (`base_from_frame0`) and `H` the
//! tool (`frame_n_from_tool`).
//!
//! # Extracting D-H parameters from axes ([`DhChain::from_axes`])
//! Frame `i−1`'s `z` is joint `i`'s axis, with the axis's direction (so a positive `qᵢ` turns
//! the same way in both forms). Frame `i`'s `x` is the common normal from axis `i` to axis
//! `i+1`, its origin the normal's foot on axis `i+1`. After the last joint a virtual axis, the
//! tool's `z` line, plays axis `n+1`. The degenerate cases get these conventions:
//!
//! * **Frame 0** has its origin at the point of axis 1 nearest the base origin, and `x` the base
//!   `x` projected onto the plane normal to the axis (the base `y` when `x` is along the axis).
//! * **Intersecting axes** (common normal shorter than [`DH_LENGTH_TOLERANCE`]): `xᵢ = zᵢ₋₁ × zᵢ`
//!   (so `αᵢ ∈ (0, π)`), the origin at the intersection; `aᵢ` keeps the (tiny, signed) length.
//! * **Parallel axes** (`‖zᵢ₋₁ × zᵢ‖ <` [`DH_PARALLEL_TOLERANCE`]): the common normal is not
//!   unique; we take the one through frame `i−1`'s origin, so `dᵢ = 0` (the textbook choice),
//!   and `αᵢ` is `0` or `π`.
//! * **Coincident axes** (parallel and closer than [`DH_LENGTH_TOLERANCE`]): `xᵢ = xᵢ₋₁`, so
//!   `θᵢ = dᵢ = aᵢ = 0` and `αᵢ` is `0` or `π`.
//!
//! Near-parallel axes that are not within the tolerance have a unique common normal whose foot
//! can lie far away (`dᵢ` large): the D-H form is exact there but ill-conditioned, the known
//! weakness of D-H parameters that the axis (Plücker) form used everywhere else avoids. The
//! D-H parameters are therefore informational output (model files, `handsynth model --format
//! dh`); the project's computations use the axes.

use handsynth_dualquat::{dh_matrix, DualQuat, Line};
use nalgebra::{Matrix4, Rotation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::TreeModel;

/// Common normals shorter than this (mm) count as intersections.
pub const DH_LENGTH_TOLERANCE: f64 = 1e-9;
/// Axes whose directions' cross product is shorter than this count as parallel.
pub const DH_PARALLEL_TOLERANCE: f64 = 1e-12;

/// One D-H row: `Z(θ + q, d) X(α, a)` (thesis eq. 2.1). Angles in rad, lengths in mm.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DhParams {
    /// Rotation about the incoming `z` at zero joint angle.
    pub theta: f64,
    /// Translation along the incoming `z`.
    pub d: f64,
    /// Twist: rotation about the new `x`.
    pub alpha: f64,
    /// Length: translation along the new `x`.
    pub a: f64,
}

impl DhParams {
    /// A row.
    pub fn new(theta: f64, d: f64, alpha: f64, a: f64) -> Self {
        Self { theta, d, alpha, a }
    }

    /// The link transform at joint angle `q` as a dual quaternion.
    pub fn transform(&self, q: f64) -> DualQuat {
        DualQuat::dh(self.theta + q, self.d, self.alpha, self.a)
    }

    /// The link transform at joint angle `q` as a 4×4 matrix.
    pub fn matrix(&self, q: f64) -> Matrix4<f64> {
        dh_matrix(self.theta + q, self.d, self.alpha, self.a)
    }
}

/// A serial chain in D-H form: `D(q) = G T₁(q₁) ⋯ Tₙ(qₙ) H` (thesis eq. 2.2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DhChain {
    /// `G`: the base frame of the chain's frame 0.
    pub base: DualQuat,
    /// One row per joint, proximal to distal.
    pub links: Vec<DhParams>,
    /// `H`: the tool in the last link's frame.
    pub tool: DualQuat,
}

impl DhChain {
    /// Forward kinematics `G T₁(q₁) ⋯ Tₙ(qₙ) H` with dual quaternions.
    ///
    /// # Panics
    /// When `q.len()` differs from the number of links.
    #[track_caller]
    pub fn fk(&self, q: &[f64]) -> DualQuat {
        assert_eq!(q.len(), self.links.len(), "one angle per link");
        self.links
            .iter()
            .zip(q)
            .fold(self.base, |acc, (l, &t)| acc * l.transform(t))
            * self.tool
    }

    /// Forward kinematics with 4×4 matrices (the textbook computation of eq. 2.2).
    ///
    /// # Panics
    /// When `q.len()` differs from the number of links.
    #[track_caller]
    pub fn fk_matrix(&self, q: &[f64]) -> Matrix4<f64> {
        assert_eq!(q.len(), self.links.len(), "one angle per link");
        self.links
            .iter()
            .zip(q)
            .fold(self.base.to_matrix4(), |acc, (l, &t)| acc * l.matrix(t))
            * self.tool.to_matrix4()
    }

    /// The joint axes at zero joint angles, in the base frame: axis `i` is the `z` line of
    /// `G T₁(0) ⋯ Tᵢ₋₁(0)`. With [`DhChain::tool_at_zero`] they give the same forward
    /// kinematics as a product of exponentials (eq. 4.28).
    pub fn axes(&self) -> Vec<Line> {
        let mut out = Vec::with_capacity(self.links.len());
        let mut f = self.base;
        for l in &self.links {
            out.push(z_line(&f));
            f = f * l.transform(0.0);
        }
        out
    }

    /// The tool pose at zero joint angles, `D(0)`.
    pub fn tool_at_zero(&self) -> DualQuat {
        self.fk(&vec![0.0; self.links.len()])
    }

    /// D-H parameters of the serial chain with the given joint axes (in the reference
    /// configuration) and tool pose there (`base_from_tool`), by the common-normal
    /// construction and the conventions of the module docs. `D(q)` of the result equals the
    /// product of exponentials of `axes` times `tool` for every `q`.
    pub fn from_axes(axes: &[Line], tool: &DualQuat) -> DhChain {
        let tool_z = z_line(tool);
        let Some(first) = axes.first() else {
            return DhChain {
                base: DualQuat::identity(),
                links: Vec::new(),
                tool: *tool,
            };
        };
        // Frame 0.
        let z0 = *first.direction();
        let o0 = first.closest_point(&Vector3::zeros());
        let mut x0 = Vector3::x() - z0 * z0.x;
        if x0.norm() < 1e-6 {
            x0 = Vector3::y() - z0 * z0.y;
        }
        let x0 = x0.normalize();
        let base = frame(&o0, &x0, &z0);

        let mut links = Vec::with_capacity(axes.len());
        let (mut o, mut x) = (o0, x0);
        for i in 0..axes.len() {
            let cur = &axes[i];
            let next = axes.get(i + 1).unwrap_or(&tool_z);
            let z = *cur.direction();
            let zn = *next.direction();
            let cross = z.cross(&zn);
            let (foot, xn, on) = if cross.norm() < DH_PARALLEL_TOLERANCE {
                let q = next.closest_point(&o);
                let v = q - o;
                let v = v - z * z.dot(&v);
                if v.norm() < DH_LENGTH_TOLERANCE {
                    (o, x, o) // coincident
                } else {
                    (o, v.normalize(), o + v) // parallel: d = 0
                }
            } else {
                let (p, q) = cur.common_normal(next);
                let v = q - p;
                let xn = if v.norm() < DH_LENGTH_TOLERANCE {
                    cross.normalize()
                } else {
                    v.normalize()
                };
                // Exact frame origin: the foot on the next axis.
                (p, xn, q)
            };
            let theta = x.cross(&xn).dot(&z).atan2(x.dot(&xn));
            let d = (foot - o).dot(&z);
            let alpha = z.cross(&zn).dot(&xn).atan2(z.dot(&zn));
            let a = (on - foot).dot(&xn);
            links.push(DhParams::new(theta, d, alpha, a));
            o = on;
            x = xn;
        }
        // The frame the links reach, and the tool relative to it.
        let chain = DhChain {
            base,
            links,
            tool: DualQuat::identity(),
        };
        let end = chain.tool_at_zero();
        DhChain {
            tool: end.inverse_unit() * *tool,
            ..chain
        }
    }
}

/// The D-H form of branch `k`'s whole chain (common joints, then the branch's) in `model`'s
/// reference configuration.
///
/// # Panics
/// When `k` is not a branch of `model`.
#[track_caller]
pub fn branch_dh(model: &TreeModel, k: usize) -> DhChain {
    let axes: Vec<Line> = model
        .common
        .iter()
        .chain(&model.branches[k].joints)
        .map(|j| j.axis)
        .collect();
    DhChain::from_axes(&axes, &model.branches[k].tool)
}

/// The `z` line of a frame.
fn z_line(f: &DualQuat) -> Line {
    Line::from_point_dir(&f.translation(), &f.transform_vector(&Vector3::z()))
}

/// The frame with origin `o`, unit `x` and unit `z` (perpendicular).
fn frame(o: &Vector3<f64>, x: &Vector3<f64>, z: &Vector3<f64>) -> DualQuat {
    let y = z.cross(x);
    let r = Rotation3::from_basis_unchecked(&[*x, y, *z]);
    DualQuat::from_rotation_translation(&UnitQuaternion::from_rotation_matrix(&r), o)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::{fk_branch, nominal_hand};
    use core::f64::consts::PI;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Max |entry| difference of the two 4×4 forms of a pose.
    fn max_diff(a: &Matrix4<f64>, b: &Matrix4<f64>) -> f64 {
        (a - b).abs().max()
    }

    /// D-H FK (both dual quaternion and 4×4) of every branch agrees with PoE FK on `n` random
    /// configurations to 1e-12 relative to a 200 mm chain.
    pub(crate) fn check_dh_matches_poe(model: &TreeModel, n: usize, seed: u64) {
        let chains: Vec<DhChain> = (0..model.n_branches())
            .map(|k| branch_dh(model, k))
            .collect();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut worst: f64 = 0.0;
        for _ in 0..n {
            let q: Vec<f64> = (0..model.dof())
                .map(|_| rng.random_range(-PI..PI))
                .collect();
            for (k, c) in chains.iter().enumerate() {
                let qc: Vec<f64> = model.chain_indices(k).iter().map(|&i| q[i]).collect();
                let poe = fk_branch(model, k, &q).to_matrix4();
                worst = worst
                    .max(max_diff(&c.fk(&qc).to_matrix4(), &poe))
                    .max(max_diff(&c.fk_matrix(&qc), &poe));
            }
        }
        eprintln!(
            "{}: max |D-H - PoE| over {n} configurations = {worst:e} mm",
            model.name
        );
        assert!(worst < 1e-12 * 200.0, "max |D-H - PoE| = {worst:e}");
    }

    #[test]
    fn nominal_hand_dh_matches_poe_on_10000_configurations() {
        check_dh_matches_poe(&nominal_hand(), 10_000, 1);
    }

    #[test]
    fn axes_of_extracted_chain_are_the_model_axes() {
        let h = nominal_hand();
        for k in 0..h.n_branches() {
            let c = branch_dh(&h, k);
            let idx = h.chain_indices(k);
            let axes = h.axes();
            for (a, &i) in c.axes().iter().zip(&idx) {
                assert!(a.angle_to(&axes[i]) < 1e-12 && a.distance_to(&axes[i]) < 1e-9);
                assert!(a.direction().dot(axes[i].direction()) > 0.0, "same sense");
            }
            let (ang, dist) =
                handsynth_dualquat::pose_distance(&c.tool_at_zero(), &h.branches[k].tool);
            assert!(ang < 1e-12 && dist < 1e-10);
        }
    }

    #[test]
    fn degenerate_cases_follow_the_conventions() {
        let h = nominal_hand();
        let c = branch_dh(&h, 0); // wrist FE, AA, PS, index MCP-AA, MCP-FE, PIP, DIP
                                  // Concurrent wrist axes: a = 0, twists ±90°.
        for l in &c.links[..2] {
            assert!(l.a.abs() < 1e-9);
            assert!((l.alpha.abs() - PI / 2.0).abs() < 1e-12);
        }
        // MCP-FE -> PIP -> DIP parallel: alpha 0, d 0, a = phalanx lengths (> 0).
        for l in &c.links[4..6] {
            assert!(l.alpha.abs() < 1e-12, "{l:?}");
            assert!(l.d.abs() < 1e-12 && l.a > 10.0, "{l:?}");
        }
    }

    #[test]
    fn dh_chain_round_trips_through_axes() {
        // A textbook chain, to axes and back: same forward kinematics.
        let c = DhChain {
            base: DualQuat::dh(0.2, 5.0, 0.3, 1.0),
            links: vec![
                DhParams::new(0.1, 10.0, PI / 2.0, 0.0),
                DhParams::new(-0.4, 0.0, 0.0, 40.0),
                DhParams::new(0.0, 0.0, 0.0, 0.0), // coincident with the next
                DhParams::new(0.7, 3.0, -0.6, 25.0),
                DhParams::new(0.0, 0.0, PI, 12.0), // anti-parallel
            ],
            tool: DualQuat::dh(0.3, 8.0, 0.2, 4.0),
        };
        let back = DhChain::from_axes(&c.axes(), &c.tool_at_zero());
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..1000 {
            let q: Vec<f64> = (0..5).map(|_| rng.random_range(-PI..PI)).collect();
            assert!(max_diff(&c.fk_matrix(&q), &back.fk_matrix(&q)) < 1e-12 * 200.0);
        }
        // The parallel / coincident rows follow the conventions.
        assert!(back.links[1].d.abs() < 1e-12, "{:?}", back.links[1]);
        let l = back.links[2];
        assert!(
            l.a.abs() < 1e-9 && l.theta.abs() < 1e-12 && l.d.abs() < 1e-12,
            "{l:?}"
        );
    }

    #[test]
    fn empty_chain_is_the_tool() {
        let t = DualQuat::dh(0.3, 8.0, 0.2, 4.0);
        let c = DhChain::from_axes(&[], &t);
        assert_eq!(c.fk(&[]), t);
    }
}
