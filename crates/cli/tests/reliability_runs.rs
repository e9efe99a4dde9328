//! Runs, outputs and checkpoints survive hostile use (issue 23 items 3, 4, 7, 11 and must-show
//! 3), each reproduced on the real `handsynth` binary: edited GA checkpoints are refused with
//! the place of the fault (never a panic, never trusted), an unusable `-o OUT` fails before the
//! work starts, a fresh GA run does not replace a checkpoint, output folders are replaced as a
//! whole, SIGTERM is handled like Ctrl-C with its own exit status, and 20 `kill -9` at random
//! moments of an LM solve leave OUT either the old result or the new one, whole.
//!
//! Linux only (signals, `kill`, /proc): the `kill` command (procps) must be installed.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

fn hs() -> Command {
    Command::new(env!("CARGO_BIN_EXE_handsynth"))
}

fn run(args: &[&str]) -> Output {
    hs().args(args).output().expect("handsynth runs")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// A subject task of `poses` frames, all five fingers (solves pick some with `-f`).
fn task(dir: &Path, poses: usize) -> PathBuf {
    let t = dir.join(format!("task{poses}.json"));
    let o = run(&[
        "gen-data",
        "--subject",
        "--poses",
        &poses.to_string(),
        "--seed",
        "2",
        "-o",
        s(&t),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    t
}

/// A short GA run's arguments (two fingers, 4 individuals, `gens` generations).
fn ga_args(task: &Path, out: &Path, gens: u64) -> Vec<String> {
    [
        "solve",
        "-S",
        "ga",
        "-f",
        "index,middle",
        "-p",
        "4",
        "-g",
        &gens.to_string(),
        "--keep-going",
        "--local-iterations",
        "3",
        "--checkpoint-every",
        "1",
        "--seed",
        "5",
        s(task),
        "-o",
        s(out),
    ]
    .iter()
    .map(|x| x.to_string())
    .collect()
}

fn ga(args: &[String], extra: &[&str]) -> Output {
    hs().args(args)
        .args(extra)
        .output()
        .expect("handsynth runs")
}

/// Exit status 1 with a message containing `expect`, and no panic.
fn refused(o: &Output, expect: &str, what: &str) {
    let t = text(o);
    assert_eq!(
        o.status.code(),
        Some(1),
        "{what}: exit status; output:\n{t}"
    );
    assert!(!t.contains("panicked"), "{what}: panicked:\n{t}");
    assert!(t.contains(expect), "{what}: expected `{expect}` in:\n{t}");
}

fn json(p: &Path) -> serde_json::Value {
    let t = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&t).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Items 3 and 4: `--resume` on an edited checkpoint is refused with the place of the fault
/// (never a panic); options the command line refuses are refused from a checkpoint too; a
/// checkpoint's claimed errors are recomputed from its genes.
#[test]
fn edited_checkpoints_are_refused_or_rescored_never_trusted() {
    let dir = tempfile::tempdir().expect("tempdir");
    let t = task(dir.path(), 50);
    let out = dir.path().join("ga");
    let o = ga(&ga_args(&t, &out, 1), &[]);
    assert!(o.status.success(), "{}", text(&o));
    let good = json(&out.join("checkpoint.json"));
    assert_eq!(good["generation"], 1);
    let before = std::fs::read(out.join("model.json")).expect("model.json");

    type Edit = fn(&mut serde_json::Value);
    let cases: Vec<(&str, Edit, &str)> = vec![
        (
            "population 1",
            |v| v["options"]["population"] = 1.into(),
            "population must be at least 4",
        ),
        (
            "elite fraction 2",
            |v| v["options"]["elite_fraction"] = 2.0.into(),
            "eliteness must lie in [0, 1]",
        ),
        (
            "crossover rate 5",
            |v| v["options"]["crossover_rate"] = 5.0.into(),
            "crossover rate must lie in [0, 1]",
        ),
        (
            "negative migration rate",
            |v| v["options"]["migration_rate"] = (-0.5).into(),
            "migration rate must lie in [0, 1]",
        ),
        (
            "negative mutation rate",
            |v| v["options"]["mutation_rate"] = (-0.5).into(),
            "mutation rate",
        ),
        (
            "zero islands",
            |v| v["options"]["islands"] = 0.into(),
            "at least one island",
        ),
        (
            "island count",
            |v| v["options"]["islands"] = 3.into(),
            "options.islands is 3 but the checkpoint holds 1 island(s)",
        ),
        (
            "population count",
            |v| v["options"]["population"] = 9.into(),
            "island 0 holds 4 individual(s), options.population is 9",
        ),
        (
            "genes one number short",
            |v| {
                v["islands"][0][2]["x"].as_array_mut().expect("x").pop();
            },
            "island 0, individual 2:",
        ),
        (
            "empty genes",
            |v| v["islands"][0][0]["x"] = serde_json::json!([]),
            "island 0, individual 0: 0 gene(s)",
        ),
        (
            "best claimed exact with all-zero genes",
            |v| {
                let n = v["dim"].as_u64().expect("dim") as usize;
                v["best"] = serde_json::json!({"x": vec![0.0; n], "error": 0.0});
            },
            "best: the axis direction of joint",
        ),
        (
            "wrong schema",
            |v| v["schema"] = "something/1".into(),
            "schema",
        ),
    ];
    for (what, edit, expect) in cases {
        let mut v = good.clone();
        edit(&mut v);
        let ck = dir.path().join("edited.json");
        std::fs::write(&ck, serde_json::to_string(&v).expect("json")).expect("write");
        let o = ga(&ga_args(&t, &out, 2), &["--resume", "--checkpoint", s(&ck)]);
        refused(&o, expect, what);
        assert!(text(&o).contains("edited.json"), "{what}: names the file");
        assert_eq!(
            std::fs::read(out.join("model.json")).expect("model.json"),
            before,
            "{what}: OUT untouched"
        );
    }

    // Claimed errors of 0 on real (non-exact) genes: recomputed, so the run does not end as
    // "target reached" (no generation runs: -g 1 is where the checkpoint stopped).
    let mut v = good.clone();
    for isl in v["islands"].as_array_mut().expect("islands") {
        for ind in isl.as_array_mut().expect("island") {
            ind["error"] = 0.0.into();
        }
    }
    v["best"]["error"] = 0.0.into();
    let ck = dir.path().join("claims.json");
    std::fs::write(&ck, serde_json::to_string(&v).expect("json")).expect("write");
    let o = hs()
        .args(ga_args(&t, &out, 1).iter().filter(|a| *a != "--keep-going"))
        .args(["--resume", "--checkpoint", s(&ck)])
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", text(&o));
    let sum = json(&out.join("summary.json"));
    assert_ne!(sum["termination"], "target_reached", "{sum}");
    let e = sum["best_error"].as_f64().expect("best_error");
    assert!(e > 1e-9, "the claimed error 0 was kept: {e}");
    assert_eq!(
        sum["best_error"], good["best"]["error"],
        "recomputed exactly"
    );
}

/// Item 7: an unusable `-o OUT` fails before the solve starts, for LM and GA.
#[test]
fn unusable_output_fails_before_the_work() {
    let dir = tempfile::tempdir().expect("tempdir");
    let t = task(dir.path(), 50);
    let blocker = dir.path().join("a_file");
    std::fs::write(&blocker, "not a folder").expect("write");
    let under_file = blocker.join("out");

    // LM on the whole hand: seconds of work, refused in a fraction of it.
    let good = dir.path().join("lm_ok");
    let t0 = Instant::now();
    let o = run(&["solve", s(&t), "-o", s(&good)]);
    let solve_time = t0.elapsed();
    assert!(o.status.success(), "{}", text(&o));
    for bad in [&under_file, &blocker] {
        let t0 = Instant::now();
        let o = run(&["solve", s(&t), "-o", s(bad)]);
        let fail_time = t0.elapsed();
        refused(&o, "-o", "LM with an unusable OUT");
        assert!(
            fail_time * 4 < solve_time,
            "LM: refused after {fail_time:?}, the solve takes {solve_time:?}"
        );
    }
    // GA with --init nominal: refused before the LM seed starts ("seeding: ..." on stderr).
    for bad in [&under_file, &blocker] {
        let o = ga(&ga_args(&t, bad, 1), &["--init", "nominal"]);
        refused(&o, "-o", "GA with an unusable OUT");
        assert!(!text(&o).contains("seeding"), "{}", text(&o));
    }
    // And the noise experiment.
    let o = run(&["solve", s(&t), "-o", s(&under_file), "--noise-rot", "0.01"]);
    refused(&o, "-o", "noise experiment with an unusable OUT");
    assert_eq!(
        std::fs::read_to_string(&blocker).expect("file"),
        "not a folder"
    );
}

/// Item 11: a fresh GA run refuses to replace an existing checkpoint; `--overwrite` does
/// replace it, `--resume` continues it.
#[test]
fn fresh_ga_run_does_not_replace_a_checkpoint() {
    let dir = tempfile::tempdir().expect("tempdir");
    let t = task(dir.path(), 50);
    let out = dir.path().join("ga");
    let o = ga(&ga_args(&t, &out, 1), &[]);
    assert!(o.status.success(), "{}", text(&o));
    let ck = out.join("checkpoint.json");
    let saved = std::fs::read(&ck).expect("checkpoint");
    let o = ga(&ga_args(&t, &out, 2), &[]);
    refused(&o, "checkpoint.json", "fresh run over a checkpoint");
    let t2 = text(&o);
    assert!(
        t2.contains("--resume") && t2.contains("--overwrite"),
        "{t2}"
    );
    assert_eq!(std::fs::read(&ck).expect("checkpoint"), saved, "untouched");
    let o = ga(&ga_args(&t, &out, 2), &["--resume"]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(json(&ck)["generation"], 2);
    let o = ga(&ga_args(&t, &out, 1), &["--overwrite"]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(json(&ck)["generation"], 1, "a new run replaced it");
    assert!(
        text(&o).contains("replacing its previous content as a whole"),
        "{}",
        text(&o)
    );
    let o = ga(&ga_args(&t, &out, 1), &["--overwrite", "--resume"]);
    assert_eq!(o.status.code(), Some(2), "conflicting flags: {}", text(&o));
}

/// Item 11: an existing OUT is replaced as a whole (a file of the old content does not
/// survive beside the new), the CLI says so, and no staging folder is left behind.
#[test]
fn existing_output_is_replaced_as_a_whole() {
    let dir = tempfile::tempdir().expect("tempdir");
    let t = task(dir.path(), 50);
    let out = dir.path().join("fit");
    std::fs::create_dir_all(&out).expect("dir");
    std::fs::write(out.join("convergence.png"), "stale").expect("write");
    std::fs::write(out.join("alternative_3.json"), "stale").expect("write");
    let o = run(&["solve", "-f", "index,middle", s(&t), "-o", s(&out)]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("replacing its previous content as a whole"),
        "{}",
        text(&o)
    );
    assert!(!out.join("alternative_3.json").exists());
    let png = std::fs::read(out.join("convergence.png")).expect("png");
    assert!(
        png.starts_with(b"\x89PNG"),
        "the old convergence.png survived"
    );
    assert_eq!(siblings(dir.path(), "fit"), BTreeSet::new());
}

/// Staging folders (`.NAME.partial-PID`, `.NAME.old-PID`) beside OUT.
fn siblings(parent: &Path, name: &str) -> BTreeSet<String> {
    std::fs::read_dir(parent)
        .expect("read_dir")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(&format!(".{name}.")))
        .collect()
}

fn signal(child: &Child, sig: &str) {
    let st = Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .expect("the `kill` command (procps) is needed by this test");
    assert!(st.success(), "kill {sig} failed");
}

/// Waits until the run has checked OUT (its staging folder exists): its signal handler is
/// installed by then.
fn wait_started(child: &mut Child, parent: &Path, name: &str) {
    let staging = parent.join(format!(".{name}.partial-{}", child.id()));
    let t0 = Instant::now();
    while !staging.exists() {
        assert!(child.try_wait().expect("wait").is_none(), "ended too soon");
        assert!(t0.elapsed() < Duration::from_secs(120), "never started");
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Item 11: SIGTERM stops an LM solve and a GA run like Ctrl-C: the best so far is written and
/// the exit status is 130, not 0.
#[test]
fn sigterm_writes_the_best_so_far_and_exits_130() {
    let dir = tempfile::tempdir().expect("tempdir");
    let t = task(dir.path(), 50);
    // LM on the whole hand with many restarts: far longer than the signal's delay.
    let out = dir.path().join("lm");
    let mut child = hs()
        .args(["solve", s(&t), "-o", s(&out), "--restarts", "50"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawns");
    wait_started(&mut child, dir.path(), "lm");
    std::thread::sleep(Duration::from_millis(300));
    signal(&child, "-TERM");
    let o = child.wait_with_output().expect("waits");
    assert_eq!(o.status.code(), Some(130), "{}", text(&o));
    assert!(text(&o).contains("interrupted"), "{}", text(&o));
    let sum = json(&out.join("summary.json"));
    assert_eq!(sum["stopped"], true);
    for f in ["model.json", "model.urdf", "axes.txt", "convergence.csv"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }

    // GA: many generations, stopped after its first checkpoint.
    let out = dir.path().join("ga");
    let mut child = hs()
        .args(ga_args(&t, &out, 100_000))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawns");
    let ck = out.join("checkpoint.json");
    let t0 = Instant::now();
    while !ck.exists() {
        assert!(child.try_wait().expect("wait").is_none(), "ended too soon");
        assert!(t0.elapsed() < Duration::from_secs(300), "no checkpoint");
        std::thread::sleep(Duration::from_millis(20));
    }
    signal(&child, "-TERM");
    let o = child.wait_with_output().expect("waits");
    assert_eq!(o.status.code(), Some(130), "{}", text(&o));
    let sum = json(&out.join("summary.json"));
    assert_eq!(sum["termination"], "interrupted");
    assert_eq!(json(&ck)["generation"], sum["generations"]);
    assert!(out.join("model.json").is_file());
}

/// What an LM result folder of the fingers `fingers` must hold, each file parseable and of
/// that run: returns which run it is.
fn check_whole(out: &Path, runs: &[(&str, &[&str])]) -> usize {
    let names: BTreeSet<String> = std::fs::read_dir(out)
        .unwrap_or_else(|e| panic!("OUT missing after a kill: {e}"))
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    let sum = json(&out.join("summary.json"));
    let branches: Vec<&str> = sum["branches"]
        .as_array()
        .expect("branches")
        .iter()
        .map(|b| b.as_str().expect("name"))
        .collect();
    let k = runs
        .iter()
        .position(|(_, f)| *f == branches.as_slice())
        .unwrap_or_else(|| panic!("summary.json of an unknown run: {branches:?}"));
    let mut expected: BTreeSet<String> = [
        "summary.json",
        "model.json",
        "model.urdf",
        "axes.txt",
        "anglesTest.txt",
        "convergence.csv",
        "convergence.png",
    ]
    .iter()
    .map(|x| x.to_string())
    .collect();
    expected.extend(branches.iter().map(|b| format!("{b}FK.txt")));
    let missing: Vec<_> = expected.difference(&names).collect();
    assert!(
        missing.is_empty(),
        "run {k}: missing {missing:?} in {names:?}"
    );
    // Every file of that run: the FK files of exactly its fingers, the model of its fingers.
    for n in &names {
        if let Some(f) = n.strip_suffix("FK.txt") {
            assert!(
                branches.contains(&f),
                "{n} beside a summary of {branches:?}"
            );
        }
    }
    let model = json(&out.join("model.json"));
    let mtext = model.to_string();
    for (_, fs) in runs {
        for f in *fs {
            assert_eq!(
                mtext.contains(&format!("\"{f}\"")),
                branches.contains(f),
                "model.json and summary.json of different runs ({f})"
            );
        }
    }
    let urdf = std::fs::read_to_string(out.join("model.urdf")).expect("urdf");
    assert!(
        urdf.trim_end().ends_with("</robot>"),
        "model.urdf cut short"
    );
    for f in &branches {
        assert!(urdf.contains(f), "model.urdf of another run");
    }
    let csv = std::fs::read_to_string(out.join("convergence.csv")).expect("csv");
    assert!(csv.starts_with("attempt,run,iteration") && csv.ends_with('\n'));
    let png = std::fs::read(out.join("convergence.png")).expect("png");
    assert!(png.starts_with(b"\x89PNG") && png.ends_with(b"IEND\xaeB`\x82"));
    let o = run(&["model", s(&out.join("model.json")), "--format", "json"]);
    assert!(o.status.success(), "model.json unreadable: {}", text(&o));
    k
}

/// A seeded generator of the kill moments (SplitMix64).
struct SplitMix(u64);

impl SplitMix {
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Copies the files of folder `from` into a new folder `to`.
fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("dir");
    for e in std::fs::read_dir(from).expect("read_dir").flatten() {
        std::fs::copy(e.path(), to.join(e.file_name())).expect("copy");
    }
}

/// Must-show 3: 20 `kill -9` at random (seeded) moments of an LM solve into an existing OUT:
/// after each, OUT is the old result or the new one, whole and of one run.
#[test]
fn kill_9_during_lm_leaves_the_old_or_the_new_output_whole() {
    let dir = tempfile::tempdir().expect("tempdir");
    // Enough frames for three fingers (16 axes with the wrist).
    let t = task(dir.path(), 60);
    let old_fingers: &[&str] = &["index", "middle"];
    let new_fingers: &[&str] = &["index", "middle", "third"];
    let runs = [("old", old_fingers), ("new", new_fingers)];
    let old = dir.path().join("old_result");
    let o = run(&["solve", "-f", "index,middle", s(&t), "-o", s(&old)]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(check_whole(&old, &runs), 0);
    // One uninterrupted new run: how long the work takes.
    let new_ref = dir.path().join("new_result");
    let t0 = Instant::now();
    let o = run(&[
        "solve",
        "-f",
        "index,middle,third",
        s(&t),
        "-o",
        s(&new_ref),
    ]);
    let span = t0.elapsed();
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(check_whole(&new_ref, &runs), 1);

    let out = dir.path().join("out");
    let mut rng = SplitMix(23);
    let mut seen = [0usize; 2];
    for i in 0..20 {
        if out.exists() {
            std::fs::remove_dir_all(&out).expect("rm");
        }
        copy_dir(&old, &out);
        let mut child = hs()
            .args(["solve", "-f", "index,middle,third", s(&t), "-o", s(&out)])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("spawns");
        let at = span.mul_f64(1.1 * rng.unit());
        std::thread::sleep(at);
        let _ = child.kill(); // SIGKILL
        let _ = child.wait();
        let k = check_whole(&out, &runs);
        seen[k] += 1;
        eprintln!("kill {i} at {at:?} of {span:?}: {}", runs[k].0);
    }
    eprintln!("old {} times, new {} times", seen[0], seen[1]);
    // The next run into OUT cleans what the killed ones left beside it.
    let o = run(&["solve", "-f", "index,middle,third", s(&t), "-o", s(&out)]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(check_whole(&out, &runs), 1);
    assert_eq!(siblings(dir.path(), "out"), BTreeSet::new());
}
