//! Hostile model, task and thesis-folder input against the real `handsynth` binary: each test
//! reproduces one finding of the reliability review (deep nesting, duplicate branch names,
//! unusable files in a thesis folder, implausible numbers, oversized files) and checks that
//! it is now refused with exit status 1 and a message naming the file, the place and the
//! limit (docs/LIMITS.md), never a crash, a hang or silently dropped data.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Runs the binary with a watchdog: a hang (e.g. blocking on a FIFO) fails the test instead
/// of hanging it.
fn hs(args: &[&str]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_handsynth"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("binary runs");
    let start = Instant::now();
    while child.try_wait().expect("wait").is_none() {
        if start.elapsed() > Duration::from_secs(60) {
            child.kill().expect("kill");
            panic!("handsynth {args:?} did not finish within 60 s (blocked?)");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}

fn ok(args: &[&str]) -> String {
    let o = hs(args);
    assert!(
        o.status.success(),
        "handsynth {args:?} failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Runs a command that must be refused cleanly (exit 1, not a signal); returns stderr after
/// checking that it contains every needle.
fn refused(args: &[&str], needles: &[&str]) -> String {
    let o = hs(args);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(
        o.status.code(),
        Some(1),
        "handsynth {args:?} should exit 1 (status {:?}):\n{err}",
        o.status
    );
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(
            err.contains(n),
            "`{n}` not in the error of {args:?}:\n{err}"
        );
    }
    err
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// A valid 5-frame thesis folder (with truth) in `dir/thesis`.
fn thesis_dir(dir: &Path) -> PathBuf {
    let out = dir.join("thesis");
    ok(&[
        "gen-data",
        "--poses",
        "5",
        "--zero",
        "--format",
        "thesis",
        "-o",
        s(&out),
    ]);
    assert!(ok(&["inspect", s(&out)]).contains("valid"));
    out
}

/// A valid 5-frame task JSON (with truth) at `dir/task.json`, and its parsed form.
fn task_json(dir: &Path) -> (PathBuf, serde_json::Value) {
    let p = dir.join("task.json");
    ok(&["gen-data", "--poses", "5", "-o", s(&p)]);
    let v = serde_json::from_str(&std::fs::read_to_string(&p).expect("read")).expect("json");
    (p, v)
}

fn write_json(p: &Path, v: &serde_json::Value) {
    std::fs::write(p, serde_json::to_string_pretty(v).expect("json")).expect("write");
}

#[test]
fn deep_brace_nesting_in_a_thesis_file_is_refused_not_an_abort() {
    let dir = tempfile::tempdir().expect("tmp");
    let t = thesis_dir(dir.path());
    std::fs::write(t.join("indexFK.txt"), "{".repeat(20_000)).expect("write");
    refused(
        &["inspect", s(&t)],
        &["indexFK.txt:1", "nesting depth", "limit of 16 levels"],
    );
}

#[test]
fn deep_element_nesting_in_a_urdf_is_refused_not_an_abort() {
    let dir = tempfile::tempdir().expect("tmp");
    let p = dir.path().join("d.urdf");
    let text = format!(
        "<robot name=\"r\"><link name=\"b\"/>{}",
        "<a>".repeat(20_000)
    );
    std::fs::write(&p, text).expect("write");
    refused(
        &["model", s(&p)],
        &[
            "d.urdf:1",
            "nesting depth of XML elements",
            "limit of 64 levels",
        ],
    );
    // Deep but closed, on a later line: refused at that line.
    let text = format!(
        "<robot name=\"r\">\n<link name=\"b\"/>\n{}{}</robot>",
        "<a>".repeat(100),
        "</a>".repeat(100)
    );
    std::fs::write(&p, text).expect("write");
    refused(&["model", s(&p)], &["d.urdf:3", "limit of 64 levels"]);
    // A normal URDF (our own export) still reads.
    let hand = dir.path().join("hand.urdf");
    ok(&["model", "--format", "urdf", "-o", s(&hand)]);
    assert!(ok(&["model", s(&hand)]).contains("handsynth.model/1"));
}

#[test]
fn deep_json_nesting_in_task_and_model_files_is_a_clean_error() {
    let dir = tempfile::tempdir().expect("tmp");
    let task = dir.path().join("deep_task.json");
    std::fs::write(
        &task,
        format!(
            "{{\"schema\": \"handsynth.task/1\", \"branches\": {}",
            "[".repeat(20_000)
        ),
    )
    .expect("write");
    refused(&["inspect", s(&task)], &["deep_task.json", "line 1"]);
    // Deep nesting where the reader skips values (an unknown field) meets serde_json's limit.
    std::fs::write(
        &task,
        format!(
            "{{\"schema\": \"handsynth.task/1\", \"x\": {}",
            "[".repeat(20_000)
        ),
    )
    .expect("write");
    // (serde_json skips unknown values without recursing: a located EOF error here.)
    refused(&["inspect", s(&task)], &["deep_task.json", "line 1"]);
    let model = dir.path().join("deep_model.json");
    std::fs::write(
        &model,
        format!(
            "{{\"schema\": \"handsynth.model/1\", \"name\": \"m\", \"common\": {}",
            "{\"a\": ".repeat(20_000)
        ),
    )
    .expect("write");
    refused(&["model", s(&model)], &["deep_model.json", "line 1"]);
}

#[test]
fn duplicate_branch_names_are_refused_on_reading_not_after_a_solve() {
    let dir = tempfile::tempdir().expect("tmp");
    let (p, mut v) = task_json(dir.path());
    // The task's own branch list names `index` twice (its truth model is untouched).
    v["branches"][1] = "index".into();
    let dup = dir.path().join("dup.json");
    write_json(&dup, &v);
    refused(
        &["inspect", s(&dup)],
        &[
            "dup.json",
            "branch name `index` appears twice (branches 0 and 1)",
        ],
    );
    // `solve` refuses it before solving: quickly, and with nothing written.
    let out = dir.path().join("out");
    let t0 = Instant::now();
    refused(
        &["solve", s(&dup), "-o", s(&out)],
        &["dup.json", "appears twice"],
    );
    assert!(t0.elapsed() < Duration::from_secs(5), "{:?}", t0.elapsed());
    assert!(!out.join("model.json").exists());

    // A truth model with duplicate branch names: refused by `inspect` too.
    let (_, mut v) = task_json(&dir.path().join("b"));
    v["truth"]["model"]["branches"][1]["name"] = "index".into();
    v["branches"][1] = "index".into();
    write_json(&dup, &v);
    refused(&["inspect", s(&dup)], &["dup.json", "appears twice"]);

    // And a model file with them: refused by `handsynth model`.
    let m = dir.path().join("m.json");
    ok(&["model", "-o", s(&m)]);
    let mut mv: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&m).expect("read")).expect("json");
    mv["branches"][2]["name"] = "index".into();
    write_json(&m, &mv);
    refused(
        &["model", s(&m)],
        &[
            "m.json",
            "branch name `index` appears twice (branches 0 and 2)",
        ],
    );
    // Duplicate joint names within one chain, likewise.
    mv["branches"][2]["name"] = "third".into();
    mv["branches"][0]["joints"][1]["name"] = mv["branches"][0]["joints"][0]["name"].clone();
    write_json(&m, &mv);
    refused(
        &["model", s(&m)],
        &["m.json", "appears twice in branch `index`"],
    );
    let _ = p;
}

#[cfg(unix)]
#[test]
fn unusable_files_in_a_thesis_folder_are_errors_naming_them() {
    let dir = tempfile::tempdir().expect("tmp");
    let t = thesis_dir(dir.path());
    let fk = t.join("indexFK.txt");

    // A dangling symbolic link.
    std::fs::remove_file(&fk).expect("rm");
    std::os::unix::fs::symlink(dir.path().join("nowhere.txt"), &fk).expect("symlink");
    refused(
        &["inspect", s(&t)],
        &["indexFK.txt", "dangling symbolic link", "nowhere.txt"],
    );

    // A folder.
    std::fs::remove_file(&fk).expect("rm");
    std::fs::create_dir(&fk).expect("mkdir");
    refused(&["inspect", s(&t)], &["indexFK.txt", "is a folder"]);

    // A FIFO: named from its metadata, never opened (opening would block forever).
    std::fs::remove_dir(&fk).expect("rmdir");
    mkfifo(&fk);
    refused(&["inspect", s(&t)], &["indexFK.txt", "FIFO"]);

    // The other expected files likewise (here: the angles file as a folder).
    std::fs::remove_file(&fk).expect("rm");
    let good = thesis_dir(&dir.path().join("g"));
    std::fs::copy(good.join("indexFK.txt"), &fk).expect("copy");
    assert!(ok(&["inspect", s(&t)]).contains("valid"));
    std::fs::remove_file(t.join("anglesTest.txt")).expect("rm");
    std::fs::create_dir(t.join("anglesTest.txt")).expect("mkdir");
    refused(&["inspect", s(&t)], &["anglesTest.txt", "is a folder"]);
    // A symbolic link to a good file is a good file.
    std::fs::remove_dir(t.join("anglesTest.txt")).expect("rmdir");
    std::os::unix::fs::symlink(good.join("anglesTest.txt"), t.join("anglesTest.txt"))
        .expect("symlink");
    assert!(ok(&["inspect", s(&t)]).contains("valid"));

    // A task or model path that is a FIFO or a dangling link: named, not opened.
    let fifo = dir.path().join("fifo.json");
    mkfifo(&fifo);
    refused(&["inspect", s(&fifo)], &["fifo.json", "FIFO"]);
    refused(&["model", s(&fifo)], &["fifo.json", "FIFO"]);
    let dangling = dir.path().join("gone.json");
    std::os::unix::fs::symlink(dir.path().join("nothing.json"), &dangling).expect("symlink");
    refused(
        &["inspect", s(&dangling)],
        &["gone.json", "dangling symbolic link"],
    );
}

/// Makes a FIFO with the system's `mkfifo` (coreutils); the test fails if it is missing.
#[cfg(unix)]
fn mkfifo(p: &Path) {
    let st = Command::new("mkfifo")
        .arg(p)
        .status()
        .expect("`mkfifo` (coreutils) must be installed for this test");
    assert!(st.success(), "mkfifo {}", p.display());
}

#[test]
fn implausible_translations_and_non_finite_numbers_are_refused() {
    let dir = tempfile::tempdir().expect("tmp");
    // A unit dual quaternion whose translation is 1e300 mm: real = identity, dual = t/2.
    let (_, mut v) = task_json(dir.path());
    v["poses"][0][2] =
        serde_json::json!({"real": [0.0, 0.0, 0.0, 1.0], "dual": [5e299, 0.0, 0.0, 0.0]});
    let far = dir.path().join("far.json");
    write_json(&far, &v);
    refused(
        &["inspect", s(&far)],
        &[
            "far.json",
            "branch `index`, frame 2",
            "1e300 mm",
            "over the limit of 10000 mm",
        ],
    );
    // The same in a thesis FK matrix, located by line.
    let t = thesis_dir(dir.path());
    let fk = t.join("middleFK.txt");
    let text = std::fs::read_to_string(&fk).expect("read");
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines[3] = "{{1, 0, 0, 1e300}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}}".into();
    std::fs::write(&fk, lines.join("\n") + "\n").expect("write");
    refused(
        &["inspect", s(&t)],
        &["middleFK.txt:4", "1e300 mm", "over the limit of 10000 mm"],
    );
    // A number beyond f64 in JSON: refused with its line.
    std::fs::write(
        &far,
        r#"{"schema": "handsynth.task/1", "branches": ["index"], "poses": [[{"real": [0, 0, 0, 1], "dual": [1e400, 0, 0, 0]}]]}"#,
    )
    .expect("write");
    refused(&["inspect", s(&far)], &["far.json", "line"]);
    // A truth angle of 1e300 rad.
    let (_, mut v) = task_json(&dir.path().join("b"));
    v["truth"]["angles"][1][4] = 1e300.into();
    write_json(&far, &v);
    refused(
        &["inspect", s(&far)],
        &[
            "far.json",
            "truth frame 1, joint 4",
            "over the limit of 10000 rad",
        ],
    );
    // A model tool 1e300 mm away.
    let m = dir.path().join("m.json");
    ok(&["model", "-o", s(&m)]);
    let mut mv: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&m).expect("read")).expect("json");
    mv["branches"][0]["tool"] =
        serde_json::json!({"real": [0.0, 0.0, 0.0, 1.0], "dual": [0.0, 5e299, 0.0, 0.0]});
    write_json(&m, &mv);
    refused(
        &["model", s(&m)],
        &["m.json", "branch `index`", "over the limit of 10000 mm"],
    );
}

#[test]
fn urdf_joint_limits_of_1e308_are_refused() {
    let dir = tempfile::tempdir().expect("tmp");
    let p = dir.path().join("arm.urdf");
    let urdf = |lower: &str, upper: &str| {
        format!(
            r#"<robot name="arm">
  <link name="a"/><link name="tip"/>
  <joint name="j1" type="revolute"><parent link="a"/><child link="tip"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="{lower}" upper="{upper}" effort="1" velocity="1"/></joint>
</robot>"#
        )
    };
    std::fs::write(&p, urdf("-1", "1")).expect("write");
    ok(&["model", s(&p)]);
    std::fs::write(&p, urdf("-1e308", "1e308")).expect("write");
    refused(
        &["model", s(&p)],
        &[
            "arm.urdf",
            "joint `j1`",
            "1e308 rad",
            "over the limit of 12.566371 rad",
        ],
    );
}

#[test]
fn tasks_with_no_frames_or_no_branches_are_invalid() {
    let dir = tempfile::tempdir().expect("tmp");
    let p = dir.path().join("empty.json");
    std::fs::write(
        &p,
        r#"{"schema": "handsynth.task/1", "branches": ["index"], "poses": [[]]}"#,
    )
    .expect("write");
    refused(
        &["inspect", s(&p)],
        &["empty.json", "the task has no frames"],
    );
    std::fs::write(
        &p,
        r#"{"schema": "handsynth.task/1", "branches": [], "poses": []}"#,
    )
    .expect("write");
    refused(
        &["inspect", s(&p)],
        &["empty.json", "the task has no branches"],
    );
    // A thesis folder whose FK files are empty has no frames either.
    let t = thesis_dir(dir.path());
    for f in ["anglesTest.txt", "axes.txt"] {
        std::fs::remove_file(t.join(f)).expect("rm");
    }
    for f in [
        "indexFK.txt",
        "middleFK.txt",
        "thirdFK.txt",
        "fourthFK.txt",
        "thumbFK.txt",
    ] {
        std::fs::write(t.join(f), "").expect("write");
    }
    refused(&["inspect", s(&t)], &["thesis", "no frames"]);
}

#[test]
fn files_over_the_size_limits_are_refused_before_reading() {
    let dir = tempfile::tempdir().expect("tmp");
    // Sparse files: the size is in the metadata, no disk is used, and nothing is read.
    let sparse = |p: &Path, len: u64| {
        std::fs::File::create(p)
            .expect("create")
            .set_len(len)
            .expect("set_len");
    };
    let task = dir.path().join("big_task.json");
    sparse(&task, (256 << 20) + 1);
    let t0 = Instant::now();
    refused(
        &["inspect", s(&task)],
        &[
            "big_task.json",
            "268435457 bytes",
            "over the limit of 268435456 bytes",
        ],
    );
    let model = dir.path().join("big_model.urdf");
    sparse(&model, (64 << 20) + 1);
    refused(
        &["model", s(&model)],
        &["big_model.urdf", "over the limit of 67108864 bytes"],
    );
    let t = thesis_dir(dir.path());
    sparse(&t.join("thumbFK.txt"), (256 << 20) + 1);
    refused(
        &["inspect", s(&t)],
        &["thumbFK.txt", "over the limit of 268435456 bytes"],
    );
    // Refused from the size alone: far faster than reading 256 MiB would be.
    assert!(t0.elapsed() < Duration::from_secs(20), "{:?}", t0.elapsed());
}
