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

mod bodies;
mod inertia;

use handsynth_dualquat::DualQuat;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

pub use bodies::{model_bodies, ros_safe};
pub use inertia::{inertial_of, solid_inertial};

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

#[cfg(test)]
mod tests;
