//! Synthetic scenes for tests, benches, examples and the demo: five markers laid out like
//! fingernails of a hand in front of a 1288x964 camera (the thesis's Flea 2 resolution,
//! §3.5.1), moving smoothly over a sequence. Deterministic in `(seed, frame)`.

use handsynth_dualquat::DualQuat;
use nalgebra::{UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::render::MarkerSpec;
use crate::{Camera, Distortion};

/// A 1288x964 camera with moderate barrel distortion.
pub fn flea2_camera() -> Camera {
    Camera {
        fx: 1400.0,
        fy: 1398.0,
        cx: 643.7,
        cy: 481.2,
        width: 1288,
        height: 964,
        distortion: Distortion {
            k1: -0.12,
            k2: 0.05,
            p1: 0.0006,
            p2: -0.0004,
            k3: 0.0,
            ..Distortion::default()
        },
    }
}

/// Finger order of [`hand_scene`]'s markers: thumb, index, middle, third, fourth.
pub const SCENE_FINGERS: usize = 5;

/// Side of the scene's markers, mm.
pub const SCENE_MARKER_MM: f64 = 9.0;

/// The five markers of frame `frame` of sequence `seed`: nails of a right hand seen from
/// above at ~200 mm, each tilted by up to `max_tilt_deg` (about an axis in the marker plane)
/// and turned in-plane by up to ±25°, all varying smoothly with `frame`.
pub fn hand_scene(seed: u64, frame: usize, max_tilt_deg: f64) -> Vec<MarkerSpec> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // Nail centres (mm, camera frame) of thumb, index, middle, third, fourth.
    let base = [
        Vector3::new(-55.0, 30.0, 205.0),
        Vector3::new(-25.0, -38.0, 200.0),
        Vector3::new(3.0, -48.0, 198.0),
        Vector3::new(30.0, -40.0, 202.0),
        Vector3::new(55.0, -22.0, 207.0),
    ];
    let face = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let f = frame as f64;
    base.iter()
        .map(|b| {
            let phase: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let speed: f64 = rng.random_range(0.05..0.12);
            let axis_ang: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let spin0: f64 = rng.random_range(-0.3..0.3);
            let s = (f * speed + phase).sin();
            let c = (f * speed * 0.7 + phase).cos();
            let pos = b + Vector3::new(6.0 * s, 5.0 * c, 8.0 * (s * c));
            // Tilt sweeps the whole range [−max, max] over the sequence.
            let tilt = max_tilt_deg.to_radians() * s;
            let axis = nalgebra::Unit::new_normalize(Vector3::new(
                (axis_ang + 0.3 * c).cos(),
                (axis_ang + 0.3 * c).sin(),
                0.0,
            ));
            let spin = spin0 + 0.12 * c;
            let r = face
                * UnitQuaternion::from_axis_angle(&axis, tilt)
                * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), spin);
            MarkerSpec::plain(
                DualQuat::from_rotation_translation(&r, &pos),
                SCENE_MARKER_MM,
            )
        })
        .collect()
}
