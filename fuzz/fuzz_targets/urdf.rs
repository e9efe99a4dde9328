//! URDF, read by `handsynth model FILE.urdf` (and every `--init`/`--model` option) through
//! `io::read_model`, then written as `handsynth model` does.
#![no_main]

use handsynth_fuzz::input_file;
use handsynth_kinematics::io::{self, urdf};
use libfuzzer_sys::fuzz_target;

fuzz_target!(init: handsynth_fuzz::seeds_from_env("urdf"), |data: &[u8]| {
    let p = input_file("model.urdf", data);
    if let Ok(model) = io::read_model(&p) {
        let _ = io::model_to_json(&model);
        let _ = urdf::model_to_urdf(&model);
    }
});
