//! Camera calibration in OpenCV FileStorage XML (`<opencv_storage>`), read by `detect` and `track --camera` through
//! `Camera::from_file` (the format is chosen by content; this target's seeds are xml), then
//! used as `detect` uses it.
#![no_main]

use handsynth_fuzz::{input_file, use_camera};
use handsynth_vision::Camera;
use libfuzzer_sys::fuzz_target;

fuzz_target!(init: handsynth_fuzz::seeds_from_env("camera_xml"), |data: &[u8]| {
    let p = input_file("camera.xml", data);
    if let Ok(c) = Camera::from_file(&p) {
        use_camera(&c);
    }
});
