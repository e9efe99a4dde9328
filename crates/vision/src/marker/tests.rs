use super::*;
use crate::render::{render, MarkerSpec, RenderOptions};
use crate::testing::{flea2_camera, hand_scene};

fn opts(seed: u64) -> RenderOptions {
    RenderOptions {
        blur_sigma_px: 0.8,
        noise_sigma: 0.01,
        clutter: 25,
        seed,
        ..RenderOptions::default()
    }
}

/// Largest corner error of each true marker's best-matching detection, px.
fn match_errors(specs: &[MarkerSpec], quads: &[Quad], cam: &Camera) -> Vec<Option<f64>> {
    specs
        .iter()
        .map(|s| {
            let truth = s.corners_px(cam)?;
            quads
                .iter()
                .flat_map(|q| (0..4).map(move |k| q.rotated(k)))
                .map(|q| {
                    (0..4)
                        .map(|i| (q.corners_px[i] - truth[i]).norm())
                        .fold(0.0, f64::max)
                })
                .min_by(f64::total_cmp)
                .filter(|e| *e < 3.0)
        })
        .collect()
}

#[test]
fn contour_mode_finds_all_markers_with_subpixel_corners() {
    let cam = flea2_camera();
    let mut worst: f64 = 0.0;
    for frame in 0..6 {
        let specs = hand_scene(11, frame * 7, 50.0);
        let img = render(&cam, &specs, &opts(frame as u64));
        let quads = detect_quads(&img, Some(&cam), &DetectorOptions::default());
        let errs = match_errors(&specs, &quads, &cam);
        for (i, e) in errs.iter().enumerate() {
            let e = e.unwrap_or_else(|| panic!("frame {frame}: marker {i} not found"));
            worst = worst.max(e);
        }
        assert!(
            quads.len() <= specs.len() + 1,
            "frame {frame}: {} quads",
            quads.len()
        );
    }
    assert!(worst < 0.5, "worst corner error {worst} px");
}

#[test]
fn patterned_markers_count_by_their_outer_corners() {
    let cam = flea2_camera();
    let mut specs = hand_scene(5, 3, 30.0);
    let bits: Vec<bool> = (0..36)
        .map(|i| {
            let (r, c) = (i / 6, i % 6);
            r > 0 && r < 5 && c > 0 && c < 5 && (r * 7 + c * 3) % 3 != 0
        })
        .collect();
    for s in &mut specs {
        s.pattern = Some((6, bits.clone()));
    }
    let img = render(&cam, &specs, &opts(1));
    let quads = detect_quads(&img, Some(&cam), &DetectorOptions::default());
    for (i, e) in match_errors(&specs, &quads, &cam).iter().enumerate() {
        assert!(e.is_some_and(|e| e < 0.5), "marker {i}: {e:?}");
    }
}

#[test]
fn thesis_mode_finds_large_markers() {
    let cam = flea2_camera();
    // Thesis Alg. 1 accepts areas 50²..150² px: bring the hand closer (about 85 px markers).
    let specs: Vec<MarkerSpec> = hand_scene(2, 0, 25.0)
        .into_iter()
        .map(|mut s| {
            let t = s.camera_from_marker.translation();
            let r = s.camera_from_marker.rotation();
            let t = nalgebra::Vector3::new(t.x * 0.7, t.y * 0.7, t.z * 0.72);
            s.camera_from_marker = handsynth_dualquat::DualQuat::from_rotation_translation(&r, &t);
            s
        })
        .collect();
    let o = RenderOptions {
        clutter: 0,
        ..opts(3)
    };
    let img = render(&cam, &specs, &o);
    let d = DetectorOptions {
        mode: MarkerMode::Thesis,
        ..DetectorOptions::default()
    };
    let quads = detect_quads(&img, Some(&cam), &d);
    let errs = match_errors(&specs, &quads, &cam);
    let found = errs.iter().filter(|e| e.is_some()).count();
    assert!(found >= 4, "thesis mode found {found}/5: {errs:?}");
}

#[test]
fn wrong_image_size_is_refused() {
    let cam = flea2_camera();
    let img = GrayImage::filled(100, 100, 0.5);
    assert!(matches!(
        detect_markers(
            &img,
            &cam,
            9.0,
            &DetectorOptions::default(),
            PoseMethod::Ippe
        ),
        Err(Error::ImageSize { .. })
    ));
}

/// The bench scene (~60 px markers tilted up to 50°): with Alg. 1's area bounds moved down to
/// this camera's markers, the thesis mode returns the black squares themselves, not sets of
/// two black-square and two white-square corners of one marker (which the strict contrast
/// test refuses), with corners refined to the edges.
#[test]
fn thesis_mode_with_area_for_the_camera_finds_tilted_markers() {
    let cam = flea2_camera();
    let d = DetectorOptions {
        mode: MarkerMode::Thesis,
        thesis_area_px2: [30.0 * 30.0, heuristic::MAX_AREA_PX2],
        ..DetectorOptions::default()
    };
    let (mut found, mut worst) = (0, 0.0f64);
    for frame in 0..3 {
        let specs = hand_scene(1, frame * 5, 50.0);
        let o = RenderOptions {
            clutter: 0,
            ..opts(frame as u64)
        };
        let img = render(&cam, &specs, &o);
        let quads = detect_quads(&img, Some(&cam), &d);
        for e in match_errors(&specs, &quads, &cam).into_iter().flatten() {
            found += 1;
            worst = worst.max(e);
        }
        // Every returned quad is a marker's black square.
        assert!(
            quads.len() <= specs.len(),
            "frame {frame}: {} quads",
            quads.len()
        );
    }
    assert!(found >= 14, "thesis mode found {found}/15");
    assert!(worst < 1.5, "worst corner error {worst} px");
}

#[test]
fn strict_contrast_refuses_a_quad_mixing_black_and_white_corners() {
    let cam = flea2_camera();
    let spec = hand_scene(1, 0, 0.0).swap_remove(1);
    let o = RenderOptions {
        clutter: 0,
        ..opts(1)
    };
    let img = render(&cam, std::slice::from_ref(&spec), &o);
    let black = spec.corners_px(&cam).expect("in view");
    let white = MarkerSpec::plain(spec.camera_from_marker, 1.5 * spec.side_mm)
        .corners_px(&cam)
        .expect("in view");
    let d = DetectorOptions::default();
    assert!(contour::rim_contrast_strict(&img, &black) > d.min_contrast);
    // Two corners of the black square and the two opposite corners of the white one.
    let mixed = [black[0], black[1], white[2], white[3]];
    assert!(
        contour::rim_contrast_strict(&img, &mixed) < d.min_contrast,
        "mixed quad contrast {}",
        contour::rim_contrast_strict(&img, &mixed)
    );
}
