//! Square-marker tracking on fingernails: image sequences in, nail poses out (thesis
//! chapter 3).
//!
//! Responsible for: reading frames ([`sequence`]) and camera calibrations ([`camera`]),
//! Harris corners ([`harris`], thesis §3.5.2), finding the markers — a white square with a
//! black square inside (thesis §3.3) — by the default contour detector or by the thesis
//! heuristic ([`marker`], Alg. 1), their poses by IPPE, Orthogonal Iteration or RPP
//! ([`pnp`], §3.5.5), tracking them through a sequence with finger labels ([`track`],
//! §3.5.4), choosing frames for the solver ([`select`], §3.7), the pose-error simulation
//! ([`simulate`], §3.6.1), a renderer of synthetic marker images ([`render`]), and nail poses
//! from optical motion-capture marker clusters ([`mocap`]: C3D and TRC files).
//! Not responsible for: kinematic models or task files (that is `handsynth-kinematics`; this
//! crate returns per-frame, per-marker `camera_from_marker` observations and the CLI
//! converts), plotting or progress output.
//!
//! # Conventions
//! * **Pixels**: `(u, v)`, origin at the *centre* of the top-left pixel, `u` right, `v` down.
//! * **Camera frame**: `x` right, `y` down, `z` forward along the optical axis; mm.
//! * **Marker frame**: centred on the black square, `x` along the side from corner 0 to
//!   corner 1, `z` out of the marker's face (towards the camera that sees it). Corners in
//!   OpenCV `SOLVEPNP_IPPE_SQUARE` order `(−s/2, s/2), (s/2, s/2), (s/2, −s/2), (−s/2, −s/2)`,
//!   which appear clockwise on screen. `s` is the side of the *black* square.
//! * **Poses**: `camera_from_marker` as a [`handsynth_dualquat::DualQuat`] (`r + ε ½ t r`) or
//!   as `R`, `t` with `x_camera = R x_marker + t`.
//! * **Images**: [`GrayImage`], `f32` in `[0, 1]`, 0 black.
//! * **Errors**: every input error names its file, line or frame ([`Error`]); degenerate
//!   geometry is an outcome ([`pnp::PoseFailure`]), never a panic.
//!
//! Hand-written where a crate could have served: the FileStorage YAML/XML readers (see
//! [`camera`]'s `io` module docs: the format is not valid YAML), natural sort order (see
//! [`sequence`]), the image filters (a Gaussian blur, an integral image and bilinear
//! sampling on `f32` buffers; the `image`/`imageproc` filters work on integer buffers and
//! would add a conversion per stage), the minimum-cost assignment of tracks to candidates
//! (see [`track::assign`]: a handful of rows, and the crates offering Kuhn–Munkres want
//! integer weights), run-based connected components (see [`marker::contour`]), and the TRC
//! marker-file reader (see [`mocap::trc`]: a tab-separated table with no maintained Rust
//! reader; C3D is read by `c3dio`).
#![deny(missing_docs)]

pub mod camera;
pub mod error;
pub mod gray;
pub mod sequence;

pub use camera::{Camera, Distortion};
pub use error::{CalibrationIssue, Error, Result};
pub use gray::GrayImage;
pub mod harris;
pub mod marker;
pub mod mocap;
pub mod pnp;
pub mod render;
pub mod scene;
pub mod select;
pub mod simulate;
pub mod testing;
pub mod track;
