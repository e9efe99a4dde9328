use super::*;
use rand::Rng;

use crate::ga::operators::roulette;
use core::ops::Range;

/// `Σ (xᵢ² − 1)²`: 2ⁿ exact minima at xᵢ = ±1.
struct DoubleWell {
    n: usize,
}

impl GaProblem for DoubleWell {
    fn dim(&self) -> usize {
        self.n
    }
    fn chromosomes(&self) -> Vec<Range<usize>> {
        (0..self.n).map(|i| i..i + 1).collect()
    }
    fn random_individual(&self, rng: &mut ChaCha8Rng) -> Vec<f64> {
        (0..self.n).map(|_| rng.random_range(-2.0..2.0)).collect()
    }
    fn error(&self, x: &[f64]) -> f64 {
        x.iter().map(|v| (v * v - 1.0).powi(2)).sum()
    }
    fn local_search(&self, x: &mut Vec<f64>, max_iterations: usize) -> f64 {
        // Newton on each coordinate: f = (x² − 1)², minimum at ±1 unless x = 0.
        for _ in 0..max_iterations {
            for v in x.iter_mut() {
                if v.abs() > 1e-3 {
                    let g = 4.0 * *v * (*v * *v - 1.0);
                    let h = 12.0 * *v * *v - 4.0;
                    if h > 0.0 {
                        *v -= g / h;
                    }
                }
            }
        }
        self.error(x)
    }
}

fn opts() -> GaOptions {
    GaOptions {
        population: 40,
        generations: 30,
        local_search: true,
        local_iterations: 8,
        checkpoint_every: None,
        checkpoint_every_generations: 0,
        archive_tolerance: 1e-6,
        stop_at_target: false,
        seed: 7,
        ..GaOptions::default()
    }
}

fn run_with_threads(threads: usize, o: &GaOptions) -> GaState {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    let stop = AtomicBool::new(false);
    pool.install(|| {
        run(&DoubleWell { n: 4 }, o, None, None, &stop, &mut |_| true)
            .expect("runs")
            .state
    })
}

#[test]
fn hybrid_finds_exact_solutions_and_archives_distinct_ones() {
    let s = run_with_threads(2, &opts());
    assert!(
        s.best.inverse_fitness() >= 1e12,
        "best error {}",
        s.best.error
    );
    // 16 exact minima exist; a population of 40 over 30 generations lands on several.
    assert!(s.archive.len() >= 4, "archived {}", s.archive.len());
    for a in &s.archive.solutions {
        assert!(a.individual.x.iter().all(|v| (v.abs() - 1.0).abs() < 1e-5));
    }
}

#[test]
fn identical_whatever_the_thread_count() {
    for variant in [Variant::Genetic, Variant::Differential] {
        let o = GaOptions {
            variant,
            islands: 2,
            migration_rate: 0.05,
            local_iterations: 1,
            ..opts()
        };
        let a = run_with_threads(1, &o);
        let b = run_with_threads(2, &o);
        assert_eq!(a.islands, b.islands);
        assert_eq!(a.history.len(), b.history.len());
        assert_eq!(a.archive, b.archive);
    }
}

#[test]
fn resume_continues_exactly() {
    let dir = std::env::temp_dir().join(format!("hs-ga-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let ck = dir.join("ck.json");
    let full = run_with_threads(2, &opts());
    let stop = AtomicBool::new(false);
    let half = GaOptions {
        generations: 12,
        ..opts()
    };
    run(
        &DoubleWell { n: 4 },
        &half,
        None,
        Some(&ck),
        &stop,
        &mut |_| true,
    )
    .expect("half");
    let loaded = GaState::load(&ck).expect("checkpoint");
    assert_eq!(loaded.generation, 12);
    let resumed = run(
        &DoubleWell { n: 4 },
        &opts(),
        Some(loaded),
        Some(&ck),
        &stop,
        &mut |_| true,
    )
    .expect("resumed")
    .state;
    assert_eq!(resumed.islands, full.islands);
    assert_eq!(resumed.best, full.best);
    assert_eq!(resumed.archive, full.archive);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn stop_flag_interrupts_and_keeps_best() {
    let stop = AtomicBool::new(false);
    let mut n = 0;
    let out = run(
        &DoubleWell { n: 4 },
        &opts(),
        None,
        None,
        &stop,
        &mut |_| {
            n += 1;
            n < 3
        },
    )
    .expect("runs");
    assert_eq!(out.termination, GaTermination::Interrupted);
    assert_eq!(out.state.generation, 3);
    assert!(out.state.best.error.is_finite());
}

#[test]
fn pure_ga_without_local_search_improves() {
    let o = GaOptions {
        local_search: false,
        generations: 40,
        ..opts()
    };
    let s = run_with_threads(1, &o);
    let first = s.history.first().expect("history").best_error;
    assert!(s.best.error <= first);
}

#[test]
fn roulette_follows_weights() {
    let w = [0.0, 3.0, 1.0];
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut c = [0usize; 3];
    for _ in 0..4000 {
        c[roulette(&w, 4.0, &mut rng)] += 1;
    }
    assert_eq!(c[0], 0);
    assert!((c[1] as f64 / c[2] as f64 - 3.0).abs() < 0.4, "{c:?}");
}

/// A checkpoint of a short run of `opts()` (3 generations), as JSON.
fn checkpoint_json(dir: &Path) -> serde_json::Value {
    let ck = dir.join("ck.json");
    let stop = AtomicBool::new(false);
    let half = GaOptions {
        generations: 3,
        ..opts()
    };
    run(
        &DoubleWell { n: 4 },
        &half,
        None,
        Some(&ck),
        &stop,
        &mut |_| true,
    )
    .expect("half");
    serde_json::from_str(&std::fs::read_to_string(&ck).expect("read")).expect("json")
}

/// Writes `v`, loads it and resumes it: the error, which must exist (never a panic).
fn resume_edited(dir: &Path, v: &serde_json::Value) -> Result<GaOutcome, Error> {
    let ck = dir.join("edited.json");
    std::fs::write(&ck, serde_json::to_string(v).expect("json")).expect("write");
    let s = GaState::load(&ck)?;
    let stop = AtomicBool::new(false);
    run(
        &DoubleWell { n: 4 },
        &opts(),
        Some(s),
        Some(&ck),
        &stop,
        &mut |_| true,
    )
}

#[test]
fn edited_checkpoints_are_refused_with_the_place_of_the_fault() {
    let dir = tempfile_dir("edited");
    let good = checkpoint_json(&dir);
    type Edit = fn(&mut serde_json::Value);
    let cases: [(&str, Edit, &str); 12] = [
        (
            "population",
            |v| v["options"]["population"] = 1.into(),
            "population",
        ),
        ("islands", |v| v["options"]["islands"] = 2.into(), "island"),
        (
            "zero islands",
            |v| v["options"]["islands"] = 0.into(),
            "island",
        ),
        (
            "pop mismatch",
            |v| v["options"]["population"] = 60.into(),
            "island 0 holds",
        ),
        (
            "elite",
            |v| v["options"]["elite_fraction"] = 2.0.into(),
            "eliteness",
        ),
        (
            "crossover",
            |v| v["options"]["crossover_rate"] = 5.0.into(),
            "crossover",
        ),
        (
            "negative",
            |v| v["options"]["migration_rate"] = (-0.1).into(),
            "migration",
        ),
        (
            "negative mutation",
            |v| v["options"]["mutation_rate"] = (-1.0).into(),
            "mutation",
        ),
        (
            "short genes",
            |v| {
                v["islands"][0][3]["x"].as_array_mut().expect("x").pop();
            },
            "island 0, individual 3: 3 gene(s)",
        ),
        (
            "empty genes",
            |v| v["islands"][0][1]["x"] = serde_json::json!([]),
            "individual 1",
        ),
        (
            "best genes",
            |v| v["best"]["x"] = serde_json::json!([1.0]),
            "best",
        ),
        ("dim", |v| v["dim"] = 7.into(), "dim is 7"),
    ];
    for (what, edit, expect) in cases {
        let mut v = good.clone();
        edit(&mut v);
        match resume_edited(&dir, &v) {
            Ok(_) => panic!("{what}: the edited checkpoint was run"),
            Err(e) => {
                let m = e.to_string();
                assert!(m.contains(expect), "{what}: {m}");
                assert!(m.contains("edited.json"), "{what}: names the file: {m}");
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn stored_errors_are_recomputed_from_the_genes() {
    let dir = tempfile_dir("claims");
    let good = checkpoint_json(&dir);
    // A best claimed exact with all-zero genes (DoubleWell error 4 there).
    let mut v = good.clone();
    v["best"] = serde_json::json!({"x": [0.0, 0.0, 0.0, 0.0], "error": 0.0});
    for isl in v["islands"].as_array_mut().expect("islands") {
        for ind in isl.as_array_mut().expect("island") {
            ind["x"] = serde_json::json!([0.0, 0.0, 0.0, 0.0]);
            ind["error"] = 0.0.into();
        }
    }
    v["archive"]["solutions"] = serde_json::json!([]);
    let stop = AtomicBool::new(false);
    let ck = dir.join("claims.json");
    std::fs::write(&ck, serde_json::to_string(&v).expect("json")).expect("write");
    let s = GaState::load(&ck).expect("structurally valid");
    let no_more = GaOptions {
        generations: 3,
        ..opts()
    };
    let out = run(
        &DoubleWell { n: 4 },
        &no_more,
        Some(s),
        None,
        &stop,
        &mut |_| true,
    )
    .expect("resumes");
    assert_ne!(out.termination, GaTermination::TargetReached);
    assert_eq!(out.state.best.error, 4.0);
    assert!(out.state.islands[0].iter().all(|i| i.error == 4.0));
    // An archived "exact solution" that is not one is refused.
    let mut v = good.clone();
    v["archive"]["solutions"] = serde_json::json!([
        {"individual": {"x": [0.0, 0.0, 0.0, 0.0], "error": 0.0}, "found_at": 1, "hits": 1}
    ]);
    let e = resume_edited(&dir, &v).expect_err("refused").to_string();
    assert!(
        e.contains("archive solution 0") && e.contains("not an exact solution"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

fn tempfile_dir(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("hs-ga-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("dir");
    d
}

#[test]
fn bad_options_refused() {
    let stop = AtomicBool::new(false);
    let o = GaOptions {
        population: 2,
        ..opts()
    };
    assert!(run(&DoubleWell { n: 2 }, &o, None, None, &stop, &mut |_| true).is_err());
}

/// The per-island steps, each island held apart (as a distributed front-end does: bred in
/// any order, handed back by value), give the run of [`run`] bit for bit.
#[test]
fn per_island_steps_reproduce_the_run() {
    for variant in [Variant::Genetic, Variant::Differential] {
        let o = GaOptions {
            variant,
            islands: 4,
            migration_rate: 0.05,
            generations: 12,
            local_iterations: 2,
            ..opts()
        };
        let p = DoubleWell { n: 4 };
        let whole = run_with_threads(2, &o);
        let islands: Vec<Vec<Individual>> = (0..o.islands)
            .rev()
            .map(|i| init_island(&p, &o, i))
            .rev()
            .collect();
        let mut s = start_state(&p, &o, islands, 0.0);
        while termination(&s, false).is_none() {
            let g = s.generation + 1;
            for i in (0..o.islands).rev() {
                let mut isl = s.islands[i].clone();
                breed_island(&p, &o, g, i, &mut isl);
                s.islands[i] = isl;
            }
            end_generation(&p, &mut s, 0.0);
        }
        assert_eq!(s.generation, whole.generation);
        assert_eq!(s.islands, whole.islands);
        assert_eq!(s.best.error.to_bits(), whole.best.error.to_bits());
        assert_eq!(s.best, whole.best);
        assert_eq!(s.archive, whole.archive);
        assert!(!s.archive.is_empty());
        let strip = |h: &[GenerationStats]| -> Vec<GenerationStats> {
            h.iter()
                .map(|g| GenerationStats {
                    elapsed_secs: 0.0,
                    ..g.clone()
                })
                .collect()
        };
        assert_eq!(strip(&s.history), strip(&whole.history));
    }
}
