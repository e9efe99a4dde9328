//! The breeding operators: selection weights, roulette, crossover, mutation, and the genetic
//! and differential-evolution children.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::{FitnessMode, GaOptions, GaProblem, Individual};

/// Selection weights of a sorted population (thesis Alg. 2 reads them as fitness).
pub(super) fn weights(pop: &[Individual], mode: FitnessMode) -> Vec<f64> {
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
pub(super) fn roulette(w: &[f64], total: f64, rng: &mut ChaCha8Rng) -> usize {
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
pub(super) fn crossover(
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
pub(super) fn mutate<P: GaProblem + ?Sized>(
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

pub(super) enum Child {
    Keep(Individual),
    Eval(Vec<f64>),
}

pub(super) fn breed_genetic<P: GaProblem + ?Sized>(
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

pub(super) fn breed_differential(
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
