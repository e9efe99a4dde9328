//! Runs the hybrid GA on a generated subject and prints what it found per generation, then
//! one `RESULT` line (used by `bench/ga_random_start.sh`).
//!
//! `cargo run --release -p handsynth-synth --example ga_experiment -- [fingers] [frames] [pop]
//! [iters] [seed] [gens] [limit_s] [random|prior] [stop|keep]` with fingers a comma list (default
//! `index,middle`). `prior` seeds half the population from the nominal hand placed on the data
//! and pulls the local search toward it with a relaxed prior (the anatomical mode); `random`
//! (default) starts with no anatomical knowledge. `keep` runs to the limits, collecting distinct
//! exact solutions.

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use handsynth_kinematics::{
    axes_at, generate_task, nominal_hand, random_subject, rng_for, GenOptions, SubjectOptions,
};
use handsynth_synth::ga::{run, GaOptions, MechanismGa, RandomBox};
use handsynth_synth::init::initialise;
use handsynth_synth::quality::axis_errors;
use handsynth_synth::{LmOptions, Prior, Problem};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let fingers = a.get(1).cloned().unwrap_or("index,middle".into());
    let frames: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(45);
    let pop: usize = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(20);
    let iters: usize = a.get(4).and_then(|s| s.parse().ok()).unwrap_or(60);
    let seed: u64 = a.get(5).and_then(|s| s.parse().ok()).unwrap_or(1);
    let gens: u64 = a.get(6).and_then(|s| s.parse().ok()).unwrap_or(20);
    let limit_s: f64 = a.get(7).and_then(|s| s.parse().ok()).unwrap_or(600.0);
    let anatomical = a.get(8).is_some_and(|s| s == "prior");
    // "keep": run to the limits to collect distinct exact solutions instead of stopping at the
    // first.
    let keep_going = a.get(9).is_some_and(|s| s == "keep");
    let names: Vec<&str> = fingers.split(',').collect();
    let nominal = nominal_hand().select_branches(&names).expect("fingers");
    let subject = random_subject(&nominal, &SubjectOptions::default(), &mut rng_for(seed, 1))
        .expect("subject");
    let task = generate_task(
        &subject,
        &GenOptions {
            poses: frames,
            ..GenOptions::default()
        },
        &mut rng_for(seed, 2),
    );
    let problem = Problem::new(&subject, &task, 50.0).expect("problem");
    let reference = initialise(&nominal, &task, 50.0).expect("initialisation");
    let prior = Prior::new(reference.state.axes.clone(), 1.0);
    let mut ga = MechanismGa::new(
        &problem,
        anatomical.then_some(&prior),
        LmOptions::default(),
        RandomBox::around(&problem),
    );
    if anatomical {
        ga = ga
            .with_seeds(vec![reference.state.clone()], 0.5, 0.02)
            .with_prior_schedule(vec![1.0, 1e-2, 0.0]);
    }
    let o = GaOptions {
        population: pop,
        generations: gens,
        local_search: true,
        local_iterations: iters,
        seed,
        checkpoint_every: None,
        checkpoint_every_generations: 0,
        time_limit: Some(std::time::Duration::from_secs_f64(limit_s)),
        stop_at_target: !keep_going,
        ..GaOptions::default()
    };
    let t = Instant::now();
    let stop = AtomicBool::new(false);
    let out = run(&ga, &o, None, None, &stop, &mut |s| {
        println!(
            "gen {:3}  best error {:.3e}  mean fitness {:.3e}  archived {}  {:.1}s",
            s.generation,
            s.best_error,
            s.mean_fitness,
            s.archived,
            t.elapsed().as_secs_f64()
        );
        true
    })
    .expect("run");
    let truth = task
        .truth
        .as_ref()
        .expect("generated tasks carry their truth");
    let truth_axes = axes_at(&truth.model, &truth.angles[0]);
    let best = ga.decode(&out.state.best.x);
    let pts: Vec<_> = best.axes.iter().map(|x| x.point).collect();
    let errs = axis_errors(
        &problem.model.qualified_joint_names(),
        &best.lines(),
        &pts,
        &truth_axes,
    );
    let max_dir = errs.iter().map(|e| e.direction).fold(0.0, f64::max);
    let max_pos = errs.iter().map(|e| e.position).fold(0.0, f64::max);
    println!(
        "RESULT fingers={fingers} frames={frames} seed={seed} mode={} termination={:?} generations={} seconds={:.1} best_error={:.3e} distinct={} max_dir_err_rad={max_dir:.3e} max_pos_err_mm={max_pos:.3e} subject_recovered={}",
        if anatomical { "prior" } else { "random" },
        out.termination,
        out.state.generation,
        t.elapsed().as_secs_f64(),
        out.state.best.error,
        out.state.archive.len(),
        max_dir < 1e-6 && max_pos < 1e-6
    );
}
