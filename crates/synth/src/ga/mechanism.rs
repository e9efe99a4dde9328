//! The design equations as a [`GaProblem`]: an individual is every joint axis and every
//! relative joint angle of frames 2..m (thesis App. B.1).
//!
//! Layout of an individual's vector (`r` joints, `m` frames):
//! `[s₁ p₁ s₂ p₂ … s_r p_r | Δθ₁(2..m) … Δθ_r(2..m)]`: per joint its unit direction `s` and
//! a point `p` of its axis (mm), then per joint its angles across the frames. The
//! chromosomes are the direction and the point of each axis (the thesis treats an axis as
//! one 6-component chromosome or as orientation and moment separately; we keep the point,
//! which stays meaningful under crossover, where the moment `p × s` would not) and each
//! joint's angles.

use core::ops::Range;

use handsynth_dualquat::nalgebra::Vector3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::GaProblem;
use crate::lm::{levenberg_marquardt, Control, LmOptions};
use crate::problem::{Axis, Prior, Problem, State};

/// How random individuals are drawn.
#[derive(Clone, Debug)]
pub struct RandomBox {
    /// Centre of the box that axis points are drawn in, mm.
    pub center: Vector3<f64>,
    /// Half the box's side, mm.
    pub half_extent: f64,
    /// Angles are drawn in `[-max_angle, max_angle]`, rad.
    pub max_angle: f64,
}

impl RandomBox {
    /// The box around the data: centred on the mean nail position of frame 1, half side
    /// the largest distance of a nail from that centre (at least 50 mm), angles in ±π/2.
    pub fn around(problem: &Problem) -> Self {
        let pts: Vec<Vector3<f64>> = (0..problem.n_branches())
            .map(|k| problem.first_pose(k).translation())
            .collect();
        let n = pts.len().max(1) as f64;
        let center = pts.iter().sum::<Vector3<f64>>() / n;
        let half = pts.iter().map(|p| (p - center).norm()).fold(50.0, f64::max);
        Self {
            center,
            half_extent: half,
            max_angle: core::f64::consts::FRAC_PI_2,
        }
    }
}

/// Synthesis I's whole default strategy ([`crate::solve`]: prior path, basin hopping) from
/// the anatomical model `init` with hop seed `seed`, as an exact seed for the GA
/// ([`MechanismGa::with_exact_seeds`]): the GA then starts from the best a local strategy
/// finds. `stop` ends it early (the best so far is returned). The state's range-penalty
/// offsets are dropped (the GA's problem has none).
pub fn lm_seed(
    task: &handsynth_kinematics::Task,
    init: &handsynth_kinematics::TreeModel,
    seed: u64,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<crate::Solution, crate::Error> {
    let so = crate::SolveOptions {
        seed,
        ..crate::SolveOptions::default()
    };
    let mut sol = crate::solve(task, init, &so, &mut |_| {
        if stop.load(std::sync::atomic::Ordering::SeqCst) {
            Control::Stop
        } else {
            Control::Continue
        }
    })?;
    sol.state.offsets.clear();
    Ok(sol)
}

/// Error (½ Σ r², mm²) at or below which an individual counts as exact (the default target
/// fitness, 1e12, is an error of 1e-12) and its local search runs without the prior.
const EXACT_ERROR: f64 = 1e-12;

/// The synthesis problem for the GA.
pub struct MechanismGa<'a> {
    problem: &'a Problem,
    /// The same problem with every axis held: the local search first fits the angles of a
    /// new individual's axes (a per-frame inverse kinematics) before moving everything.
    angles_only: Problem,
    prior: Option<&'a Prior>,
    lm: LmOptions,
    bounds: RandomBox,
    seeds: Vec<State>,
    exact_seeds: Vec<State>,
    seed_fraction: f64,
    seed_sigma: f64,
    prior_schedule: Vec<f64>,
}

impl<'a> MechanismGa<'a> {
    /// A GA over `problem`, each individual polished by `lm` (its iteration limit is replaced
    /// by the GA's `local_iterations`) with the optional `prior`; random individuals drawn in
    /// `bounds`.
    pub fn new(
        problem: &'a Problem,
        prior: Option<&'a Prior>,
        lm: LmOptions,
        bounds: RandomBox,
    ) -> Self {
        let mut angles_only = problem.clone();
        angles_only.set_free(vec![false; problem.n_joints()]);
        Self {
            problem,
            angles_only,
            prior,
            lm,
            bounds,
            seeds: Vec::new(),
            exact_seeds: Vec::new(),
            seed_fraction: 0.0,
            seed_sigma: 0.0,
            prior_schedule: Vec::new(),
        }
    }

    /// With a prior, runs the local search's LM once per weight of `weights` (the prior's own
    /// weight is replaced; 0 means no prior), splitting the iterations evenly: the relaxed
    /// prior of the LM strategy, so that a seeded individual descends to the exact solution
    /// nearest the prior's model.
    pub fn with_prior_schedule(mut self, weights: Vec<f64>) -> Self {
        self.prior_schedule = weights;
        self
    }

    /// Starts a fraction of the initial population from `seeds` (e.g. the anatomical
    /// initialisation), perturbed by `sigma` (rad for directions and angles, `sigma · 10` mm
    /// for points).
    pub fn with_seeds(mut self, seeds: Vec<State>, fraction: f64, sigma: f64) -> Self {
        self.seeds = seeds;
        self.seed_fraction = fraction.clamp(0.0, 1.0);
        self.seed_sigma = sigma;
        self
    }

    /// Individuals placed unperturbed at the head of island 0's initial population (e.g.
    /// Synthesis I's fit), so the search starts from the best a local strategy found.
    pub fn with_exact_seeds(mut self, seeds: Vec<State>) -> Self {
        self.exact_seeds = seeds;
        self
    }

    fn r(&self) -> usize {
        self.problem.n_joints()
    }

    fn frames(&self) -> usize {
        self.problem.n_frames - 1
    }

    /// The vector of a state.
    pub fn encode(&self, st: &State) -> Vec<f64> {
        let (r, f) = (self.r(), self.frames());
        let mut x = Vec::with_capacity(6 * r + r * f);
        for a in &st.axes {
            x.extend_from_slice(a.dir.as_slice());
            x.extend_from_slice(a.point.as_slice());
        }
        for i in 0..r {
            for fr in &st.angles {
                x.push(fr[i]);
            }
        }
        x
    }

    /// The state of a vector (directions normalised).
    pub fn decode(&self, x: &[f64]) -> State {
        let (r, f) = (self.r(), self.frames());
        let axes = (0..r)
            .map(|i| {
                let d = Vector3::new(x[6 * i], x[6 * i + 1], x[6 * i + 2]);
                let n = d.norm();
                Axis {
                    dir: if n > 0.0 { d / n } else { Vector3::z() },
                    point: Vector3::new(x[6 * i + 3], x[6 * i + 4], x[6 * i + 5]),
                }
            })
            .collect();
        let base = 6 * r;
        let angles = (0..f)
            .map(|j| (0..r).map(|i| x[base + i * f + j]).collect())
            .collect();
        State {
            axes,
            angles,
            offsets: Vec::new(),
        }
    }

    fn random_state(&self, rng: &mut ChaCha8Rng) -> State {
        let (r, f) = (self.r(), self.frames());
        let b = &self.bounds;
        let axes = (0..r)
            .map(|_| {
                let d = loop {
                    let v: Vector3<f64> = Vector3::new(
                        StandardNormal.sample(rng),
                        StandardNormal.sample(rng),
                        StandardNormal.sample(rng),
                    );
                    if v.norm() > 1e-6 {
                        break v.normalize();
                    }
                };
                let p = b.center
                    + Vector3::new(
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                    ) * b.half_extent;
                Axis { dir: d, point: p }
            })
            .collect();
        let angles = (0..f)
            .map(|_| {
                (0..r)
                    .map(|_| rng.random_range(-b.max_angle..b.max_angle))
                    .collect()
            })
            .collect();
        State {
            axes,
            angles,
            offsets: Vec::new(),
        }
    }
}

impl GaProblem for MechanismGa<'_> {
    fn dim(&self) -> usize {
        6 * self.r() + self.r() * self.frames()
    }

    fn chromosomes(&self) -> Vec<Range<usize>> {
        let (r, f) = (self.r(), self.frames());
        let mut c: Vec<Range<usize>> = (0..r)
            .flat_map(|i| [6 * i..6 * i + 3, 6 * i + 3..6 * i + 6])
            .collect();
        c.extend((0..r).map(|i| 6 * r + i * f..6 * r + (i + 1) * f));
        c
    }

    fn initial_individual(&self, island: usize, k: usize) -> Option<Vec<f64>> {
        (island == 0)
            .then(|| self.exact_seeds.get(k).map(|s| self.encode(s)))
            .flatten()
    }

    fn random_individual(&self, rng: &mut ChaCha8Rng) -> Vec<f64> {
        if !self.seeds.is_empty() && rng.random::<f64>() < self.seed_fraction {
            let s = &self.seeds[rng.random_range(0..self.seeds.len())];
            let mut x = self.encode(s);
            let r = self.r();
            for (k, v) in x.iter_mut().enumerate() {
                let n: f64 = StandardNormal.sample(rng);
                let scale = if k < 6 * r && k % 6 >= 3 { 10.0 } else { 1.0 };
                *v += self.seed_sigma * scale * n;
            }
            x
        } else {
            let st = self.random_state(rng);
            self.encode(&st)
        }
    }

    /// Every axis direction must be a unit vector (the engine's repair and the local search
    /// keep them so): a zero or unnormalised one is a degenerate or edited individual.
    fn check(&self, x: &[f64]) -> Result<(), String> {
        if x.len() != self.dim() {
            return Err(format!(
                "{} gene(s), this problem has {}",
                x.len(),
                self.dim()
            ));
        }
        let names = self.problem.model.qualified_joint_names();
        for i in 0..self.r() {
            let n = Vector3::new(x[6 * i], x[6 * i + 1], x[6 * i + 2]).norm();
            if !((n - 1.0).abs() <= 1e-6) {
                return Err(format!(
                    "the axis direction of joint {} (genes {}..{}) has length {n}, not a unit vector",
                    names.get(i).map_or("?", String::as_str),
                    6 * i,
                    6 * i + 3
                ));
            }
        }
        Ok(())
    }

    fn error(&self, x: &[f64]) -> f64 {
        self.problem.data_cost(&self.decode(x)).0
    }

    /// Levenberg-Marquardt: a few iterations over the angles alone (the axes held), then
    /// everything, `max_iterations` in all.
    fn local_search(&self, x: &mut Vec<f64>, max_iterations: usize) -> f64 {
        let mut st = self.decode(x);
        // A (nearly) exact solution is at a global minimum of the error: a polish with the
        // prior on could only move it away, so it only gets a prior-free run.
        let e0 = self.problem.data_cost(&st).0;
        if e0 <= EXACT_ERROR {
            let opts = LmOptions {
                max_iterations: max_iterations.max(1),
                ..self.lm.clone()
            };
            if let Ok((s, sum)) =
                levenberg_marquardt(self.problem, st, None, &opts, &mut |_| Control::Continue)
            {
                if sum.final_cost <= e0 {
                    *x = self.encode(&s);
                    return sum.final_cost;
                }
            }
            return e0;
        }
        let n_angles = (max_iterations / 4).clamp(1, 10);
        let ao = LmOptions {
            max_iterations: n_angles,
            ..self.lm.clone()
        };
        if let Ok((s, _)) =
            levenberg_marquardt(&self.angles_only, st.clone(), None, &ao, &mut |_| {
                Control::Continue
            })
        {
            st = s;
        }
        let remaining = max_iterations.saturating_sub(n_angles).max(1);
        if let (Some(p), false) = (self.prior, self.prior_schedule.is_empty()) {
            let per = (remaining / self.prior_schedule.len()).max(1);
            let opts = LmOptions {
                max_iterations: per,
                ..self.lm.clone()
            };
            for &w in &self.prior_schedule {
                let pr = Prior {
                    axes: p.axes.clone(),
                    weight: w,
                    root: p.root.clone(),
                };
                let pr = (w > 0.0).then_some(&pr);
                match levenberg_marquardt(self.problem, st.clone(), pr, &opts, &mut |_| {
                    Control::Continue
                }) {
                    Ok((s, _)) => st = s,
                    Err(_) => return f64::MAX,
                }
            }
            *x = self.encode(&st);
            return self.problem.data_cost(&st).0;
        }
        let opts = LmOptions {
            max_iterations: remaining,
            ..self.lm.clone()
        };
        match levenberg_marquardt(self.problem, st, self.prior, &opts, &mut |_| {
            Control::Continue
        }) {
            Ok((st, _)) => {
                *x = self.encode(&st);
                self.problem.data_cost(&st).0
            }
            Err(_) => f64::MAX,
        }
    }

    fn repair(&self, x: &mut [f64]) {
        for i in 0..self.r() {
            let d = Vector3::new(x[6 * i], x[6 * i + 1], x[6 * i + 2]);
            let n = d.norm();
            let d = if n > 1e-12 { d / n } else { Vector3::z() };
            x[6 * i..6 * i + 3].copy_from_slice(d.as_slice());
        }
    }

    fn random_chromosome(&self, c: usize, rng: &mut ChaCha8Rng) -> Option<Vec<f64>> {
        let r = self.r();
        let b = &self.bounds;
        Some(if c < 2 * r {
            if c.is_multiple_of(2) {
                let v: Vector3<f64> = loop {
                    let v = Vector3::new(
                        StandardNormal.sample(rng),
                        StandardNormal.sample(rng),
                        StandardNormal.sample(rng),
                    );
                    if v.norm() > 1e-6 {
                        break v;
                    }
                };
                v.normalize().as_slice().to_vec()
            } else {
                (0..3)
                    .map(|k| b.center[k] + rng.random_range(-1.0..1.0) * b.half_extent)
                    .collect()
            }
        } else {
            (0..self.frames())
                .map(|_| rng.random_range(-b.max_angle..b.max_angle))
                .collect()
        })
    }

    fn mutation_scale(&self, c: usize) -> f64 {
        let r = self.r();
        if c < 2 * r {
            if c.is_multiple_of(2) {
                1.0 // direction, unit vector
            } else {
                0.2 * self.bounds.half_extent // point, mm
            }
        } else {
            1.0 // angles, rad
        }
    }

    /// The largest distance between corresponding axes, with directions weighed by the
    /// problem's rotation scale ℓ (mm per rad): `max_i (ℓ·angle_i + distance_i)`.
    fn solution_distance(&self, a: &[f64], b: &[f64]) -> f64 {
        let (sa, sb) = (self.decode(a), self.decode(b));
        let ell = self.problem.rot_scale;
        sa.lines()
            .iter()
            .zip(sb.lines())
            .map(|(x, y)| ell * x.angle_to(&y) + x.distance_to(&y))
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ga::{run, GaOptions};
    use handsynth_dualquat::{DualQuat, Line};
    use handsynth_kinematics::{generate_task, rng_for, Branch, GenOptions, Joint, TreeModel};
    use std::sync::atomic::AtomicBool;

    /// One common joint and two one-joint branches: `6b − r = 9 > 0`, 3 frames determine it.
    fn toy() -> (TreeModel, handsynth_kinematics::Task) {
        let l =
            |p: [f64; 3], d: [f64; 3]| Line::from_point_dir(&Vector3::from(p), &Vector3::from(d));
        let j = |n: &str, a: Line| Joint::new(n, a, -1.0, 1.0);
        let tool = |p: [f64; 3]| DualQuat::from_translation(&Vector3::from(p));
        let model = TreeModel {
            name: "toy".into(),
            common: vec![j("c", l([0.0, 0.0, 0.0], [0.1, 0.2, 1.0]))],
            branches: vec![
                Branch {
                    name: "a".into(),
                    joints: vec![j("a1", l([0.0, 40.0, 3.0], [1.0, 0.1, -0.2]))],
                    tool: tool([5.0, 80.0, 0.0]),
                },
                Branch {
                    name: "b".into(),
                    joints: vec![j("b1", l([30.0, 35.0, -4.0], [0.9, -0.3, 0.2]))],
                    tool: tool([35.0, 70.0, 2.0]),
                },
            ],
        };
        let opts = GenOptions {
            poses: 6,
            zero: true,
            ..GenOptions::default()
        };
        let task = generate_task(&model, &opts, &mut rng_for(3, 0));
        (model, task)
    }

    fn ga_opts() -> GaOptions {
        GaOptions {
            population: 16,
            generations: 15,
            local_search: true,
            local_iterations: 40,
            checkpoint_every: None,
            checkpoint_every_generations: 0,
            seed: 11,
            ..GaOptions::default()
        }
    }

    #[test]
    fn encode_decode_round_trip() {
        let (model, task) = toy();
        let p = Problem::new(&model, &task, 50.0).expect("problem");
        let ga = MechanismGa::new(&p, None, LmOptions::default(), RandomBox::around(&p));
        let mut rng = crate::ga::tests_support::rng(5);
        let x = ga.random_individual(&mut rng);
        assert_eq!(x.len(), ga.dim());
        let y = ga.encode(&ga.decode(&x));
        for (a, b) in x.iter().zip(&y) {
            assert!((a - b).abs() < 1e-12);
        }
        let covered: usize = ga.chromosomes().iter().map(|c| c.len()).sum();
        assert_eq!(covered, ga.dim());
    }

    #[test]
    fn hybrid_finds_an_exact_solution_from_random_starts() {
        let (model, task) = toy();
        let p = Problem::new(&model, &task, 50.0).expect("problem");
        let ga = MechanismGa::new(&p, None, LmOptions::default(), RandomBox::around(&p));
        let stop = AtomicBool::new(false);
        let out = run(&ga, &ga_opts(), None, None, &stop, &mut |_| true).expect("runs");
        assert!(
            out.state.best.inverse_fitness() >= 1e12,
            "best error {}",
            out.state.best.error
        );
        assert!(!out.state.archive.is_empty());
    }

    #[test]
    fn same_result_with_one_and_two_threads() {
        let (model, task) = toy();
        let p = Problem::new(&model, &task, 50.0).expect("problem");
        let ga = MechanismGa::new(&p, None, LmOptions::default(), RandomBox::around(&p));
        let o = GaOptions {
            generations: 3,
            local_iterations: 5,
            stop_at_target: false,
            ..ga_opts()
        };
        let go = |threads| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool");
            let stop = AtomicBool::new(false);
            pool.install(|| run(&ga, &o, None, None, &stop, &mut |_| true).expect("runs"))
        };
        let (a, b) = (go(1), go(2));
        assert_eq!(a.state.islands, b.state.islands);
        assert_eq!(a.state.best, b.state.best);
    }
}
