//! Joint-angle trajectories of a scene: every finger on its own smooth random path through
//! its joint ranges, thumb opposition episodes, and a wrist that turns fast at times and
//! swings the hand partly out of the view. A continuous function of time (in frames), so
//! that motion blur can sample between frames.

use std::f64::consts::TAU;

use handsynth_kinematics::TreeModel;
use rand::Rng;

/// A smooth random signal in `[-1, 1]`: a sum of sinusoids with random periods and phases,
/// the amplitudes summing to one.
#[derive(Clone, Debug)]
pub(crate) struct Drive {
    terms: Vec<(f64, f64, f64)>,
}

impl Drive {
    /// Three to four sinusoids with periods drawn from `[period_min, period_max]` frames.
    pub(crate) fn random<R: Rng>(rng: &mut R, period_min: f64, period_max: f64) -> Self {
        let n = rng.random_range(3..=4);
        let mut terms: Vec<(f64, f64, f64)> = (0..n)
            .map(|_| {
                let a: f64 = rng.random_range(0.3..1.0);
                let p: f64 = rng.random_range(period_min..period_max);
                (a, TAU / p, rng.random_range(0.0..TAU))
            })
            .collect();
        let sum: f64 = terms.iter().map(|t| t.0).sum();
        for t in &mut terms {
            t.0 /= sum;
        }
        Self { terms }
    }

    /// The value at time `t` (frames).
    pub(crate) fn at(&self, t: f64) -> f64 {
        self.terms
            .iter()
            .map(|(a, w, p)| a * (w * t + p).sin())
            .sum()
    }
}

/// `3s² − 2s³` of `s` clamped to `[0, 1]`.
pub(crate) fn smoothstep(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * (3.0 - 2.0 * s)
}

/// A piecewise-smooth offset: holds, then moves to a new target by a smoothstep over a
/// transition, `keys[i] = (start, duration, from, to)`.
#[derive(Clone, Debug, Default)]
struct Steps {
    keys: Vec<(f64, f64, Vec<f64>, Vec<f64>)>,
}

impl Steps {
    fn at(&self, t: f64, dim: usize) -> Vec<f64> {
        let mut out = vec![0.0; dim];
        for (start, dur, from, to) in &self.keys {
            if t < *start {
                break;
            }
            let s = smoothstep((t - start) / dur.max(1e-9));
            for (o, (a, b)) in out.iter_mut().zip(from.iter().zip(to)) {
                *o = a + s * (b - a);
            }
        }
        out
    }
}

/// What moves and how fast ([`Motion::new`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionOptions {
    /// Number of frames the motion is planned for.
    pub frames: usize,
    /// Speed factor: 1 gives wrist turns of up to about 8°/frame (about 80 px of nail motion
    /// per frame at the default framing) and finger periods of 30 to 160 frames.
    pub speed: f64,
    /// Thumb opposition episodes (the thumb tip swept across the other fingers).
    pub opposition: bool,
    /// Wrist excursions large enough to swing part of the hand out of the view.
    pub excursions: bool,
}

impl Default for MotionOptions {
    fn default() -> Self {
        Self {
            frames: 300,
            speed: 1.0,
            opposition: true,
            excursions: true,
        }
    }
}

/// Frames the sequence holds still at the start (the tracker labels the fingers there),
/// and over which the motion then fades in.
const STILL_FRAMES: f64 = 3.0;
const FADE_IN_FRAMES: f64 = 10.0;
/// Largest wrist turn per frame at speed 1, rad (the peak of a smoothstep is 1.5x its mean).
const MAX_WRIST_STEP: f64 = 8.0 * std::f64::consts::PI / 180.0;
/// Fraction of a finger flexion joint's range around which the fingers move: small enough
/// that the nails mostly face the camera, large enough for closed-hand moments.
const FLEX_MEAN: f64 = 0.2;
const FLEX_SWING: f64 = 0.32;

/// The planned motion of one sequence.
#[derive(Clone, Debug)]
pub struct Motion {
    lo: Vec<f64>,
    hi: Vec<f64>,
    rest: Vec<f64>,
    /// Per joint: its drive and how it maps to an angle.
    joints: Vec<JointPlan>,
    /// Wrist offsets (FE, AA, PS) added to the wrist joints' drives.
    wrist: Steps,
    wrist_idx: Vec<usize>,
    /// Thumb joint indices and the opposition pose they blend towards.
    thumb_idx: Vec<usize>,
    opposition_pose: Vec<f64>,
    /// Opposition episodes `(start, length)` in frames.
    episodes: Vec<(f64, f64)>,
}

#[derive(Clone, Debug)]
enum JointPlan {
    /// A flexion joint: the finger's shared flexion drive mixed with its own.
    Flex { finger: Drive, own: Drive },
    /// A symmetric joint (abduction, wrist): mid-range plus `amp` × half-span × drive.
    Sym { drive: Drive, amp: f64 },
}

/// Whether joint `name` bends a finger (its range starts at 0, flexion towards the palm).
fn is_flexion(name: &str) -> bool {
    name.ends_with("-FE")
}

impl Motion {
    /// Plans the motion of `model`'s joints. `opposition_pose` gives the thumb joints'
    /// angles (in branch order) at the height of an opposition episode; the caller finds it
    /// from the camera's view.
    pub fn new<R: Rng>(
        model: &TreeModel,
        opts: &MotionOptions,
        opposition_pose: Option<Vec<f64>>,
        rng: &mut R,
    ) -> Self {
        let (lo, hi) = model.limits();
        let speed = opts.speed.max(1e-3);
        let n_common = model.common.len();
        let mut joints = Vec::with_capacity(model.dof());
        for _ in &model.common {
            joints.push(JointPlan::Sym {
                drive: Drive::random(rng, 90.0 / speed, 260.0 / speed),
                amp: 0.25,
            });
        }
        for b in &model.branches {
            let finger = Drive::random(rng, 30.0 / speed, 160.0 / speed);
            for j in &b.joints {
                joints.push(if is_flexion(&j.name) {
                    JointPlan::Flex {
                        finger: finger.clone(),
                        own: Drive::random(rng, 25.0 / speed, 120.0 / speed),
                    }
                } else {
                    JointPlan::Sym {
                        drive: Drive::random(rng, 40.0 / speed, 180.0 / speed),
                        amp: 0.6,
                    }
                });
            }
        }
        let rest: Vec<f64> = model
            .joints()
            .enumerate()
            .map(|(i, j)| {
                if i >= n_common && is_flexion(&j.name) {
                    j.lower + 0.1 * (j.upper - j.lower)
                } else {
                    j.mid_range()
                }
            })
            .collect();
        let wrist_idx: Vec<usize> = (0..n_common).collect();
        let wrist = wrist_steps(model, opts, rng);
        let thumb_idx: Vec<usize> = model
            .branch_index("thumb")
            .map(|k| {
                let off = model.branch_offset(k);
                (off..off + model.branches[k].joints.len()).collect()
            })
            .unwrap_or_default();
        let mut episodes = Vec::new();
        if opts.opposition && opposition_pose.is_some() && !thumb_idx.is_empty() {
            let mut t = STILL_FRAMES + FADE_IN_FRAMES + rng.random_range(10.0..50.0) / speed;
            while t < opts.frames as f64 {
                let len = rng.random_range(25.0..45.0) / speed;
                episodes.push((t, len));
                t += len + rng.random_range(40.0..110.0) / speed;
            }
        }
        Self {
            lo,
            hi,
            rest,
            joints,
            wrist,
            wrist_idx,
            thumb_idx,
            opposition_pose: opposition_pose.unwrap_or_default(),
            episodes,
        }
    }

    /// The rest pose the sequence starts from (fingers nearly straight, wrist centred).
    pub fn rest(&self) -> &[f64] {
        &self.rest
    }

    /// The opposition episodes `(start, length)`, frames.
    pub fn episodes(&self) -> &[(f64, f64)] {
        &self.episodes
    }

    /// How far into an opposition episode time `t` is: 0 outside, 1 at its height.
    pub fn opposition_weight(&self, t: f64) -> f64 {
        self.episodes
            .iter()
            .map(|&(s, len)| {
                let ramp = (0.3 * len).max(1.0);
                smoothstep((t - s) / ramp).min(smoothstep((s + len - t) / ramp))
            })
            .fold(0.0, f64::max)
    }

    /// The joint angles at time `t` (frames; global joint order), inside the joint limits.
    pub fn angles_at(&self, t: f64) -> Vec<f64> {
        let mut q: Vec<f64> = self
            .joints
            .iter()
            .enumerate()
            .map(|(i, plan)| {
                let (lo, hi) = (self.lo[i], self.hi[i]);
                match plan {
                    JointPlan::Flex { finger, own } => {
                        let u = FLEX_MEAN + FLEX_SWING * (0.7 * finger.at(t) + 0.3 * own.at(t));
                        lo + u.clamp(0.0, 1.0) * (hi - lo)
                    }
                    JointPlan::Sym { drive, amp } => {
                        0.5 * (lo + hi) + amp * 0.5 * (hi - lo) * drive.at(t)
                    }
                }
            })
            .collect();
        let off = self.wrist.at(t, self.wrist_idx.len());
        for (&i, o) in self.wrist_idx.iter().zip(off) {
            q[i] += o;
        }
        let w = self.opposition_weight(t);
        if w > 0.0 {
            for (&i, p) in self.thumb_idx.iter().zip(&self.opposition_pose) {
                q[i] += w * (p - q[i]);
            }
        }
        let e = smoothstep((t - STILL_FRAMES) / FADE_IN_FRAMES);
        for (i, x) in q.iter_mut().enumerate() {
            *x = (self.rest[i] + e * (*x - self.rest[i])).clamp(self.lo[i], self.hi[i]);
        }
        q
    }
}

/// The wrist's offsets: holds of 8 to 40 frames, then a move to a new target, fast (3 to 6
/// frames, as fast as [`MAX_WRIST_STEP`] allows) in a third of the moves; with
/// `excursions`, one move in seven goes to 70-90 % of a wrist joint's half-span.
fn wrist_steps<R: Rng>(model: &TreeModel, opts: &MotionOptions, rng: &mut R) -> Steps {
    let speed = opts.speed.max(1e-3);
    let half: Vec<f64> = model
        .common
        .iter()
        .map(|j| 0.5 * (j.upper - j.lower))
        .collect();
    let dim = half.len();
    let mut steps = Steps::default();
    let mut cur = vec![0.0; dim];
    let mut t = STILL_FRAMES + FADE_IN_FRAMES + rng.random_range(5.0..20.0) / speed;
    while t < opts.frames as f64 + 10.0 {
        let fast = rng.random_bool(1.0 / 3.0);
        let excursion = opts.excursions && rng.random_bool(1.0 / 7.0);
        let mut to: Vec<f64> = half
            .iter()
            .map(|h| {
                if excursion {
                    0.0
                } else {
                    rng.random_range(-0.45..0.45) * h
                }
            })
            .collect();
        if excursion && dim > 0 {
            // FE or AA (the joints that swing the fingers across the view), to one side.
            let j = rng.random_range(0..dim.min(2));
            let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            to[j] = sign * rng.random_range(0.7..0.9) * half[j];
        }
        let biggest = to
            .iter()
            .zip(&cur)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let dur = if fast {
            (1.5 * biggest / (MAX_WRIST_STEP * speed)).max(3.0 / speed.max(1.0))
        } else {
            rng.random_range(10.0..25.0) / speed
        }
        .max(1.5 * biggest / (MAX_WRIST_STEP * speed));
        steps.keys.push((t, dur, cur.clone(), to.clone()));
        cur = to;
        let hold = if excursion {
            rng.random_range(6.0..15.0)
        } else {
            rng.random_range(8.0..40.0)
        };
        t += dur + hold / speed;
    }
    steps
}

#[cfg(test)]
mod tests {
    use super::*;
    use handsynth_kinematics::{nominal_hand, rng_for};

    #[test]
    fn angles_stay_in_limits_and_are_continuous() {
        let m = nominal_hand();
        let motion = Motion::new(&m, &MotionOptions::default(), None, &mut rng_for(1, 0));
        let (lo, hi) = m.limits();
        let mut prev = motion.angles_at(0.0);
        assert_eq!(prev, motion.rest());
        for f in 1..600 {
            let q = motion.angles_at(f as f64 * 0.5);
            for (i, x) in q.iter().enumerate() {
                assert!(*x >= lo[i] - 1e-12 && *x <= hi[i] + 1e-12);
                // Half a frame: at most the wrist's fast turn plus the fingers' swing.
                assert!((x - prev[i]).abs() < 0.12, "joint {i} at {f}");
            }
            prev = q;
        }
    }
}
