//! The cost of one Levenberg-Marquardt iteration (normal equations + Schur
//! elimination + reduced solve + retraction + cost) for the full hand at m = 27 … 500.
//! `RAYON_NUM_THREADS=1 cargo bench -p handsynth-synth --bench lm_iteration`
#[path = "../tests/support/mod.rs"]
mod support;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use handsynth_kinematics::nominal_hand;
use handsynth_synth::{initialise, levenberg_marquardt, Control, LmOptions, Problem};

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("lm_iteration_full_hand");
    g.sample_size(10);
    for m in [27usize, 50, 100, 200, 500] {
        let subj = support::subject(5, 5f64.to_radians(), 2.0);
        let q = support::angles(&subj, m, 5);
        let task = support::task(&subj, &q);
        let p = Problem::new(&nominal_hand(), &task, 50.0).expect("problem");
        let init = initialise(&nominal_hand(), &task, 50.0).expect("init");
        let opts = LmOptions {
            max_iterations: 1,
            ..LmOptions::default()
        };
        g.bench_with_input(BenchmarkId::from_parameter(m), &m, |b, _| {
            b.iter(|| {
                let (st, s) = levenberg_marquardt(&p, init.state.clone(), None, &opts, &mut |_| {
                    Control::Continue
                })
                .expect("lm");
                assert_eq!(s.iterations, 1);
                st
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
