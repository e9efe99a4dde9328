//! GA checkpoints (`solve -S ga --resume`), read through `GaState::load` and resumed by
//! `ga::run` for one more generation on a small problem (the index finger of a generated
//! task), as the CLI resumes them.
#![no_main]

use std::sync::atomic::AtomicBool;

use handsynth_fuzz::{input_file, small_ga};
use handsynth_synth::ga::{run, GaOptions, GaState};
use libfuzzer_sys::fuzz_target;

fuzz_target!(init: handsynth_fuzz::seeds_from_env("checkpoint"), |data: &[u8]| {
    let p = input_file("checkpoint.json", data);
    let Ok(state) = GaState::load(&p) else { return };
    let ga = small_ga();
    let opts = GaOptions {
        generations: state.generation.saturating_add(1),
        checkpoint_every: None,
        ..GaOptions::default()
    };
    let stop = AtomicBool::new(false);
    let _ = run(&ga, &opts, Some(state), None, &stop, &mut |_| true);
});
