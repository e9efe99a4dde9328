//! The problem instances of the scipy side-by-side
//! (`bench/synth_peer.sh`), and our solver's result on each.
//!
//! `RAYON_NUM_THREADS=1 cargo run --release -p handsynth-synth --example peer_problems -- OUT.json [SUBJECTS]`
//!
//! Instances: index+middle (11 joints, m = 45 — the minimum of Table 5.2 — and 50) and the full
//! hand (26 joints, m = 27 and 50), `SUBJECTS` random generic subjects each (default 3), each
//! started (i) from the truth perturbed (every axis tilted by 1° and offset by 0.5 mm in random
//! normal directions, every relative angle moved by U[-0.02, 0.02] rad) and (ii) from the
//! nominal hand through [`initialise`]. Every instance is solved by plain
//! [`levenberg_marquardt`] (default options: analytic Jacobian, Schur complement), no prior,
//! no restarts, from exactly the state written to the file, so that the peers solve the same
//! problem from the same start. The time is the median of 3 runs. The nominal starts are also
//! solved by [`solve`] with its default options (`handsynth solve`'s default strategy: prior
//! schedule, range penalty, hops, scaled attempts, from the nominal hand through the same
//! [`initialise`]), recorded as `ours_solve` (one run).
//!
//! `PEER_ONLY="full hand:50"` (comma-separated `problem:m`): only those instances.
//!
//! JSON (one object, `instances` array), dual quaternions as 8 numbers
//! `[w, x, y, z, ε w, ε x, ε y, ε z]` in the displacement convention `Q = r + ε ½ t r`:
//! `chains` (per branch, global joint indices proximal to distal), `t1` (per branch, nail
//! pose of frame 1), `tj` (per branch, frames 2..m), `init`/`truth` (axes as `dirs` and
//! `points` at frame 1's configuration, `angles[j - 2][i]` relative to frame 1), `ours`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // an example may panic on a broken invariant
#[path = "../tests/support/mod.rs"]
mod support;

use std::time::Instant;

use handsynth_dualquat::nalgebra::{UnitQuaternion, Vector3};
use handsynth_dualquat::DualQuat;
use handsynth_kinematics::{axes_at, nominal_hand, TreeModel};
use handsynth_synth::init::state_from_model;
use handsynth_synth::quality::axis_errors;
use handsynth_synth::{
    initialise, levenberg_marquardt, solve, Axis, Control, LmOptions, Problem, SolveOptions, State,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};

fn state_json(st: &State) -> Value {
    json!({
        "dirs": st.axes.iter().map(|a| [a.dir.x, a.dir.y, a.dir.z]).collect::<Vec<_>>(),
        "points": st.axes.iter().map(|a| [a.point.x, a.point.y, a.point.z]).collect::<Vec<_>>(),
        "angles": st.angles,
    })
}

/// A unit vector normal to `d`, random.
fn normal_to(rng: &mut ChaCha8Rng, d: &Vector3<f64>) -> Vector3<f64> {
    loop {
        let v = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let p = v - d * d.dot(&v);
        if p.norm() > 0.1 {
            return p.normalize();
        }
    }
}

/// The truth tilted by `tilt` rad and offset by `offset` mm per axis, angles moved by up to
/// `dq` rad.
fn perturbed(truth: &State, seed: u64, tilt: f64, offset: f64, dq: f64) -> State {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let axes = truth
        .axes
        .iter()
        .map(|a| {
            let w = normal_to(&mut rng, &a.dir);
            let dir = (UnitQuaternion::from_scaled_axis(w * tilt) * a.dir).normalize();
            let point = a.point + normal_to(&mut rng, &dir) * offset;
            Axis { dir, point }
        })
        .collect();
    let angles = truth
        .angles
        .iter()
        .map(|f| f.iter().map(|x| x + rng.random_range(-dq..dq)).collect())
        .collect();
    State {
        axes,
        angles,
        offsets: Vec::new(),
    }
}

/// Max direction (rad) and position (mm) errors of `st`'s axes against `truth` (lines at
/// frame 1), at `st`'s anchor points.
fn max_errors(p: &Problem, st: &State, truth: &State) -> (f64, f64) {
    let e = axis_errors(
        &p.model.qualified_joint_names(),
        &st.lines(),
        &st.axes.iter().map(|a| a.point).collect::<Vec<_>>(),
        &truth.lines(),
    );
    (
        e.iter().map(|x| x.direction).fold(0.0, f64::max),
        e.iter().map(|x| x.position).fold(0.0, f64::max),
    )
}

fn dq(q: &DualQuat) -> [f64; 8] {
    q.normalize().to_array()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let out = args
        .get(1)
        .cloned()
        .unwrap_or_else(|| "peer_problems.json".into());
    let n_subjects: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(3);
    let configs: [(&str, &[&str], [usize; 2]); 2] = [
        ("index+middle", &["index", "middle"], [45, 50]),
        (
            "full hand",
            &["index", "middle", "third", "fourth", "thumb"],
            [27, 50],
        ),
    ];
    let only: Option<Vec<String>> = std::env::var("PEER_ONLY")
        .ok()
        .map(|v| v.split(',').map(|x| x.trim().to_string()).collect());
    let nominal = nominal_hand();
    let mut instances = Vec::new();
    println!("problem       m  subject start      ours: iters  cost       max dir err  max pos err  recovered  time");
    for (name, branches, ms) in configs {
        for m in ms {
            if only
                .as_ref()
                .is_some_and(|o| !o.contains(&format!("{name}:{m}")))
            {
                continue;
            }
            for s in 0..n_subjects {
                let full = support::subject(7000 + s, 5f64.to_radians(), 2.0);
                let subj: TreeModel = full.select_branches(branches).expect("branches");
                let q = support::angles(&subj, m, 8000 + s);
                let task = support::task(&subj, &q);
                let problem = Problem::new(&nominal, &task, 50.0).expect("problem");
                let truth = state_from_model(&subj, &DualQuat::identity(), &q);
                // Sanity: the truth has zero residual.
                let c_truth = problem.cost(&truth, None);
                assert!(c_truth < 1e-18, "truth cost {c_truth}");
                debug_assert_eq!(truth.axes.len(), axes_at(&subj, &q[0]).len());
                let nominal_start = initialise(&nominal, &task, 50.0).expect("initialise").state;
                let starts = [
                    (
                        "perturbed",
                        perturbed(&truth, 9000 + s, 1f64.to_radians(), 0.5, 0.02),
                    ),
                    ("nominal", nominal_start),
                ];
                for (start, init) in starts {
                    let opts = LmOptions::default();
                    let mut times = Vec::new();
                    let mut result = None;
                    for _ in 0..3 {
                        let t0 = Instant::now();
                        let r =
                            levenberg_marquardt(&problem, init.clone(), None, &opts, &mut |_| {
                                Control::Continue
                            })
                            .expect("lm");
                        times.push(t0.elapsed().as_secs_f64());
                        result = Some(r);
                    }
                    times.sort_by(f64::total_cmp);
                    let (st, sum) = result.expect("ran");
                    let (ed, ep) = max_errors(&problem, &st, &truth);
                    let (ed0, ep0) = max_errors(&problem, &init, &truth);
                    let rec = ed < 1e-6 && ep < 1e-6;
                    println!(
                        "{name:12} {m:3} {s:7} {start:10} {:5}  {:.2e}   {ed:.2e}     {ep:.2e}     {rec:9}  {:.4} s",
                        sum.iterations, sum.final_cost, times[1]
                    );
                    // The default strategy, from the nominal hand (the same initialisation).
                    let ours_solve = (start == "nominal").then(|| {
                        let t0 = Instant::now();
                        let sol = solve(&task, &nominal, &SolveOptions::default(), &mut |_| {
                            Control::Continue
                        })
                        .expect("solve");
                        let seconds = t0.elapsed().as_secs_f64();
                        let (ed, ep) = support::max_errors(&sol, &task);
                        let rec = ed < 1e-6 && ep < 1e-6;
                        let iterations: usize = sol.runs.iter().map(|r| r.iterations).sum();
                        println!(
                            "{name:12} {m:3} {s:7} {start:10} solve {iterations:5}  {:.2e}   {ed:.2e}     {ep:.2e}     {rec:9}  {seconds:.4} s (default strategy, {} attempt(s))",
                            sol.cost, sol.attempts
                        );
                        json!({
                            "solver": "ours (handsynth solve default strategy)",
                            "seconds": seconds,
                            "iterations": iterations,
                            "attempts": sol.attempts,
                            "final_cost": sol.cost,
                            "max_dir": ed,
                            "max_pos": ep,
                            "recovered": rec,
                        })
                    });
                    let chains: Vec<Vec<usize>> = problem.chains.clone();
                    instances.push(json!({
                        "name": format!("{name} m={m} subject={s} start={start}"),
                        "problem": name,
                        "branches": branches,
                        "m": m,
                        "subject": s,
                        "start": start,
                        "n_joints": problem.n_joints(),
                        "rot_scale": problem.rot_scale,
                        "chains": chains,
                        "t1": task.poses.iter().map(|b| dq(&b[0].expect("frame 1"))).collect::<Vec<_>>(),
                        "tj": task.poses.iter().map(|b| b[1..].iter().map(|p| dq(&p.expect("observed"))).collect::<Vec<_>>()).collect::<Vec<_>>(),
                        "init": state_json(&init),
                        "truth": state_json(&truth),
                        "init_errors": {"max_dir": ed0, "max_pos": ep0},
                        "init_cost": problem.cost(&init, None),
                        "ours": {
                            "solver": "ours (LM, analytic, Schur)",
                            "seconds": times[1],
                            "iterations": sum.iterations,
                            "termination": format!("{:?}", sum.termination),
                            "final_cost": sum.final_cost,
                            "max_dir": ed,
                            "max_pos": ep,
                            "recovered": rec,
                        },
                        "ours_solve": ours_solve,
                    }));
                }
            }
        }
    }
    if instances.is_empty() {
        eprintln!(
            "PEER_ONLY={:?} matches no instance (expected problem:m among index+middle:45, \
             index+middle:50, full hand:27, full hand:50)",
            std::env::var("PEER_ONLY").unwrap_or_default()
        );
        std::process::exit(2);
    }
    let doc = json!({
        "schema": "handsynth-peer-problems/1",
        "dq_layout": "[w,x,y,z, eps w,eps x,eps y,eps z], Q = r + eps 1/2 t r",
        "residual": "per branch k and frame j>=2: E = T_j^-1 (prod_i exp(dtheta_i/2 S_i)) T_1, r = [2 l sigma vec(E.real); 2 vec(E.dual E.real*)], sigma = sign(E.real.w)",
        "recovered_if": "every axis within 1e-6 rad in direction and 1e-6 mm in position (anchor point's distance to the true line)",
        "instances": instances,
    });
    std::fs::write(&out, serde_json::to_string(&doc).expect("json")).expect("write");
    println!(
        "wrote {} instances to {out}",
        doc["instances"].as_array().map_or(0, Vec::len)
    );
}
