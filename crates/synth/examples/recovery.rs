//! Recovery of random generic subjects from the nominal hand.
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
    if std::env::var("PLAINPRIOR").is_ok() {
        opts.prior_shape = None;
    }
    if let Ok(s) = std::env::var("PRIORSIGMA") {
        opts.prior_sigma = s.parse().unwrap();
    }
    if let Ok(s) = std::env::var("RANGEW") {
        opts.range_weight = s.parse().unwrap();
    }
    if let Ok(s) = std::env::var("INNER") {
        opts.lm.inner_iterations = s.parse().unwrap();
    }
    if let Ok(s) = std::env::var("LAMDEC") {
        opts.lm.lambda_decrease = s.parse().unwrap();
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
    if let Ok(s) = std::env::var("PLATEAU") {
        // WINDOW,REDUCTION; 0,0 turns the plateau stop off.
        let v: Vec<&str> = s.split(',').collect();
        opts.lm.plateau_window = v[0].parse().unwrap();
        opts.lm.plateau_reduction = v[1].parse().unwrap();
    }
    if let Ok(s) = std::env::var("PRIORPLATEAU") {
        // WINDOW,REDUCTION of the runs with the prior on; 0,0: off.
        let v: Vec<&str> = s.split(',').collect();
        opts.prior_plateau_window = v[0].parse().unwrap();
        opts.prior_plateau_reduction = v[1].parse().unwrap();
    }
    if std::env::var("SHAPEDONLY").is_ok() {
        opts.square_plain_pull = false;
    }
    if std::env::var("FIRSTEXACT").is_ok() {
        opts.nearest_exact = false;
    }
    if std::env::var("WHOLEFRAME").is_ok() {
        opts.per_branch_starts = false;
    }
    if let Ok(s) = std::env::var("RSCALES") {
        // Comma-separated restart scales; empty: none.
        opts.restart_scales = s
            .split(',')
            .filter(|x| !x.is_empty())
            .map(|x| x.parse().unwrap())
            .collect();
    }
    if let Ok(s) = std::env::var("RESTARTS") {
        opts.restarts = s.parse().unwrap();
    }
    let mut ok = 0;
    let mut times = Vec::new();
    let mut dirs = Vec::new();
    let mut poss = Vec::new();
    // FIRST: the first subject's number (to rerun one subject).
    let first: u64 = std::env::var("FIRST").map_or(0, |s| s.parse().unwrap());
    for s in first..first + n {
        let subj = support::subject(1000 + s, 5f64.to_radians(), 2.0);
        let q = support::angles(&subj, m, 2000 + s);
        let mut task = support::task(&subj, &q);
        if camera {
            task = support::in_camera(&task, 3000 + s);
        }
        // INITSCALE: start from the nominal hand scaled about its base origin.
        let init = match std::env::var("INITSCALE") {
            Ok(x) => nominal_hand().scaled(x.parse().unwrap()),
            Err(_) => nominal_hand(),
        };
        let sol = match solve(&task, &init, &opts, &mut |_| Control::Continue) {
            Ok(s) => s,
            Err(e) => {
                println!("subject {s}: error {e}");
                continue;
            }
        };
        if std::env::var("HIST").is_ok() {
            let t0 = std::time::Instant::now();
            let _ = handsynth_synth::initialise(&nominal_hand(), &task, opts.rot_scale);
            println!(
                "  initialisation alone: {:.3} s",
                t0.elapsed().as_secs_f64()
            );
            // Every run: iterations, first and last cost; long runs sampled (cost, λ).
            for (k, r) in sol.runs.iter().enumerate() {
                let samples: Vec<String> = r
                    .history
                    .iter()
                    .step_by((r.history.len() / 8).max(1))
                    .map(|h| {
                        format!(
                            "{:.1e}/{:.0e}{}",
                            h.cost,
                            h.lambda,
                            if h.accepted { "" } else { "x" }
                        )
                    })
                    .collect();
                println!(
                    "  run {k}: {} it {:.2e} -> {:.2e} {:.2} s  {}",
                    r.iterations,
                    r.initial_cost,
                    r.final_cost,
                    r.seconds,
                    samples.join(" ")
                );
            }
        }
        if std::env::var("AXERR").is_ok() {
            for e in support::axis_errors(&sol, &task) {
                if e.direction > 1e-4 || e.position > 1e-3 {
                    println!(
                        "  {}: {:.2e} rad {:.2e} mm",
                        e.joint, e.direction, e.position
                    );
                }
            }
        }
        if std::env::var("ALTS").is_ok() {
            for (k, alt) in sol.alternatives.iter().enumerate() {
                let mut other = sol.clone();
                other.state = alt.clone();
                let (ed, ep) = support::max_errors(&other, &task);
                println!("  alternative {k}: dir {ed:.2e} rad pos {ep:.2e} mm");
            }
        }
        if std::env::var("FRAMES").is_ok() {
            let fr = sol.problem.frame_residuals(&sol.state);
            let v: Vec<String> = fr.iter().map(|(p, _)| format!("{p:.0e}")).collect();
            println!("  frame position RMS: {}", v.join(" "));
        }
        let (ed, ep) = support::max_errors(&sol, &task);
        let rec = ed < 1e-6 && ep < 1e-6;
        ok += rec as usize;
        times.push(sol.seconds);
        dirs.push(ed);
        poss.push(ep);
        println!(
            "subject {s}: recovered {rec} dir {ed:.2e} rad pos {ep:.2e} mm  rms {:.2e} mm  init rms {:.2} mm  attempts {} exact fits {} runs {:?} time {:.3} s rank {}/{}",
            sol.rms.0,
            sol.initial.rms_position,
            sol.attempts,
            sol.exact_fits,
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
