//! `handsynth mocap` end to end on a TRC file written here (the independent-writer round trips,
//! C3D by ezc3d and TRC by OpenSim, are in crates/py/tests/test_mocap.py): poses back exactly,
//! gaps as missing, covariances written, errors named.

use std::path::Path;
use std::process::{Command, Output};

use handsynth_dualquat::{pose_distance, DualQuat};
use handsynth_kinematics::io::read_task;
use nalgebra::{UnitQuaternion, Vector3};

fn hs(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_handsynth"))
        .args(args)
        .output()
        .expect("the handsynth binary runs")
}

/// A cluster in its own nail frame (centroid origin, M1 -> M2 along x, M1 M2 M3 about +z).
const CLUSTER: [[f64; 3]; 3] = [[-4.0, -2.0, 0.0], [4.0, -2.0, 0.0], [0.0, 4.0, 0.0]];

/// A TRC file in metres of `poses[branch][frame]`'s clusters; `hide(f, b, k)` hides a marker.
fn write_trc(path: &Path, poses: &[Vec<DualQuat>], hide: impl Fn(usize, usize, usize) -> bool) {
    let (nb, m) = (poses.len(), poses[0].len());
    let mut t = format!(
        "PathFileType\t4\t(X/Y/Z)\thand.trc\n\
         DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n\
         120\t120\t{m}\t{}\tm\t120\t1\t{m}\nFrame#\tTime",
        3 * nb
    );
    for b in 0..nb {
        for k in 0..3 {
            t += &format!("\tB{b}M{k}\t\t");
        }
    }
    t += "\n\t";
    for i in 1..=3 * nb {
        t += &format!("\tX{i}\tY{i}\tZ{i}");
    }
    t += "\n\n";
    for f in 0..m {
        t += &format!("{}\t{:.4}", f + 1, f as f64 / 120.0);
        for (b, pb) in poses.iter().enumerate() {
            for (k, c) in CLUSTER.iter().enumerate() {
                if hide(f, b, k) {
                    t += "\t\t\t";
                } else {
                    let p = pb[f].transform_point(&Vector3::from(*c)) / 1000.0;
                    t += &format!("\t{:.12}\t{:.12}\t{:.12}", p.x, p.y, p.z);
                }
            }
        }
        t += "\n";
    }
    std::fs::write(path, t).expect("write the TRC file");
}

#[test]
fn trc_markers_give_the_poses_gaps_and_covariances() {
    // Two nails moving through a smooth motion, 100-200 mm from the capture origin.
    let poses: Vec<Vec<DualQuat>> = (0..2)
        .map(|b| {
            (0..12)
                .map(|f| {
                    let s = f as f64 * 0.4 + b as f64;
                    DualQuat::from_rotation_translation(
                        &UnitQuaternion::from_scaled_axis(Vector3::new(
                            s.sin(),
                            0.7 * s,
                            -0.3 * s.cos(),
                        )),
                        &Vector3::new(
                            150.0 + 20.0 * s.cos(),
                            -120.0 + 10.0 * b as f64,
                            180.0 * s.sin(),
                        ),
                    )
                })
                .collect()
        })
        .collect();
    let dir = tempfile::tempdir().expect("tempdir");
    let trc = dir.path().join("hand.trc");
    // Frame 3: branch 0 loses two markers (missing); frame 7: branch 1 loses all three.
    write_trc(&trc, &poses, |f, b, k| {
        (f == 3 && b == 0 && k > 0) || (f == 7 && b == 1)
    });
    let out = dir.path().join("task.json");
    let report = dir.path().join("report.json");
    let o = hs(&[
        "mocap",
        trc.to_str().expect("utf-8"),
        "--cluster",
        "index=B0M0,B0M1,B0M2",
        "--cluster",
        "middle=B1M0,B1M1,B1M2",
        "-o",
        out.to_str().expect("utf-8"),
        "--report",
        report.to_str().expect("utf-8"),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("index: 11 of 12 frames posed (0 with markers hidden), 1 missing (fewer than 3 markers: 1, collinear: 0; frames 4)"), "{stdout}");
    let task = read_task(&out).expect("read the task");
    assert_eq!(task.branches, ["index", "middle"]);
    assert_eq!(task.frame_names[0], "1");
    for (b, pb) in poses.iter().enumerate() {
        for (f, truth) in pb.iter().enumerate() {
            let missing = (f == 3 && b == 0) || (f == 7 && b == 1);
            match task.poses[b][f] {
                None => assert!(missing, "branch {b} frame {f} missing"),
                Some(p) => {
                    assert!(!missing, "branch {b} frame {f} posed");
                    let (dr, dt) = pose_distance(&p, truth);
                    assert!(
                        dr < 1e-9 && dt < 1e-8,
                        "branch {b} frame {f}: {dr} rad {dt} mm"
                    );
                }
            }
            assert_eq!(task.covariances[b][f].is_some(), !missing);
        }
    }
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).expect("report")).expect("json");
    assert_eq!(rep[1]["gaps"], serde_json::json!([[8, 8]]));
    assert_eq!(rep[0]["posed"], 11);
}

#[test]
fn bad_input_is_refused_with_the_file_and_line() {
    let dir = tempfile::tempdir().expect("tempdir");
    let trc = dir.path().join("bad.trc");
    std::fs::write(
        &trc,
        "PathFileType\t4\t(X/Y/Z)\tbad.trc\nDataRate\tNumFrames\tNumMarkers\tUnits\n\
         100\t1\t3\tmm\nFrame#\tTime\tA\t\t\tB\t\t\tC\n\t\tX1\n\n1\t0\t1\t2\t3\t4\t5\t6\t7\tq\t9\n",
    )
    .expect("write");
    let out = dir.path().join("t.json");
    let args = |c: &str| {
        hs(&[
            "mocap",
            trc.to_str().expect("utf-8"),
            "--cluster",
            c,
            "-o",
            out.to_str().expect("utf-8"),
        ])
    };
    let o = args("index=A,B,C");
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        e.contains("bad.trc:7: marker `C` y: `q` is not a finite number"),
        "{e}"
    );
    let o = args("index=A;B;C");
    assert!(String::from_utf8_lossy(&o.stderr).contains("1 markers"));
    assert!(!out.exists());
    let o = hs(&["mocap", "x.csv", "--cluster", "index=A,B,C", "-o", "t.json"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("x.csv: unknown marker file type"));
}
