//! Basin hopping after the final run: angle hops (multi-start per frame) and axis hops.

use crate::lm::{levenberg_marquardt, Control, Iteration, LmOptions, LmSummary};
use crate::problem::{Problem, State};
use crate::Error;

use super::{rms, SolveOptions};

/// RMS nail error (mm) under which an axis hop counts as finishing a convergence
/// ([`hop`]), with its own budget of `FINISHING_HOPS`.
const NEAR_EXACT_RMS: f64 = 1e-6;

/// Hops allowed from near-exact fits, besides `axis_hops`.
const FINISHING_HOPS: usize = 20;

/// Axis hop size per mm of RMS nail error (rad/mm), before `hop_sizes` and clamped to
/// [1e-4, 0.05] rad.
const HOP_RAD_PER_MM: f64 = 20.0;

/// Random starting angles for every frame: uniform in the joint ranges, as angles relative to
/// frame 1 (whose absolute angles are the range penalty's offsets when it is on).
pub(super) fn random_starts(
    problem: &Problem,
    st: &State,
    count: usize,
    rng: &mut rand_chacha::ChaCha8Rng,
) -> Vec<Vec<f64>> {
    use rand::Rng;
    let (lo, hi) = problem.model.limits();
    let r = problem.n_joints();
    (0..count)
        .map(|_| {
            (0..r)
                .map(|i| {
                    let (a, b) = (lo[i].min(hi[i]), lo[i].max(hi[i]));
                    let c = st.offsets.get(i).copied().unwrap_or(0.5 * (a + b));
                    if b > a {
                        rng.random_range(a..=b) - c
                    } else {
                        a - c
                    }
                })
                .collect()
        })
        .collect()
}

/// Basin hopping after the final run, while the fit is above `accept_rms`.
///
/// The local minima the prior-free run stops in are of two kinds. (1) Some frames' angles sit in a wrong basin of that frame's inverse
/// kinematics (nearly planar fingers have several), and the axes bend to fit them; a
/// multi-start re-solve of every frame's angles with the axes held (`angle_starts` random
/// points in the ranges per frame, the best kept, so the cost never rises) followed by
/// another run escapes them. Even on the true model, one LM from mid-range left 2 of 50
/// frames in such a basin. (2) Minima of the axes themselves, often within 0.01 rad and
/// 0.2 mm of the subject: a random perturbation of every axis (uniform, up to `20 rad/mm`
/// times the RMS nail error times `hop_sizes` in turn, clamped to [1e-4, 0.05] rad; 30 mm
/// per rad for positions), angles re-solved as in (1), and a run; kept when it lowers
/// the cost (up to `axis_hops` tries, each followed by (1) again when it helped).
/// `observer` sees every iteration (with the number of the hop's run) and may stop the
/// search; the third value is then true.
pub fn hop(
    problem: &Problem,
    st: State,
    runs: Vec<LmSummary>,
    opts: &SolveOptions,
    rng: &mut rand_chacha::ChaCha8Rng,
    observer: &mut dyn FnMut(usize, &Iteration) -> Control,
) -> Result<(State, Vec<LmSummary>, bool), Error> {
    let mut h = Hopper {
        problem,
        opts,
        lm: LmOptions {
            inner_iterations: 0,
            ..opts.lm.clone()
        },
        runs,
        stopped: false,
        rng,
        observer,
    };
    if h.done(&st) || (opts.angle_starts == 0 && opts.axis_hops == 0) {
        return Ok((st, h.runs, false));
    }
    let st = h.angle_rounds(st)?;
    let st = h.axis_hops(st)?;
    Ok((st, h.runs, h.stopped))
}

/// The state of [`hop`].
struct Hopper<'a> {
    problem: &'a Problem,
    opts: &'a SolveOptions,
    lm: LmOptions,
    runs: Vec<LmSummary>,
    stopped: bool,
    rng: &'a mut rand_chacha::ChaCha8Rng,
    observer: &'a mut dyn FnMut(usize, &Iteration) -> Control,
}

impl Hopper<'_> {
    fn done(&self, st: &State) -> bool {
        rms(self.problem, st).0 <= self.opts.accept_rms
    }

    /// One prior-free run from `cand` (its summary kept), with or without the plateau
    /// stop: the state and its cost.
    fn run(&mut self, cand: State, plateau: bool) -> Result<(State, f64), Error> {
        let rn = self.runs.len();
        let obs = &mut *self.observer;
        let lm = LmOptions {
            plateau_window: if plateau { self.lm.plateau_window } else { 0 },
            ..self.lm.clone()
        };
        let (s2, sum) = levenberg_marquardt(self.problem, cand, None, &lm, &mut |it| obs(rn, it))?;
        let c = sum.final_cost;
        self.stopped |= sum.termination == crate::Termination::Stopped;
        self.runs.push(sum);
        Ok((s2, c))
    }

    /// Axis hops (kind 2 of [`hop`]) and finishing hops, each followed by angle hops when
    /// it helped.
    fn axis_hops(&mut self, mut st: State) -> Result<State, Error> {
        use rand::Rng;
        // Hops from a near-exact fit (RMS ≤ 1e-6 mm) finish a convergence that the nearly
        // singular Jacobian of a (nearly) square system makes slow; they have their own budget.
        let (mut hops, mut finishing) = (0, 0);
        for k in 0.. {
            let err = rms(self.problem, &st).0;
            if err <= self.opts.accept_rms || self.stopped {
                break;
            }
            if err <= NEAR_EXACT_RMS {
                if finishing >= FINISHING_HOPS || self.opts.axis_hops == 0 {
                    break;
                }
                finishing += 1;
            } else {
                if hops >= self.opts.axis_hops {
                    break;
                }
                hops += 1;
            }
            let c0 = self.problem.cost(&st, None);
            // Measured at the axis minima: the worst axis error is 15-30 rad per mm of the RMS
            // nail error; the hop is scaled to it.
            let base = (HOP_RAD_PER_MM * err).clamp(1e-4, 0.05);
            let size = base * self.opts.hop_sizes[k % self.opts.hop_sizes.len()];
            let mut cand = st.clone();
            for (a, free) in cand.axes.iter_mut().zip(&self.problem.free) {
                if *free {
                    let d = [
                        self.rng.random_range(-size..size),
                        self.rng.random_range(-size..size),
                        30.0 * self.rng.random_range(-size..size),
                        30.0 * self.rng.random_range(-size..size),
                    ];
                    *a = a.retract(&d);
                }
            }
            let starts = random_starts(self.problem, &cand, self.opts.angle_starts, self.rng);
            let cand =
                self.problem
                    .optimise_angles_split(cand, &starts, 100, self.opts.per_branch_starts);
            // From a near-exact fit the run must finish a slow convergence: no plateau stop
            // (measured at m = 27: with it, 3 of 8 recovered subjects ended at 1e-7 mm RMS).
            let (s2, c1) = self.run(cand, err > NEAR_EXACT_RMS)?;
            if c1 < c0 {
                st = self.angle_rounds(s2)?;
            }
        }
        Ok(st)
    }

    /// Angle hops (kind 1 of [`hop`]) until a round no longer lowers the cost by 0.1 %.
    fn angle_rounds(&mut self, mut st: State) -> Result<State, Error> {
        if self.opts.angle_starts == 0 {
            return Ok(st);
        }
        for _ in 0..20 {
            // A near-exact fit has no frame in a wrong basin left to move (measured: three
            // rounds from 9e-13 mm RMS in a row that changed nothing, 0.3 s at m = 50).
            if rms(self.problem, &st).0 <= NEAR_EXACT_RMS || self.stopped {
                break;
            }
            let c0 = self.problem.cost(&st, None);
            let starts = random_starts(self.problem, &st, self.opts.angle_starts, self.rng);
            let cand = self.problem.optimise_angles_split(
                st.clone(),
                &starts,
                100,
                self.opts.per_branch_starts,
            );
            let (s2, c1) = self.run(cand, true)?;
            if c1 < c0 {
                st = s2;
            }
            if !(c1 < 0.999 * c0) {
                break;
            }
        }
        Ok(st)
    }
}
