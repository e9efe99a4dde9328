//! Runs the `handsynth` binary: model, gen-data, inspect.

use std::path::Path;
use std::process::{Command, Output};

fn hs(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_handsynth"))
        .args(args)
        .output()
        .expect("binary runs")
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

/// Runs a command that must fail; returns stderr.
fn fails(args: &[&str]) -> String {
    let o = hs(args);
    assert_eq!(o.status.code(), Some(1), "handsynth {args:?} should exit 1");
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

#[test]
fn help_reads_like_a_manual() {
    for cmd in ["model", "gen-data", "inspect"] {
        let h = ok(&[cmd, "--help"]);
        assert!(
            h.contains("EXAMPLES:") && h.contains(&format!("handsynth {cmd}")),
            "{h}"
        );
        assert!(h.len() > 800, "{cmd} --help is too short");
    }
    assert!(ok(&["--help"]).contains("EXAMPLES:"));
}

#[test]
fn gen_data_thesis_writes_the_seven_files_and_inspects() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("thesis40");
    ok(&[
        "gen-data",
        "--poses",
        "40",
        "--zero",
        "--format",
        "thesis",
        "-o",
        s(&out),
    ]);
    let mut names: Vec<String> = std::fs::read_dir(&out)
        .expect("dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "anglesTest.txt",
            "axes.txt",
            "fourthFK.txt",
            "indexFK.txt",
            "middleFK.txt",
            "thirdFK.txt",
            "thumbFK.txt"
        ]
    );
    let angles = std::fs::read_to_string(out.join("anglesTest.txt")).expect("angles");
    assert_eq!(angles.lines().count(), 26);
    assert!(angles.lines().all(|l| l.split(',').count() == 40));
    assert_eq!(
        std::fs::read_to_string(out.join("indexFK.txt"))
            .expect("fk")
            .lines()
            .count(),
        40
    );
    let info = ok(&["inspect", s(&out)]);
    assert!(info.contains("frames: 40"), "{info}");
    assert!(
        info.contains("thumb") && info.contains("26 joints"),
        "{info}"
    );
    assert!(
        info.contains("common chain: 3 joints (FE, AA, PS)"),
        "{info}"
    );
}

#[test]
fn gen_data_json_subject_is_deterministic_and_inspects() {
    let dir = tempfile::tempdir().expect("tmp");
    let a = dir.path().join("a/task.json");
    let b = dir.path().join("b.json");
    let c = dir.path().join("c.json");
    ok(&[
        "gen-data",
        "--subject",
        "--poses",
        "30",
        "--seed",
        "5",
        "-o",
        s(&a),
    ]);
    ok(&[
        "gen-data",
        "--subject",
        "--poses",
        "30",
        "--seed",
        "5",
        "-o",
        s(&b),
    ]);
    ok(&[
        "gen-data",
        "--subject",
        "--poses",
        "30",
        "--seed",
        "6",
        "-o",
        s(&c),
    ]);
    let (ta, tb, tc) = (
        std::fs::read_to_string(&a).expect("a"),
        std::fs::read_to_string(&b).expect("b"),
        std::fs::read_to_string(&c).expect("c"),
    );
    assert_eq!(ta, tb);
    assert_ne!(ta, tc);
    assert!(ta.contains("\"schema\": \"handsynth.task/1\"") && ta.contains("\"truth\""));
    let info = ok(&["inspect", s(&a)]);
    assert!(
        info.contains("frames: 30") && info.contains("ground truth: yes"),
        "{info}"
    );
    // The subject is the task's truth and prints as a model.
    let dh = ok(&["model", s(&a), "--format", "dh"]);
    assert!(dh.contains("[index]") && dh.contains("common/FE"), "{dh}");
}

#[test]
fn model_formats_round_trip() {
    let dir = tempfile::tempdir().expect("tmp");
    let urdf = dir.path().join("hand.urdf");
    let json = dir.path().join("hand.json");
    ok(&["model", "--format", "urdf", "-o", s(&urdf)]);
    let text = std::fs::read_to_string(&urdf).expect("urdf");
    assert_eq!(text.matches("type=\"revolute\"").count(), 26);
    ok(&["model", s(&urdf), "-o", s(&json)]);
    let from_urdf = std::fs::read_to_string(&json).expect("json");
    assert!(from_urdf.contains("handsynth.model/1") && from_urdf.contains("\"dof\": 26"));
    let again = ok(&["model", s(&json)]);
    assert_eq!(again, from_urdf);
    let dh = ok(&["model", "--format", "dh"]);
    assert_eq!(dh.matches("\n[").count(), 5);
}

#[test]
fn model_format_mjcf_has_hinges_geometry_and_nail_sites() {
    let dir = tempfile::tempdir().expect("tmp");
    let mjcf = dir.path().join("hand.mjcf.xml");
    ok(&["model", "--format", "mjcf", "-o", s(&mjcf)]);
    let text = std::fs::read_to_string(&mjcf).expect("mjcf");
    assert!(text.starts_with("<mujoco ") && text.trim_end().ends_with("</mujoco>"));
    assert_eq!(text.matches("type=\"hinge\"").count(), 26);
    for finger in ["index", "middle", "third", "fourth", "thumb"] {
        assert_eq!(
            text.matches(&format!("<site name=\"{finger}_nail\""))
                .count(),
            1,
            "{finger}"
        );
    }
    // Geometry: capsules along the bones, the palm box, every size nonzero.
    let geoms: Vec<&str> = text
        .split("<geom ")
        .skip(1)
        .map(|g| g.split('>').next().unwrap_or(g))
        .collect();
    assert!(geoms.iter().any(|g| g.contains("type=\"capsule\"")));
    assert!(geoms.iter().any(|g| g.contains("type=\"box\"")));
    let sized: Vec<&str> = geoms
        .iter()
        .filter_map(|g| g.split("size=\"").nth(1)?.split('"').next())
        .collect();
    assert!(sized.len() >= 26, "{} sized geoms", sized.len());
    for size in sized {
        let first: f64 = size
            .split(' ')
            .next()
            .and_then(|x| x.parse().ok())
            .expect("a number");
        assert!(first > 0.0, "geom size {size}");
    }
    // The same document on standard output without -o.
    assert_eq!(ok(&["model", "--format", "mjcf"]), text);
}

#[test]
fn bad_data_exits_1_with_a_located_message() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("t");
    ok(&[
        "gen-data",
        "--poses",
        "5",
        "--format",
        "thesis",
        "-o",
        s(&out),
    ]);
    let fk = out.join("middleFK.txt");
    let text = std::fs::read_to_string(&fk).expect("fk");
    std::fs::write(&fk, text.replacen("{{", "{{NaN, ", 1)).expect("write");
    let e = fails(&["inspect", s(&out)]);
    assert!(
        e.contains("middleFK.txt:1") && e.contains("finite number"),
        "{e}"
    );

    let j = dir.path().join("t.json");
    ok(&["gen-data", "--poses", "5", "-o", s(&j)]);
    let text = std::fs::read_to_string(&j).expect("json");
    std::fs::write(&j, &text[..text.len() / 3]).expect("write");
    let e = fails(&["inspect", s(&j)]);
    assert!(e.contains("t.json") && e.contains("line"), "{e}");

    let e = fails(&["inspect", s(&dir.path().join("missing"))]);
    assert!(e.contains("no such file"), "{e}");
    let e = fails(&["gen-data", "--poses", "0", "-o", s(&j)]);
    assert!(e.contains("--poses"), "{e}");
}

#[test]
fn solve_refuses_negative_noise_and_noise_without_truth() {
    let dir = tempfile::tempdir().expect("tmp");
    let t = dir.path().join("t.json");
    ok(&["gen-data", "--poses", "30", "-o", s(&t)]);
    let out = dir.path().join("o");
    let e = fails(&["solve", s(&t), "-o", s(&out), "--noise-rot=-0.1"]);
    assert!(
        e.contains("rotation noise must be a finite, non-negative"),
        "{e}"
    );
    // Without the truth there is nothing to start from.
    let text = std::fs::read_to_string(&t).expect("task");
    let mut v: serde_json::Value = serde_json::from_str(&text).expect("json");
    v.as_object_mut().expect("object").remove("truth");
    let bare = dir.path().join("bare.json");
    std::fs::write(&bare, v.to_string()).expect("write");
    let e = fails(&["solve", s(&bare), "-o", s(&out), "--noise-rot", "0.01"]);
    assert!(
        e.contains("start from the truth") && e.contains("bare.json"),
        "{e}"
    );
}

#[test]
fn solve_refuses_bad_restart_scales_and_plateau() {
    let dir = tempfile::tempdir().expect("tmp");
    let t = dir.path().join("t.json");
    ok(&["gen-data", "--poses", "30", "-o", s(&t)]);
    let out = dir.path().join("o");
    let e = fails(&["solve", s(&t), "-o", s(&out), "--restart-scales", "0.9,big"]);
    assert!(e.contains("--restart-scales") && e.contains("`big`"), "{e}");
    let e = fails(&["solve", s(&t), "-o", s(&out), "--restart-scales=-1"]);
    assert!(
        e.contains("restart scales must be finite and positive"),
        "{e}"
    );
    let e = fails(&["solve", s(&t), "-o", s(&out), "--plateau", "2.5,0.1"]);
    assert!(
        e.contains("--plateau") && e.contains("WINDOW,REDUCTION"),
        "{e}"
    );
    let e = fails(&["solve", s(&t), "-o", s(&out), "--plateau", "10,1"]);
    assert!(e.contains("plateau reduction must be in [0, 1)"), "{e}");
    let e = fails(&["solve", s(&t), "-o", s(&out), "--prior-plateau", "3"]);
    assert!(
        e.contains("--prior-plateau") && e.contains("WINDOW,REDUCTION"),
        "{e}"
    );
    let e = fails(&["solve", s(&t), "-o", s(&out), "--prior-plateau", "3,1.5"]);
    assert!(
        e.contains("prior runs' plateau reduction must be in [0, 1)"),
        "{e}"
    );
    let e = fails(&["solve", s(&t), "-o", s(&out), "--lambda-decrease", "1"]);
    assert!(
        e.contains("damping decrease factor must be in (0, 1), got 1"),
        "{e}"
    );
    // Not a number: a usage error (clap's exit code 2) naming the flag and the value.
    let o = hs(&["solve", s(&t), "-o", s(&out), "--lambda-decrease", "fast"]);
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("--lambda-decrease") && e.contains("fast"), "{e}");
    // A valid value reaches the solver: summary.json records the options it ran with.
    ok(&[
        "solve",
        s(&t),
        "-o",
        s(&out),
        "-I",
        "2",
        "--restart-scales",
        "none",
        "--angle-starts",
        "0",
        "--axis-hops",
        "0",
        "--lambda-decrease",
        "0.25",
    ]);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("summary"))
            .expect("json");
    assert_eq!(
        v["options"]["lm"]["lambda_decrease"], 0.25,
        "{}",
        v["options"]
    );
    assert_eq!(v["options"]["lm"]["max_iterations"], 2);
    assert_eq!(v["options"]["axis_hops"], 0);
}

/// `--posterior` on noisy data writes the maximum a posteriori fit with posterior standard
/// deviations; on exact data it says why there is none; its options are checked.
#[test]
fn solve_posterior_writes_the_map_fit_and_refuses_bad_options() {
    let dir = tempfile::tempdir().expect("tmp");
    let noisy = dir.path().join("noisy.json");
    let exact = dir.path().join("exact.json");
    let base = ["gen-data", "--subject", "--seed", "5", "--poses", "50"];
    ok(&[&base[..], &["--pose-noise", "0.2,0.2", "-o", s(&noisy)]].concat());
    ok(&[&base[..], &["-o", s(&exact)]].concat());
    let quick = [
        "-f",
        "index,middle",
        "--restart-scales",
        "none",
        "--axis-hops",
        "0",
        "--posterior",
        "--rot-scale",
        "57.3",
    ];
    let summary = |out: &Path| -> serde_json::Value {
        let t = std::fs::read_to_string(out.join("summary.json")).expect("summary");
        serde_json::from_str(&t).expect("json")
    };
    // The held-out validation chooses between the two fits (two fingers need 45 frames, so
    // 5 folds need 56); off, the MAP fit is written. At 50 frames there is none.
    let long = dir.path().join("long.json");
    ok(&[
        "gen-data",
        "--subject",
        "--seed",
        "5",
        "--poses",
        "60",
        "--pose-noise",
        "0.2,0.2",
        "-o",
        s(&long),
    ]);
    let out = dir.path().join("o1h");
    let msg = ok(&[&["solve", s(&long), "-o", s(&out)][..], &quick[..]].concat());
    let v = summary(&out);
    let h = &v["holdout"];
    assert_eq!(h["folds"], 5, "{v}");
    assert_eq!(h["frames"], 59, "{v}");
    let score = |name: &str| -> f64 {
        h["scores"]
            .as_array()
            .expect("scores")
            .iter()
            .find(|c| c["fit"] == name)
            .and_then(|c| c["score_mm"].as_f64())
            .unwrap_or_else(|| panic!("no {name} in {h}"))
    };
    let (ls, map, init) = (
        score("least squares"),
        score("maximum a posteriori"),
        score("initial model"),
    );
    assert!(ls < init && map < init, "{h}");
    let better = if ls < map {
        "least squares"
    } else {
        "maximum a posteriori"
    };
    assert_eq!(v["estimate"], better, "{h}");
    assert!(
        msg.contains("held-out prediction (5 folds over 59 frames"),
        "{msg}"
    );
    let out = dir.path().join("o1");
    let msg = ok(&[
        &["solve", s(&noisy), "-o", s(&out), "--holdout-folds", "0"][..],
        &quick[..],
    ]
    .concat());
    let v = summary(&out);
    assert_eq!(v["holdout"], serde_json::Value::Null, "{v}");
    assert_eq!(v["estimate"], "maximum a posteriori", "{msg}");
    let out = dir.path().join("o1n");
    ok(&[&["solve", s(&noisy), "-o", s(&out)][..], &quick[..]].concat());
    assert_eq!(
        summary(&out)["holdout"],
        serde_json::Value::Null,
        "too few frames"
    );
    let noise = v["posterior"]["pose_noise_mm"].as_f64().expect("noise");
    assert!((0.1..0.4).contains(&noise), "estimated pose noise {noise}");
    assert_eq!(v["posterior"]["noise_given"], false);
    for a in v["axes"].as_array().expect("axes") {
        let sd = a["position_std_mm"]
            .as_f64()
            .expect("posterior σ for every axis");
        assert!(sd > 0.0 && sd < 50.0, "{a}");
    }
    assert!(msg.contains("maximum a posteriori"), "{msg}");
    // Exact data: the fit is its own estimate, and the summary says why. An earlier run's
    // alternative exact fit in the same folder is removed (50 frames are not square: none
    // of this run's).
    let out = dir.path().join("o2");
    std::fs::create_dir_all(&out).expect("mkdir");
    std::fs::write(out.join("alternative_3.json"), "{}").expect("stale file");
    let msg = ok(&[&["solve", s(&exact), "-o", s(&out)][..], &quick[..]].concat());
    let v = summary(&out);
    assert_eq!(v["estimate"], "least squares");
    // The errors against the embedded truth, and the same with the task given as --truth
    // (its truth at its first frame, not at the model's reference configuration).
    let against = |m: &str| -> String {
        m.lines()
            .find(|l| l.starts_with("against the truth"))
            .unwrap_or_else(|| panic!("no error line in {m}"))
            .to_string()
    };
    let embedded = against(&msg);
    let o2t = dir.path().join("o2t");
    let msg_t = ok(&[
        &["solve", s(&exact), "-o", s(&o2t), "--truth", s(&exact)][..],
        &quick[..],
    ]
    .concat());
    assert_eq!(against(&msg_t), embedded);
    assert!(
        !out.join("alternative_3.json").exists(),
        "stale alternative kept"
    );
    assert_eq!(v["alternatives"], serde_json::json!([]), "{v}");
    let why = v["posterior_unavailable"].as_str().expect("reason");
    assert!(why.contains("fitted exactly"), "{why}");
    // Bad options.
    let out = dir.path().join("o3");
    let e = fails(&[
        "solve",
        s(&exact),
        "-o",
        s(&out),
        "--plain-prior",
        "--variability",
        "0.1,2,1",
    ]);
    assert!(e.contains("give --posterior too"), "{e}");
    let e = fails(&["solve", s(&exact), "-o", s(&out), "--prior-sigma=-1"]);
    assert!(e.contains("--prior-sigma"), "{e}");
    let e = fails(&[
        "solve",
        s(&exact),
        "-o",
        s(&out),
        "--posterior",
        "--variability",
        "0.1,2",
    ]);
    assert!(e.contains("expected 3"), "{e}");
    let e = fails(&["solve", s(&exact), "-o", s(&out), "--pose-noise=-1"]);
    assert!(e.contains("--pose-noise"), "{e}");
    let e = fails(&["gen-data", "--pose-noise", "0.2", "-o", s(&out)]);
    assert!(e.contains("expected MM,DEG"), "{e}");
    let e = fails(&["gen-data", "--pose-noise=-0.2,1", "-o", s(&out)]);
    assert!(e.contains("non-negative"), "{e}");
}
