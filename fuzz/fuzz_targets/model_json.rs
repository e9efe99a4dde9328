//! Model JSON (`handsynth.model/1`, or a task's truth), read by `handsynth model FILE`,
//! `solve --init`, `gen-data --model` through `io::read_model`, then turned into every output
//! form of `handsynth model` (JSON with D-H parameters, URDF).
#![no_main]

use handsynth_fuzz::input_file;
use handsynth_kinematics::io::{self, urdf};
use libfuzzer_sys::fuzz_target;

fuzz_target!(init: handsynth_fuzz::seeds_from_env("model_json"), |data: &[u8]| {
    let p = input_file("model.json", data);
    if let Ok(model) = io::read_model(&p) {
        let _ = io::model_to_json(&model);
        let _ = urdf::model_to_urdf(&model);
    }
});
