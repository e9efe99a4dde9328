//! How far from the truth does the solver still recover it?
//! `basin M SUBJECTS TILT_DEG OFFSET_MM`
#![allow(clippy::unwrap_used)] // tests and examples may panic on a broken invariant
#[path = "../tests/support/mod.rs"]
mod support;

use handsynth_synth::{solve, Control, SolveOptions};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let m: usize = a[1].parse().unwrap();
    let n: u64 = a[2].parse().unwrap();
    let tilt: f64 = a[3].parse::<f64>().unwrap().to_radians();
    let off: f64 = a[4].parse().unwrap();
    let mut opts = SolveOptions::default();
    if let Ok(s) = std::env::var("STEPS") {
        opts.stages = s
            .split(';')
            .map(|x| handsynth_synth::Stage {
                branches: x.split(',').map(String::from).collect(),
            })
            .collect();
    }
    if let Ok(s) = std::env::var("PRIOR") {
        opts.prior_schedule = s.split(',').map(|x| x.parse().unwrap()).collect();
    }
    if let Ok(s) = std::env::var("RESTARTS") {
        opts.restarts = s.parse().unwrap();
    }
    if let Ok(s) = std::env::var("PRIOR") {
        opts.prior_schedule = s.split(',').map(|x| x.parse().unwrap()).collect();
    }
    if let Ok(s) = std::env::var("RESTARTS") {
        opts.restarts = s.parse().unwrap();
    }
    if let Ok(s) = std::env::var("TOL") {
        opts.lm.tolerance = s.parse().unwrap();
    }
    if let Ok(s) = std::env::var("ITER") {
        opts.lm.max_iterations = s.parse().unwrap();
    }
    let mut ok = 0;
    for s in 0..n {
        let subj = support::subject(1000 + s, 5f64.to_radians(), 2.0);
        let q = support::angles(&subj, m, 2000 + s);
        let task = support::task(&subj, &q);
        let init = support::perturb(&subj, s, tilt, off);
        let sol = solve(&task, &init, &opts, &mut |_| Control::Continue).unwrap();
        let (ed, ep) = support::max_errors(&sol, &task);
        let rec = ed < 1e-6 && ep < 1e-6;
        ok += rec as usize;
        if std::env::var("VERBOSE").is_ok() && !rec {
            let tr = task.truth.as_ref().unwrap();
            let ta = handsynth_kinematics::axes_at(&tr.model, &tr.angles[0]);
            let e = handsynth_synth::quality::axis_errors(
                &sol.problem.model.qualified_joint_names(),
                &sol.state.lines(),
                &sol.state.axes.iter().map(|a| a.point).collect::<Vec<_>>(),
                &ta,
            );
            for x in e {
                println!("   {} {:.2e} {:.2e}", x.joint, x.direction, x.position);
            }
            let fr = sol.problem.frame_residuals(&sol.state);
            println!(
                "   frames {:?}",
                fr.iter()
                    .map(|x| format!("{:.1e}", x.0))
                    .collect::<Vec<_>>()
            );
            for it in sol.runs.last().unwrap().history.iter().rev().take(12) {
                println!(
                    "   it {} cost {:.3e} lam {:.1e} step {:.1e} acc {}",
                    it.iteration, it.cost, it.lambda, it.step_norm, it.accepted
                );
            }
            println!(
                "   ident rank {} cond {:.2e} und {:?}",
                sol.identifiability.rank,
                sol.identifiability.condition,
                sol.identifiability.undetermined.len()
            );
        }
        println!(
            "subject {s}: {rec} dir {ed:.2e} pos {ep:.2e} rms {:.2e} init {:.3} mm runs {:?} {:.2} s",
            sol.rms.0,
            sol.initial.rms_position,
            sol.runs.iter().map(|r| (r.iterations, format!("{:?}", r.termination), format!("{:.1e}", r.final_cost))).collect::<Vec<_>>(),
            sol.seconds
        );
    }
    println!("recovered {ok}/{n}");
}
