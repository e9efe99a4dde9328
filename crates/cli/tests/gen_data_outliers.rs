//! `handsynth gen-data`: pose covariances (--pose-noise, --pose-covariance) and injected
//! outliers with their sidecar (--outliers ...).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use handsynth_kinematics::{io, OutlierKind, OutlierReport, PoseCovariance, Task};

fn hs(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_handsynth"))
        .args(args)
        .output()
        .expect("binary runs")
}

fn ok(args: &[&str]) {
    let o = hs(args);
    assert!(
        o.status.success(),
        "handsynth {args:?} failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Runs a command that must fail; returns stderr.
fn fails(args: &[&str]) -> String {
    let o = hs(args);
    assert!(!o.status.success(), "handsynth {args:?} should fail");
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

fn task(p: &Path) -> Task {
    io::read_task(p).expect("task reads")
}

fn report(p: &Path) -> OutlierReport {
    let text = std::fs::read_to_string(p).expect("sidecar written");
    serde_json::from_str(&text).expect("sidecar parses")
}

/// A clean and a corrupted task of the same seed; returns their paths.
fn pair(dir: &Path, extra: &[&str]) -> (PathBuf, PathBuf) {
    let (clean, bad) = (dir.join("clean.json"), dir.join("bad.json"));
    let base = ["gen-data", "--subject", "--poses", "40", "--seed", "9"];
    let mut a: Vec<&str> = base.to_vec();
    a.extend(["--pose-noise", "0.3,0.3", "-o", s(&clean)]);
    ok(&a);
    let mut b: Vec<&str> = base.to_vec();
    b.extend(["--pose-noise", "0.3,0.3", "-o", s(&bad)]);
    b.extend(extra);
    ok(&b);
    (clean, bad)
}

#[test]
fn outliers_are_where_the_sidecar_says_and_nowhere_else() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (clean, bad) = pair(
        dir.path(),
        &[
            "--outliers",
            "0.1",
            "--outlier-fingers",
            "2",
            "--outlier-kind",
            "mixed",
        ],
    );
    assert!(
        !dir.path().join("clean.outliers.json").exists(),
        "no sidecar without --outliers"
    );
    let rep = report(&dir.path().join("bad.outliers.json"));
    assert_eq!(rep.schema, "handsynth.outliers/1");
    let (c, b) = (task(&clean), task(&bad));
    assert_eq!(rep.outliers.len(), 8, "4 of 40 poses in each of 2 fingers");
    let fingers: std::collections::BTreeSet<&str> =
        rep.outliers.iter().map(|o| o.branch.as_str()).collect();
    assert_eq!(fingers.len(), 2);
    let mut changed = 0;
    for (k, name) in b.branches.iter().enumerate() {
        assert_eq!(b.poses[k][0], c.poses[k][0], "frame 1 untouched");
        for f in 0..b.n_frames() {
            let listed = rep
                .outliers
                .iter()
                .any(|o| &o.branch == name && o.frame_index == f);
            let differs = b.poses[k][f] != c.poses[k][f];
            assert_eq!(listed, differs, "{name} frame {f}");
            changed += usize::from(differs);
        }
    }
    assert_eq!(changed, 8);
    assert_eq!(b.truth, c.truth, "the truth stays the clean one");
    assert_eq!(
        b.covariances, c.covariances,
        "outliers keep the pose's covariance"
    );
    // Deterministic for the seed.
    let again = dir.path().join("again.json");
    ok(&[
        "gen-data",
        "--subject",
        "--poses",
        "40",
        "--seed",
        "9",
        "--pose-noise",
        "0.3,0.3",
        "--outliers",
        "0.1",
        "--outlier-fingers",
        "2",
        "--outlier-kind",
        "mixed",
        "-o",
        s(&again),
    ]);
    assert_eq!(task(&again), b);
    assert_eq!(report(&dir.path().join("again.outliers.json")), rep);
}

#[test]
fn named_fingers_swaps_and_the_first_frame() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (clean, bad) = pair(
        dir.path(),
        &[
            "--outliers",
            "0.5",
            "--outlier-branches",
            "index,middle",
            "--outlier-kind",
            "swap",
            "--outliers-in-first-frame",
        ],
    );
    let rep = report(&dir.path().join("bad.outliers.json"));
    let (c, b) = (task(&clean), task(&bad));
    assert_eq!(rep.outliers.len(), 40);
    let idx = |n: &str| c.branches.iter().position(|x| x == n).expect("branch");
    for o in &rep.outliers {
        assert!(o.branch == "index" || o.branch == "middle", "{}", o.branch);
        assert_eq!(o.kind, OutlierKind::Swap);
        let src = o.source_branch.as_deref().expect("a swap names its source");
        let allowed: &[&str] = if o.branch == "index" {
            &["thumb", "middle"]
        } else {
            &["index", "third"]
        };
        assert!(allowed.contains(&src), "{} swapped with {src}", o.branch);
        assert_eq!(
            b.poses[idx(&o.branch)][o.frame_index],
            c.poses[idx(src)][o.frame_index]
        );
    }
    // Every frame of one finger, frame 1 included when asked (and only then).
    let sub = dir.path().join("all");
    std::fs::create_dir_all(&sub).expect("mkdir");
    let every = |first: bool| {
        let mut extra = vec!["--outliers", "1", "--outlier-branches", "index"];
        if first {
            extra.push("--outliers-in-first-frame");
        }
        pair(&sub, &extra);
        report(&sub.join("bad.outliers.json"))
    };
    let with = every(true);
    assert_eq!(with.outliers.len(), 40);
    assert!(with.outliers.iter().any(|o| o.frame_index == 0));
    let without = every(false);
    assert_eq!(without.outliers.len(), 39);
    assert!(without.outliers.iter().all(|o| o.frame_index > 0));
}

#[test]
fn thesis_output_has_the_sidecar_inside() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("th");
    let o = hs(&[
        "gen-data",
        "--poses",
        "20",
        "--seed",
        "2",
        "--pose-noise",
        "0.2,0.2",
        "--outliers",
        "0.2",
        "--outlier-kind",
        "flip",
        "--format",
        "thesis",
        "-o",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no pose covariances"));
    let rep = report(&out.join("outliers.json"));
    assert_eq!(rep.outliers.len(), 4);
    assert!(rep.outliers.iter().all(|o| o.kind == OutlierKind::Flip));
    assert!(rep.outliers.iter().all(|o| o.frame_index > 0));
}

#[test]
fn pose_noise_writes_its_diagonal_covariance() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = dir.path().join("n.json");
    ok(&[
        "gen-data",
        "--poses",
        "5",
        "--pose-noise",
        "0.3,0.5",
        "-o",
        s(&p),
    ]);
    let t = task(&p);
    let rad = 0.5f64.to_radians();
    let mut want = [[0.0; 6]; 6];
    for (i, row) in want.iter_mut().enumerate() {
        row[i] = if i < 3 { rad * rad } else { 0.09 };
    }
    assert_eq!(t.covariances.len(), 5);
    for c in t.covariances.iter().flatten() {
        let c = c.expect("every observed pose");
        for i in 0..6 {
            for j in 0..6 {
                assert!((c[i][j] - want[i][j]).abs() < 1e-15, "({i}, {j})");
            }
        }
    }
    // Without noise, no covariances.
    let q = dir.path().join("q.json");
    ok(&["gen-data", "--poses", "5", "-o", s(&q)]);
    assert!(task(&q).covariances.is_empty());
}

/// A correlated, anisotropic covariance (rad², rad·mm, mm²).
fn cov() -> PoseCovariance {
    let mut c = [[0.0; 6]; 6];
    let sd = [1e-3, 2e-3, 1.5e-3, 0.2, 0.5, 0.3];
    for i in 0..6 {
        for j in 0..6 {
            let r = if i == j { 1.0 } else { 0.3 };
            c[i][j] = r * sd[i] * sd[j];
        }
    }
    c
}

#[test]
fn pose_covariance_file_is_used_and_written() {
    let dir = tempfile::tempdir().expect("tempdir");
    let f = dir.path().join("cov.json");
    std::fs::write(&f, serde_json::to_string(&cov()).expect("json")).expect("write");
    let (p, clean) = (dir.path().join("c.json"), dir.path().join("z.json"));
    ok(&[
        "gen-data",
        "--poses",
        "6",
        "--seed",
        "4",
        "--pose-covariance",
        s(&f),
        "-o",
        s(&p),
    ]);
    ok(&["gen-data", "--poses", "6", "--seed", "4", "-o", s(&clean)]);
    let (t, z) = (task(&p), task(&clean));
    assert!(t
        .covariances
        .iter()
        .flatten()
        .all(|c| c.as_ref() == Some(&cov())));
    assert_eq!(t.covariances.iter().flatten().count(), 30);
    assert_ne!(t.poses, z.poses, "noise was added");
    assert_eq!(t.truth, z.truth);
}

#[test]
fn bad_covariance_files_are_refused_naming_the_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("o.json");
    let mut indefinite = cov();
    indefinite[0][3] = 10.0 * indefinite[0][3].abs().sqrt();
    indefinite[3][0] = indefinite[0][3];
    let mut asymmetric = cov();
    asymmetric[1][2] *= 2.0;
    for (name, text, why) in [
        (
            "indefinite.json",
            serde_json::to_string(&indefinite).expect("json"),
            "positive definite",
        ),
        (
            "asymmetric.json",
            serde_json::to_string(&asymmetric).expect("json"),
            "not symmetric",
        ),
        ("five.json", "[[1,0,0,0,0]]".to_string(), "6x6"),
        ("garbage.json", "not json".to_string(), "6x6"),
    ] {
        let f = dir.path().join(name);
        std::fs::write(&f, text).expect("write");
        let e = fails(&[
            "gen-data",
            "--poses",
            "3",
            "--pose-covariance",
            s(&f),
            "-o",
            s(&out),
        ]);
        assert!(e.contains(name) && e.contains(why), "{name}: {e}");
        assert!(!out.exists(), "nothing written for {name}");
    }
    let e = fails(&[
        "gen-data",
        "--poses",
        "3",
        "--pose-covariance",
        "missing.json",
        "-o",
        s(&out),
    ]);
    assert!(e.contains("missing.json"), "{e}");
}

#[test]
fn conflicting_and_bad_outlier_options_are_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("o.json");
    let o = s(&out);
    let e = fails(&[
        "gen-data",
        "--pose-noise",
        "0.1,0.1",
        "--pose-covariance",
        "c.json",
        "-o",
        o,
    ]);
    assert!(e.contains("cannot be used with"), "{e}");
    let e = fails(&["gen-data", "--outlier-fingers", "2", "-o", o]);
    assert!(e.contains("--outliers"), "{e}");
    let e = fails(&[
        "gen-data",
        "--outliers",
        "0.1",
        "--outlier-fingers",
        "3",
        "-o",
        o,
    ]);
    assert!(e.contains("3"), "{e}");
    let e = fails(&[
        "gen-data",
        "--outliers",
        "0.1",
        "--outlier-fingers",
        "2",
        "--outlier-branches",
        "index",
        "-o",
        o,
    ]);
    assert!(e.contains("cannot be used with"), "{e}");
    let e = fails(&["gen-data", "--poses", "4", "--outliers", "1.5", "-o", o]);
    assert!(e.contains("[0, 1]"), "{e}");
    let e = fails(&[
        "gen-data",
        "--poses",
        "4",
        "--outliers",
        "0.5",
        "--outlier-branches",
        "toe",
        "-o",
        o,
    ]);
    assert!(e.contains("toe") && e.contains("index"), "{e}");
    assert!(!out.exists());
}
