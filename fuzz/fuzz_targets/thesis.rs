//! The thesis text format: a task folder read by `handsynth inspect DIR` (and `solve`,
//! `render`, `gen-data --init`) through `io::read_task`. The input is up to three files
//! separated by `\n%%\n`: `indexFK.txt`, then `axes.txt`, then `anglesTest.txt` (the last two
//! only when present, which also exercises the truth reader).
#![no_main]

use handsynth_fuzz::{empty_dir, split_parts};
use handsynth_kinematics::io;
use libfuzzer_sys::fuzz_target;

fuzz_target!(init: handsynth_fuzz::seeds_from_env("thesis"), |data: &[u8]| {
    let dir = empty_dir("thesis");
    let parts = split_parts(data, 3);
    let names = ["indexFK.txt", "axes.txt", "anglesTest.txt"];
    for (name, part) in names.iter().zip(&parts) {
        std::fs::write(dir.join(name), part).expect("write");
    }
    if let Ok(task) = io::read_task(&dir) {
        let _ = io::task_to_json(&task);
    }
});
