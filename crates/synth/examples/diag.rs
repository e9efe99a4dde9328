//! Diagnostics of one recovery subject: `cargo run --release -p handsynth-synth --example diag -- M SUBJECT`
//! (env: ITERS, PRIOR, RANGEW, INNER, LAMBDA, LINEAR, GEO; INIT=truth, lengths, randSEED, flatSEED,
//! pertDEG,MM; IKERR=1 prints the initial angle errors per frame; SPECTRUM=1 the reduced spectrum
//! at the truth).
#![allow(clippy::unwrap_used)]
#[path = "../tests/support/mod.rs"]
mod support;

use handsynth_kinematics::nominal_hand;
use handsynth_synth::{solve, Control, SolveOptions};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let m: usize = args[1].parse().unwrap();
    let s: u64 = args[2].parse().unwrap();
    let mut opts = SolveOptions::default();
    if let Ok(x) = std::env::var("ITERS") {
        opts.lm.max_iterations = x.parse().unwrap();
    }
    if let Ok(x) = std::env::var("PRIOR") {
        opts.prior_schedule = x.split(',').map(|x| x.parse().unwrap()).collect();
    }
    if let Ok(x) = std::env::var("RANGEW") {
        opts.range_weight = x.parse().unwrap();
    }
    if let Ok(x) = std::env::var("INNER") {
        opts.lm.inner_iterations = x.parse().unwrap();
    }
    if let Ok(x) = std::env::var("LAMBDA") {
        opts.lm.initial_lambda = x.parse().unwrap();
    }
    if let Ok(x) = std::env::var("LINEAR") {
        opts.lm.linear = serde_json::from_str(&format!("\"{x}\"")).unwrap();
    }
    if let Ok(x) = std::env::var("HOPSIZES") {
        opts.hop_sizes = x.split(',').map(|x| x.parse().unwrap()).collect();
    }
    if let Ok(x) = std::env::var("AXISHOPS") {
        opts.axis_hops = x.parse().unwrap();
    }
    if let Ok(x) = std::env::var("ACCEPT") {
        opts.accept_rms = x.parse().unwrap();
    }
    if let Ok(x) = std::env::var("PTOL") {
        opts.prior_tolerance = x.parse().unwrap();
    }
    if let Ok(x) = std::env::var("STARTS") {
        opts.angle_starts = x.parse().unwrap();
    }
    if std::env::var("GEO").is_ok() {
        opts.lm.geodesic = true;
    }
    let subj = support::subject(1000 + s, 5f64.to_radians(), 2.0);
    let q = support::angles(&subj, m, 2000 + s);
    let task = support::task(&subj, &q);
    let init = match std::env::var("INIT").as_deref() {
        Ok("lengths") => support::subject(1000 + s, 1e-12, 1e-12),
        Ok("truth") => subj.clone(),
        Ok(x) if x.starts_with("rand") => {
            support::subject(x[4..].parse().unwrap(), 5f64.to_radians(), 2.0)
        }
        Ok(x) if x.starts_with("pert") => {
            let v: Vec<f64> = x[4..].split(',').map(|v| v.parse().unwrap()).collect();
            support::perturb(&subj, 77 + s, v[0].to_radians(), v[1])
        }
        Ok(x) if x.starts_with("flat") => support::subject(x[4..].parse().unwrap(), 1e-12, 1e-12),
        _ => nominal_hand(),
    };
    if std::env::var("SPECTRUM").is_ok() {
        let mut p = handsynth_synth::Problem::new(&subj, &task, opts.rot_scale).unwrap();
        p.set_limits(None);
        let st = handsynth_synth::init::state_from_model(
            &subj,
            &handsynth_dualquat::DualQuat::identity(),
            &q,
        );
        let ev = handsynth_synth::quality::reduced_spectrum(&p, &st);
        let s: Vec<String> = ev.iter().map(|e| format!("{e:.1e}")).collect();
        println!("spectrum {}", s.join(" "));
        return;
    }
    let sol = solve(&task, &init, &opts, &mut |_| Control::Continue).unwrap();
    if std::env::var("IKERR").is_ok() {
        let e: Vec<String> = sol
            .initial
            .angles
            .iter()
            .zip(&q)
            .map(|(a, b)| {
                let (i, e) = a
                    .iter()
                    .zip(b)
                    .map(|(x, y)| (x - y).abs())
                    .enumerate()
                    .fold((0, 0.0), |m, (i, e)| if e > m.1 { (i, e) } else { m });
                format!("{e:.0e}@{i}")
            })
            .collect();
        println!("ik errors {}", e.join(" "));
    }
    for (i, r) in sol.runs.iter().enumerate() {
        let h = &r.history;
        let pick: Vec<String> = h
            .iter()
            .enumerate()
            .filter(|(k, _)| k % (h.len() / 8).max(1) == 0 || *k + 1 == h.len())
            .map(|(_, it)| format!("{}:{:.2e}/{:.0e}", it.iteration, it.cost, it.lambda))
            .collect();
        println!(
            "run {i}: {} its {:?} {:.2}s  {}",
            r.iterations,
            r.termination,
            r.seconds,
            pick.join(" ")
        );
    }
    for e in &support::axis_errors(&sol, &task) {
        println!(
            "{:>24} dir {:.2e} pos {:.2e}",
            e.joint, e.direction, e.position
        );
    }
    for (k, (t, a)) in sol.problem.branch_rms(&sol.state).iter().enumerate() {
        println!("branch {k}: rms {t:.2e} mm {a:.2e} rad");
    }
    println!("time {:.2}", sol.seconds);
}
