//! With pose noise, are the actual axis errors consistent with the
//! predicted standard deviations (`quality::identifiability`: the sandwich covariance with
//! the noise shared through the first frame's poses)?
//!
//! `cargo run --release -p handsynth-synth --example noise_consistency -- [M] [SUBJECTS]
//! [SIGMA_MM] [SIGMA_DEG]`
//!
//! For each random generic subject: a noise-free task of `M` frames, then every nail pose
//! moved in its own frame by a rotation vector and a translation whose components are
//! `N(0, SIGMA_DEG)` and `N(0, SIGMA_MM)`; LM (no prior, no range penalty, `ℓ = σ_t / σ_r`)
//! started AT THE TRUTH, so that what is measured is the statistics of the least-squares
//! minimum, not the basin (recovery from the nominal hand is measured by the `recovery`
//! example). Prints the RMS over all axes and subjects of the actual direction and position
//! errors and of the predicted standard deviations, and their ratio, for σ² estimated from
//! the residual (not possible where the system is square, m = 27) and for σ given (the
//! simulated noise level).
//!
//! The posterior (`prior` module): `PRIOR=variability` (the population;
//! `PRIOR=variability:LEN,TILT_DEG,OFFSET_MM[,ANGLE,BASE_ROT,BASE_MM]` for others, the last
//! three in rad, rad, mm; `PRIOR=DEG,MM` for independent per-axis σ) adds a third report: the
//! maximum a posteriori fit under that prior centred on the initialised nominal hand and its
//! posterior σ. `PRIOR_START`: where that fit starts, the prior-free fit (default), `truth`,
//! `centre`, or `solve`: the whole pipeline, `solve` from the nominal hand with the default
//! strategy and `SolveOptions::posterior` (the pipeline as a user runs it). `PRIOR_NOISE=given`:
//! the simulated noise level instead of the estimate (needed at m = 27).
//! `PRIOR_CENTRE=oracle`: the prior centred on the nominal hand at the true frame-1 angles.
//! `PER_JOINT=1`: per-joint RMS of the errors and σ. `FIRST=k`: start at subject k (split runs).
#![allow(clippy::unwrap_used)] // examples may panic on a broken invariant
#[path = "../tests/support/mod.rs"]
mod support;

use handsynth_dualquat::nalgebra::{DMatrix, DVector};
use handsynth_dualquat::nalgebra::{UnitQuaternion, Vector3};
use handsynth_dualquat::DualQuat;
use handsynth_kinematics::nominal_hand;
use handsynth_synth::init::{initialise, state_from_model};
use handsynth_synth::prior::{variability_covariance, Variability};
use handsynth_synth::quality::{axis_errors, identifiability_with, posterior, Identifiability};
use handsynth_synth::{
    levenberg_marquardt, solve, Control, LmOptions, Prior, Problem, SolveOptions, State,
};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let m: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(50);
    let n: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(20);
    let st_mm: f64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(0.2);
    let sr_deg: f64 = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(0.2);
    let sr = sr_deg.to_radians();
    let ell = st_mm / sr;
    // `PRIOR=variability` (the population, `prior::Variability::default`),
    // `PRIOR=variability:LENGTH,TILT_DEG,OFFSET_MM` (standard deviations) or `PRIOR=DEG,MM`
    // (independent per axis and tangent component): also the maximum a posteriori estimate
    // under that Gaussian prior, centred on the initialised nominal hand, σ_t estimated from
    // the prior-free fit, and its posterior standard deviations.
    let gauss: Option<Result<Variability, (f64, f64)>> = std::env::var("PRIOR").ok().map(|v| {
        let nums = |t: &str| -> Vec<f64> {
            t.split(',')
                .map(|x| x.parse::<f64>().expect("PRIOR: numbers"))
                .collect()
        };
        if v == "variability" {
            Ok(Variability::default())
        } else if let Some(t) = v.strip_prefix("variability:") {
            let x = nums(t);
            let d = Variability::default();
            Ok(Variability {
                length: x[0],
                tilt: x[1].to_radians(),
                offset: x[2],
                angle: x.get(3).copied().unwrap_or(d.angle),
                base_rotation: x.get(4).copied().unwrap_or(d.base_rotation),
                base_translation: x.get(5).copied().unwrap_or(d.base_translation),
            })
        } else {
            let x = nums(&v);
            Err((x[0].to_radians(), x[1]))
        }
    });
    // Per noise source (estimated, given, posterior): actual and predicted, direction and
    // position.
    let mut acc: [[Vec<f64>; 4]; 3] = Default::default();
    let mut dev: [Vec<f64>; 4] = Default::default();
    let mut failed = 0;
    let mut per_joint: Vec<[f64; 7]> = Vec::new();
    let mut joint_names: Vec<String> = Vec::new();
    // `FIRST=k`: subjects k .. k + SUBJECTS (to split a set over processes; each subject's
    // line carries its sums of squares, so split runs combine exactly).
    let first: u64 = std::env::var("FIRST")
        .ok()
        .map(|v| v.parse().expect("FIRST: a subject index"))
        .unwrap_or(0);
    for s in first..first + n {
        let subj = support::subject(1000 + s, 5f64.to_radians(), 2.0);
        let q = support::angles(&subj, m, 2000 + s);
        let mut task = support::task(&subj, &q);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5000 + s);
        let nr = Normal::new(0.0, sr).unwrap();
        let nt = Normal::new(0.0, st_mm).unwrap();
        for b in &mut task.poses {
            for p in b.iter_mut().flatten() {
                let w = Vector3::new(
                    nr.sample(&mut rng),
                    nr.sample(&mut rng),
                    nr.sample(&mut rng),
                );
                let t = Vector3::new(
                    nt.sample(&mut rng),
                    nt.sample(&mut rng),
                    nt.sample(&mut rng),
                );
                *p = *p
                    * DualQuat::from_rotation_translation(&UnitQuaternion::from_scaled_axis(w), &t);
            }
        }
        let problem = Problem::new(&nominal_hand(), &task, ell).unwrap();
        let truth = state_from_model(&subj, &DualQuat::identity(), &q);
        let opts = LmOptions {
            max_iterations: 3000,
            ..LmOptions::default()
        };
        let (st, sum) = levenberg_marquardt(&problem, truth.clone(), None, &opts, &mut |_| {
            Control::Continue
        })
        .unwrap();
        let mut ids = vec![
            identifiability_with(&problem, &st, 1e-10, None),
            identifiability_with(&problem, &st, 1e-10, Some(st_mm)),
        ];
        let names = problem.model.qualified_joint_names();
        let errors = |st: &State| {
            axis_errors(
                &names,
                &st.lines(),
                &st.axes.iter().map(|a| a.point).collect::<Vec<_>>(),
                &truth.lines(),
            )
        };
        let mut errs = vec![errors(&st), errors(&st)];
        if let Some(kind) = &gauss {
            let init = initialise(&nominal_hand(), &task, ell).unwrap();
            let (centre, cov) = match kind {
                Ok(var) if std::env::var("PRIOR_CENTRE").as_deref() == Ok("oracle") => {
                    variability_covariance(&nominal_hand(), &DualQuat::identity(), &q[0], var)
                        .unwrap()
                }
                Ok(var) => {
                    variability_covariance(&nominal_hand(), &init.base, &init.angles[0], var)
                        .unwrap()
                }
                Err((sd, sp)) => {
                    let r = init.state.axes.len();
                    let diag = (0..4 * r).map(|i| if i % 4 < 2 { sd * sd } else { sp * sp });
                    (
                        init.state.axes.clone(),
                        DMatrix::from_diagonal(&DVector::from_iterator(4 * r, diag)),
                    )
                }
            };
            let center = State {
                axes: centre.clone(),
                ..init.state.clone()
            };
            for (i, e) in errors(&center).iter().enumerate() {
                dev[0].push(e.direction);
                dev[1].push(e.position);
                dev[2].push((cov[(4 * i, 4 * i)] + cov[(4 * i + 1, 4 * i + 1)]).sqrt());
                dev[3].push((cov[(4 * i + 2, 4 * i + 2)] + cov[(4 * i + 3, 4 * i + 3)]).sqrt());
            }
            // `PRIOR_NOISE=given`: the simulated level instead of the prior-free estimate.
            let noise = if std::env::var("PRIOR_NOISE").as_deref() == Ok("given") {
                st_mm
            } else {
                ids[0].residual_variance.sqrt().max(1e-12)
            };
            let prior = Prior::gaussian(centre, &cov, noise).unwrap();
            // `PRIOR_START=solve`: the whole pipeline, `solve` from the nominal hand with
            // its default strategy and `SolveOptions::posterior` (the prior built by the
            // solve itself).
            if std::env::var("PRIOR_START").as_deref() == Ok("solve") {
                let t0 = std::time::Instant::now();
                let sopts = SolveOptions {
                    rot_scale: ell,
                    posterior: Some(
                        *kind
                            .as_ref()
                            .expect("PRIOR_START=solve needs PRIOR=variability"),
                    ),
                    pose_noise: (std::env::var("PRIOR_NOISE").as_deref() == Ok("given"))
                        .then_some(st_mm),
                    ..SolveOptions::default()
                };
                let sol =
                    solve(&task, &nominal_hand(), &sopts, &mut |_| Control::Continue).unwrap();
                let fit = sol.posterior.unwrap().unwrap();
                println!(
                    "subject {s}: solve {:.1} s, least-squares RMS {:.3} mm, MAP RMS {:.3} mm, noise {:.3} mm",
                    t0.elapsed().as_secs_f64(),
                    sol.rms.0,
                    fit.rms.0,
                    fit.pose_noise
                );
                ids.push(fit.identifiability);
                errs.push(errors(&fit.state));
            } else {
                let start = if std::env::var("PRIOR_START").as_deref() == Ok("truth") {
                    truth.clone()
                } else if std::env::var("PRIOR_START").as_deref() == Ok("centre") {
                    center.clone()
                } else {
                    st.clone()
                };
                let (sp_st, _) =
                    levenberg_marquardt(&problem, start, Some(&prior), &opts, &mut |_| {
                        Control::Continue
                    })
                    .unwrap();
                ids.push(posterior(&problem, &sp_st, 1e-10, noise, &prior));
                errs.push(errors(&sp_st));
            }
        }
        if std::env::var("PER_JOINT").is_ok() {
            if let (Some(id), Some(e)) = (ids.get(2), errs.get(2)) {
                let e_len = e.len();
                for (j, (e, s)) in e.iter().zip(&id.std_devs).enumerate() {
                    per_joint.resize(per_joint.len().max(j + 1), [0.0; 7]);
                    let pj = &mut per_joint[j];
                    pj[0] += e.direction * e.direction;
                    pj[1] += s.direction.unwrap_or(f64::NAN).powi(2);
                    pj[2] += e.position * e.position;
                    pj[3] += s.position.unwrap_or(f64::NAN).powi(2);
                    pj[4] += 1.0;
                    let k = dev[1].len() - e_len + j;
                    pj[5] += dev[1][k] * dev[1][k];
                    pj[6] += dev[3][k] * dev[3][k];
                }
                joint_names = names.clone();
            }
        }
        let mut line = String::new();
        for (src, (id, errs)) in ids.iter().zip(&errs).enumerate() {
            let id: &Identifiability = id;
            let (mut a, mut b, mut c, mut d) = (0.0, 0.0, 0.0, 0.0);
            for (e, s) in errs.iter().zip(&id.std_devs) {
                if let (Some(x), Some(y)) = (s.direction, s.position) {
                    if id.residual_variance > 0.0 {
                        acc[src][0].push(e.direction);
                        acc[src][1].push(x);
                        acc[src][2].push(e.position);
                        acc[src][3].push(y);
                    }
                    a += e.direction * e.direction;
                    b += x * x;
                    c += e.position * e.position;
                    d += y * y;
                }
            }
            line += &format!(
                "; σ {} {:.3} mm: RMS dir err/sd {:.2}, pos err/sd {:.2} (sums of squares: dir err {a:.6e}, sd {b:.6e}, pos err {c:.6e}, sd {d:.6e})",
                ["estimated", "given", "posterior"][src],
                id.residual_variance.sqrt(),
                (a / b).sqrt(),
                (c / d).sqrt()
            );
        }
        if !sum.termination.converged() {
            failed += 1;
        }
        println!(
            "subject {s}: {:?} after {} its, rank {}/{}{line}",
            sum.termination, sum.iterations, ids[0].rank, ids[0].parameters,
        );
    }
    for (j, pj) in per_joint.iter().enumerate() {
        println!(
            "  {:>24}: direction RMS {:.4} vs σ {:.4} rad, position RMS {:.3} vs σ {:.3} mm; prior centre position RMS {:.3} vs prior σ {:.3} mm",
            joint_names[j],
            (pj[0] / pj[4]).sqrt(),
            (pj[1] / pj[4]).sqrt(),
            (pj[2] / pj[4]).sqrt(),
            (pj[3] / pj[4]).sqrt(),
            (pj[5] / pj[4]).sqrt(),
            (pj[6] / pj[4]).sqrt()
        );
    }
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt();
    // Per axis, the error in units of its own predicted σ: RMS 1 when consistent, whatever
    // the spread of the σ over axes (the ratio of RMSs is dominated by the weakest axes).
    let z = |e: &[f64], s: &[f64]| {
        let v: Vec<f64> = e.iter().zip(s).map(|(a, b)| a / b.max(1e-300)).collect();
        let mut w = v.clone();
        w.sort_by(f64::total_cmp);
        (rms(&v), w.get(w.len() / 2).copied().unwrap_or(f64::NAN))
    };
    if gauss.is_some() {
        println!(
            "prior centre (initialised nominal hand) vs truth: RMS direction {:.4} rad, RMS position {:.3} mm; the prior's σ: RMS {:.4} rad, {:.3} mm",
            rms(&dev[0]),
            rms(&dev[1]),
            rms(&dev[2]),
            rms(&dev[3])
        );
    }
    for (src, [ed, sd, ep, sp]) in acc.iter().enumerate().filter(|(_, a)| !a[0].is_empty()) {
        let (zd, md) = z(ed, sd);
        let (zp, mp) = z(ep, sp);
        println!(
            "σ {}: {} axes; per axis, error / predicted σ: direction RMS {zd:.2} (median {md:.2}), \
position RMS {zp:.2} (median {mp:.2}); a Rayleigh-distributed 2-D error has RMS 1 and median 0.83 in these units",
            ["estimated from the residual", "given", "posterior (Gaussian prior, σ estimated)"][src],
            ed.len()
        );
        println!(
            "m = {m}, {n} subjects, noise {st_mm} mm / {sr_deg} deg, ℓ = {ell:.1} mm/rad ({failed} runs not converged): \
RMS direction error {:.3e} rad vs RMS predicted sd {:.3e} rad: ratio {:.2}; \
RMS position error {:.3e} mm vs {:.3e} mm: ratio {:.2}",
            rms(ed),
            rms(sd),
            rms(ed) / rms(sd),
            rms(ep),
            rms(sp),
            rms(ep) / rms(sp)
        );
        // The same over the parameters inside the linear regime (predicted σ below 0.1 rad,
        // 10 mm): beyond it the linearisation behind σ does not hold (errors saturate).
        let keep = |e: &[f64], s: &[f64], cap: f64| -> (Vec<f64>, Vec<f64>) {
            e.iter()
                .zip(s)
                .filter(|(_, s)| **s < cap)
                .map(|(a, b)| (*a, *b))
                .unzip()
        };
        let (ed2, sd2) = keep(ed, sd, 0.1);
        let (ep2, sp2) = keep(ep, sp, 10.0);
        println!(
            "  linear regime only: {} directions (σ < 0.1 rad): RMS {:.3e} vs {:.3e} rad, ratio {:.2}; \
{} positions (σ < 10 mm): RMS {:.3e} vs {:.3e} mm, ratio {:.2}",
            ed2.len(),
            rms(&ed2),
            rms(&sd2),
            rms(&ed2) / rms(&sd2),
            ep2.len(),
            rms(&ep2),
            rms(&sp2),
            rms(&ep2) / rms(&sp2)
        );
    }
}
