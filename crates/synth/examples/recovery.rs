//! Must-show 1: recovery of random generic subjects from the nominal hand.
//! `cargo run --release -p handsynth-synth --example recovery -- [M] [SUBJECTS] [camera]`
#![allow(clippy::unwrap_used)] // tests and examples may panic on a broken invariant
#[path = "../tests/support/mod.rs"]
mod support;

use handsynth_kinematics::nominal_hand;
use handsynth_synth::{solve, Control, SolveOptions};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let m: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(27);
    let n: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(20);
    let camera = args.iter().any(|a| a == "camera");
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
    if let Ok(s) = std::env::var("RANGEW") {
        opts.range_weight = s.parse().unwrap();
    }
    if let Ok(s) = std::env::var("INNER") {
        opts.lm.inner_iterations = s.parse().unwrap();
    }
    if std::env::var("GEO").is_ok() {
        opts.lm.geodesic = true;
    }
    if let Ok(s) = std::env::var("SLACK") {
        opts.range_slack = s.parse().unwrap();
    }
    if let Ok(s) = std::env::var("ITERS") {
        opts.lm.max_iterations = s.parse().unwrap();
    }
    if let Ok(s) = std::env::var("PTOL") {
        opts.prior_tolerance = s.parse().unwrap();
    }
    if let Ok(s) = std::env::var("STARTS") {
        opts.angle_starts = s.parse().unwrap();
    }
    if let Ok(s) = std::env::var("AXISHOPS") {
        opts.axis_hops = s.parse().unwrap();
    }
    if let Ok(s) = std::env::var("RESTARTS") {
        opts.restarts = s.parse().unwrap();
    }
    let mut ok = 0;
    let mut times = Vec::new();
    let mut dirs = Vec::new();
    let mut poss = Vec::new();
    for s in 0..n {
        let subj = support::subject(1000 + s, 5f64.to_radians(), 2.0);
        let q = support::angles(&subj, m, 2000 + s);
        let mut task = support::task(&subj, &q);
        if camera {
            task = support::in_camera(&task, 3000 + s);
        }
        let sol = match solve(&task, &nominal_hand(), &opts, &mut |_| Control::Continue) {
            Ok(s) => s,
            Err(e) => {
                println!("subject {s}: error {e}");
                continue;
            }
        };
        let (ed, ep) = support::max_errors(&sol, &task);
        let rec = ed < 1e-6 && ep < 1e-6;
        ok += rec as usize;
        times.push(sol.seconds);
        dirs.push(ed);
        poss.push(ep);
        println!(
            "subject {s}: recovered {rec} dir {ed:.2e} rad pos {ep:.2e} mm  rms {:.2e} mm  init rms {:.2} mm  attempts {} runs {:?} time {:.3} s rank {}/{}",
            sol.rms.0,
            sol.initial.rms_position,
            sol.attempts,
            sol.runs.iter().map(|r| (r.iterations, format!("{:?}", r.termination))).collect::<Vec<_>>(),
            sol.seconds,
            sol.identifiability.rank,
            sol.identifiability.parameters,
        );
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    let med = median(&mut times);
    println!(
        "m = {m}: recovered {ok} / {n}, median time {med:.3} s, median of the worst axis error {:.2e} rad {:.2e} mm",
        median(&mut dirs),
        median(&mut poss)
    );
}
