//! Square-marker tracking on fingernails (thesis chapter 3).
#![deny(missing_docs)]

pub mod camera;
pub mod error;
pub mod gray;
pub mod sequence;

pub use camera::{Camera, Distortion};
pub use error::{CalibrationIssue, Error, Result};
pub use gray::GrayImage;
pub mod pnp;
pub mod render;
pub mod harris;
pub mod marker;
pub mod testing;
