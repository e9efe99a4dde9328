use super::*;
use handsynth_dualquat::pose_distance;
use nalgebra::{Matrix6, UnitQuaternion, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A 5-marker cluster already in its own nail frame (centroid at the origin, `M1 → M2` along
/// `x`, `M1, M2, M3` anticlockwise about `z`, as on a flat plate); `M1, M5, M2` lie on one
/// line.
fn geometry() -> Vec<Vector3<f64>> {
    vec![
        Vector3::new(-6.0, 0.0, 0.0),
        Vector3::new(6.0, 0.0, 0.0),
        Vector3::new(0.0, 5.0, 0.0),
        Vector3::new(0.0, -5.0, 0.0),
        Vector3::new(0.0, 0.0, 0.0),
    ]
}

fn names() -> Vec<String> {
    (1..=5).map(|i| format!("M{i}")).collect()
}

fn random_pose(rng: &mut ChaCha8Rng) -> DualQuat {
    let w = Vector3::from_fn(|_, _| rng.random_range(-2.0..2.0));
    let t = Vector3::from_fn(|_, _| rng.random_range(-300.0..300.0));
    DualQuat::from_rotation_translation(&UnitQuaternion::from_scaled_axis(w), &t)
}

/// Marker data of `truth` poses with Gaussian noise `sigma` (mm) on every coordinate.
fn data(truth: &[DualQuat], sigma: f64, rng: &mut ChaCha8Rng) -> MarkerData {
    let normal = rand_distr::Normal::new(0.0, sigma.max(1e-300)).expect("normal");
    let g = geometry();
    MarkerData {
        labels: names(),
        positions: truth
            .iter()
            .map(|t| {
                g.iter()
                    .map(|p| {
                        let e =
                            Vector3::from_fn(
                                |_, _| if sigma > 0.0 { rng.sample(normal) } else { 0.0 },
                            );
                        Some(t.transform_point(p) + e)
                    })
                    .collect()
            })
            .collect(),
        frame_numbers: (1..=truth.len() as i64).collect(),
        rate_hz: 100.0,
        resolution_mm: 0.0,
    }
}

fn cluster(markers: &[&str]) -> Cluster {
    Cluster {
        name: "index".into(),
        markers: markers.iter().map(|m| m.to_string()).collect(),
    }
}

#[test]
fn noise_free_markers_give_the_poses_exactly_with_gaps_as_missing() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let truth: Vec<_> = (0..40).map(|_| random_pose(&mut rng)).collect();
    let mut d = data(&truth, 0.0, &mut rng);
    // Frame 5: two markers seen (too few). Frames 6, 7: only M1, M5, M2 (collinear).
    // Frame 9: M4 and M5 hidden (posed from three). Frame 12: nothing seen.
    d.positions[5] = vec![d.positions[5][0], None, None, d.positions[5][3], None];
    for f in [6, 7] {
        d.positions[f] = vec![
            d.positions[f][0],
            d.positions[f][1],
            None,
            None,
            d.positions[f][4],
        ];
    }
    d.positions[9][3] = None;
    d.positions[9][4] = None;
    d.positions[12] = vec![None; 5];
    d.resolution_mm = 1e-12;
    let tracks = track_clusters(
        &d,
        &[cluster(&["M1", "M2", "M3", "M4", "M5"])],
        &TrackOptions::default(),
    )
    .expect("track");
    let t = &tracks[0];
    for (a, b) in t.geometry.iter().zip(geometry()) {
        assert!((a - b).norm() < 1e-10, "geometry {a} vs {b}");
    }
    for (f, (p, q)) in t.poses.iter().zip(&truth).enumerate() {
        match f {
            5 | 12 => assert_eq!(t.gaps[f], Some(Gap::TooFewMarkers), "frame {f}"),
            6 | 7 => assert_eq!(t.gaps[f], Some(Gap::Collinear), "frame {f}"),
            _ => {
                let (dr, dt) = pose_distance(&p.expect("posed"), q);
                assert!(dr < 1e-12 && dt < 1e-10, "frame {f}: {dr} rad, {dt} mm");
                assert!(t.covariances[f].is_some(), "frame {f}");
            }
        }
    }
    assert_eq!(t.posed(), 36);
    assert_eq!(t.partial(), 1);
    assert_eq!(t.gap_runs(), [(5, 7), (12, 12)]);
    assert_eq!(t.seen[9], 3);
    // No noise and no rounding given: the residual variance is ~0 but the covariance of each
    // fit still comes out (tiny) and positive definite.
    assert!(t.sigma_mm.expect("sigma") < 1e-9);
}

#[test]
fn covariance_is_consistent_with_injected_marker_noise() {
    // Monte Carlo: 2000 frames with σ = 0.05 mm on every coordinate, one marker hidden in a
    // third of them. The normalised errors d' C⁻¹ d of the poses against the truth follow
    // χ² with 6 degrees of freedom: mean 6 (the mean of 2000 has a standard deviation 0.08).
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let sigma = 0.05;
    let truth: Vec<_> = (0..2000).map(|_| random_pose(&mut rng)).collect();
    let mut d = data(&truth, sigma, &mut rng);
    for f in (0..truth.len()).filter(|f| f % 3 == 1) {
        d.positions[f][2 + f % 2] = None;
    }
    let c = cluster(&["M1", "M2", "M3", "M4"]);
    let t = &track_clusters(&d, &[c], &TrackOptions::default()).expect("track")[0];
    let s = t.sigma_mm.expect("sigma");
    assert!((s / sigma - 1.0).abs() < 0.03, "pooled sigma {s}");
    let mut sum = 0.0;
    let mut n = 0;
    for (f, q) in truth.iter().enumerate() {
        let (Some(p), Some(cov)) = (t.poses[f], t.covariances[f]) else {
            panic!("frame {f} not posed")
        };
        let dd = q.inverse_unit() * p;
        let w = dd.rotation().scaled_axis();
        let v = dd.translation();
        let e = Vector6::new(w.x, w.y, w.z, v.x, v.y, v.z);
        let cm = Matrix6::from_fn(|i, j| cov[i][j]);
        sum += (e.transpose() * cm.try_inverse().expect("invertible") * e)[0];
        n += 1;
    }
    let mean = sum / n as f64;
    assert!((mean - 6.0).abs() < 0.4, "mean Mahalanobis {mean}");
    // The partly seen frames are less certain than the fully seen ones.
    let trace = |f: usize| {
        (0..6)
            .map(|i| t.covariances[f].expect("present")[i][i])
            .sum::<f64>()
    };
    assert!(trace(1) > trace(0));
}

#[test]
fn rounding_floors_the_noise_and_units_follow_the_data() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let truth: Vec<_> = (0..10).map(|_| random_pose(&mut rng)).collect();
    let mut d = data(&truth, 0.0, &mut rng);
    d.resolution_mm = 0.01;
    let t = &track_clusters(
        &d,
        &[cluster(&["M1", "M2", "M3"])],
        &TrackOptions::default(),
    )
    .expect("track")[0];
    let s = t.sigma_mm.expect("sigma");
    assert!((s - 0.01 / 12f64.sqrt()).abs() < 1e-12, "{s}");
    // 10 frames of 3 markers: 10 * 3 - 3 residual degrees of freedom.
    assert_eq!(t.dof, 27);
}

#[test]
fn a_cluster_seen_in_one_frame_has_poses_but_no_covariance() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let truth = [random_pose(&mut rng)];
    let d = data(&truth, 0.0, &mut rng);
    let t = &track_clusters(
        &d,
        &[cluster(&["M1", "M2", "M3"])],
        &TrackOptions::default(),
    )
    .expect("track")[0];
    assert!(t.poses[0].is_some());
    assert_eq!(t.dof, 0);
    assert_eq!(t.sigma_mm, None);
    assert_eq!(t.covariances[0], None);
}

#[test]
fn cluster_specs_parse_and_bad_ones_are_refused() {
    let c: Cluster = "index = I1, I2,I3".parse().expect("parse");
    assert_eq!(c.name, "index");
    assert_eq!(c.markers, ["I1", "I2", "I3"]);
    for (spec, needle) in [
        ("index", "expected NAME=M1,M2,M3"),
        ("=A,B,C", "finger name"),
        ("index=A,B", "2 markers"),
        ("index=A,,C", "empty marker name"),
        ("index=A,B,A", "listed twice"),
    ] {
        let e = spec.parse::<Cluster>().expect_err(spec).to_string();
        assert!(e.contains(needle), "{spec}: {e}");
    }
}

#[test]
fn clusters_that_cannot_work_are_refused_with_a_reason() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let truth: Vec<_> = (0..5).map(|_| random_pose(&mut rng)).collect();
    let d = data(&truth, 0.0, &mut rng);
    let opts = TrackOptions::default();
    let e = track_clusters(&d, &[cluster(&["M1", "M2", "X9"])], &opts)
        .expect_err("refused")
        .to_string();
    assert!(
        e.contains("cluster `index`: no marker named `X9`; the file has: M1, M2"),
        "{e}"
    );
    let two = [
        cluster(&["M1", "M2", "M3"]),
        Cluster {
            name: "middle".into(),
            markers: vec!["M3".into(), "M4".into(), "M5".into()],
        },
    ];
    let e = track_clusters(&d, &two, &opts)
        .expect_err("refused")
        .to_string();
    assert!(
        e.contains("cluster `middle`: marker `M3` is also in cluster `index`"),
        "{e}"
    );
    let e = track_clusters(&d, &[cluster(&["M1", "M5", "M2"])], &opts)
        .expect_err("refused")
        .to_string();
    assert!(e.contains("first three markers are on one line"), "{e}");
    let mut holes = d.clone();
    for (f, row) in holes.positions.iter_mut().enumerate() {
        row[f % 3] = None;
    }
    let e = track_clusters(&holes, &[cluster(&["M1", "M2", "M3"])], &opts)
        .expect_err("refused")
        .to_string();
    assert!(
        e.contains("no frame shows all 3 of its markers (M1, M2, M3)"),
        "{e}"
    );
    let mut dup = d.clone();
    dup.labels[3] = "M1".into();
    let e = track_clusters(&dup, &[cluster(&["M1", "M2", "M3"])], &opts)
        .expect_err("refused")
        .to_string();
    assert!(e.contains("more than one marker named `M1`"), "{e}");
}

#[test]
fn marker_files_are_chosen_by_extension() {
    let e = read_markers(Path::new("walk.csv"))
        .expect_err("refused")
        .to_string();
    assert!(e.contains("walk.csv: unknown marker file type"), "{e}");
    let e = read_markers(Path::new("/nonexistent/walk.TRC"))
        .expect_err("refused")
        .to_string();
    assert!(e.contains("/nonexistent/walk.TRC"), "{e}");
    assert_eq!(unit_scale("M"), Some(1000.0));
    assert_eq!(unit_scale("in"), None);
}

/// The TRC reader and the tracker together: a file written here in metres gives the poses.
#[test]
fn trc_text_in_metres_gives_the_poses() {
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let truth: Vec<_> = (0..6).map(|_| random_pose(&mut rng)).collect();
    let d = data(&truth, 0.0, &mut rng);
    let mut text = format!(
        "PathFileType\t4\t(X/Y/Z)\tt.trc\nDataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\n\
         100\t100\t{}\t5\tm\nFrame#\tTime\tM1\t\t\tM2\t\t\tM3\t\t\tM4\t\t\tM5\t\t\n\t\t",
        truth.len()
    );
    text += &(1..=5)
        .map(|i| format!("X{i}\tY{i}\tZ{i}"))
        .collect::<Vec<_>>()
        .join("\t");
    text += "\n\n";
    for (f, row) in d.positions.iter().enumerate() {
        text += &format!("{}\t{:.2}", f + 1, f as f64 / 100.0);
        for p in row {
            let p = p.expect("present") / 1000.0;
            text += &format!("\t{:.12}\t{:.12}\t{:.12}", p.x, p.y, p.z);
        }
        text += "\n";
    }
    let back = trc::parse_trc(&text, Path::new("t.trc")).expect("parse");
    assert!(
        (back.resolution_mm - 1e-9).abs() < 1e-15,
        "{}",
        back.resolution_mm
    );
    let t = &track_clusters(
        &back,
        &[cluster(&["M1", "M2", "M3", "M4"])],
        &TrackOptions::default(),
    )
    .expect("track")[0];
    for (p, q) in t.poses.iter().zip(&truth) {
        let (dr, dt) = pose_distance(&p.expect("present"), q);
        assert!(dr < 1e-9 && dt < 1e-8, "{dr} rad, {dt} mm");
    }
}
