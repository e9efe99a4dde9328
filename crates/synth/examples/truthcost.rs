#[path = "../tests/support/mod.rs"]
mod support;
use handsynth_dualquat::DualQuat;
use handsynth_synth::{init::state_from_model, Problem};
fn main() {
    for s in 0..4u64 {
        let subj = support::subject(1000 + s, 5f64.to_radians(), 2.0);
        let q = support::angles(&subj, 50, 2000 + s);
        let task = support::task(&subj, &q);
        let p = Problem::new(&subj, &task, 50.0).unwrap();
        let st = state_from_model(&subj, &DualQuat::identity(), &q);
        let fr = p.frame_residuals(&st);
        let worst = fr.iter().map(|x| x.0).fold(0.0, f64::max);
        println!(
            "subject {s}: truth cost {:.3e} worst frame {:.2e}",
            p.cost(&st, None),
            worst
        );
    }
}
