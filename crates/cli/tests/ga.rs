//! `handsynth solve -S ga`: a run killed with SIGKILL and resumed from its checkpoint ends
//! exactly where an uninterrupted run ends, at a small size.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn hs() -> Command {
    Command::new(env!("CARGO_BIN_EXE_handsynth"))
}

fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    serde_json::from_str(&text).expect("summary is JSON")
}

fn ga_args(task: &Path, out: &Path) -> Vec<String> {
    [
        "solve",
        "-S",
        "ga",
        "-f",
        "index,middle",
        "-p",
        "6",
        "-g",
        "6",
        "--keep-going",
        "--local-iterations",
        "8",
        "--checkpoint-every",
        "1",
        "--seed",
        "5",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([
        task.display().to_string(),
        "-o".into(),
        out.display().to_string(),
    ])
    .collect()
}

#[test]
fn sigkill_then_resume_matches_an_uninterrupted_run() {
    let dir = tempfile::tempdir().expect("tempdir");
    let task = dir.path().join("task.json");
    let st = hs()
        .args([
            "gen-data",
            "--subject",
            "--poses",
            "45",
            "--seed",
            "2",
            "-o",
        ])
        .arg(&task)
        .status()
        .expect("gen-data runs");
    assert!(st.success());

    let full = dir.path().join("full");
    let st = hs()
        .args(ga_args(&task, &full))
        .stdout(Stdio::null())
        .status()
        .expect("runs");
    assert!(st.success());

    // Start the same run, kill it with SIGKILL once a checkpoint past generation 1 exists.
    let cut = dir.path().join("cut");
    let mut child = hs()
        .args(ga_args(&task, &cut))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawns");
    let ck = cut.join("checkpoint.json");
    let t0 = Instant::now();
    loop {
        if let Ok(text) = std::fs::read_to_string(&ck) {
            if let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) {
                if v["generation"].as_u64().unwrap_or(0) >= 2 {
                    break;
                }
            }
        }
        if let Ok(Some(_)) = child.try_wait() {
            break; // finished before we could kill it: the resume below still must agree
        }
        assert!(
            t0.elapsed() < Duration::from_secs(600),
            "no checkpoint appeared"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill(); // SIGKILL on Unix
    let _ = child.wait();
    let mut resume = ga_args(&task, &cut);
    resume.push("--resume".into());
    let st = hs()
        .args(resume)
        .stdout(Stdio::null())
        .status()
        .expect("resume runs");
    assert!(st.success());

    let (a, b) = (summary(&full), summary(&cut));
    assert_eq!(a["generations"], b["generations"]);
    assert_eq!(a["best_error"], b["best_error"], "resumed run differs");
    assert_eq!(a["distinct_solutions"], b["distinct_solutions"]);
}

#[test]
fn ga_help_and_bad_data() {
    let out = hs()
        .args(["solve", "-S", "ga", "--help"])
        .output()
        .expect("runs");
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("--archipelago") && text.contains("--resume"));
    let dir = tempfile::tempdir().expect("tempdir");
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, "{ not json").expect("write");
    let out = hs()
        .args(["solve", "-S", "ga"])
        .arg(&bad)
        .arg("-o")
        .arg(dir.path().join("o"))
        .output()
        .expect("runs");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("bad.json"));
}
