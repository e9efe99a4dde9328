//! Exports identical inputs for `bench/vision_peer.py` and times this crate on them:
//! * `DIR/frames/frame_NNNN.pgm`: rendered 1288x964 frames, five markers (as the criterion
//!   bench), and `DIR/frames/truth.csv` with their true corners;
//! * `DIR/trials.csv`: the §3.6.1 simulation's noisy corners and this crate's errors;
//! * `DIR/rust_timing.json`: median ms per frame of detection + pose (contour and thesis
//!   modes), one thread: wall time, and the thread's CPU time (from
//!   `/proc/thread-self/schedstat`, ns; absent off Linux), which waiting for a core on a
//!   loaded machine does not inflate.
//!
//! `cargo run --release -p handsynth-vision --example export_vision_data -- DIR`

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use handsynth_vision::marker::{detect_markers, DetectorOptions, MarkerMode};
use handsynth_vision::pnp::PoseMethod;
use handsynth_vision::render::{render, RenderOptions};
use handsynth_vision::simulate::{simulate, SimOptions};
use handsynth_vision::testing::{flea2_camera, hand_scene, SCENE_MARKER_MM};

/// This thread's CPU time so far, ns (Linux `schedstat`); `None` where unavailable.
fn thread_cpu_ns() -> Option<u64> {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "bench/data/vision".into()),
    );
    let fdir = dir.join("frames");
    std::fs::create_dir_all(&fdir)?;
    let cam = flea2_camera();
    let n = 8;
    let mut imgs = Vec::new();
    let mut truths = Vec::new();
    let mut truth = String::from("frame,marker,u0,v0,u1,v1,u2,v2,u3,v3\n");
    for f in 0..n {
        let specs = hand_scene(1, f * 5, 50.0);
        let o = RenderOptions {
            blur_sigma_px: 0.8,
            noise_sigma: 0.01,
            clutter: 25,
            seed: f as u64,
            ..RenderOptions::default()
        };
        let img = render(&cam, &specs, &o);
        img.to_luma8()
            .save(fdir.join(format!("frame_{f:04}.pgm")))?;
        for (k, s) in specs.iter().enumerate() {
            if let Some(c) = s.corners_px(&cam) {
                let _ = write!(truth, "{f},{k}");
                for p in c {
                    let _ = write!(truth, ",{:.6},{:.6}", p.x, p.y);
                }
                truth.push('\n');
            }
        }
        imgs.push(img);
        truths.push(
            specs
                .iter()
                .filter_map(|s| s.corners_px(&cam))
                .collect::<Vec<_>>(),
        );
    }
    std::fs::write(fdir.join("truth.csv"), truth)?;
    std::fs::write(dir.join("camera.yml"), cam.to_opencv_yaml())?;

    let mut timing = String::from("{");
    // The thesis mode twice: with Alg. 1's area bounds (50², 150² px²), and with the smallest
    // area set for these ~60 px markers tilted up to 50° (30² px²; `--thesis-area 900,22500`).
    let thesis_area = DetectorOptions::default().thesis_area_px2;
    for (name, mode, area) in [
        ("contour", MarkerMode::Contour, thesis_area),
        ("thesis", MarkerMode::Thesis, thesis_area),
        (
            "thesis_area900",
            MarkerMode::Thesis,
            [900.0, thesis_area[1]],
        ),
    ] {
        let opts = DetectorOptions {
            mode,
            thesis_area_px2: area,
            ..DetectorOptions::default()
        };
        let mut times = Vec::new();
        let mut cpu = Vec::new();
        let (mut found, mut extra) = (0usize, 0usize);
        for rep in 0..5 {
            for (img, truth) in imgs.iter().zip(&truths) {
                let c0 = thread_cpu_ns();
                let t0 = Instant::now();
                let d = detect_markers(img, &cam, SCENE_MARKER_MM, &opts, PoseMethod::Ippe)?;
                times.push(t0.elapsed().as_secs_f64() * 1e3);
                if let (Some(a), Some(b)) = (c0, thread_cpu_ns()) {
                    cpu.push(b.saturating_sub(a) as f64 * 1e-6);
                }
                if rep == 0 {
                    // A true marker is found when some detection has every corner within 1.5 px.
                    let hit = |t: &[nalgebra::Point2<f64>; 4], q: &[nalgebra::Point2<f64>; 4]| {
                        (0..4).any(|k| (0..4).all(|i| (q[(i + k) % 4] - t[i]).norm() < 1.5))
                    };
                    let f = truth
                        .iter()
                        .filter(|t| d.iter().any(|m| hit(t, &m.quad.corners_px)))
                        .count();
                    found += f;
                    extra += d
                        .iter()
                        .filter(|m| !truth.iter().any(|t| hit(t, &m.quad.corners_px)))
                        .count();
                }
            }
        }
        times.sort_by(f64::total_cmp);
        let med = times[times.len() / 2];
        let _ = write!(
            timing,
            "\"{name}_ms_per_frame\": {med:.4}, \"{name}_found\": {found}, \"{name}_extra\": {extra}, "
        );
        if !cpu.is_empty() {
            cpu.sort_by(f64::total_cmp);
            let _ = write!(
                timing,
                "\"{name}_cpu_ms_per_frame\": {:.4}, ",
                cpu[cpu.len() / 2]
            );
        }
    }
    let _ = write!(timing, "\"frames\": {n}, \"markers\": {}}}", n * 5);
    std::fs::write(dir.join("rust_timing.json"), &timing)?;

    let o = SimOptions {
        methods: vec![PoseMethod::Ippe, PoseMethod::Rpp],
        ..SimOptions::default()
    };
    let mut tr = String::from("tilt_deg,sigma_px,trial,u0,v0,u1,v1,u2,v2,u3,v3,ippe_rotation_deg,ippe_translation_mm,oi_rpp_rotation_deg,oi_rpp_translation_mm\n");
    for t in simulate(&o) {
        let _ = write!(tr, "{},{},{}", t.tilt_deg, t.sigma_px, t.trial);
        for c in &t.corners_px {
            let _ = write!(tr, ",{:.10},{:.10}", c.x, c.y);
        }
        for (_, r, d) in &t.errors {
            let _ = write!(tr, ",{:.10},{:.10}", r.to_degrees(), d);
        }
        tr.push('\n');
    }
    std::fs::write(dir.join("trials.csv"), tr)?;
    println!("{timing}");
    Ok(())
}
