//! Each tracked pose's covariance (`track::task_from_frames`) against the truth of rendered
//! frames: every pose of the task carries one, it is a valid covariance, and the squared
//! Mahalanobis distances of the actual pose errors are of the size a 6-DoF Gaussian error
//! gives (mean 6) within a small factor, not orders of magnitude off. (On these renders the
//! corner residuals pooled into σ hold a systematic part that moves the pose less than
//! noise would, so the covariances come out a little conservative: mean near 3.)

use handsynth_dualquat::DualQuat;
use handsynth_kinematics::task::check_covariance;
use handsynth_vision::pnp::covariance::pose_error;
use handsynth_vision::render::{render, RenderOptions};
use handsynth_vision::testing::{flea2_camera, hand_scene, SCENE_MARKER_MM};
use handsynth_vision::track::{task_from_frames, Finger, TrackOptions, Tracker, LAYOUT_ORDER};
use nalgebra::{Matrix3, Matrix6, Vector3};

fn rt(p: &DualQuat) -> (Matrix3<f64>, Vector3<f64>) {
    (*p.rotation().to_rotation_matrix().matrix(), p.translation())
}

#[test]
fn tracked_poses_carry_covariances_that_match_their_errors() {
    let cam = flea2_camera();
    let mut d2 = Vec::new();
    for seed in [3u64, 4, 5] {
        let mut tracker =
            Tracker::new(cam, SCENE_MARKER_MM, TrackOptions::default()).expect("tracker");
        let mut frames = Vec::new();
        let mut truth = Vec::new();
        for frame in 0..30 {
            let specs = hand_scene(seed, frame, 45.0);
            let o = RenderOptions {
                blur_sigma_px: 0.8,
                noise_sigma: 0.01,
                seed: seed * 100 + frame as u64,
                ..RenderOptions::default()
            };
            frames.push(tracker.process(&render(&cam, &specs, &o)).expect("frame"));
            truth.push(specs);
        }
        let names: Vec<String> = (0..frames.len()).map(|i| format!("f{i}")).collect();
        let keep: Vec<usize> = (0..frames.len()).collect();
        eprintln!(
            "seed {seed}: pooled corner sigma {:?} px",
            handsynth_vision::track::pooled_corner_sigma(&frames)
        );
        let task = task_from_frames(&frames, &names, &keep, false, &cam, SCENE_MARKER_MM);
        assert_eq!(
            task.covariances.len(),
            5,
            "seed {seed}: covariances written"
        );
        for (b, finger) in Finger::ALL.iter().enumerate() {
            let k = LAYOUT_ORDER
                .iter()
                .position(|f| f == finger)
                .expect("finger");
            for (f, pose) in task.poses[b].iter().enumerate() {
                let Some(pose) = pose else { continue };
                let c = task.covariances[b][f].expect("every pose has a covariance");
                check_covariance(&c).expect("valid covariance");
                let m = Matrix6::from_fn(|i, j| c[i][j]);
                let (rm, tm) = rt(pose);
                let (rt_, tt) = rt(&truth[f][k].camera_from_marker);
                let e = pose_error((&rt_, &tt), (&rm, &tm));
                let inv = m.cholesky().expect("positive definite").inverse();
                d2.push((e.transpose() * inv * e)[0]);
            }
        }
    }
    assert!(d2.len() >= 300, "{} poses", d2.len());
    d2.sort_by(f64::total_cmp);
    let mean = d2.iter().sum::<f64>() / d2.len() as f64;
    let median = d2[d2.len() / 2];
    eprintln!("{} poses: mean d² {mean:.2}, median {median:.2}", d2.len());
    assert!((1.0..=20.0).contains(&mean), "mean {mean}, median {median}");
}
