//! `handsynth solve` as a command line to hold: a one-screen `-h`, short flags with one
//! meaning under both solvers, plain progress lines when stderr is piped, and error texts
//! that name what is wrong.

use std::path::Path;
use std::process::{Command, Output};

fn hs() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_handsynth"));
    c.env_remove("HANDSYNTH_PROGRESS_SECONDS");
    c
}

fn run(args: &[&str]) -> Output {
    hs().args(args).output().expect("binary runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// A small task with its truth (index and middle finger, `poses` poses).
fn task(dir: &Path, poses: usize) -> std::path::PathBuf {
    let t = dir.join("task.json");
    let o = run(&[
        "gen-data",
        "--subject",
        "--poses",
        &poses.to_string(),
        "--seed",
        "4",
        "-o",
        s(&t),
    ]);
    assert!(o.status.success(), "gen-data: {}", text(&o.stderr));
    t
}

/// `-h` of a command line at a terminal width of `columns`.
fn short_help(args: &[&str], columns: usize) -> String {
    let o = hs()
        .args(args)
        .arg("-h")
        .env("COLUMNS", columns.to_string())
        .output()
        .expect("binary runs");
    assert!(o.status.success(), "{args:?} -h: {}", text(&o.stderr));
    text(&o.stdout)
}

/// The flags a help text lists as options (the first word of each option line, after a
/// short flag if any).
fn option_lines(h: &str) -> String {
    h.lines()
        .filter(|l| l.starts_with("  "))
        .filter_map(|l| {
            let t = l.trim_start();
            let t = match t.strip_prefix('-') {
                Some(r) if r.chars().nth(1) == Some(',') => r[2..].trim_start(),
                _ => t,
            };
            t.starts_with("--")
                .then(|| t.split([' ', '=']).next().unwrap_or(t).to_string())
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn short_help_fits_one_screen_and_points_to_the_long_help() {
    for args in [&["solve"][..], &["solve", "-S", "ga"][..]] {
        for columns in [80, 100] {
            let h = short_help(args, columns);
            let lines = h.lines().count();
            assert!(
                lines <= 45,
                "{args:?} -h at {columns} columns has {lines} lines:\n{h}"
            );
            assert!(h.contains("--help` shows all options"), "{h}");
        }
        let long = text(&run(&[args, &["--help"]].concat()).stdout);
        assert!(
            long.lines().count() > 2 * short_help(args, 100).lines().count(),
            "{args:?} --help is not the full manual"
        );
        assert!(long.contains("HANDSYNTH_PROGRESS_SECONDS"), "{long}");
    }
    // The expert options are in --help only.
    let h = option_lines(&short_help(&["solve"], 100));
    let long = text(&run(&["solve", "--help"]).stdout);
    for flag in [
        "--jacobian",
        "--lambda-decrease",
        "--plateau",
        "--variability",
    ] {
        assert!(!h.lines().any(|l| l == flag), "{flag} in solve -h:\n{h}");
        assert!(long.contains(flag), "{flag} missing from solve --help");
    }
    for flag in ["--tolerance", "--noise-angle", "--prior", "--output"] {
        assert!(
            h.lines().any(|l| l == flag),
            "{flag} missing from solve -h:\n{h}"
        );
    }
    let h = option_lines(&short_help(&["solve", "-S", "ga"], 100));
    let long = text(&run(&["solve", "-S", "ga", "--help"]).stdout);
    for flag in [
        "--threaded",
        "--minpack",
        "--checkpoint-every",
        "--local-iterations",
    ] {
        assert!(
            !h.lines().any(|l| l == flag),
            "{flag} in solve -S ga -h:\n{h}"
        );
        assert!(
            long.contains(flag),
            "{flag} missing from solve -S ga --help"
        );
    }
    // The LM-only options the GA refuses are not listed as GA options.
    assert!(!long.contains("--noise-angle <"), "{long}");
}

#[test]
fn short_flags_mean_one_thing_under_both_solvers() {
    let dir = tempfile::tempdir().expect("tempdir");
    let missing = dir.path().join("missing.json");
    let out = dir.path().join("out");
    let (m, o) = (s(&missing), s(&out));
    // -t is the LM tolerance: under -S ga it is refused as such, naming the long flags.
    let r = run(&["solve", "-S", "ga", m, "-o", o, "-t", "1e-6"]);
    assert_eq!(r.status.code(), Some(2));
    let e = text(&r.stderr);
    assert!(
        e.contains("--tolerance") && e.contains("--threaded") && e.contains("--local-iterations"),
        "{e}"
    );
    assert!(!e.contains("unexpected argument"), "{e}");
    // Under -S lm it parses (the run then fails on the missing data, exit 1).
    let r = run(&["solve", m, "-o", o, "-t", "1e-6"]);
    assert_eq!(r.status.code(), Some(1), "{}", text(&r.stderr));
    // -m is --noise-angle under both: the LM reads it as such, the GA names it and its
    // own mutation flag.
    let r = run(&["solve", m, "-o", o, "-m", "much"]);
    assert_eq!(r.status.code(), Some(2));
    assert!(
        text(&r.stderr).contains("--noise-angle"),
        "{}",
        text(&r.stderr)
    );
    let r = run(&["solve", "-S", "ga", m, "-o", o, "-m", "0.3"]);
    assert_eq!(r.status.code(), Some(2));
    let e = text(&r.stderr);
    assert!(
        e.contains("--noise-angle") && e.contains("--mutation"),
        "{e}"
    );
    let r = run(&["solve", "-S", "ga", m, "-o", o, "-N", "0.1"]);
    assert_eq!(r.status.code(), Some(2));
    let e = text(&r.stderr);
    assert!(
        e.contains("--noise-trans") && e.contains("--minpack"),
        "{e}"
    );
    // Every long flag of the GA still parses; -i is the starting model under both.
    let r = run(&[
        "solve",
        "--solver=ga",
        m,
        "-o",
        o,
        "--threaded",
        "--minpack",
        "--mutation",
        "0.4",
        "--inverse",
        "-i",
        "nominal",
    ]);
    assert_eq!(r.status.code(), Some(1), "{}", text(&r.stderr));
    // `-i` names the initial model in both: a missing one is reported as that file.
    let t = task(dir.path(), 12);
    for solver in ["lm", "ga"] {
        let r = run(&[
            "solve",
            "-S",
            solver,
            s(&t),
            "-o",
            o,
            "-i",
            s(&dir.path().join("no_model.json")),
        ]);
        assert_eq!(r.status.code(), Some(1), "{solver}: {}", text(&r.stderr));
        assert!(
            text(&r.stderr).contains("no_model.json"),
            "{solver}: {}",
            text(&r.stderr)
        );
    }
}

#[test]
fn a_missing_task_is_reported_as_missing() {
    let dir = tempfile::tempdir().expect("tempdir");
    let missing = dir.path().join("nowhere.json");
    for solver in ["lm", "ga"] {
        let r = run(&[
            "solve",
            "-S",
            solver,
            s(&missing),
            "-o",
            s(&dir.path().join("o")),
        ]);
        assert_eq!(r.status.code(), Some(1));
        let e = text(&r.stderr);
        assert!(
            e.contains(&format!("cannot read {}", missing.display())) && e.contains("No such file"),
            "{solver}: {e}"
        );
        assert!(!e.contains("invalid task data"), "{solver}: {e}");
    }
    let h = text(&run(&["track", "--help"]).stdout);
    assert!(h.contains("handsynth solve"), "{h}");
    assert!(!h.contains("handsynth synth"), "{h}");
}

/// Runs `args` with stderr piped and progress lines every `secs` seconds.
fn piped(args: &[&str], secs: &str) -> Output {
    let o = hs()
        .args(args)
        .env("HANDSYNTH_PROGRESS_SECONDS", secs)
        .output()
        .expect("binary runs");
    assert!(o.status.success(), "{args:?}: {}", text(&o.stderr));
    o
}

/// The progress lines of a piped run: `prefix` lines ending in elapsed seconds, no
/// terminal control sequences.
fn progress_lines(stderr: &[u8], prefix: &str) -> Vec<String> {
    let e = text(stderr);
    assert!(!e.contains('\u{1b}') && !e.contains('\r'), "{e:?}");
    let lines: Vec<String> = e
        .lines()
        .filter(|l| l.starts_with(prefix))
        .map(String::from)
        .collect();
    for l in &lines {
        let secs = l
            .rsplit(", ")
            .next()
            .and_then(|x| x.strip_suffix(" s"))
            .and_then(|x| x.parse::<f64>().ok());
        assert!(secs.is_some_and(|x| x >= 0.0), "no elapsed seconds: {l}");
    }
    lines
}

#[test]
fn piped_runs_print_plain_progress_lines() {
    let dir = tempfile::tempdir().expect("tempdir");
    let t = task(dir.path(), 50);
    let base = ["-f", "index,middle", s(&t)];
    // LM (a short strategy: two prior runs of few iterations): a line per iteration at
    // interval 0.
    let out = dir.path().join("lm");
    let short = [
        "--prior",
        "1,0",
        "-I",
        "5",
        "--angle-starts",
        "0",
        "--axis-hops",
        "0",
        "--restart-scales",
        "none",
    ];
    let o = piped(
        &[&["solve"][..], &base, &short, &["-o", s(&out)]].concat(),
        "0",
    );
    let lines = progress_lines(&o.stderr, "solve: ");
    assert!(lines.len() > 3, "{}", text(&o.stderr));
    assert!(
        lines[0].starts_with("solve: attempt 1 run 1 iteration ") && lines[0].contains("cost "),
        "{}",
        lines[0]
    );
    assert!(out.join("convergence.png").is_file());
    // The noise experiment (from the task's truth): a line per run at interval 0, none at
    // a long interval.
    let noise_out = dir.path().join("noise");
    let noise = [
        "solve",
        s(&t),
        "-o",
        s(&noise_out),
        "-m",
        "0.01",
        "-r",
        "2",
        "--noise-levels",
        "1",
    ];
    let o = piped(&noise, "0");
    let lines = progress_lines(&o.stderr, "noise: ");
    assert_eq!(lines.len(), 2, "{}", text(&o.stderr));
    assert!(lines[1].starts_with("noise: 2/2 runs"), "{}", lines[1]);
    let o = piped(&noise, "1000");
    assert!(progress_lines(&o.stderr, "noise: ").is_empty());
    // The GA, two generations.
    let o = piped(
        &[
            &["solve", "-S", "ga"][..],
            &base,
            &["-o", s(&dir.path().join("ga")), "-g", "2", "-p", "4"],
        ]
        .concat(),
        "0",
    );
    let lines = progress_lines(&o.stderr, "ga: ");
    assert!(!lines.is_empty(), "{}", text(&o.stderr));
    assert!(lines
        .last()
        .is_some_and(|l| l.starts_with("ga: generation 2/2, best error ")));
}

/// `--max-seconds` ends a solve at its time limit with the best so far written and exit 0;
/// only Ctrl-C and SIGTERM are interruptions (exit 130).
#[test]
fn a_time_limited_solve_writes_its_best_and_exits_0() {
    let dir = tempfile::tempdir().expect("tempdir");
    let t = task(dir.path(), 50);
    let out = dir.path().join("fit");
    let o = run(&["solve", s(&t), "-o", s(&out), "--max-seconds", "0.2"]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(err.contains("time limit"), "{err}");
    assert!(out.join("model.json").is_file());
}
