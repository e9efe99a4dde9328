//! Finger labels (`track --labels FILE`), read through `FingerLabels::from_file` and used as
//! `track` uses them: a tracker labelled by them processes a rendered frame of five markers.
#![no_main]

use handsynth_fuzz::{input_file, small_camera, small_frame};
use handsynth_vision::testing::SCENE_MARKER_MM;
use handsynth_vision::track::{FingerLabels, TrackOptions, Tracker};
use libfuzzer_sys::fuzz_target;

fuzz_target!(init: handsynth_fuzz::seeds_from_env("labels"), |data: &[u8]| {
    let p = input_file("labels.json", data);
    let Ok(labels) = FingerLabels::from_file(&p) else {
        return;
    };
    let Ok(tracker) = Tracker::new(small_camera(), SCENE_MARKER_MM, TrackOptions::default())
    else {
        return;
    };
    let mut tracker = tracker.with_labels(labels);
    let _ = tracker.process(small_frame());
});
