//! Images (PNG, JPEG, PNM; the format guessed from the content, as for any file name),
//! decoded by `detect` and `track` through `sequence::load_gray`; an image small enough to
//! keep the target fast then goes through `detect`'s marker detection and pose estimation
//! with a camera of its size.
#![no_main]

use handsynth_fuzz::input_file;
use handsynth_vision::marker::{detect_markers, DetectorOptions};
use handsynth_vision::pnp::PoseMethod;
use handsynth_vision::sequence::load_gray;
use handsynth_vision::Camera;
use libfuzzer_sys::fuzz_target;

/// Largest image (pixels) that also runs the detector.
const DETECT_MAX_PIXELS: usize = 400 * 300;

fuzz_target!(init: handsynth_fuzz::seeds_from_env("image"), |data: &[u8]| {
    let p = input_file("image.png", data);
    let Ok(img) = load_gray(&p) else { return };
    let (w, h) = (img.width(), img.height());
    if w * h > DETECT_MAX_PIXELS {
        return;
    }
    let f = 2.0 * w.max(h) as f64;
    let Ok(camera) = Camera::new(f, f, 0.5 * w as f64, 0.5 * h as f64, w as u32, h as u32) else {
        return;
    };
    for method in [PoseMethod::Ippe, PoseMethod::Rpp] {
        let _ = detect_markers(&img, &camera, 9.0, &DetectorOptions::default(), method);
    }
});
