#[path = "../tests/support/mod.rs"]
mod support;
use handsynth_kinematics::fk_all;
use handsynth_synth::initialise;
fn main() {
    let subj = support::subject(1000, 5f64.to_radians(), 2.0);
    let q = support::angles(&subj, 27, 2000);
    let task = support::task(&subj, &q);
    let init = initialise(&subj, &task, 50.0).unwrap();
    println!("rms {}", init.rms_position);
    for j in 0..5 {
        let e: Vec<String> = init.angles[j]
            .iter()
            .zip(&q[j])
            .map(|(a, b)| format!("{:.2}", a - b))
            .collect();
        println!("frame {j}: {}", e.join(" "));
        let p = fk_all(&subj, &init.angles[j]);
        let t = fk_all(&subj, &q[j]);
        let d: Vec<String> = p
            .iter()
            .zip(&t)
            .map(|(a, b)| format!("{:.2}", (a.translation() - b.translation()).norm()))
            .collect();
        println!("   nail err {}", d.join(" "));
    }
    println!(
        "mounts {:?}",
        init.mounts
            .iter()
            .map(|m| m.translation().norm())
            .collect::<Vec<_>>()
    );
}
