//! Experiment: data continuation from a generic start hand (its own exact data at the
//! initialisation's angles) to the measured data, tracking the exact solution with LM.
//! `cargo run --release -p handsynth-synth --example homotopy -- [M] [SUBJECTS] [STEPS]`
#![allow(clippy::unwrap_used)] // tests and examples may panic on a broken invariant
#[path = "../tests/support/mod.rs"]
mod support;

use handsynth_dualquat::sclerp;
use handsynth_kinematics::{axes_at, nominal_hand, Task};
use handsynth_synth::init::state_from_model;
use handsynth_synth::{initialise, levenberg_marquardt, Control, LmOptions, Problem};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let m: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(27);
    let n: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(5);
    let steps: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(20);
    let tilt: f64 = std::env::var("TILT")
        .map(|s| s.parse().unwrap())
        .unwrap_or(1.0);
    let off: f64 = std::env::var("OFF")
        .map(|s| s.parse().unwrap())
        .unwrap_or(0.5);
    let nominal = nominal_hand();
    let mut ok = 0;
    for s in 0..n {
        let t0 = std::time::Instant::now();
        let subj = support::subject(1000 + s, 5f64.to_radians(), 2.0);
        let q = support::angles(&subj, m, 2000 + s);
        let real = support::task(&subj, &q);
        let init = initialise(&nominal, &real, 50.0).unwrap();
        let h0 = support::perturb(&nominal, 77 + s, tilt.to_radians(), off);
        let start = support::task(&h0, &init.angles);
        let ident = handsynth_dualquat::DualQuat::identity();
        let mut st = state_from_model(&h0, &ident, &init.angles);
        let p0 = Problem::new(&nominal, &start, 50.0).unwrap();
        println!("  start cost {:.2e}", p0.cost(&st, None));
        let mut its = 0;
        let mut worst = 0.0f64;
        for k in 1..=steps {
            let t = k as f64 / steps as f64;
            let poses: Vec<Vec<Option<_>>> = start
                .poses
                .iter()
                .zip(&real.poses)
                .map(|(a, b)| {
                    a.iter()
                        .zip(b)
                        .map(|(x, y)| Some(sclerp(&x.unwrap(), &y.unwrap(), t)))
                        .collect()
                })
                .collect();
            let task = Task {
                poses,
                truth: None,
                ..real.clone()
            };
            let p = Problem::new(&nominal, &task, 50.0).unwrap();
            let lm = LmOptions {
                tolerance: if k == steps { 1e-14 } else { 1e-8 },
                max_iterations: if k == steps { 400 } else { 100 },
                ..LmOptions::default()
            };
            let (s2, sum) =
                levenberg_marquardt(&p, st, None, &lm, &mut |_| Control::Continue).unwrap();
            its += sum.iterations;
            let rms = (2.0 * sum.final_cost / (6.0 * (m as f64 - 1.0) * 5.0)).sqrt();
            worst = worst.max(rms);
            st = s2;
            if std::env::var("V").is_ok() {
                println!(
                    "  t {t:.3}: {} it, cost {:.2e}",
                    sum.iterations, sum.final_cost
                );
            }
        }
        let p = Problem::new(&nominal, &real, 50.0).unwrap();
        let truth_axes = axes_at(&subj, &q[0]);
        let errs = handsynth_synth::quality::axis_errors(
            &p.model.qualified_joint_names(),
            &st.lines(),
            &st.axes.iter().map(|a| a.point).collect::<Vec<_>>(),
            &truth_axes,
        );
        let ed = errs.iter().map(|e| e.direction).fold(0.0, f64::max);
        let ep = errs.iter().map(|e| e.position).fold(0.0, f64::max);
        let rec = ed < 1e-6 && ep < 1e-6;
        ok += rec as usize;
        println!(
            "subject {s}: recovered {rec} dir {ed:.2e} pos {ep:.2e} final cost {:.2e} worst path rms {worst:.2e} its {its} time {:.2} s",
            p.cost(&st, None),
            t0.elapsed().as_secs_f64()
        );
    }
    println!("m = {m}: {ok} / {n}");
}
