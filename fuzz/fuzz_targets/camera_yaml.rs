//! Camera calibration in OpenCV FileStorage YAML (`%YAML:1.0`), read by `detect` and `track --camera` through
//! `Camera::from_file` (the format is chosen by content; this target's seeds are yaml), then
//! used as `detect` uses it.
#![no_main]

use handsynth_fuzz::{input_file, use_camera};
use handsynth_vision::Camera;
use libfuzzer_sys::fuzz_target;

fuzz_target!(init: handsynth_fuzz::seeds_from_env("camera_yaml"), |data: &[u8]| {
    let p = input_file("camera.yaml", data);
    if let Ok(c) = Camera::from_file(&p) {
        use_camera(&c);
    }
});
