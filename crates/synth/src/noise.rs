//! The noise experiments of thesis App. A: start the solver from the true solution
//! perturbed by Gaussian noise on the axis directions (`--noise-rot`), the axis positions
//! (`--noise-trans`) and the joint angles (`--noise-angle`), and record how far the
//! solution it reaches is from the truth.
//!
//! Each axis is moved on its manifold ([`crate::Axis::retract`]) by a tangent step whose two
//! rotation components are `N(0, σ_rot)` (rad) and whose two translation components are
//! `N(0, σ_trans)` (mm); every relative angle gets `N(0, σ_angle)` (rad). The experiment runs
//! `levels` noise levels, the sigmas scaled by `l / levels` for `l = 1..=levels` (the thesis's
//! figures sweep the standard deviation), `repetitions` runs each, with plain
//! Levenberg-Marquardt (no prior, no range penalty: App. A measures the local solver).

use handsynth_kinematics::{Task, TreeModel};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::init::state_from_model;
use crate::lm::{levenberg_marquardt, Control, LmOptions, Termination};
use crate::problem::{Problem, State};
use crate::quality::axis_errors;
use crate::Error;

/// Options of [`noise_experiment`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NoiseOptions {
    /// Standard deviation of the axis direction noise, rad (per tangent component).
    pub rot: f64,
    /// Standard deviation of the axis position noise, mm (per tangent component).
    pub trans: f64,
    /// Standard deviation of the joint angle noise, rad.
    pub angle: f64,
    /// Runs per level.
    pub repetitions: usize,
    /// Noise levels (sigmas scaled by `l / levels`).
    pub levels: usize,
    /// Seed of the perturbations.
    pub seed: u64,
}

impl Default for NoiseOptions {
    fn default() -> Self {
        Self {
            rot: 0.0,
            trans: 0.0,
            angle: 0.0,
            repetitions: 10,
            levels: 5,
            seed: 1,
        }
    }
}

impl NoiseOptions {
    /// True when some noise is asked for.
    pub fn any(&self) -> bool {
        self.rot > 0.0 || self.trans > 0.0 || self.angle > 0.0
    }

    /// Checks the numbers.
    pub fn validate(&self) -> Result<(), Error> {
        for (n, v) in [
            ("rotation", self.rot),
            ("translation", self.trans),
            ("angle", self.angle),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(Error::InvalidOptions(format!(
                    "{n} noise must be a finite, non-negative standard deviation, got {v}"
                )));
            }
        }
        if self.repetitions == 0 || self.levels == 0 {
            return Err(Error::InvalidOptions(
                "repetitions and noise levels must be at least 1".into(),
            ));
        }
        Ok(())
    }
}

/// One run of the experiment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NoiseRun {
    /// Level, 1-based.
    pub level: usize,
    /// Repetition, 0-based.
    pub repetition: usize,
    /// The sigmas of this level: rotation (rad), translation (mm), angle (rad).
    pub sigmas: (f64, f64, f64),
    /// Cost `½ Σ r²` at the start and at the end.
    pub initial_cost: f64,
    /// Final cost.
    pub final_cost: f64,
    /// Largest axis direction (rad) and position (mm) error at the start.
    pub initial_error: (f64, f64),
    /// Largest axis direction (rad) and position (mm) error at the end.
    pub max_error: (f64, f64),
    /// Mean axis direction (rad) and position (mm) error at the end.
    pub mean_error: (f64, f64),
    /// Iterations.
    pub iterations: usize,
    /// Why LM stopped.
    pub termination: Termination,
    /// Wall time, s.
    pub seconds: f64,
}

fn errors(p: &Problem, st: &State, truth: &State) -> ((f64, f64), (f64, f64)) {
    let names = p.model.qualified_joint_names();
    let e = axis_errors(
        &names,
        &st.lines(),
        &st.axes.iter().map(|a| a.point).collect::<Vec<_>>(),
        &truth.lines(),
    );
    let n = e.len().max(1) as f64;
    (
        (
            e.iter().map(|x| x.direction).fold(0.0, f64::max),
            e.iter().map(|x| x.position).fold(0.0, f64::max),
        ),
        (
            e.iter().map(|x| x.direction).sum::<f64>() / n,
            e.iter().map(|x| x.position).sum::<f64>() / n,
        ),
    )
}

/// The true unknowns of `task` (which must carry its truth, model in the data's frame) and
/// the problem on the truth's topology.
pub fn truth_state(task: &Task, rot_scale: f64) -> Result<(Problem, State), Error> {
    let truth = task.truth.as_ref().ok_or_else(|| {
        Error::Task("the noise experiments start from the truth: the task has none".into())
    })?;
    let names: Vec<&str> = task.branches.iter().map(String::as_str).collect();
    let sub: TreeModel = truth.model.select_branches(&names)?;
    let all = truth.model.qualified_joint_names();
    let idx: Vec<usize> = sub
        .qualified_joint_names()
        .iter()
        .map(|n| {
            all.iter()
                .position(|x| x == n)
                .ok_or_else(|| Error::Task(format!("truth lacks joint `{n}`")))
        })
        .collect::<Result<_, _>>()?;
    if truth.angles.len() != task.n_frames() {
        return Err(Error::Task(format!(
            "the truth has angles for {} frames, the task {} frames",
            truth.angles.len(),
            task.n_frames()
        )));
    }
    let q: Vec<Vec<f64>> = truth
        .angles
        .iter()
        .enumerate()
        .map(|(f, a)| {
            idx.iter()
                .map(|&i| {
                    a.get(i).copied().ok_or_else(|| {
                        Error::Task(format!("truth angles of frame {} are too short", f + 1))
                    })
                })
                .collect()
        })
        .collect::<Result<_, _>>()?;
    let problem = Problem::new(&sub, task, rot_scale)?;
    let st = state_from_model(&sub, &handsynth_dualquat::DualQuat::identity(), &q);
    Ok((problem, st))
}

/// Runs the experiment; `observer(done, total)` after every run may stop it (the runs done
/// so far are returned).
pub fn noise_experiment(
    task: &Task,
    lm: &LmOptions,
    rot_scale: f64,
    opts: &NoiseOptions,
    observer: &mut dyn FnMut(usize, usize, &NoiseRun) -> Control,
) -> Result<Vec<NoiseRun>, Error> {
    opts.validate()?;
    lm.validate()?;
    let (problem, truth) = truth_state(task, rot_scale)?;
    let std =
        |s: f64| Normal::new(0.0, s.max(1e-300)).map_err(|e| Error::InvalidOptions(e.to_string()));
    let total = opts.levels * opts.repetitions;
    let mut out = Vec::with_capacity(total);
    for level in 1..=opts.levels {
        let k = level as f64 / opts.levels as f64;
        let (sr, st_, sa) = (opts.rot * k, opts.trans * k, opts.angle * k);
        let (nr, nt, na) = (std(sr)?, std(st_)?, std(sa)?);
        for rep in 0..opts.repetitions {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(
                opts.seed ^ ((level as u64) << 32) ^ rep as u64,
            );
            let mut s0 = truth.clone();
            for a in &mut s0.axes {
                let d = [
                    if sr > 0.0 { nr.sample(&mut rng) } else { 0.0 },
                    if sr > 0.0 { nr.sample(&mut rng) } else { 0.0 },
                    if st_ > 0.0 { nt.sample(&mut rng) } else { 0.0 },
                    if st_ > 0.0 { nt.sample(&mut rng) } else { 0.0 },
                ];
                *a = a.retract(&d);
            }
            if sa > 0.0 {
                for f in &mut s0.angles {
                    for x in f.iter_mut() {
                        *x += na.sample(&mut rng);
                    }
                }
            }
            let initial_cost = problem.cost(&s0, None);
            let (e0, _) = errors(&problem, &s0, &truth);
            let (s1, sum) =
                levenberg_marquardt(&problem, s0, None, lm, &mut |_| Control::Continue)?;
            let (max_error, mean_error) = errors(&problem, &s1, &truth);
            let run = NoiseRun {
                level,
                repetition: rep,
                sigmas: (sr, st_, sa),
                initial_cost,
                final_cost: sum.final_cost,
                initial_error: e0,
                max_error,
                mean_error,
                iterations: sum.iterations,
                termination: sum.termination,
                seconds: sum.seconds,
            };
            let ctl = observer(out.len() + 1, total, &run);
            out.push(run);
            if ctl == Control::Stop {
                return Ok(out);
            }
        }
    }
    Ok(out)
}
