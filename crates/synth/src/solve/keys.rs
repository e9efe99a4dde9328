//! The flat option names of a solve (the Python keywords; the command line's flags map onto
//! them) and the one path from given names and values onto the defaults: the defaults
//! serialised to JSON, the given keys set, the result deserialised and validated.
//!
//! Most names are a field of [`SolveOptions`] (or of its [`LmOptions`](crate::LmOptions)
//! `lm`); four are spelled differently from the fields they set: `stages` (lists of branch
//! names), `plain_prior`, `variability` and `posterior` (together the optional
//! [`Variability`] of `prior_shape` and `posterior`).

use serde_json::{Map, Value};

use super::SolveOptions;
use crate::prior::Variability;
use crate::Error;

/// One option name: where it goes in the serialised [`SolveOptions`] and what it means.
#[derive(Clone, Copy, Debug)]
pub struct OptionKey {
    /// The name (a Python keyword of `solve`).
    pub name: &'static str,
    /// The field it sets (`["lm", "tolerance"]`); empty for the four names that are not a
    /// field (module docs).
    pub path: &'static [&'static str],
    /// One line on what it is.
    pub doc: &'static str,
}

const fn key(name: &'static str, path: &'static [&'static str], doc: &'static str) -> OptionKey {
    OptionKey { name, path, doc }
}

/// Every option name, in the order of the Python signature.
pub const OPTION_KEYS: &[OptionKey] = &[
    key(
        "tolerance",
        &["lm", "tolerance"],
        "stop a run when the relative cost reduction or step is below this, in (0, 1)",
    ),
    key(
        "max_iterations",
        &["lm", "max_iterations"],
        "iteration limit of each LM run",
    ),
    key(
        "jacobian",
        &["lm", "jacobian"],
        "\"analytic\" (exact derivatives) or \"fd\" (forward differences, dense solver only)",
    ),
    key(
        "linear",
        &["lm", "linear"],
        "\"schur\", \"schur-qr\" or \"dense\": how the damped normal equations are solved",
    ),
    key(
        "initial_lambda",
        &["lm", "initial_lambda"],
        "initial LM damping, relative to the diagonal",
    ),
    key(
        "lambda_decrease",
        &["lm", "lambda_decrease"],
        "smallest factor by which an accepted step lowers the damping, in (0, 1)",
    ),
    key(
        "lambda_increase",
        &["lm", "lambda_increase"],
        "factor by which a rejected step first raises the damping (doubled at each further rejection), above 1",
    ),
    key(
        "cost_floor",
        &["lm", "cost_floor"],
        "stop when the cost falls below this",
    ),
    key(
        "inner_iterations",
        &["lm", "inner_iterations"],
        "per-frame angle re-optimisations after every LM step; 0: off",
    ),
    key(
        "geodesic",
        &["lm", "geodesic"],
        "geodesic acceleration of every LM step (Schur solver only)",
    ),
    key(
        "rot_scale",
        &["rot_scale"],
        "mm per rad, weighing rotation against position errors",
    ),
    key(
        "prior_schedule",
        &["prior_schedule"],
        "prior weights toward the initial axes, one LM run each",
    ),
    key(
        "stages",
        &[],
        "branch groups solved one after another before the joint solve",
    ),
    key(
        "restarts",
        &["restarts"],
        "extra attempts from perturbed angles when the fit is not exact",
    ),
    key(
        "restart_scales",
        &["restart_scales"],
        "scales of the initial model for further attempts while none fits exactly",
    ),
    key(
        "restart_sigma",
        &["restart_sigma"],
        "standard deviation (rad) of the restart perturbation",
    ),
    key(
        "accept_rms",
        &["accept_rms"],
        "RMS nail position error (mm) accepted as exact",
    ),
    key(
        "seed",
        &["seed"],
        "seed of the random perturbations and starts",
    ),
    key(
        "rank_tolerance",
        &["rank_tolerance"],
        "relative eigenvalue under which an axis parameter counts as undetermined",
    ),
    key(
        "range_weight",
        &["range_weight"],
        "weight (mm² per rad²) of the joint-range penalty; 0: off",
    ),
    key(
        "range_slack",
        &["range_slack"],
        "slack (rad) on both sides of every joint range",
    ),
    key(
        "angle_starts",
        &["angle_starts"],
        "random starting points per frame of the angle hops; 0: off",
    ),
    key(
        "axis_hops",
        &["axis_hops"],
        "random perturbations of all axes after the angle hops; 0: off",
    ),
    key(
        "hop_sizes",
        &["hop_sizes"],
        "sizes of the axis perturbations, used in turn, as multiples of 20 rad per mm of the current RMS nail error",
    ),
    key(
        "plateau_window",
        &["lm", "plateau_window"],
        "plateau stop: iterations looked back over; 0: off",
    ),
    key(
        "plateau_reduction",
        &["lm", "plateau_reduction"],
        "plateau stop: relative cost reduction below which a run ends, in [0, 1)",
    ),
    key(
        "prior_plateau_window",
        &["prior_plateau_window"],
        "the plateau window of the runs with the prior on",
    ),
    key(
        "prior_plateau_reduction",
        &["prior_plateau_reduction"],
        "the plateau reduction of the runs with the prior on",
    ),
    key(
        "per_branch_starts",
        &["per_branch_starts"],
        "angle re-solves start each branch's own joints with the shared ones held",
    ),
    key(
        "nearest_exact",
        &["nearest_exact"],
        "at square data, every attempt and the exact fit nearest the initial model",
    ),
    key(
        "square_plain_pull",
        &["square_plain_pull"],
        "at square data, every attempt again with the plain pull",
    ),
    key(
        "plain_prior",
        &[],
        "the prior runs pull every axis alike instead of by the variability model",
    ),
    key(
        "prior_sigma",
        &["prior_sigma"],
        "pose noise (mm) the variability prior stands for at weight 1",
    ),
    key(
        "posterior",
        &[],
        "also the maximum a posteriori fit under the variability prior (Solution.posterior)",
    ),
    key(
        "variability",
        &[],
        "how hands vary around the initial model, as standard deviations: relative link length, axis tilt (rad per component), axis offset (mm per component), optionally then the frame-1 joint angles (rad), base rotation (rad) and base translation (mm); null: the default",
    ),
    key(
        "pose_noise",
        &["pose_noise"],
        "pose noise of the data, mm per translation component (rotation: this / rot_scale); null: estimated from the residual",
    ),
    key(
        "max_seconds",
        &["max_seconds"],
        "wall-clock limit of the solve, s (stops with the best so far); null: none",
    ),
    key(
        "pose_frame",
        &["pose_frame"],
        "\"auto\" or \"camera\" (estimate the base transform) or \"model\" (poses in the model's frame)",
    ),
    key(
        "holdout_folds",
        &["holdout_folds"],
        "folds of the held-out validation over frames (Solution.holdout); 0: off",
    ),
    key(
        "robust_loss",
        &["robust", "loss"],
        "\"none\" (default: least squares, every pose kept, the covariances checked), or \"cauchy\", \"huber\", \"tukey\" (robust loss, then the outlier test)",
    ),
    key(
        "robust_scale",
        &["robust", "scale"],
        "the robust loss's scale, standard deviations of a pose residual",
    ),
    key(
        "outlier_level",
        &["robust", "outlier_level"],
        "false-alarm probability of the per-pose outlier test",
    ),
];

/// A JSON number for `x`, or an error naming `name` when it is not finite (JSON has no NaN
/// or infinity).
pub fn finite_number(name: &str, x: f64) -> Result<Value, Error> {
    serde_json::Number::from_f64(x)
        .map(Value::Number)
        .ok_or_else(|| Error::InvalidOptions(format!("{name} must be a finite number, got {x}")))
}

impl SolveOptions {
    /// The defaults under the flat option names ([`OPTION_KEYS`]): what
    /// [`from_keys`](Self::from_keys) starts from (`plain_prior` false, `posterior` false,
    /// `variability` null: the default model).
    pub fn default_keys() -> Map<String, Value> {
        let d = SolveOptions::default();
        let v = serde_json::to_value(&d).unwrap_or(Value::Null);
        let mut m = Map::new();
        for k in OPTION_KEYS {
            let x = match k.name {
                "stages" => Value::Array(
                    d.stages
                        .iter()
                        .map(|s| Value::from(s.branches.clone()))
                        .collect(),
                ),
                "plain_prior" => Value::Bool(d.prior_shape.is_none()),
                "robust_loss" => Value::from(d.robust.as_ref().map_or("none", |r| r.loss.name())),
                "posterior" => Value::Bool(d.posterior.is_some()),
                "variability" => Value::Null,
                _ => k
                    .path
                    .iter()
                    .try_fold(&v, |v, p| v.get(p))
                    .cloned()
                    .unwrap_or(Value::Null),
            };
            m.insert(k.name.to_string(), x);
        }
        m
    }

    /// The defaults with the given options set, validated: the one way from option names
    /// and values (the command line's flags, Python's keywords) to the options of a solve.
    /// A name not in [`OPTION_KEYS`], or a value of the wrong type, is an error naming it;
    /// a null value is the default. `variability` with `plain_prior` shapes nothing but the
    /// posterior's prior, so it needs `posterior`.
    pub fn from_keys(given: &Map<String, Value>) -> Result<SolveOptions, Error> {
        let mut v = serde_json::to_value(SolveOptions::default())
            .map_err(|e| Error::InvalidOptions(e.to_string()))?;
        let flag = |name: &str| -> Result<bool, Error> {
            match given.get(name) {
                None | Some(Value::Null) => Ok(false),
                Some(Value::Bool(b)) => Ok(*b),
                Some(x) => Err(Error::InvalidOptions(format!(
                    "{name}: expected true or false, got {x}"
                ))),
            }
        };
        let plain = flag("plain_prior")?;
        let posterior = flag("posterior")?;
        for (name, x) in given {
            let Some(k) = OPTION_KEYS.iter().find(|k| k.name == name) else {
                return Err(Error::InvalidOptions(format!(
                    "unknown option {name:?} (the options: {})",
                    OPTION_KEYS
                        .iter()
                        .map(|k| k.name)
                        .collect::<Vec<_>>()
                        .join(", ")
                )));
            };
            if x.is_null() {
                continue;
            }
            let (path, x): (&[&str], Value) = match name.as_str() {
                "stages" => {
                    let lists: Vec<Vec<String>> = typed(name, x)?;
                    let stages: Vec<Value> = lists
                        .into_iter()
                        .map(|branches| serde_json::json!({ "branches": branches }))
                        .collect();
                    (&["stages"], Value::Array(stages))
                }
                "plain_prior" | "posterior" | "variability" => continue,
                _ => (k.path, x.clone()),
            };
            set(&mut v, path, x);
            // Each value is checked as it is set, so that a wrong type names its option.
            typed::<SolveOptions>(name, &v)?;
        }
        let mut o: SolveOptions = typed("options", &v)?;
        let var = match given.get("variability") {
            None | Some(Value::Null) => None,
            Some(x) => Some(Variability::from_values(&typed::<Vec<f64>>(
                "variability",
                x,
            )?)?),
        };
        if plain && var.is_some() && !posterior {
            return Err(Error::InvalidOptions(
                "variability with plain_prior shapes only the prior of posterior=true: give posterior=true too, or leave out plain_prior".into(),
            ));
        }
        let var = var.unwrap_or_default();
        o.prior_shape = (!plain).then_some(var);
        o.posterior = posterior.then_some(var);
        o.validate()?;
        Ok(o)
    }
}

/// `x` as a `T`, or an error naming `name`.
fn typed<T: serde::de::DeserializeOwned>(name: &str, x: &Value) -> Result<T, Error> {
    T::deserialize(x).map_err(|e| Error::InvalidOptions(format!("{name}: {e}")))
}

/// Sets the field at `path` of the object `v`.
fn set(v: &mut Value, path: &[&str], x: Value) {
    let mut at = v;
    for (i, p) in path.iter().enumerate() {
        let Some(obj) = at.as_object_mut() else {
            return;
        };
        if i + 1 == path.len() {
            obj.insert((*p).to_string(), x);
            return;
        }
        at = obj.entry(*p).or_insert_with(|| Value::Object(Map::new()));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{JacobianMode, LinearSolver};
    use serde_json::json;

    fn keys(v: Value) -> Map<String, Value> {
        v.as_object().cloned().expect("object")
    }

    #[test]
    fn no_keys_give_the_defaults_and_the_defaults_round_trip() {
        assert_eq!(
            SolveOptions::from_keys(&Map::new()).expect("defaults"),
            SolveOptions::default()
        );
        let d = SolveOptions::default_keys();
        assert_eq!(d.len(), OPTION_KEYS.len());
        assert_eq!(
            SolveOptions::from_keys(&d).expect("defaults"),
            SolveOptions::default()
        );
        assert_eq!(d["jacobian"], json!("analytic"));
        assert_eq!(d["plain_prior"], json!(false));
    }

    #[test]
    fn keys_reach_their_fields() {
        let o = SolveOptions::from_keys(&keys(json!({
            "tolerance": 1e-6, "max_iterations": 7, "linear": "schur-qr", "seed": 9,
            "stages": [["index"], ["middle", "third"]], "plain_prior": true,
            "pose_noise": 0.2, "hop_sizes": [2.0]
        })))
        .expect("options");
        assert_eq!(o.lm.tolerance, 1e-6);
        assert_eq!(o.lm.max_iterations, 7);
        assert_eq!(o.lm.linear, LinearSolver::SchurQr);
        assert_eq!(o.seed, 9);
        assert_eq!(o.stages[1].branches, vec!["middle", "third"]);
        assert!(o.prior_shape.is_none() && o.posterior.is_none());
        assert_eq!(o.pose_noise, Some(0.2));
        assert_eq!(o.hop_sizes, vec![2.0]);
        let o = SolveOptions::from_keys(&keys(json!({"posterior": true}))).expect("posterior");
        assert_eq!(o.posterior, Some(Variability::default()));
        assert!(o.prior_shape.is_some());
    }

    #[test]
    fn bad_keys_are_errors_naming_them() {
        let err = |v: Value| {
            SolveOptions::from_keys(&keys(v))
                .expect_err("refused")
                .to_string()
        };
        assert!(err(json!({"tolerence": 1e-3})).contains("\"tolerence\""));
        assert!(err(json!({"max_iterations": "ten"})).contains("max_iterations:"));
        assert!(err(json!({"inner_iterations": -1})).contains("inner_iterations:"));
        let e = err(json!({"jacobian": "exact"}));
        assert!(e.contains("jacobian") && e.contains("fd"), "{e}");
        let e = err(json!({"plain_prior": true, "variability": [0.1, 0.03, 1.0]}));
        assert!(e.contains("give posterior=true too"), "{e}");
        let e = err(json!({"posterior": true, "variability": [0.1, 0.03]}));
        assert!(e.contains("expected 3"), "{e}");
        // The cross-field rule is validate()'s, whatever sets the fields.
        let e = err(json!({"jacobian": "fd"}));
        assert!(e.contains("dense"), "{e}");
        let o = SolveOptions::from_keys(&keys(json!({"jacobian": "fd", "linear": "dense"})))
            .expect("fd with dense");
        assert_eq!(o.lm.jacobian, JacobianMode::FiniteDifference);
        assert!(finite_number("range_weight", f64::NAN)
            .expect_err("nan")
            .to_string()
            .contains("range_weight"));
    }

    #[test]
    fn every_key_but_the_four_derived_names_a_field() {
        let v = serde_json::to_value(SolveOptions::default()).expect("json");
        for k in OPTION_KEYS {
            let derived = ["stages", "plain_prior", "posterior", "variability"].contains(&k.name);
            assert_eq!(k.path.is_empty(), derived, "{}", k.name);
            if !derived {
                assert!(
                    k.path.iter().try_fold(&v, |v, p| v.get(p)).is_some(),
                    "{} has no field",
                    k.name
                );
            }
        }
    }

    #[test]
    fn max_seconds_stops_the_solve_with_the_best_so_far() {
        use rand::SeedableRng;
        let hand = handsynth_kinematics::nominal_hand();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let (_, task) = crate::test_support::random_task(&hand, 30, &mut rng);
        let o = SolveOptions::from_keys(&keys(json!({"max_seconds": 1e-6}))).expect("options");
        let sol = crate::solve(&task, &hand, &o, &mut |_| crate::Control::Continue).expect("solve");
        assert!(
            sol.stopped && sol.attempts == 1,
            "{} attempts",
            sol.attempts
        );
        assert!(sol.cost.is_finite());
        let e = SolveOptions::from_keys(&keys(json!({"max_seconds": 0.0}))).expect_err("0 s");
        assert!(e.to_string().contains("max_seconds"), "{e}");
    }
}
