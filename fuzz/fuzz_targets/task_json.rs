//! Task JSON (`handsynth.task/1`), read by `inspect`, `solve`, `render` through
//! `io::read_task`, then written back as `track`/`render` do; a task that reads must read
//! back after writing.
#![no_main]

use handsynth_fuzz::input_file;
use handsynth_kinematics::io;
use libfuzzer_sys::fuzz_target;

fuzz_target!(init: handsynth_fuzz::seeds_from_env("task_json"), |data: &[u8]| {
    let p = input_file("task.json", data);
    if let Ok(task) = io::read_task(&p) {
        let text = io::task_to_json(&task);
        if let Err(e) = io::task_from_json(&text, &p) {
            panic!("a written task does not read back: {e}\n{text}");
        }
    }
});
