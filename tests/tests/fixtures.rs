//! Regression tests on the committed fixtures (`fixtures/`, made by `fixtures/make.sh`; see
//! fixtures/README.md): the rendered sequence tracked with `handsynth track` reproduces its
//! ground-truth poses, and `handsynth solve` runs on the thesis-format folder and writes
//! axes.txt.
//!
//! Bounds for the sequence (640×480 px, f = 1050 px, 9 mm markers about 30 px wide at
//! Z ≈ 320 mm): by the estimate in tests/pipeline.rs the depth is found to about 0.75 mm and
//! the tilt to 0.2-0.6 deg; with only 10 frames (about 45 poses) the bounds are median
//! 2 deg / 2 mm; every good pose within 10 mm (no swapped identities: swapping two adjacent
//! nails moves a pose by the 15-20 mm between them). Measured when the fixture was made:
//! median 0.71 deg / 0.56 mm, worst translation 7.5 mm.
//!
//! A further requirement (test `fixture_sequence_poses_are_not_flipped`, passing since the
//! tracker follows both planar-pose minima through the sequence): at most 10 % of the poses more than 5 deg off
//! (the other planar minimum of a 30 px marker lies 10-30 deg away). Measured 10 of 44: the
//! thumb's marker, seen obliquely, is 15-22 deg off in all 9 frames where it is tracked.

use handsynth_e2e::{arg, fixture, ok, read_task, PoseComparison};

#[test]
fn tracking_the_fixture_sequence_reproduces_the_truth() {
    let seq = fixture("sequence");
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("tracked.json");
    track_fixture(&seq, &seq.join("camera.yml"), &out);
    let tracked = read_task(&out);
    let truth = read_task(&seq.join("truth.json"));
    assert_eq!(tracked.frame_names, truth.frame_names, "every frame read");
    let cmp = PoseComparison::new(&tracked, &truth);
    assert!(
        cmp.errors.len() * 10 >= cmp.truth_nails * 8,
        "only {} of {} drawn nails tracked as good",
        cmp.errors.len(),
        cmp.truth_nails
    );
    let (deg, mm) = (cmp.median_deg(), cmp.median_mm());
    let worst = cmp
        .errors
        .iter()
        .fold((0.0_f64, 0.0_f64), |m, e| (m.0.max(e.0), m.1.max(e.1)));
    eprintln!(
        "fixture sequence: {} poses, median {deg:.3} deg / {mm:.3} mm, worst {:.3} deg / {:.3} mm",
        cmp.errors.len(),
        worst.0,
        worst.1
    );
    assert!(deg < 2.0 && mm < 2.0, "median {deg} deg, {mm} mm");
    assert!(worst.1 < 10.0, "worst {} mm: swapped identities?", worst.1);
}

/// Tracks the fixture sequence with its calibration and labels.
fn track_fixture(seq: &std::path::Path, camera: &std::path::Path, out: &std::path::Path) {
    ok(&[
        "track",
        arg(seq),
        "--camera",
        arg(camera),
        "--marker-size",
        "9",
        "--labels",
        arg(&seq.join("labels.json")),
        "-o",
        arg(out),
    ]);
}

#[test]
fn fixture_sequence_poses_are_not_flipped() {
    let seq = fixture("sequence");
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("tracked.json");
    track_fixture(&seq, &seq.join("camera.yml"), &out);
    let cmp = PoseComparison::new(&read_task(&out), &read_task(&seq.join("truth.json")));
    let flipped = cmp.outliers(5.0, f64::INFINITY);
    assert!(
        flipped * 10 <= cmp.errors.len(),
        "{flipped} of {} poses more than 5 deg off",
        cmp.errors.len()
    );
}

#[test]
fn a_wrong_calibration_file_breaks_the_fixture_tracking() {
    // The same images with the calibration's focal length 20 % short: depths shrink by 20 %.
    let seq = fixture("sequence");
    let dir = tempfile::tempdir().expect("tmp");
    let yml = std::fs::read_to_string(seq.join("camera.yml")).expect("camera.yml");
    let wrong = rescale_focal(&yml, 0.8);
    assert_ne!(wrong, yml, "the focal length was found in camera.yml");
    let cam = dir.path().join("wrong.yml");
    std::fs::write(&cam, wrong).expect("write");
    let out = dir.path().join("tracked.json");
    track_fixture(&seq, &cam, &out);
    let cmp = PoseComparison::new(&read_task(&out), &read_task(&seq.join("truth.json")));
    eprintln!(
        "fixture sequence, focal 20 % short: median {:.3} deg / {:.3} mm",
        cmp.median_deg(),
        cmp.median_mm()
    );
    assert!(cmp.errors.len() > 10, "nothing tracked");
    assert!(cmp.median_mm() > 30.0, "median {} mm", cmp.median_mm());
}

/// camera.yml (OpenCV FileStorage) with fx and fy of `camera_matrix` multiplied by `k`.
fn rescale_focal(yml: &str, k: f64) -> String {
    // camera_matrix: !!opencv-matrix { rows: 3, cols: 3, dt: d, data: [ fx, 0, cx, 0, fy, cy, 0, 0, 1 ] }
    let start = yml
        .find("camera_matrix")
        .expect("camera_matrix in camera.yml");
    let open = start + yml[start..].find('[').expect("data: [");
    let close = open + yml[open..].find(']').expect("]");
    let mut v: Vec<f64> = yml[open + 1..close]
        .split(',')
        .map(|x| x.trim().parse().expect("a number"))
        .collect();
    assert_eq!(v.len(), 9, "3x3 camera matrix");
    v[0] *= k;
    v[4] *= k;
    let data: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
    format!("{}{}{}", &yml[..=open], data.join(", "), &yml[close..])
}

#[test]
fn solving_the_thesis_fixture_writes_axes() {
    let data = fixture("thesis");
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("fit");
    // No restarts (`-r 0`): one staged LM run, to keep the suite short; the restarts only
    // repeat it from perturbed angles.
    ok(&["solve", arg(&data), "-o", arg(&out), "--restarts", "0"]);
    let axes = std::fs::read_to_string(out.join("axes.txt")).expect("axes.txt written");
    let lines: Vec<&str> = axes.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 26, "one axis per joint");
    for (i, l) in lines.iter().enumerate() {
        let nums: Vec<f64> = l
            .split(['{', '}', ','])
            .filter(|s| !s.trim().is_empty())
            .map(|s| {
                s.trim()
                    .parse()
                    .unwrap_or_else(|e| panic!("axes.txt:{}: {s:?}: {e}", i + 1))
            })
            .collect();
        assert_eq!(nums.len(), 6, "axes.txt:{}: {l}", i + 1);
        assert!(
            nums.iter().all(|x| x.is_finite()),
            "axes.txt:{}: {l}",
            i + 1
        );
        let d = (nums[0] * nums[0] + nums[1] * nums[1] + nums[2] * nums[2]).sqrt();
        assert!(
            (d - 1.0).abs() < 1e-6,
            "axes.txt:{}: direction not unit",
            i + 1
        );
    }
    // The whole output reads back as a thesis folder (the fit's angles and the data's poses).
    let fitted = handsynth_kinematics::io::read_task(&out).expect("thesis folder");
    let original = handsynth_kinematics::io::read_task(&data).expect("fixture");
    assert_eq!(fitted.n_frames(), original.n_frames());
}

#[test]
fn the_thesis_fixture_holds_its_truth() {
    // gen-data wrote the truth (anglesTest.txt, axes.txt) beside the poses; it reads back and
    // reproduces the poses by forward kinematics.
    let t = handsynth_kinematics::io::read_task(&fixture("thesis")).expect("fixture");
    let truth = t.truth.as_ref().expect("anglesTest.txt and axes.txt");
    assert_eq!(t.n_frames(), 30);
    let mut worst = (0.0_f64, 0.0_f64);
    for (f, q) in truth.angles.iter().enumerate() {
        let poses = handsynth_kinematics::fk_all(&truth.model, q);
        for (k, p) in poses.iter().enumerate() {
            let m = t.poses[k][f].expect("every pose observed");
            let (a, d) = handsynth_dualquat::pose_distance(p, &m);
            worst = (worst.0.max(a), worst.1.max(d));
        }
    }
    assert!(worst.0 < 1e-6 && worst.1 < 1e-4, "{worst:?}");
}
