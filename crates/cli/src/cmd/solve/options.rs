//! From the command line to [`SolveOptions`]: every flag given is put under its option name
//! ([`handsynth_synth::OPTION_KEYS`]) and the library sets them on its defaults and checks
//! them ([`SolveOptions::from_keys`]); its messages name the options, which are told here
//! by their flags.

use anyhow::{anyhow, bail};
use handsynth_synth::SolveOptions;
use serde_json::Value;

use super::Args;

/// The flag of each option name (where the two differ beyond `_` and `-`).
const FLAGS: &[(&str, &str)] = &[
    ("max_iterations", "--iterate"),
    ("inner_iterations", "--inner"),
    ("prior_schedule", "--prior"),
    ("plateau_window", "--plateau"),
    ("plateau_reduction", "--plateau"),
    ("prior_plateau_window", "--prior-plateau"),
    ("prior_plateau_reduction", "--prior-plateau"),
    ("per_branch_starts", "--whole-frame-starts"),
    ("nearest_exact", "--first-exact"),
    ("square_plain_pull", "--shaped-pull-only"),
    ("stages", "--step"),
];

/// The options of the solve: the library's defaults with every option given on the command
/// line, checked.
pub(super) fn solve_options(a: &Args) -> anyhow::Result<SolveOptions> {
    // The option fields of `Args` under their option names; a flag not given (none, false,
    // an empty list) leaves the library's default.
    let Value::Object(mut m) = serde_json::to_value(a)? else {
        bail!("the solve flags did not serialise to a map");
    };
    m.retain(|_, v| {
        !(v.is_null() || *v == Value::Bool(false) || v.as_array().is_some_and(Vec::is_empty))
    });
    let mut put = |key: &str, v: Value| {
        m.insert(key.to_string(), v);
    };
    if let Some(v) = &a.restart_scales {
        put("restart_scales", restart_scales_arg(v)?.into());
    }
    if let Some((w, r)) = plateau_arg("--plateau", &a.plateau)? {
        put("plateau_window", w.into());
        put("plateau_reduction", r.into());
    }
    if let Some((w, r)) = plateau_arg("--prior-plateau", &a.prior_plateau)? {
        put("prior_plateau_window", w.into());
        put("prior_plateau_reduction", r.into());
    }
    if !a.variability.is_empty() {
        put("variability", variability_rad(&a.variability).into());
    }
    if a.whole_frame_starts {
        put("per_branch_starts", false.into());
    }
    if a.first_exact {
        put("nearest_exact", false.into());
    }
    if a.shaped_pull_only {
        put("square_plain_pull", false.into());
    }
    if let Some(s) = &a.step {
        let stages: Vec<Vec<String>> = s
            .split(';')
            .filter(|x| !x.trim().is_empty())
            .map(|x| x.split(',').map(|b| b.trim().to_string()).collect())
            .collect();
        put("stages", serde_json::to_value(stages)?);
    }
    SolveOptions::from_keys(&m).map_err(|e| anyhow!(flag_names(&e.to_string())))
}

/// The flag of option `key`.
fn flag(key: &str) -> String {
    FLAGS.iter().find(|(k, _)| *k == key).map_or_else(
        || format!("--{}", key.replace('_', "-")),
        |(_, f)| f.to_string(),
    )
}

/// `msg` with the option names it gives as names (a word with `_`, or one at the start,
/// in parentheses or before `:`/`=`) told by their flags; `name=true` is the flag alone.
fn flag_names(msg: &str) -> String {
    let is_word = |c: char| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_';
    let mut out = String::new();
    let mut rest = msg;
    let mut prev: Option<char> = None;
    while let Some(c) = rest.chars().next() {
        if !is_word(c) {
            out.push(c);
            prev = Some(c);
            rest = &rest[c.len_utf8()..];
            continue;
        }
        let end = rest.find(|c: char| !is_word(c)).unwrap_or(rest.len());
        let (word, after) = rest.split_at(end);
        let next = after.chars().next();
        let named = handsynth_synth::OPTION_KEYS.iter().any(|k| k.name == word)
            && (word.contains('_')
                || matches!(prev, None | Some('('))
                || matches!(next, Some(':' | ')' | '=')));
        rest = after;
        if named {
            out.push_str(&flag(word));
            if let Some(r) = rest.strip_prefix("=true") {
                rest = r;
            }
        } else {
            out.push_str(word);
        }
        prev = word.chars().last();
    }
    out
}

/// `--restart-scales S,...|none`.
fn restart_scales_arg(v: &str) -> anyhow::Result<Vec<f64>> {
    if v.trim() == "none" {
        return Ok(Vec::new());
    }
    v.split(',')
        .map(|x| {
            x.trim().parse::<f64>().map_err(|_| {
                anyhow!("--restart-scales {v}: `{x}` is not a number (expected S,... or none)")
            })
        })
        .collect()
}

/// `--variability LEN,TILT,OFFSET[,ANGLE,BASE_ROT,BASE_MM]`, its angles given in degrees, in
/// radians.
pub(super) fn variability_rad(v: &[f64]) -> Vec<f64> {
    v.iter()
        .enumerate()
        .map(|(i, x)| {
            if [1, 3, 4].contains(&i) {
                x.to_radians()
            } else {
                *x
            }
        })
        .collect()
}

/// A `WINDOW,REDUCTION` plateau option: none when not given.
fn plateau_arg(flag: &str, v: &[f64]) -> anyhow::Result<Option<(usize, f64)>> {
    match v {
        [] => Ok(None),
        [w, r] if *w >= 0.0 && w.fract() == 0.0 => Ok(Some((*w as usize, *r))),
        other => bail!(
            "{flag} {other:?}: expected WINDOW,REDUCTION (a whole number of iterations and a relative reduction in [0, 1))"
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_tell_options_by_their_flags() {
        assert_eq!(
            flag_names("the shaped prior's sigma must be positive (prior_sigma), got -1"),
            "the shaped prior's sigma must be positive (--prior-sigma), got -1"
        );
        assert_eq!(
            flag_names("variability with plain_prior shapes only the prior of posterior=true: give posterior=true too"),
            "--variability with --plain-prior shapes only the prior of --posterior: give --posterior too"
        );
        assert_eq!(
            flag_names(
                "the iteration limit must be at least 1 (max_iterations); prior-run tolerance"
            ),
            "the iteration limit must be at least 1 (--iterate); prior-run tolerance"
        );
        assert_eq!(
            flag_names("tolerance must be in (0, 1)"),
            "--tolerance must be in (0, 1)"
        );
    }
}
