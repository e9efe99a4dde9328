//! Detection + pose per 1288x964 frame with five markers, one thread (issue target: 5 ms),
//! the contour mode beside the thesis mode (Alg. 1), and per-stage timings.
//!
//! `cargo bench -p handsynth-vision --bench bench_detect`

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use handsynth_vision::marker::{detect_markers, DetectorOptions, MarkerMode};
use handsynth_vision::pnp::PoseMethod;
use handsynth_vision::render::{render, RenderOptions};
use handsynth_vision::testing::{flea2_camera, hand_scene, SCENE_MARKER_MM};
use handsynth_vision::track::{TrackOptions, Tracker};
use std::hint::black_box;

fn frames(n: usize) -> Vec<handsynth_vision::GrayImage> {
    let cam = flea2_camera();
    (0..n)
        .map(|f| {
            let o = RenderOptions {
                blur_sigma_px: 0.8,
                noise_sigma: 0.01,
                clutter: 25,
                seed: f as u64,
                ..RenderOptions::default()
            };
            render(&cam, &hand_scene(1, f * 5, 50.0), &o)
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let cam = flea2_camera();
    let imgs = frames(8);
    let mut g = c.benchmark_group("detect_1288x964_5_markers");
    g.sample_size(30);
    for (name, mode) in [
        ("contour", MarkerMode::Contour),
        ("thesis_alg1", MarkerMode::Thesis),
    ] {
        let opts = DetectorOptions {
            mode,
            ..DetectorOptions::default()
        };
        let mut i = 0;
        g.bench_function(name, |b| {
            b.iter(|| {
                i = (i + 1) % imgs.len();
                let found =
                    detect_markers(&imgs[i], &cam, SCENE_MARKER_MM, &opts, PoseMethod::Ippe);
                black_box(found.map(|v| v.len()).unwrap_or(0))
            })
        });
    }
    g.bench_function("contour_pose_rpp", |b| {
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) % imgs.len();
            let found = detect_markers(
                &imgs[i],
                &cam,
                SCENE_MARKER_MM,
                &DetectorOptions::default(),
                PoseMethod::Rpp,
            );
            black_box(found.map(|v| v.len()).unwrap_or(0))
        })
    });
    // Consecutive frames: the tracker has seen two frames (labels, velocities) and times the
    // third: region-of-interest detection, descriptors, assignment, poses.
    let seq: Vec<_> = (0..3)
        .map(|f| {
            let o = RenderOptions {
                blur_sigma_px: 0.8,
                noise_sigma: 0.01,
                clutter: 25,
                seed: 50 + f as u64,
                ..RenderOptions::default()
            };
            render(&cam, &hand_scene(1, f, 50.0), &o)
        })
        .collect();
    g.bench_function("track_frame_with_descriptors", |b| {
        b.iter_batched(
            || {
                let mut t =
                    Tracker::new(cam, SCENE_MARKER_MM, TrackOptions::default()).expect("tracker");
                let _ = t.process(&seq[0]);
                let _ = t.process(&seq[1]);
                t
            },
            |mut t| black_box(t.process(&seq[2]).map(|o| o.markers.len()).unwrap_or(0)),
            BatchSize::SmallInput,
        )
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
