//! The generation loop: breeding, parallel evaluation, migration, archive, checkpoints.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{
    Archive, FitnessMode, GaOptions, GaProblem, GaState, GenerationStats, Individual, Variant,
    CHECKPOINT_SCHEMA,
};
use crate::Error;

/// Why a run stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GaTermination {
    /// The best fitness reached the target.
    TargetReached,
    /// The generation limit.
    GenerationLimit,
    /// The time limit.
    TimeLimit,
    /// The stop flag was raised (Ctrl-C) or the observer asked to stop.
    Interrupted,
}

/// The result of [`run`]: the final state (also what the last checkpoint holds) and why it
/// stopped.
#[derive(Clone, Debug)]
pub struct GaOutcome {
    /// The final state.
    pub state: GaState,
    /// Why the run stopped.
    pub termination: GaTermination,
}

/// Called after every generation with its statistics; returning `false` stops the run.
pub type GaObserver<'a> = &'a mut dyn FnMut(&GenerationStats) -> bool;

const PURPOSE_INIT: u64 = 1;
const PURPOSE_BREED: u64 = 2;

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The random stream for `(seed, generation, island, purpose, index)`.
fn stream(seed: u64, generation: u64, island: u64, purpose: u64, index: u64) -> ChaCha8Rng {
    let mut h = splitmix(seed);
    for v in [generation, island, purpose, index] {
        h = splitmix(h ^ v);
    }
    ChaCha8Rng::seed_from_u64(h)
}

fn sort_population(pop: &mut [Individual]) {
    pop.sort_by(|a, b| a.error.total_cmp(&b.error));
}

fn sanitize(e: f64) -> f64 {
    // Non-finite errors become f64::MAX so that checkpoints (JSON) stay representable.
    if e.is_finite() {
        e.max(0.0)
    } else {
        f64::MAX
    }
}

/// Repairs, optionally polishes, and scores `x`. The error stored is always `p.error` of
/// the final genes (not the local search's own figure), so that a resumed run can recompute
/// every stored error from the genes and get the same numbers bit for bit.
fn evaluate<P: GaProblem + ?Sized>(p: &P, o: &GaOptions, mut x: Vec<f64>) -> Individual {
    p.repair(&mut x);
    if o.local_search {
        p.local_search(&mut x, o.local_iterations);
    }
    Individual {
        error: sanitize(p.error(&x)),
        x,
    }
}

/// A state read from a checkpoint, made safe to continue: its structure and options are
/// checked ([`GaState::check_structure`], after the limits of this call are merged in), its
/// individuals must fit `problem` ([`GaProblem::check`]), and no stored error is trusted:
/// each is recomputed from the genes (identical for a checkpoint this engine wrote), the
/// islands re-sorted, the best re-derived, and an archived solution whose genes are not
/// exact refused.
fn resume_state<P: GaProblem + ?Sized>(
    problem: &P,
    options: &GaOptions,
    mut s: GaState,
    checkpoint: Option<&Path>,
) -> Result<GaState, Error> {
    let bad = |message: String| Error::Checkpoint {
        path: checkpoint.map_or_else(|| "(resumed state)".into(), Path::to_path_buf),
        message,
    };
    if s.dim != problem.dim() {
        return Err(bad(format!(
            "it holds individuals of length {}, this problem has {} (another task, finger \
selection or model?)",
            s.dim,
            problem.dim()
        )));
    }
    s.options.generations = options.generations;
    s.options.time_limit = options.time_limit;
    s.options.stop_at_target = options.stop_at_target;
    s.options.checkpoint_every_generations = options.checkpoint_every_generations;
    s.options.checkpoint_every = options.checkpoint_every;
    s.check_structure().map_err(bad)?;
    let rescore = |ind: &mut Individual, at: &dyn Fn() -> String| -> Result<(), Error> {
        problem
            .check(&ind.x)
            .map_err(|m| bad(format!("{}: {m}", at())))?;
        ind.error = sanitize(problem.error(&ind.x));
        Ok(())
    };
    for (i, isl) in s.islands.iter_mut().enumerate() {
        for (k, ind) in isl.iter_mut().enumerate() {
            rescore(ind, &|| format!("island {i}, individual {k}"))?;
        }
        sort_population(isl);
    }
    rescore(&mut s.best, &|| "best".to_string())?;
    let threshold = 1.0 / s.options.target_fitness;
    for (j, a) in s.archive.solutions.iter_mut().enumerate() {
        rescore(&mut a.individual, &|| format!("archive solution {j}"))?;
        if a.individual.error > threshold {
            return Err(bad(format!(
                "archive solution {j}: its genes give the error {:e}, above the exact-solution \
threshold {threshold:e} (1 / target fitness): not an exact solution",
                a.individual.error
            )));
        }
    }
    if let Some(b) = s
        .islands
        .iter()
        .filter_map(|i| i.first())
        .min_by(|a, b| a.error.total_cmp(&b.error))
    {
        if b.error < s.best.error {
            s.best = b.clone();
        }
    }
    Ok(s)
}

/// Selection weights of a sorted population (thesis Alg. 2 reads them as fitness).
fn weights(pop: &[Individual], mode: FitnessMode) -> Vec<f64> {
    let emin = pop.first().map_or(0.0, |i| i.error);
    let emax = pop
        .iter()
        .map(|i| i.error)
        .filter(|e| *e < f64::MAX)
        .fold(emin, f64::max);
    match mode {
        // 1/e normalised by the best: the same proportions as 1/e, without overflow.
        FitnessMode::Inverse => pop
            .iter()
            .map(|i| {
                if i.error == 0.0 {
                    1.0
                } else if emin == 0.0 || i.error >= f64::MAX {
                    0.0
                } else {
                    emin / i.error
                }
            })
            .collect(),
        FitnessMode::Linear => {
            let span = emax - emin;
            pop.iter()
                .map(|i| {
                    if i.error >= f64::MAX {
                        0.0
                    } else if span > 0.0 {
                        (emax - i.error) + 1e-9 * span
                    } else {
                        1.0
                    }
                })
                .collect()
        }
    }
}

/// Fitness-proportional (roulette) selection, thesis Alg. 2.
fn roulette(w: &[f64], total: f64, rng: &mut ChaCha8Rng) -> usize {
    if !(total > 0.0) {
        return rng.random_range(0..w.len());
    }
    let r = rng.random::<f64>() * total;
    let mut acc = 0.0;
    for (k, &wk) in w.iter().enumerate() {
        acc += wk;
        if r < acc {
            return k;
        }
    }
    w.len() - 1
}

/// Gene-swap crossover, thesis Alg. 4: for each chromosome a fair coin decides which parent
/// gives it to the daughter; the son gets the other.
fn crossover(
    mother: &[f64],
    father: &[f64],
    chromosomes: &[core::ops::Range<usize>],
    rng: &mut ChaCha8Rng,
) -> (Vec<f64>, Vec<f64>) {
    let mut d = mother.to_vec();
    let mut s = father.to_vec();
    for c in chromosomes {
        if rng.random::<bool>() {
            d[c.clone()].copy_from_slice(&father[c.clone()]);
            s[c.clone()].copy_from_slice(&mother[c.clone()]);
        }
    }
    (d, s)
}

/// Mutation (thesis Alg. 5, whose body the OCR lost; our reading): one chromosome chosen at
/// random either receives Gaussian noise of standard deviation `sigma · scale(c)` on every
/// component or, with probability one half when the problem offers
/// [`GaProblem::random_chromosome`], is replaced by a fresh random value.
fn mutate<P: GaProblem + ?Sized>(
    p: &P,
    x: &mut [f64],
    chromosomes: &[core::ops::Range<usize>],
    sigma: f64,
    rng: &mut ChaCha8Rng,
) {
    let c = rng.random_range(0..chromosomes.len());
    let reset = rng.random::<bool>();
    if reset {
        if let Some(v) = p.random_chromosome(c, rng) {
            if v.len() == chromosomes[c].len() {
                x[chromosomes[c].clone()].copy_from_slice(&v);
                return;
            }
        }
    }
    let s = sigma * p.mutation_scale(c);
    for v in &mut x[chromosomes[c].clone()] {
        let n: f64 = StandardNormal.sample(rng);
        *v += s * n;
    }
}

enum Child {
    Keep(Individual),
    Eval(Vec<f64>),
}

fn breed_genetic<P: GaProblem + ?Sized>(
    p: &P,
    o: &GaOptions,
    pop: &[Individual],
    chromosomes: &[core::ops::Range<usize>],
    rng: &mut ChaCha8Rng,
) -> Vec<Child> {
    let n = o.population;
    let elites = o.n_elites();
    let w = weights(pop, o.fitness);
    let total: f64 = w.iter().sum();
    // With local search, elites are polished again: a near-solution whose descent was cut
    // by the iteration cap goes on descending (a converged one stops at once).
    let mut out: Vec<Child> = pop[..elites]
        .iter()
        .map(|i| {
            if o.local_search {
                Child::Eval(i.x.clone())
            } else {
                Child::Keep(i.clone())
            }
        })
        .collect();
    while out.len() < n {
        let (a, b) = (roulette(&w, total, rng), roulette(&w, total, rng));
        let crossed = rng.random::<f64>() < o.crossover_rate;
        let pair = if crossed {
            let (d, s) = crossover(&pop[a].x, &pop[b].x, chromosomes, rng);
            [(d, true, a), (s, true, b)]
        } else {
            [(pop[a].x.clone(), false, a), (pop[b].x.clone(), false, b)]
        };
        for (mut x, mut changed, parent) in pair {
            if out.len() >= n {
                break;
            }
            if rng.random::<f64>() < o.mutation_rate {
                mutate(p, &mut x, chromosomes, o.mutation_sigma, rng);
                changed = true;
            }
            out.push(if changed {
                Child::Eval(x)
            } else {
                Child::Keep(pop[parent].clone())
            });
        }
    }
    out
}

fn breed_differential(
    o: &GaOptions,
    pop: &[Individual],
    chromosomes: &[core::ops::Range<usize>],
    rng: &mut ChaCha8Rng,
) -> Vec<Vec<f64>> {
    let n = pop.len();
    let f = o.mutation_rate;
    let cr = o.crossover_rate;
    (0..n)
        .map(|i| {
            let mut pick = |excl: &[usize]| loop {
                let k = rng.random_range(0..n);
                if !excl.contains(&k) {
                    break k;
                }
            };
            let a = pick(&[i]);
            let b = pick(&[i, a]);
            let c = pick(&[i, a, b]);
            let forced = rng.random_range(0..chromosomes.len());
            let mut trial = pop[i].x.clone();
            for (ci, ch) in chromosomes.iter().enumerate() {
                if ci == forced || rng.random::<f64>() < cr {
                    for k in ch.clone() {
                        trial[k] = pop[a].x[k] + f * (pop[b].x[k] - pop[c].x[k]);
                    }
                }
            }
            trial
        })
        .collect()
}

fn stats(state: &GaState) -> GenerationStats {
    let all: Vec<&Individual> = state.islands.iter().flatten().collect();
    let n = all.len().max(1) as f64;
    // Each term capped at 1e300 so the mean stays finite (and JSON-representable).
    let mean = all
        .iter()
        .map(|i| i.inverse_fitness().min(1e300) / n)
        .sum::<f64>();
    GenerationStats {
        generation: state.generation,
        best_fitness: state.best.inverse_fitness(),
        mean_fitness: mean,
        best_error: state.best.error,
        archived: state.archive.len(),
        elapsed_secs: state.elapsed_secs,
    }
}

fn update_best_and_archive<P: GaProblem + ?Sized>(p: &P, state: &mut GaState) {
    let o = &state.options;
    let threshold = 1.0 / o.target_fitness;
    for isl in &state.islands {
        if let Some(b) = isl.first() {
            if b.error < state.best.error {
                state.best = b.clone();
            }
        }
        for ind in isl {
            if ind.error <= threshold {
                state
                    .archive
                    .insert(p, ind, state.generation, o.archive_tolerance);
            }
        }
    }
}

fn migrate(state: &mut GaState) {
    let k = state.options.n_migrants();
    let n = state.islands.len();
    if k == 0 || n < 2 {
        return;
    }
    let migrants: Vec<Vec<Individual>> = state
        .islands
        .iter()
        .map(|isl| isl[..k.min(isl.len())].to_vec())
        .collect();
    for (i, m) in migrants.into_iter().enumerate() {
        let dst = &mut state.islands[(i + 1) % n];
        let len = dst.len();
        for (j, ind) in m.into_iter().enumerate() {
            dst[len - 1 - j] = ind;
        }
        sort_population(dst);
    }
}

fn initial_state<P: GaProblem + ?Sized>(p: &P, o: &GaOptions) -> GaState {
    let jobs: Vec<(usize, usize)> = (0..o.islands)
        .flat_map(|i| (0..o.population).map(move |k| (i, k)))
        .collect();
    let inds: Vec<Individual> = jobs
        .par_iter()
        .map(|&(i, k)| {
            let mut rng = stream(o.seed, 0, i as u64, PURPOSE_INIT, k as u64);
            let x = p
                .initial_individual(i, k)
                .unwrap_or_else(|| p.random_individual(&mut rng));
            evaluate(p, o, x)
        })
        .collect();
    let mut islands: Vec<Vec<Individual>> = inds.chunks(o.population).map(|c| c.to_vec()).collect();
    for isl in &mut islands {
        sort_population(isl);
    }
    let best = islands
        .iter()
        .filter_map(|i| i.first())
        .min_by(|a, b| a.error.total_cmp(&b.error))
        .cloned()
        .unwrap_or(Individual {
            x: vec![0.0; p.dim()],
            error: f64::MAX,
        });
    GaState {
        schema: CHECKPOINT_SCHEMA.to_string(),
        options: o.clone(),
        dim: p.dim(),
        generation: 0,
        islands,
        best,
        history: Vec::new(),
        archive: Archive::default(),
        elapsed_secs: 0.0,
    }
}

fn next_generation<P: GaProblem + ?Sized>(p: &P, state: &mut GaState) {
    let o = state.options.clone();
    let chromosomes = p.chromosomes();
    let g = state.generation + 1;
    for (i, isl) in state.islands.iter_mut().enumerate() {
        let mut rng = stream(o.seed, g, i as u64, PURPOSE_BREED, 0);
        match o.variant {
            Variant::Genetic => {
                let children = breed_genetic(p, &o, isl, &chromosomes, &mut rng);
                let mut next: Vec<Individual> = children
                    .into_par_iter()
                    .map(|c| match c {
                        Child::Keep(ind) => ind,
                        Child::Eval(x) => evaluate(p, &o, x),
                    })
                    .collect();
                sort_population(&mut next);
                *isl = next;
            }
            Variant::Differential => {
                let trials = breed_differential(&o, isl, &chromosomes, &mut rng);
                let evaluated: Vec<Individual> =
                    trials.into_par_iter().map(|x| evaluate(p, &o, x)).collect();
                for (cur, t) in isl.iter_mut().zip(evaluated) {
                    if t.error <= cur.error {
                        *cur = t;
                    }
                }
                sort_population(isl);
            }
        }
    }
    state.generation = g;
    migrate(state);
}

/// Runs (or, with `resume`, continues) a GA search.
///
/// The evaluation runs on the current rayon pool (install a pool to choose the thread
/// count). With `checkpoint`, the whole state is written atomically every
/// `checkpoint_every_generations` generations, whenever `checkpoint_every` has passed, and
/// when the run ends for any reason; a resumed run takes its options from the checkpoint
/// except the limits (`generations`, `time_limit`, `stop_at_target`) and the checkpoint
/// cadence, which come from `options`. A resumed state is checked in full first and its
/// stored errors are recomputed from the genes (a checkpoint is never trusted: an edited one
/// is refused with the place of the fault, never run or panicked on). `stop` is polled
/// between generations (Ctrl-C keeps the best so far).
pub fn run<P: GaProblem + ?Sized>(
    problem: &P,
    options: &GaOptions,
    resume: Option<GaState>,
    checkpoint: Option<&Path>,
    stop: &AtomicBool,
    observer: GaObserver<'_>,
) -> Result<GaOutcome, Error> {
    options.validate()?;
    let started = Instant::now();
    let mut state = match resume {
        Some(s) => resume_state(problem, options, s, checkpoint)?,
        None => {
            let mut s = initial_state(problem, options);
            update_best_and_archive(problem, &mut s);
            s.elapsed_secs = started.elapsed().as_secs_f64();
            let st = stats(&s);
            s.history.push(st);
            s
        }
    };
    let base_elapsed = state.elapsed_secs - started.elapsed().as_secs_f64();
    let mut last_checkpoint = Instant::now();
    let save = |s: &GaState| -> Result<(), Error> {
        match checkpoint {
            Some(path) => s.save(path),
            None => Ok(()),
        }
    };
    let termination = loop {
        let o = &state.options;
        if state.best.inverse_fitness() >= o.target_fitness && o.stop_at_target {
            break GaTermination::TargetReached;
        }
        if state.generation >= o.generations {
            break GaTermination::GenerationLimit;
        }
        if let Some(t) = o.time_limit {
            if state.elapsed_secs >= t.as_secs_f64() {
                break GaTermination::TimeLimit;
            }
        }
        if stop.load(Ordering::SeqCst) {
            break GaTermination::Interrupted;
        }
        next_generation(problem, &mut state);
        update_best_and_archive(problem, &mut state);
        state.elapsed_secs = base_elapsed + started.elapsed().as_secs_f64();
        let st = stats(&state);
        state.history.push(st.clone());
        let o = &state.options;
        let by_count = o.checkpoint_every_generations > 0
            && state.generation % o.checkpoint_every_generations == 0;
        let by_time = o
            .checkpoint_every
            .is_some_and(|d| last_checkpoint.elapsed() >= d);
        if by_count || by_time {
            save(&state)?;
            last_checkpoint = Instant::now();
        }
        if !observer(&st) {
            break GaTermination::Interrupted;
        }
    };
    save(&state)?;
    Ok(GaOutcome { state, termination })
}

#[cfg(test)]
mod tests {
    use super::*;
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
}
