//! The measurement behind `SolveOptions::nearest_exact`: where the first exact fit
//! at the minimal number of frames is another hand, is the subject or that hand nearer the
//! initial model? `cargo run --release -p handsynth-synth --example nonunique -- M SUBJECT..`
//! (subjects as in `examples/recovery`; the solve stops at its first exact fit).
#![allow(clippy::unwrap_used)]
#[path = "../tests/support/mod.rs"]
mod support;

use handsynth_kinematics::nominal_hand;
use handsynth_synth::{quality, solve, Control, SolveOptions};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let m: usize = args[1].parse().unwrap();
    for s in args[2..].iter().map(|x| x.parse::<u64>().unwrap()) {
        let subj = support::subject(1000 + s, 5f64.to_radians(), 2.0);
        let q = support::angles(&subj, m, 2000 + s);
        let task = support::task(&subj, &q);
        let opts = SolveOptions {
            nearest_exact: false,
            ..SolveOptions::default()
        };
        let sol = solve(&task, &nominal_hand(), &opts, &mut |_| Control::Continue).unwrap();
        let names = sol.problem.model.qualified_joint_names();
        let reference: Vec<_> = sol.initial.state.lines();
        let pts: Vec<_> = sol.initial.state.axes.iter().map(|a| a.point).collect();
        let tr = task.truth.as_ref().unwrap();
        let truth = handsynth_kinematics::axes_at(&tr.model, &tr.angles[0]);
        let d = |lines: &[handsynth_dualquat::Line]| {
            quality::axis_errors(&names, lines, &pts, &reference)
                .iter()
                .map(|e| (50.0 * e.direction).powi(2) + e.position.powi(2))
                .sum::<f64>()
                .sqrt()
        };
        let (ed, ep) = support::max_errors(&sol, &task);
        println!(
            "subject {s}: rms {:.1e} off the subject {ed:.2e} rad {ep:.2e} mm; distance to the initial model: solution {:.2}, subject {:.2}",
            sol.rms.0,
            d(&sol.state.lines()),
            d(&truth)
        );
    }
}
