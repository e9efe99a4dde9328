//! The JSON Schemas of docs/schemas (described in docs/FORMATS.md) against the files the
//! `handsynth` binary writes and reads: a generated task and model, `track`'s task and
//! observations on fixtures/sequence, the labels fixture, `detect --json`, a camera
//! calibration, and a small solve's summary.json and model.json. Each schema must also refuse
//! a file that breaks it (a required field missing, a wrong shape), so these tests can fail.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use jsonschema::{Registry, Validator};
use serde_json::{json, Value};

const SCHEMAS: [&str; 8] = [
    "common",
    "model",
    "task",
    "labels",
    "observations",
    "detect",
    "camera",
    "summary",
];
const BASE: &str = "https://example.invalid/handsynth/schemas/";

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn read_json(p: &Path) -> Value {
    let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Every schema compiled, cross-file `$ref`s resolved from the files themselves (each
/// schema's `$id` is BASE + its file name).
struct Schemas {
    validators: Vec<(String, Validator)>,
}

impl Schemas {
    fn load() -> Self {
        let dir = root().join("docs/schemas");
        let docs: Vec<(String, Value)> = SCHEMAS
            .iter()
            .map(|n| {
                let file = format!("{n}.schema.json");
                let v = read_json(&dir.join(&file));
                assert_eq!(
                    v["$schema"], "https://json-schema.org/draft/2020-12/schema",
                    "{file}: draft 2020-12"
                );
                assert_eq!(v["$id"], format!("{BASE}{file}"), "{file}: $id");
                // The schema itself is a valid draft 2020-12 schema.
                jsonschema::meta::validate(&v).unwrap_or_else(|e| panic!("{file}: {e}"));
                (n.to_string(), v)
            })
            .collect();
        let mut reg = Registry::new();
        for (n, v) in &docs {
            reg = reg
                .add(format!("{BASE}{n}.schema.json"), v.clone())
                .unwrap_or_else(|e| panic!("{n}: {e}"));
        }
        let registry = reg.prepare().expect("registry");
        let validators = docs
            .iter()
            .map(|(n, v)| {
                let val = jsonschema::options()
                    .with_registry(&registry)
                    .build(v)
                    .unwrap_or_else(|e| panic!("{n}.schema.json: {e}"));
                (n.clone(), val)
            })
            .collect();
        Self { validators }
    }

    fn get(&self, name: &str) -> &Validator {
        &self
            .validators
            .iter()
            .find(|(n, _)| n == name)
            .unwrap_or_else(|| panic!("no schema {name}"))
            .1
    }

    /// Asserts `doc` is valid, listing every error otherwise.
    fn valid(&self, name: &str, doc: &Value, what: &str) {
        let errs: Vec<String> = self
            .get(name)
            .iter_errors(doc)
            .map(|e| format!("{} at {}", e, e.instance_path()))
            .take(10)
            .collect();
        assert!(
            errs.is_empty(),
            "{what} violates {name}.schema.json:\n{}",
            errs.join("\n")
        );
    }

    /// Asserts `doc` is refused, and that an error mentions `expect`.
    fn invalid(&self, name: &str, doc: &Value, expect: &str, what: &str) {
        let errs: Vec<String> = self
            .get(name)
            .iter_errors(doc)
            .map(|e| format!("{} at {}", e, e.instance_path()))
            .collect();
        assert!(!errs.is_empty(), "{what}: accepted by {name}.schema.json");
        assert!(
            errs.iter().any(|e| e.contains(expect)),
            "{what}: no error mentions `{expect}`: {errs:?}"
        );
    }
}

fn hs(args: &[&str]) -> Output {
    let o = Command::new(env!("CARGO_BIN_EXE_handsynth"))
        .args(args)
        .output()
        .expect("the handsynth binary runs");
    assert!(
        o.status.success(),
        "handsynth {args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// Removes `key` from the object at JSON pointer `at` of a copy of `doc`.
fn without(doc: &Value, at: &str, key: &str) -> Value {
    let mut d = doc.clone();
    d.pointer_mut(at)
        .and_then(Value::as_object_mut)
        .unwrap_or_else(|| panic!("no object at {at}"))
        .remove(key)
        .unwrap_or_else(|| panic!("no {key} at {at}"));
    d
}

/// A copy of `doc` with the value at `at` replaced.
fn with(doc: &Value, at: &str, v: Value) -> Value {
    let mut d = doc.clone();
    *d.pointer_mut(at).unwrap_or_else(|| panic!("no {at}")) = v;
    d
}

#[test]
fn task_and_model_files_match_their_schemas() {
    let sc = Schemas::load();
    let dir = tempfile::tempdir().expect("tmp");
    let task_p = dir.path().join("task.json");
    hs(&[
        "gen-data",
        "--subject",
        "--seed",
        "3",
        "--poses",
        "12",
        "-o",
        s(&task_p),
    ]);
    let task = read_json(&task_p);
    sc.valid("task", &task, "gen-data's task");
    // The quaternion order is [i, j, k, w]: the scalar is the last element.
    let t = handsynth_kinematics::io::read_task(&task_p).expect("task reads");
    let mut distinguishing = 0;
    for (f, p) in t.poses[0].iter().enumerate() {
        let q = p.expect("observed").real;
        let stored: Vec<f64> = task["poses"][0][f]["real"]
            .as_array()
            .expect("real")
            .iter()
            .map(|x| x.as_f64().expect("number"))
            .collect();
        assert_eq!(stored, vec![q.i, q.j, q.k, q.w], "frame {f}: [i, j, k, w]");
        if (q.w - q.i).abs() > 1e-3 {
            distinguishing += 1;
        }
    }
    assert!(distinguishing > 0, "no pose tells w from i");
    let truth_model = task["truth"]["model"].clone();
    assert!(truth_model.is_object(), "gen-data writes its truth");

    let model_p = dir.path().join("model.json");
    hs(&["model", "-o", s(&model_p)]);
    let model = read_json(&model_p);
    sc.valid("model", &model, "model -o model.json");
    // Covariances, in the shape the schema states, are read by handsynth too.
    let ident: Vec<Vec<f64>> = (0..6)
        .map(|i| (0..6).map(|j| if i == j { 1e-4 } else { 0.0 }).collect())
        .collect();
    let poses = task["poses"].as_array().expect("poses");
    let covs: Vec<Value> = poses
        .iter()
        .map(|b| {
            Value::Array(
                b.as_array()
                    .expect("frames")
                    .iter()
                    .enumerate()
                    .map(|(f, p)| {
                        if p.is_null() || f % 2 == 1 {
                            Value::Null
                        } else {
                            json!(ident)
                        }
                    })
                    .collect(),
            )
        })
        .collect();
    let mut with_cov = task.clone();
    with_cov["covariances"] = Value::Array(covs);
    sc.valid("task", &with_cov, "a task with covariances");
    let cov_p = dir.path().join("cov.json");
    std::fs::write(&cov_p, with_cov.to_string()).expect("write");
    let back = handsynth_kinematics::io::read_task(&cov_p).expect("handsynth reads it");
    assert!(back.covariance(0, 0).is_some() && back.covariance(0, 1).is_none());

    // Violations.
    sc.invalid(
        "task",
        &without(&task, "", "poses"),
        "poses",
        "task without poses",
    );
    sc.invalid(
        "task",
        &with(&task, "/schema", json!("handsynth.task/2")),
        "handsynth.task/1",
        "another schema tag",
    );
    sc.invalid(
        "task",
        &with(&task, "/poses/0/0/real", json!([0.0, 0.0, 1.0])),
        // Reported at the pose (neither a pose nor null).
        "/poses/0/0",
        "a 3-element quaternion",
    );
    sc.invalid(
        "task",
        &with(&task, "/pose_frame", json!("world")),
        "world",
        "an unknown pose frame",
    );
    sc.invalid(
        "task",
        &with(&with_cov, "/covariances/0/0", json!(ident[..5])),
        "/covariances/0/0",
        "a 5x6 covariance",
    );
    sc.invalid(
        "task",
        &without(&task, "/truth", "angles"),
        "angles",
        "a truth without angles",
    );
    sc.invalid(
        "model",
        &without(&model, "/branches/0/joints/0", "upper"),
        "upper",
        "a joint without its upper limit",
    );
    sc.invalid(
        "model",
        &without(&model, "/branches/1", "tool"),
        "tool",
        "a branch without its tool",
    );
    sc.invalid(
        "model",
        &with(&model, "/common/0/axis/dir", json!([1.0, 0.0])),
        "/common/0/axis/dir",
        "a 2-vector direction",
    );
}

#[test]
fn tracking_files_match_their_schemas() {
    let sc = Schemas::load();
    let dir = tempfile::tempdir().expect("tmp");
    let seq = root().join("fixtures/sequence");
    let (cam, labels) = (seq.join("camera.yml"), seq.join("labels.json"));
    let (task_p, obs_p) = (dir.path().join("tracked.json"), dir.path().join("obs.json"));
    hs(&[
        "track",
        s(&seq),
        "--camera",
        s(&cam),
        "--marker-size",
        "9",
        "--labels",
        s(&labels),
        "-o",
        s(&task_p),
        "--observations",
        s(&obs_p),
    ]);
    let task = read_json(&task_p);
    sc.valid("task", &task, "track's task");
    assert_eq!(task["pose_frame"], "camera");
    sc.valid(
        "task",
        &read_json(&seq.join("truth.json")),
        "fixtures truth.json",
    );
    let obs = read_json(&obs_p);
    assert!(
        obs.as_array().is_some_and(|a| a.len() >= 40),
        "observations written"
    );
    sc.valid("observations", &obs, "track --observations");
    let lab = read_json(&labels);
    sc.valid("labels", &lab, "fixtures labels.json");

    let frame = seq.join("frame_0000.png");
    let o = hs(&[
        "detect",
        s(&frame),
        "--camera",
        s(&cam),
        "--marker-size",
        "9",
        "--json",
    ]);
    let det: Value = serde_json::from_slice(&o.stdout).expect("detect JSON");
    assert!(det["markers"].as_array().is_some_and(|m| !m.is_empty()));
    sc.valid("detect", &det, "detect --json");

    let camera = handsynth_vision::Camera::from_file(&cam).expect("calibration");
    let cam_json: Value = serde_json::from_str(&camera.to_json()).expect("camera JSON");
    sc.valid("camera", &cam_json, "a calibration's JSON form");
    // The JSON form is read back by the commands.
    let cam_p = dir.path().join("camera.json");
    std::fs::write(&cam_p, cam_json.to_string()).expect("write");
    handsynth_vision::Camera::from_file(&cam_p).expect("reads back");

    // Violations.
    sc.invalid(
        "observations",
        &with(&obs, "/0/quality", json!("bad")),
        "bad",
        "an unknown quality",
    );
    sc.invalid(
        "observations",
        &without(&obs, "/0", "camera_from_nail"),
        "camera_from_nail",
        "an observation without a pose",
    );
    sc.invalid(
        "observations",
        &with(&obs, "/0/corners_px", json!([[0, 0], [1, 0], [1, 1]])),
        "/0/corners_px",
        "three corners",
    );
    let mut pinky = lab.clone();
    pinky["pinky"] = json!([1.0, 2.0]);
    sc.invalid("labels", &pinky, "pinky", "an unknown finger");
    sc.invalid("labels", &json!({}), "anyOf", "no finger given");
    sc.invalid(
        "labels",
        &json!({"thumb": null}),
        "anyOf",
        "only a null finger",
    );
    sc.invalid(
        "detect",
        &without(&det, "/markers/0", "corners_px"),
        "corners_px",
        "a marker without corners",
    );
    sc.invalid(
        "camera",
        &without(&cam_json, "", "camera_matrix"),
        "camera_matrix",
        "no camera matrix",
    );
    sc.invalid(
        "camera",
        &with(
            &cam_json,
            "/distortion_coefficients",
            json!([0.1, 0.2, 0.3]),
        ),
        "/distortion_coefficients",
        "three distortion coefficients",
    );
}

#[test]
fn solve_summary_and_model_match_their_schemas() {
    let sc = Schemas::load();
    let dir = tempfile::tempdir().expect("tmp");
    let task_p = dir.path().join("task.json");
    hs(&[
        "gen-data",
        "--subject",
        "--seed",
        "4",
        "--poses",
        "50",
        "-o",
        s(&task_p),
    ]);
    let out = dir.path().join("fit");
    // Two fingers at 50 frames: a solve of a few seconds.
    hs(&["solve", s(&task_p), "-f", "index,middle", "-o", s(&out)]);
    let summary = read_json(&out.join("summary.json"));
    sc.valid("summary", &summary, "solve's summary.json");
    assert_eq!(summary["branches"], json!(["index", "middle"]));
    sc.valid(
        "model",
        &read_json(&out.join("model.json")),
        "solve's model.json",
    );

    // The format grows: an unknown field is allowed; a required one is not optional.
    let mut grown = summary.clone();
    grown["outliers"] = json!([]);
    sc.valid("summary", &grown, "a summary with a new field");
    for key in ["cost", "axes", "options", "termination"] {
        sc.invalid(
            "summary",
            &without(&summary, "", key),
            key,
            &format!("a summary without {key}"),
        );
    }
    sc.invalid(
        "summary",
        &with(&summary, "/termination", json!("gave_up")),
        "gave_up",
        "an unknown termination",
    );
    sc.invalid(
        "summary",
        &with(&summary, "/frames", json!(-1)),
        "/frames",
        "a negative frame count",
    );
}

/// A TRC file (metres) of two nail clusters of three markers over 6 frames, each cluster
/// turning about z and moving along x; index's M2 and M3 are hidden in frame 3.
fn write_trc(path: &Path) {
    let cluster = [[-4.0, -2.0, 0.0], [4.0, -2.0, 0.0], [0.0, 4.0, 0.0]];
    let mut t = String::from(
        "PathFileType\t4\t(X/Y/Z)\thand.trc\n\
         DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n\
         120\t120\t6\t6\tm\t120\t1\t6\nFrame#\tTime\tI1\t\t\tI2\t\t\tI3\t\t\tM1\t\t\tM2\t\t\tM3\n\t",
    );
    for i in 1..=6 {
        t += &format!("\tX{i}\tY{i}\tZ{i}");
    }
    t += "\n\n";
    for f in 0..6 {
        t += &format!("{}\t{:.4}", f + 1, f as f64 / 120.0);
        for b in 0..2 {
            let (a, x0) = (0.2 * f as f64 + b as f64, 100.0 + 5.0 * f as f64);
            for (k, c) in cluster.iter().enumerate() {
                if b == 0 && f == 2 && k > 0 {
                    t += "\t\t\t";
                    continue;
                }
                let (x, y) = (
                    a.cos() * c[0] - a.sin() * c[1],
                    a.sin() * c[0] + a.cos() * c[1],
                );
                let p = [x + x0, y + 30.0 * b as f64, c[2] + 200.0];
                t += &format!("\t{:.9}\t{:.9}\t{:.9}", p[0] / 1e3, p[1] / 1e3, p[2] / 1e3);
            }
        }
        t += "\n";
    }
    std::fs::write(path, t).expect("write the TRC file");
}

#[test]
fn mocap_task_matches_its_schema() {
    let sc = Schemas::load();
    let dir = tempfile::tempdir().expect("tmp");
    let (trc, task_p) = (dir.path().join("hand.trc"), dir.path().join("task.json"));
    write_trc(&trc);
    hs(&[
        "mocap",
        s(&trc),
        "--cluster",
        "index=I1,I2,I3",
        "--cluster",
        "middle=M1,M2,M3",
        "-o",
        s(&task_p),
    ]);
    let task = read_json(&task_p);
    sc.valid("task", &task, "mocap's task");
    // The gap is a missing pose (null) with no covariance, the others have both.
    assert!(task["poses"][0][2].is_null(), "{}", task["poses"][0]);
    assert!(task["poses"][0][1].is_object() && task["poses"][1][2].is_object());
    assert!(task["covariances"][0][2].is_null() && task["covariances"][1][2].is_array());
    sc.invalid(
        "task",
        &with(&task, "/covariances/1/0", json!([[1.0, 0.0], [0.0, 1.0]])),
        "/covariances/1/0",
        "a 2x2 covariance",
    );
}
