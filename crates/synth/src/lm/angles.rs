//! The inner iterations: each frame's angles optimised with the axes fixed (used by every
//! outer iteration, the initialisation and the basin hops).

use handsynth_dualquat::nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use super::normal::{diag_floor, dot6};
use crate::problem::{Problem, State};

/// An inner (per-frame angle) iteration that lowers its frame's cost by this relative amount
/// or less ends that frame's iterations. The inner iterations converge only linearly on the
/// non-zero residuals of the runs with the prior on, and are about a third of a solve's work;
/// a looser stop (1e-9) makes a solve faster but loses subjects in the recovery benchmark,
/// most near the minimal number of frames, so the stop is tight.
pub(super) const INNER_REL_IMPROVEMENT: f64 = 1e-14;

impl Problem {
    /// Adds one frame's angle-prior and joint-range terms of the joints `vars` to its angle
    /// block `v` and gradient `g` (row `l` for joint `vars[l]`) at angles `th`; `active(i, w,
    /// excess)` is called for every joint beyond its range (the caller adds the coupling to
    /// the offsets).
    pub(super) fn add_angle_terms(
        &self,
        th: &[f64],
        vars: &[usize],
        bounds: &Option<crate::problem::Bounds>,
        v: &mut DMatrix<f64>,
        g: &mut DVector<f64>,
        mut active: impl FnMut(usize, f64, f64),
    ) {
        if let Some((t, w)) = &self.angle_prior {
            for (l, &i) in vars.iter().enumerate() {
                v[(l, l)] += w;
                g[l] += w * (th[i] - t[i]);
            }
        }
        if let Some((lo, hi, w, _)) = bounds {
            for (l, &i) in vars.iter().enumerate() {
                let e = th[i] - th[i].clamp(lo[i], hi[i]);
                if e != 0.0 {
                    v[(l, l)] += w;
                    g[l] += w * e;
                    active(i, *w, e);
                }
            }
        }
    }

    /// Sum of squares of relative frame `f`'s terms (data, angle prior, joint-range penalty)
    /// at angles `th`: the data of `branch` only when given, the angle terms of the joints
    /// `vars`.
    pub(super) fn frame_sq(
        &self,
        axes: &[crate::Axis],
        th: &[f64],
        f: usize,
        bounds: &Option<crate::problem::Bounds>,
        branch: Option<usize>,
        vars: &[usize],
    ) -> f64 {
        let mut c = 0.0;
        for k in 0..self.n_branches() {
            if branch.is_some_and(|b| b != k) {
                continue;
            }
            if let Some(b) = self.block_at(axes, th, f, k, false, false) {
                c += b.r.iter().map(|x| x * x).sum::<f64>();
            }
        }
        if let Some((t, w)) = &self.angle_prior {
            c += w * vars
                .iter()
                .map(|&i| (th[i] - t[i]) * (th[i] - t[i]))
                .sum::<f64>();
        }
        if let Some((lo, hi, w, _)) = bounds {
            for &i in vars {
                let e = th[i] - th[i].clamp(lo[i], hi[i]);
                c += w * e * e;
            }
        }
        c
    }

    /// Damped Gauss-Newton on relative frame `f`'s angles alone from `th0`, axes held: up
    /// to `iterations` steps, each accepted only when it lowers the frame's cost, ending
    /// after a step that lowers it by a relative [`INNER_REL_IMPROVEMENT`] or less. With
    /// `sub`, only that branch's own joints move and only its terms count (the other angles
    /// held).
    /// Returns the angles and their sum of squares ([`Problem::frame_sq`]).
    pub(super) fn optimise_frame(
        &self,
        axes: &[crate::Axis],
        th0: &[f64],
        f: usize,
        bounds: &Option<crate::problem::Bounds>,
        iterations: usize,
        sub: Option<&FrameSub>,
    ) -> (Vec<f64>, f64) {
        let r = self.n_joints();
        let all: Vec<usize>;
        let vars: &[usize] = match sub {
            Some(s) => &s.joints,
            None => {
                all = (0..r).collect();
                &all
            }
        };
        let branch = sub.map(|s| s.branch);
        // Global joint index -> row of the step (every joint, or the branch's own).
        let mut loc: Vec<Option<usize>> = vec![None; r];
        for (l, &i) in vars.iter().enumerate() {
            loc[i] = Some(l);
        }
        let n = vars.len();
        let mut th = th0.to_vec();
        let mut c = self.frame_sq(axes, &th, f, bounds, branch, vars);
        let mut mu = 1e-8;
        let mut it = 0;
        while it < iterations && c > 1e-30 {
            it += 1;
            let mut v = DMatrix::<f64>::zeros(n, n);
            let mut g = DVector::<f64>::zeros(n);
            for k in 0..self.n_branches() {
                if branch.is_some_and(|b| b != k) {
                    continue;
                }
                let Some(b) = self.block_at(axes, &th, f, k, true, false) else {
                    continue;
                };
                let chain = &self.chains[k];
                for (ca, &ia) in chain.iter().enumerate() {
                    let Some(la) = loc[ia] else { continue };
                    g[la] += dot6(&b.jt[ca], &b.r);
                    for (cb, &ib) in chain.iter().enumerate() {
                        if let Some(lb) = loc[ib] {
                            v[(la, lb)] += dot6(&b.jt[ca], &b.jt[cb]);
                        }
                    }
                }
            }
            self.add_angle_terms(&th, vars, bounds, &mut v, &mut g, |_, _, _| {});
            let max = (0..n).map(|i| v[(i, i)]).fold(0.0, f64::max);
            let mut improved = false;
            for _ in 0..8 {
                let mut vd = v.clone();
                for i in 0..n {
                    vd[(i, i)] += mu * diag_floor(v[(i, i)], max);
                }
                let Some(ch) = vd.cholesky() else {
                    mu *= 10.0;
                    continue;
                };
                let d = ch.solve(&(-&g));
                let mut cand = th.clone();
                for (l, &i) in vars.iter().enumerate() {
                    cand[i] += d[l];
                }
                let c2 = self.frame_sq(axes, &cand, f, bounds, branch, vars);
                if c2.is_finite() && c2 < c {
                    let rel = (c - c2) / c;
                    th = cand;
                    c = c2;
                    mu = (mu * 0.1).max(1e-12);
                    improved = rel > INNER_REL_IMPROVEMENT;
                    break;
                }
                mu *= 10.0;
            }
            if !improved {
                break;
            }
        }
        (th, c)
    }

    /// Re-optimises every frame's angles with the axes held: up to `iterations` damped
    /// Gauss-Newton steps per frame, each accepted only when it lowers that frame's cost
    /// (so the total cost never rises). Frames in parallel.
    pub fn optimise_angles(&self, st: State, iterations: usize) -> State {
        self.optimise_angles_from(st, &[], iterations)
    }

    /// Every branch with joints of its own (in no other branch's chain), and those joints.
    pub(super) fn own_joints(&self) -> Vec<FrameSub> {
        let r = self.n_joints();
        let mut uses = vec![0usize; r];
        for (k, ch) in self.chains.iter().enumerate() {
            if self.active[k] {
                for &i in ch {
                    uses[i] += 1;
                }
            }
        }
        (0..self.n_branches())
            .filter(|&k| self.active[k])
            .map(|k| FrameSub {
                branch: k,
                joints: self.chains[k]
                    .iter()
                    .copied()
                    .filter(|&i| uses[i] == 1)
                    .collect(),
            })
            .filter(|s| !s.joints.is_empty())
            .collect()
    }

    /// [`Problem::optimise_angles`] from several starting points per frame: the frame's
    /// current angles and every vector of `starts` (a global search over each frame's
    /// inverse kinematics, whose nearly planar finger chains have several local solutions);
    /// the lowest cost wins, so the total never rises. Whole-frame starts: every joint of
    /// the frame from the same vector ([`Problem::optimise_angles_split`] with
    /// `per_branch` false).
    pub fn optimise_angles_from(&self, st: State, starts: &[Vec<f64>], iterations: usize) -> State {
        self.optimise_angles_split(st, starts, iterations, false)
    }

    /// [`Problem::optimise_angles_from`], with `per_branch`: every branch's own joints (those
    /// in no other branch's chain) are started from each vector of `starts` with the shared
    /// joints held at the frame's locally re-optimised angles. With the shared joints held
    /// the frame's cost separates by branch, so each branch is a small independent problem
    /// (one branch's residual, 4-5 joints for a finger) and the best start of every branch
    /// is kept independently: 16 starts search 16⁵ combinations of the five fingers'
    /// basins. The whole frame is then polished from that combination; the lowest cost
    /// wins, so the total never rises. A wrong basin of the shared joints themselves is not
    /// left this way (whole-frame starts can; in the unit test below one frame of seven).
    /// In the recovery benchmark these starts recover at least as many subjects as
    /// whole-frame starts, in less time; mixing in whole-frame starts (for the wrist's
    /// basins) recovered fewer at the minimal number of frames.
    pub fn optimise_angles_split(
        &self,
        st: State,
        starts: &[Vec<f64>],
        iterations: usize,
        per_branch: bool,
    ) -> State {
        if iterations == 0 {
            return st;
        }
        let axes = &st.axes;
        let bounds = self.limit_bounds(&st);
        let subs = if per_branch {
            self.own_joints()
        } else {
            Vec::new()
        };
        let angles: Vec<Vec<f64>> = st
            .angles
            .par_iter()
            .enumerate()
            .map(|(f, th0)| {
                let mut best = self.optimise_frame(axes, th0, f, &bounds, iterations, None);
                if !per_branch {
                    for s in starts {
                        let cand = self.optimise_frame(axes, s, f, &bounds, iterations, None);
                        if cand.1 < best.1 {
                            best = cand;
                        }
                    }
                    return best.0;
                }
                if starts.is_empty() {
                    return best.0;
                }
                let mut comb = best.0.clone();
                for sub in &subs {
                    let mut kept = (
                        comb.clone(),
                        self.frame_sq(axes, &comb, f, &bounds, Some(sub.branch), &sub.joints),
                    );
                    for s in starts {
                        let mut th = comb.clone();
                        for &i in &sub.joints {
                            th[i] = s[i];
                        }
                        let cand =
                            self.optimise_frame(axes, &th, f, &bounds, iterations, Some(sub));
                        if cand.1 < kept.1 {
                            kept = cand;
                        }
                    }
                    for &i in &sub.joints {
                        comb[i] = kept.0[i];
                    }
                }
                let cand = self.optimise_frame(axes, &comb, f, &bounds, iterations, None);
                if cand.1 < best.1 {
                    best = cand;
                }
                best.0
            })
            .collect();
        State {
            axes: st.axes,
            angles,
            offsets: st.offsets,
        }
    }
}

/// A sub-problem of one frame's angles: one branch's terms and the joints of its own.
pub(super) struct FrameSub {
    branch: usize,
    joints: Vec<usize>,
}
